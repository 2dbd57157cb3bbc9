//! Everything `brace` writes: stdout (a closed pipe ends the program quietly, a full device is an
//! error), stderr (best effort, never a panic) and files (written to a temporary name beside the
//! target and renamed on success, so a failed write never leaves a truncated file; every error
//! names the file).

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Exit status when stdout was closed by its reader (`brace ... | head -1`): 128 + SIGPIPE, what
/// a program killed by SIGPIPE reports in a shell. Nothing is printed.
pub const EXIT_CLOSED_STDOUT: u8 = 141;

/// Why a subcommand stopped.
#[derive(Debug)]
pub enum Failure {
    /// An error for the user (printed as `error: ...`, exit 1).
    Message(String),
    /// The reader of stdout went away: quiet exit [`EXIT_CLOSED_STDOUT`].
    ClosedStdout,
}

impl From<String> for Failure {
    fn from(message: String) -> Self {
        Failure::Message(message)
    }
}

/// A stdout error as a [`Failure`].
pub fn stdout_failure(e: io::Error) -> Failure {
    if e.kind() == io::ErrorKind::BrokenPipe {
        Failure::ClosedStdout
    } else {
        Failure::Message(format!("stdout: cannot write: {e}"))
    }
}

/// Buffered stdout; every error goes through [`stdout_failure`].
pub struct Stdout {
    out: BufWriter<io::StdoutLock<'static>>,
}

impl Stdout {
    /// Locks stdout.
    pub fn new() -> Self {
        Self { out: BufWriter::with_capacity(1 << 16, io::stdout().lock()) }
    }

    /// Writes `text`.
    pub fn put(&mut self, text: &str) -> Result<(), Failure> {
        self.out.write_all(text.as_bytes()).map_err(stdout_failure)
    }

    /// Flushes (a full device reports here).
    pub fn finish(mut self) -> Result<(), Failure> {
        self.out.flush().map_err(stdout_failure)
    }
}

/// Writes `text` to stdout and flushes.
pub fn print(text: &str) -> Result<(), Failure> {
    let mut out = Stdout::new();
    out.put(text)?;
    out.finish()
}

/// Prints `warning: message` on stderr; a closed or full stderr is ignored (there is nowhere
/// left to report it).
pub fn warn(message: &str) {
    let _ = writeln!(io::stderr().lock(), "warning: {message}");
}

/// Prints `message` on stderr, best effort.
pub fn note(message: &str) {
    let _ = writeln!(io::stderr().lock(), "{message}");
}

/// `writeln!` into a `String` (which cannot fail).
#[macro_export]
macro_rules! outln {
    ($out:expr) => {{ $out.push('\n'); }};
    ($out:expr, $($arg:tt)*) => {{ use std::fmt::Write as _; let _ = writeln!($out, $($arg)*); }};
}

/// A file being written under a temporary name in the same directory; [`AtomicFile::commit`]
/// renames it over the target, dropping it uncommitted removes it.
pub struct AtomicFile {
    path: PathBuf,
    temp: PathBuf,
    file: Option<BufWriter<File>>,
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

impl AtomicFile {
    /// Opens the temporary file for `path`.
    pub fn create(path: &Path) -> Result<Self, String> {
        let temp = temp_path(path);
        let file = File::create(&temp).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        Ok(Self { path: path.to_path_buf(), temp, file: Some(BufWriter::with_capacity(1 << 16, file)) })
    }

    /// An I/O error of this file, as a message naming it.
    pub fn error(&self, e: io::Error) -> String {
        format!("{}: cannot write: {e}", self.path.display())
    }

    /// Flushes, syncs and renames onto the target; on any failure the temporary file is removed.
    pub fn commit(mut self) -> Result<(), String> {
        let Some(writer) = self.file.take() else { return Err(format!("{}: already committed", self.path.display())) };
        let result = writer
            .into_inner()
            .map_err(|e| e.into_error())
            .and_then(|file| file.sync_all())
            .and_then(|()| std::fs::rename(&self.temp, &self.path))
            .map_err(|e| self.error(e));
        if result.is_err() {
            let _ = std::fs::remove_file(&self.temp);
        }
        result
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.as_mut().ok_or_else(|| io::Error::other("committed"))?.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.as_mut().ok_or_else(|| io::Error::other("committed"))?.flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes).map_err(|e| file.error(e))?;
    file.commit()
}
