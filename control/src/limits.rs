//! Bounds on everything an outsider controls: file sizes, nesting, run length, recorded rows,
//! error excerpts. One module so that the CLI, the controller runtime, the FMU and the service
//! refuse the same inputs with the same messages.
//!
//! Every limit is a named constant; the helpers check against it and say which limit, the value
//! asked for and what to change. Nothing here allocates in proportion to an untrusted number.

use std::io::Read;
use std::path::Path;

/// Largest URDF file read (bytes). Real arm descriptions are tens of kilobytes (meshes are
/// separate files); 8 MiB leaves room for generated models with many thousand links.
pub const MAX_URDF_BYTES: u64 = 8 << 20;
/// Largest scenario file read (bytes). Ours are about 3 kB.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// Largest list of states read (`brace inspect --states`; read and evaluated one state at a time).
pub const MAX_STATE_LIST_BYTES: u64 = 1 << 30;
/// Largest service or Zenoh configuration file read (bytes). Ours are about 2 kB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Deepest element nesting accepted in a URDF (`<robot><link><inertial><origin>` is 4).
pub const MAX_URDF_DEPTH: usize = 32;
/// Most XML nodes (elements, text, comments) accepted in a URDF document.
pub const MAX_URDF_NODES: u32 = 2_000_000;
/// Most control steps of one simulated run (e.g. 5000 s at 1 kHz).
pub const MAX_CONTROL_STEPS: u64 = 5_000_000;
/// Most plant integration steps of one simulated run (e.g. 5000 s at 4 kHz).
pub const MAX_PLANT_STEPS: u64 = 20_000_000;
/// Most rows of a recorded time series (`timeseries.csv`), written as they are made.
pub const MAX_RECORDED_ROWS: u64 = 1_000_000;
/// Most rows kept in memory per run for plots (decimated; independent of the run length).
pub const MAX_PLOT_ROWS: usize = 4096;
/// Longest link or joint name accepted in a URDF (bytes): names are quoted in messages.
pub const MAX_NAME_BYTES: usize = 256;
/// Longest excerpt of user text quoted in an error message (characters).
pub const EXCERPT_CHARS: usize = 80;
/// Smallest position range `upper - lower` of a revolute or prismatic joint on the chain (rad or
/// m): narrower joints cannot move (inverse kinematics keeps 1e-6 from each limit), so the URDF
/// loader refuses them and asks for `type="fixed"`.
pub const MIN_JOINT_RANGE: f64 = 2e-6;

/// A file that could not be read within its limit.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The operating system refused.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// More bytes than the limit (the read stops one byte past it).
    #[error("is larger than the limit of {limit} bytes ({what}); refusing to read further")]
    TooLarge {
        /// The limit (bytes).
        limit: u64,
        /// What kind of file, e.g. `URDF`.
        what: &'static str,
    },
    /// Not UTF-8 text.
    #[error("is not UTF-8 text (byte {offset})")]
    NotText {
        /// Offset of the first bad byte.
        offset: usize,
    },
}

impl From<ReadError> for std::io::Error {
    fn from(e: ReadError) -> Self {
        match e {
            ReadError::Io(e) => e,
            other => std::io::Error::other(other.to_string()),
        }
    }
}

/// Opens `path` for reading if it is a regular file, after following symbolic links; anything
/// else is refused before it is opened, naming what it is: opening a FIFO blocks until a writer
/// comes, and a device such as `/dev/zero` never ends. The opened file is checked again (`fstat`),
/// so a file replaced between the two looks is refused too.
pub fn open_regular(path: &Path) -> std::io::Result<std::fs::File> {
    fn kind(t: std::fs::FileType) -> Option<&'static str> {
        use std::os::unix::fs::FileTypeExt;
        if t.is_file() {
            None
        } else if t.is_dir() {
            Some("is a directory")
        } else if t.is_fifo() {
            Some("is a FIFO (named pipe), not a regular file")
        } else if t.is_char_device() || t.is_block_device() {
            Some("is a device, not a regular file")
        } else if t.is_socket() {
            Some("is a socket, not a regular file")
        } else {
            Some("is not a regular file")
        }
    }
    if let Some(what) = kind(std::fs::metadata(path)?.file_type()) {
        return Err(std::io::Error::other(what));
    }
    let file = std::fs::File::open(path)?;
    if let Some(what) = kind(file.metadata()?.file_type()) {
        return Err(std::io::Error::other(what));
    }
    Ok(file)
}

/// Reads a whole text file, refusing anything but a regular file ([`open_regular`]), files
/// larger than `limit` bytes (at most `limit + 1` bytes are read, whatever the file's size says)
/// and non-UTF-8 content.
pub fn read_text_bounded(path: &Path, limit: u64, what: &'static str) -> Result<String, ReadError> {
    let file = open_regular(path)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge { limit, what });
    }
    String::from_utf8(bytes).map_err(|e| ReadError::NotText { offset: e.utf8_error().valid_up_to() })
}

/// A number for a message: as Rust prints it when that is short, in exponent form otherwise
/// (`1e308` rather than its 309 digits, `1e-300` rather than 300 zeros).
pub fn num(v: f64) -> String {
    let plain = format!("{v}");
    if plain.len() <= 24 {
        plain
    } else {
        format!("{v:e}")
    }
}

/// At most `max` characters of `text`, control characters escaped, with `...` when cut.
pub fn excerpt(text: &str, max: usize) -> String {
    let mut out = String::new();
    for (count, c) in text.chars().enumerate() {
        if count == max {
            out.push_str("...");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// 1-based line and column (in characters) of byte `offset` in `text`. Linear in `offset`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = 1 + before.bytes().filter(|&b| b == b'\n').count();
    (line, before[line_start..].chars().count() + 1)
}

/// The excerpt of the line of `text` that holds byte `offset`, at most [`EXCERPT_CHARS`]
/// characters, starting a little before `offset` on long lines.
pub fn line_excerpt(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = &text[start..end];
    let column = offset - start;
    // Start up to a third of the excerpt before the offset, on a character boundary.
    let mut from = column.saturating_sub(EXCERPT_CHARS / 3);
    while !line.is_char_boundary(from) {
        from -= 1;
    }
    let prefix = if from > 0 { "..." } else { "" };
    format!("{prefix}{}", excerpt(&line[from..], EXCERPT_CHARS))
}

/// How long a simulated run is, checked against the limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunSize {
    /// Control steps.
    pub control_steps: u64,
    /// Plant steps per control step.
    pub plant_substeps: u64,
    /// A row is recorded every this many control steps.
    pub record_every: u64,
    /// Rows recorded (the first step, every `record_every`-th and the last).
    pub rows: u64,
}

/// Why a run's size is refused: the field to change and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{problem}")]
pub struct RunSizeError {
    /// The scenario field (`timing.duration`, `timing.plant_rate`, ...).
    pub field: &'static str,
    /// What is wrong and what would be accepted.
    pub problem: String,
}

fn whole_ratio(a: f64, b: f64) -> Option<u64> {
    let ratio = a / b;
    let rounded = ratio.round();
    ((ratio - rounded).abs() <= 1e-9 * rounded.max(1.0) && (1.0..1e15).contains(&rounded)).then_some(rounded as u64)
}

/// Checks a run's timing (s and Hz, all finite and positive) and sizes it: at least one control
/// step, `plant_rate` a whole multiple of `control_rate`, `record_rate` a whole divisor of it, and
/// the control steps, plant steps and recorded rows within [`MAX_CONTROL_STEPS`],
/// [`MAX_PLANT_STEPS`] and [`MAX_RECORDED_ROWS`].
pub fn run_size(duration: f64, control_rate: f64, plant_rate: f64, record_rate: f64) -> Result<RunSize, RunSizeError> {
    let err = |field: &'static str, problem: String| Err(RunSizeError { field, problem });
    for (field, v) in [
        ("timing.duration", duration),
        ("timing.control_rate", control_rate),
        ("timing.plant_rate", plant_rate),
        ("timing.record_rate", record_rate),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return err(field, format!("expected a positive number, got {v}"));
        }
    }
    let steps = (duration * control_rate).round();
    if steps < 1.0 {
        return err(
            "timing.duration",
            format!(
                "{duration} s at {control_rate} Hz is less than one control step; expected at least 1 / control_rate = {} s",
                1.0 / control_rate
            ),
        );
    }
    if steps > MAX_CONTROL_STEPS as f64 {
        return err("timing.duration", format!("{duration} s at {control_rate} Hz is {steps:.3e} control steps; at most {MAX_CONTROL_STEPS:.0e} (limits::MAX_CONTROL_STEPS), i.e. duration <= {} s", MAX_CONTROL_STEPS as f64 / control_rate));
    }
    let control_steps = steps as u64;
    let Some(plant_substeps) = whole_ratio(plant_rate, control_rate) else {
        return err("timing.plant_rate", format!("expected a whole multiple of control_rate ({control_rate} Hz), got {plant_rate}"));
    };
    let plant_steps = control_steps as f64 * plant_substeps as f64;
    if plant_steps > MAX_PLANT_STEPS as f64 {
        return err("timing.plant_rate", format!("{duration} s at {plant_rate} Hz is {plant_steps:.3e} plant steps; at most {MAX_PLANT_STEPS:.0e} (limits::MAX_PLANT_STEPS): lower plant_rate or duration"));
    }
    if record_rate > control_rate * (1.0 + 1e-12) {
        return err("timing.record_rate", format!("expected at most control_rate ({control_rate} Hz), got {record_rate}"));
    }
    let Some(record_every) = whole_ratio(control_rate, record_rate) else {
        return err("timing.record_rate", format!("expected control_rate ({control_rate} Hz) divided by a whole number, got {record_rate} (control_rate / record_rate = {:.4}); e.g. {} Hz", control_rate / record_rate, control_rate / (control_rate / record_rate).round().max(1.0)));
    };
    let rows = (control_steps - 1) / record_every + 1 + u64::from((control_steps - 1) % record_every != 0);
    if rows > MAX_RECORDED_ROWS {
        return err(
            "timing.record_rate",
            format!("{duration} s at {record_rate} Hz is {rows} recorded rows; at most {MAX_RECORDED_ROWS} (limits::MAX_RECORDED_ROWS)"),
        );
    }
    Ok(RunSize { control_steps, plant_substeps, record_every, rows })
}

/// A counter of work units (loop iterations over input the caller does not control), per thread,
/// so tests can bound the work of a reader by a count instead of wall time.
pub mod work {
    use std::cell::Cell;

    thread_local! {
        static UNITS: Cell<u64> = const { Cell::new(0) };
    }

    /// Adds `units` to this thread's counter.
    #[inline]
    pub fn charge(units: u64) {
        UNITS.with(|u| u.set(u.get().saturating_add(units)));
    }

    /// Runs `f` and returns its result with the work units it charged on this thread.
    pub fn measure<R>(f: impl FnOnce() -> R) -> (R, u64) {
        let before = UNITS.with(Cell::get);
        let result = f();
        (result, UNITS.with(Cell::get) - before)
    }
}

/// Up to `max` names joined by ", ", then "and N more": lists in messages stay short.
pub fn name_list<'a>(names: impl IntoIterator<Item = &'a str>, max: usize) -> String {
    let mut out = String::new();
    let mut extra = 0usize;
    for (i, name) in names.into_iter().enumerate() {
        if i < max {
            if i > 0 {
                out.push_str(", ");
            }
            out.push_str(&excerpt(name, EXCERPT_CHARS));
        } else {
            extra += 1;
        }
    }
    if extra > 0 {
        out.push_str(&format!(" and {extra} more"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_size_counts_rows_and_refuses_what_does_not_fit() {
        let s = run_size(1.5, 1000.0, 2000.0, 100.0).unwrap();
        assert_eq!((s.control_steps, s.plant_substeps, s.record_every, s.rows), (1500, 2, 10, 151));
        assert_eq!(run_size(1.0, 1000.0, 1000.0, 1000.0).unwrap().rows, 1000);
        assert_eq!(run_size(0.0004, 1000.0, 2000.0, 100.0).unwrap_err().field, "timing.duration");
        assert_eq!(run_size(1e5, 1000.0, 2000.0, 100.0).unwrap_err().field, "timing.duration");
        assert_eq!(run_size(10.0, 1000.0, 1e8, 100.0).unwrap_err().field, "timing.plant_rate");
        assert_eq!(run_size(4000.0, 1000.0, 1000.0, 1000.0).unwrap_err().field, "timing.record_rate");
        let e = run_size(10.0, 1000.0, 2000.0, 300.0).unwrap_err();
        assert!(e.field == "timing.record_rate" && e.problem.contains("3.3333"), "{e}");
    }

    #[test]
    fn excerpts_are_short_and_escaped() {
        let long = "x".repeat(10_000);
        assert_eq!(excerpt(&long, 5), "xxxxx...");
        assert_eq!(excerpt("a\nb", 10), "a\\nb");
        let text = format!("ok\n{}BAD{}\n", "y".repeat(5000), "z".repeat(5000));
        let e = line_excerpt(&text, 3 + 5000);
        assert!(e.len() < 2 * EXCERPT_CHARS && e.contains("BAD"), "{e}");
        assert_eq!(line_column(&text, 3 + 5000), (2, 5001));
    }
}
