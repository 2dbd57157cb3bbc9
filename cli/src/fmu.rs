//! `brace fmu SCENARIO -o FILE.fmu [--method M] [--lib PATH] [--fmi-version 2|3]`: packs the
//! controller as an FMI 2.0 (default) or FMI 3.0 Co-Simulation FMU, and writes the cross-check files `<M>_in.csv`, `<M>_ref.csv`, `<M>_ref.opt`
//! beside it.
//!
//! The FMU's shared library is the `brace-fmu-export` crate's cdylib (`libbrace_fmu.so`), found
//! next to the `brace` binary or given with `--lib`; this program does not link it. The contents
//! (modelDescription.xml, documentation, resources, GUID) come from `brace-fmu-package`, which the
//! FMU also uses to check its GUID at `fmi2Instantiate`.

use brace_control::controllers::Method;
use brace_control::scenario::Scenario;
use brace_control::simulation::{simulate_with, Record};
use brace_fmu_package::FmuContents;
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The cdylib's file name as cargo builds it.
pub const LIBRARY_FILE: &str = "libbrace_fmu.so";
/// The cross-check rules' size limit for each reference file (bytes).
pub const CROSS_CHECK_MAX_BYTES: usize = 1_000_000;

/// Arguments of `brace fmu`.
#[derive(Args, Debug)]
pub struct FmuArgs {
    /// Scenario file (TOML), e.g. robots/scenarios/heavy-lift.toml.
    scenario: PathBuf,
    /// The FMU to write (FILE.fmu); the cross-check files go beside it.
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Start value of the FMU's `method` parameter: mke, mke-damped, proposed or proposed-descent.
    #[arg(long, default_value = "proposed")]
    method: Method,
    /// The FMU library (default: libbrace_fmu.so next to the brace binary).
    #[arg(long)]
    lib: Option<PathBuf>,
    /// FMI version of the FMU: 2 (FMI 2.0, scalar variables) or 3 (FMI 3.0, arrays). The same
    /// library serves both.
    #[arg(long = "fmi-version", default_value = "2", value_parser = clap::builder::PossibleValuesParser::new(["2", "3"]))]
    fmi_version: String,
}

fn find_library(lib: Option<&Path>) -> Result<PathBuf, String> {
    let build = "build it with `cargo build --release -p brace-fmu-export` (it lands next to target/release/brace), or pass --lib PATH";
    if let Some(p) = lib {
        return match std::fs::metadata(p) {
            Ok(m) if m.is_file() => Ok(p.to_path_buf()),
            Ok(_) => Err(format!("--lib {}: not a regular file (a device, a FIFO or a folder); {build}", p.display())),
            Err(e) => Err(format!("--lib {}: {e}; {build}", p.display())),
        };
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate the brace binary: {e}"))?;
    let dir = exe.parent().ok_or("the brace binary has no folder")?;
    let candidate = dir.join(LIBRARY_FILE);
    if candidate.is_file() {
        Ok(candidate)
    } else {
        Err(format!("the FMU library {LIBRARY_FILE} is not next to {} ; {build}", exe.display()))
    }
}

/// Writes the FMU zip (atomically: a temporary file renamed into place).
/// A writer that fails once and then swallows: the first error goes back to the caller, and a
/// `ZipWriter` dropped after it finalises into nothing, silently (it would print
/// `ZipWriter drop failed` to stderr when its own finish fails).
struct FailOnce<W: Write> {
    inner: W,
    failed: bool,
}

impl<W: Write> Write for FailOnce<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.failed {
            return Ok(buf.len());
        }
        self.inner.write(buf).inspect_err(|_| self.failed = true)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        if self.failed {
            return Ok(());
        }
        self.inner.flush().inspect_err(|_| self.failed = true)
    }
}

impl<W: Write + std::io::Seek> std::io::Seek for FailOnce<W> {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        if self.failed {
            return Ok(0);
        }
        self.inner.seek(pos).inspect_err(|_| self.failed = true)
    }
}

/// Writes the FMU into `tmp` (the caller renames it).
fn write_fmu(contents: &FmuContents, library: &[u8], fmi3: bool, tmp: &Path) -> Result<(), String> {
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let file = std::fs::File::create(tmp)?;
        let mut zip = zip::ZipWriter::new(FailOnce { inner: std::io::BufWriter::new(file), failed: false });
        let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        let mut add = |name: &str, bytes: &[u8]| -> Result<(), Box<dyn std::error::Error>> {
            zip.start_file(name, options)?;
            zip.write_all(bytes)?;
            Ok(())
        };
        if fmi3 {
            add("modelDescription.xml", contents.model_description_3.as_bytes())?;
            add(&format!("binaries/x86_64-linux/{}.so", contents.model_identifier), library)?;
        } else {
            add("modelDescription.xml", contents.model_description.as_bytes())?;
            add(&format!("binaries/linux64/{}.so", contents.model_identifier), library)?;
        }
        for (name, bytes) in &contents.resources {
            add(&format!("resources/{name}"), bytes)?;
        }
        add("documentation/index.html", contents.documentation.as_bytes())?;
        let mut sink = zip.finish()?;
        sink.flush()?;
        sink.inner.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        Ok(())
    })();
    result.map_err(|e| e.to_string())
}

/// The cross-check files of one `brace simulate` run recorded at every control step: inputs
/// (`q.*`, `qd.*` of the physical joints), reference outputs (`tau.*`, each row the answer to
/// that row's inputs), options. Rows stop before either CSV would pass `max_bytes`.
pub fn cross_check_files(scenario: &Scenario, method: Method, max_bytes: usize) -> Result<(String, String, String, usize), String> {
    let mut s = scenario.clone();
    s.record_rate = s.control_rate;
    let physical: Vec<usize> = (0..s.model.nv()).filter(|&i| !s.model.joints[i].is_virtual).collect();
    let name = |prefix: &str, i: usize| format!("\"{prefix}.{}\"", s.model.joints[i].name);
    let mut input = String::from("\"time\"");
    let mut reference = String::from("\"time\"");
    for &i in &physical {
        input.push(',');
        input.push_str(&name("q", i));
    }
    for &i in &physical {
        input.push(',');
        input.push_str(&name("qd", i));
    }
    for &i in &physical {
        reference.push(',');
        reference.push_str(&name("tau", i));
    }
    input.push('\n');
    reference.push('\n');
    let (mut rows, mut full, mut last_time) = (0usize, false, 0.0);
    // Rows are written as the run makes them; past the size limit the run goes on unrecorded.
    simulate_with(
        &s,
        method,
        |_| {},
        |r: &Record| {
            if full {
                return Ok::<(), std::convert::Infallible>(());
            }
            let mut a = format!("{:?}", r.time);
            for &i in &physical {
                a.push_str(&format!(",{:?}", r.q[i]));
            }
            for &i in &physical {
                a.push_str(&format!(",{:?}", r.qd[i]));
            }
            a.push('\n');
            let mut b = format!("{:?}", r.time);
            for tau in &r.outputs.tau {
                b.push_str(&format!(",{tau:?}"));
            }
            b.push('\n');
            if input.len() + a.len() > max_bytes || reference.len() + b.len() > max_bytes {
                full = true;
                return Ok(());
            }
            input.push_str(&a);
            reference.push_str(&b);
            rows += 1;
            last_time = r.time;
            Ok(())
        },
    )
    .map_err(|e| e.to_string())?;
    if rows == 0 {
        return Err("not one row of the cross-check files fits in 1 MB".into());
    }
    let dt = 1.0 / s.control_rate;
    let stop = last_time;
    let options = format!("StartTime, 0.0\nStopTime, {stop:?}\nStepSize, {dt:?}\nRelTol, 1e-06\n");
    Ok((input, reference, options, rows))
}

/// The partial file of `path`: written first, renamed over `path` only when every file of the
/// set is written.
fn partial(path: &Path) -> std::path::PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    path.with_file_name(name)
}

/// Writes every `(path, how)` to its partial file, then renames them all: on any failure no file
/// of the set is replaced and no partial file is left.
/// Writes one file of a set to the path it is given.
type WriteTo<'a> = &'a dyn Fn(&Path) -> Result<(), String>;

fn write_all_or_nothing(files: &[(&Path, WriteTo)]) -> Result<(), String> {
    let mut written = Vec::new();
    let cleanup = |written: &[std::path::PathBuf]| {
        for p in written {
            let _ = std::fs::remove_file(p);
        }
    };
    for (path, write) in files {
        if path.is_dir() {
            cleanup(&written);
            return Err(format!("{}: is a directory", path.display()));
        }
        let tmp = partial(path);
        written.push(tmp.clone());
        if let Err(e) = write(&tmp) {
            cleanup(&written);
            return Err(format!("{}: {e}", path.display()));
        }
    }
    for ((path, _), tmp) in files.iter().zip(&written) {
        if let Err(e) = std::fs::rename(tmp, path) {
            cleanup(&written);
            return Err(format!("{}: {e}", path.display()));
        }
    }
    Ok(())
}

/// `brace fmu`.
pub fn run(args: &FmuArgs) -> Result<(), crate::output::Failure> {
    let line = pack(args)?;
    crate::output::print(&line)
}

/// Packs and writes everything; the line to print.
fn pack(args: &FmuArgs) -> Result<String, String> {
    if args.output.extension().and_then(|e| e.to_str()) != Some("fmu") {
        return Err(format!("-o {}: the FMU file name must end in .fmu", args.output.display()));
    }
    let library_path = find_library(args.lib.as_deref())?;
    let library = std::fs::read(&library_path).map_err(|e| format!("{}: {e}", library_path.display()))?;
    if !library.starts_with(b"\x7fELF") {
        return Err(format!("{}: not an ELF shared library", library_path.display()));
    }
    let contents = brace_fmu_package::stage(&args.scenario, args.method).map_err(|e| e.to_string())?;
    let (input, reference, options, rows) = cross_check_files(&contents.scenario, args.method, CROSS_CHECK_MAX_BYTES)?;
    let dir = args.output.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let m = &contents.model_identifier;
    let paths: Vec<std::path::PathBuf> =
        ["_in.csv", "_ref.csv", "_ref.opt"].iter().map(|suffix| dir.join(format!("{m}{suffix}"))).collect();
    let text_writer = |text: &str| {
        let text = text.to_string();
        move |tmp: &Path| std::fs::write(tmp, &text).map_err(|e| e.to_string())
    };
    let (w_in, w_ref, w_opt) = (text_writer(&input), text_writer(&reference), text_writer(&options));
    let fmi3 = args.fmi_version == "3";
    let w_fmu = |tmp: &Path| write_fmu(&contents, &library, fmi3, tmp);
    write_all_or_nothing(&[(&args.output, &w_fmu), (&paths[0], &w_in), (&paths[1], &w_ref), (&paths[2], &w_opt)])?;
    let total = (contents.scenario.duration * contents.scenario.control_rate).round() as usize;
    let (version, token, variables) = if fmi3 {
        let runtime = brace_control::runtime::Runtime::new(
            &contents.scenario.controller_setup(),
            brace_control::runtime::RuntimeOptions::new(args.method),
        )
        .map_err(|e| e.to_string())?;
        ("FMI 3.0, instantiationToken", &contents.instantiation_token, brace_fmu_package::fmi3::variables(runtime.variables()).len() + 1)
    } else {
        ("FMI 2.0, GUID", &contents.guid, contents.model_description.matches("<ScalarVariable").count())
    };
    Ok(format!(
        "{}: modelIdentifier {m}, {version} {token}, method {}, {variables} variables; {m}_in.csv / {m}_ref.csv: {rows} of {total} control steps{}\n",
        args.output.display(),
        args.method,
        if rows < total { " (a prefix: the cross-check rules allow 1 MB per file)" } else { "" }
    ))
}
