//! The benchmark's child processes: started, waited for until they print their `serving` line,
//! and stopped by PID (SIGTERM, then SIGKILL) when dropped.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// A child process, killed (SIGTERM by PID, then SIGKILL) when dropped.
pub struct ChildProcess(Child);

impl ChildProcess {
    /// Starts `exe ARGS` and waits (at most 60 s) for its `serving` line.
    pub fn start(exe: &Path, args: &[String], what: &str) -> Result<ChildProcess, String> {
        let mut child = Process::new(exe)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("cannot start {what} ({}): {e}", exe.display()))?;
        let out = child.stdout.take().expect("piped");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut child = ChildProcess(child);
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(line) if line.starts_with("serving") => return Ok(child),
                Ok(_) => {}
                // Its stdout closed: it exited (its error is on stderr, inherited).
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    let status = child.0.wait().map_or_else(|e| e.to_string(), |s| s.to_string());
                    return Err(format!("{what} ({}) stopped before serving: {status}", exe.display()));
                }
                Err(mpsc::RecvTimeoutError::Timeout) => return Err(format!("{what} did not start within 60 s")),
            }
        }
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        let _ = Process::new("kill").arg("-TERM").arg(self.0.id().to_string()).status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The shipped service program: `given`, else `brace-service` in the directory above this
/// example's (`target/<profile>/examples/bench` -> `target/<profile>/brace-service`).
pub fn service_exe(given: Option<&Path>) -> Result<PathBuf, String> {
    if let Some(path) = given {
        return Ok(path.to_path_buf());
    }
    let me = std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?;
    let path = me.parent().and_then(Path::parent).map(|dir| dir.join("brace-service")).ok_or("current_exe has no parent directory")?;
    if !path.is_file() {
        return Err(format!(
            "{}: no such program; build it (cargo build --release -p brace-service --bins --examples) or give --service-exe",
            path.display()
        ));
    }
    Ok(path)
}

/// A free loopback TCP port (bound, then released for the child to take).
pub fn free_port() -> Result<u16, String> {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).map_err(|e| format!("no free port: {e}"))
}
