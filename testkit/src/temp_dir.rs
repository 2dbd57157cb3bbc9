//! [`TempDir`]: a fresh directory under the system temporary directory, removed when the guard
//! is dropped, also when the test panics (the guard is dropped while the panic unwinds).
//!
//! The name is `brace-<tag>-<pid>-<n>`: the process id keeps two concurrent runs of the suite
//! apart, the process-wide counter `n` keeps the tests (threads) of one run apart. The directory
//! is made with [`std::fs::create_dir`], which fails on an existing path, so a collision (a
//! directory left by an earlier process that had the same pid) is never reused: the next counter
//! value is tried, a bounded number of times.
//!
//! Set `BRACE_KEEP_TEST_DIRS=1` to keep the directories for debugging; each kept path is printed
//! to stderr when its guard is dropped.
//!
//! ```
//! let dir = brace_testkit::TempDir::new("example");
//! std::fs::write(dir.join("a.txt"), "a").unwrap();
//! let path = dir.path().to_path_buf();
//! drop(dir);
//! assert!(!path.exists() || std::env::var_os("BRACE_KEEP_TEST_DIRS").is_some());
//! ```

use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The environment variable that keeps the directories (value `1`).
pub const KEEP_VAR: &str = "BRACE_KEEP_TEST_DIRS";

/// Names tried before [`TempDir::new`] gives up on `AlreadyExists`.
const MAX_ATTEMPTS: u64 = 1000;

/// The process-wide counter behind the `<n>` of every name.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A directory that exists for as long as this guard lives. See the module docs.
#[derive(Debug)]
pub struct TempDir {
    path: PathBuf,
    keep: bool,
}

impl TempDir {
    /// A new, empty, unique directory `brace-<tag>-<pid>-<n>` under [`std::env::temp_dir`].
    ///
    /// Panics (this is test support) if `tag` is empty or holds a path separator, or if the
    /// directory cannot be made, naming the path and the OS error.
    pub fn new(tag: &str) -> TempDir {
        let keep = std::env::var(KEEP_VAR).is_ok_and(|v| v == "1");
        match create_unique(&std::env::temp_dir(), tag, &COUNTER, MAX_ATTEMPTS) {
            Ok(path) => TempDir { path, keep },
            Err(e) => panic!("TempDir::new({tag:?}): {e}"),
        }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `path().join(part)`.
    pub fn join(&self, part: impl AsRef<Path>) -> PathBuf {
        self.path.join(part)
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if self.keep {
            eprintln!("{KEEP_VAR}: kept {}", self.path.display());
        } else {
            // Errors are ignored: a drop must not panic (it may run during a panic).
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// Makes `base/brace-<tag>-<pid>-<n>` with the next value `n` of `counter`, trying up to
/// `attempts` values while the name exists already.
pub(crate) fn create_unique(base: &Path, tag: &str, counter: &AtomicU64, attempts: u64) -> io::Result<PathBuf> {
    if tag.is_empty() || tag.contains(['/', '\\', '\0']) {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("tag {tag:?} must be a non-empty name without path separators")));
    }
    let pid = std::process::id();
    for _ in 0..attempts {
        let n = counter.fetch_add(1, Ordering::Relaxed);
        let path = base.join(format!("brace-{tag}-{pid}-{n}"));
        match std::fs::create_dir(&path) {
            Ok(()) => return Ok(path),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display()))),
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AlreadyExists,
        format!("{attempts} names brace-{tag}-{pid}-<n> under {} exist already", base.display()),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    /// A guard that removes on drop whatever the environment says.
    fn removing(tag: &str) -> TempDir {
        let mut dir = TempDir::new(tag);
        dir.keep = false;
        dir
    }

    #[test]
    fn names_are_unique_across_threads_and_follow_the_pattern() {
        let dirs: Vec<TempDir> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..8).map(|_| s.spawn(|| (0..16).map(|_| removing("unique")).collect::<Vec<_>>())).collect();
            handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
        });
        let paths: HashSet<&Path> = dirs.iter().map(TempDir::path).collect();
        assert_eq!(paths.len(), 8 * 16, "two guards share a path");
        let prefix = format!("brace-unique-{}-", std::process::id());
        for d in &dirs {
            assert!(d.path().is_dir(), "{} missing", d.path().display());
            assert_eq!(d.path().parent(), Some(std::env::temp_dir().as_path()));
            let name = d.path().file_name().unwrap().to_str().unwrap();
            let n = name.strip_prefix(&prefix).unwrap_or_else(|| panic!("{name} lacks {prefix}"));
            assert!(n.parse::<u64>().is_ok(), "{name}: counter {n:?}");
            assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0, "{name} not empty");
        }
    }

    #[test]
    fn drop_removes_a_non_empty_directory() {
        let dir = removing("drop");
        std::fs::create_dir_all(dir.join("a/b/c")).unwrap();
        std::fs::write(dir.join("a/b/c/file.txt"), "x").unwrap();
        std::fs::write(dir.join("top.bin"), [0u8; 4096]).unwrap();
        std::os::unix::fs::symlink(dir.join("top.bin"), dir.join("link")).unwrap();
        let path = dir.path().to_path_buf();
        assert_eq!(dir.join("top.bin"), path.join("top.bin"));
        assert_eq!(AsRef::<Path>::as_ref(&dir), path.as_path());
        drop(dir);
        assert!(!path.exists(), "{} left behind", path.display());
    }

    #[test]
    fn a_panic_in_the_scope_still_removes_it() {
        let mut seen = None;
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let dir = removing("panic");
            std::fs::write(dir.join("half-written.csv"), "t,q\n0,").unwrap();
            seen = Some(dir.path().to_path_buf());
            panic!("the test fails here");
        }));
        assert!(result.is_err());
        let path = seen.unwrap();
        assert!(!path.exists(), "{} left behind after a panic", path.display());
    }

    #[test]
    fn keep_leaves_the_directory() {
        let mut dir = removing("keep");
        dir.keep = true;
        let path = dir.path().to_path_buf();
        drop(dir);
        assert!(path.is_dir());
        std::fs::remove_dir(&path).unwrap();
    }

    #[test]
    fn an_existing_name_is_skipped_never_reused_and_the_retries_are_bounded() {
        let base = removing("collide");
        let pid = std::process::id();
        // Names 0 and 1 exist (an earlier process with this pid): the counter moves on to 2.
        for n in 0..2 {
            std::fs::create_dir(base.join(format!("brace-t-{pid}-{n}"))).unwrap();
            std::fs::write(base.join(format!("brace-t-{pid}-{n}/old")), "stale").unwrap();
        }
        let counter = AtomicU64::new(0);
        let path = create_unique(base.path(), "t", &counter, 5).unwrap();
        assert_eq!(path, base.join(format!("brace-t-{pid}-2")));
        assert_eq!(std::fs::read_dir(&path).unwrap().count(), 0);
        assert_eq!(std::fs::read_to_string(base.join(format!("brace-t-{pid}-0/old"))).unwrap(), "stale");
        // Every name it may try exists: an error naming the pattern, after `attempts` tries.
        let counter = AtomicU64::new(0);
        let e = create_unique(base.path(), "t", &counter, 3).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::AlreadyExists);
        assert!(e.to_string().contains(&format!("3 names brace-t-{pid}-<n>")), "{e}");
        assert_eq!(counter.load(Ordering::Relaxed), 3);
        // A missing base directory is an error naming the path, not a retry loop.
        let e = create_unique(&base.join("missing"), "t", &AtomicU64::new(0), 5).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(e.to_string().contains("missing/brace-t-"), "{e}");
    }

    #[test]
    fn a_tag_with_a_path_separator_is_refused() {
        for bad in ["", "a/b", "a\\b", "x\0"] {
            let e = create_unique(&std::env::temp_dir(), bad, &AtomicU64::new(0), 5).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::InvalidInput, "{bad:?}");
        }
        // Spaces are fine (a path with a space is a test case of its own).
        let dir = removing("with space");
        assert!(dir.path().to_str().unwrap().contains("brace-with space-"));
    }
}
