//! Shared pieces of the service's integration tests: free loopback ports, a service process that
//! is stopped by its PID when the test ends, client sessions, typed step queries.
#![allow(dead_code)]

use brace_service::codec::{read_attachment, Format, JointState};
use brace_service::command::Command;
use brace_service::zconf;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::{Session, Wait};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// A scenario file by name.
pub fn scenario(name: &str) -> PathBuf {
    repo().join("robots/scenarios").join(format!("{name}.toml"))
}

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A `brace-service` process, stopped (SIGTERM, then SIGKILL after 5 s) when dropped.
pub struct Service {
    pub child: Option<Child>,
    pub port: u16,
    pub serving: String,
    pub stdout: mpsc::Receiver<String>,
}

impl Service {
    /// Starts `brace-service --listen tcp/127.0.0.1:<free port> ARGS` and waits (at most 60 s) for
    /// its `serving` line.
    pub fn start(args: &[&str]) -> Service {
        let port = free_port();
        Self::start_on(port, args)
    }

    /// As [`Service::start`] on a given port.
    pub fn start_on(port: u16, args: &[&str]) -> Service {
        let mut command = Process::new(env!("CARGO_BIN_EXE_brace-service"));
        command.env("RUST_LOG", std::env::var("RUST_LOG").unwrap_or_else(|_| "warn,zenoh=error".into())).stderr(Stdio::inherit());
        Self::spawn(command, port, args)
    }

    /// As [`Service::start`] with environment variables set for the service.
    pub fn start_with_env(args: &[&str], env: &[(&str, &str)]) -> Service {
        let mut command = Process::new(env!("CARGO_BIN_EXE_brace-service"));
        command.env("RUST_LOG", std::env::var("RUST_LOG").unwrap_or_else(|_| "warn,zenoh=error".into())).stderr(Stdio::inherit());
        command.envs(env.iter().copied());
        Self::spawn(command, free_port(), args)
    }

    /// As [`Service::start`], `RUST_LOG` unset (the service's default filter) and stderr written
    /// to `log`.
    pub fn start_logging_to(log: &std::path::Path, args: &[&str]) -> Service {
        let mut command = Process::new(env!("CARGO_BIN_EXE_brace-service"));
        command.env_remove("RUST_LOG").stderr(std::fs::File::create(log).unwrap());
        Self::spawn(command, free_port(), args)
    }

    fn spawn(mut command: Process, port: u16, args: &[&str]) -> Service {
        let mut child = command
            .arg("--listen")
            .arg(format!("tcp/127.0.0.1:{port}"))
            .args(args)
            .stdout(Stdio::piped())
            .spawn()
            .expect("brace-service starts");
        let out = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut service = Service { child: Some(child), port, serving: String::new(), stdout: rx };
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match service.stdout.recv_timeout(left) {
                Ok(line) if line.starts_with("serving") => {
                    service.serving = line;
                    return service;
                }
                Ok(_) => {}
                Err(_) => panic!("brace-service {args:?} did not print `serving` within 60 s"),
            }
        }
    }

    /// The PID.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    /// Sends `signal` and waits (at most 10 s) for the exit status.
    pub fn signal_and_wait(&mut self, signal: &str) -> std::process::ExitStatus {
        let mut child = self.child.take().unwrap();
        Process::new("kill").arg(format!("-{signal}")).arg(child.id().to_string()).status().unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = child.try_wait().unwrap() {
                return status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("brace-service did not exit within 10 s of SIG{signal}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = Process::new("kill").arg("-TERM").arg(child.id().to_string()).status();
            let deadline = Instant::now() + Duration::from_secs(5);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// A loopback client session connected to `port` (and `extra` json5 on top).
pub fn client(port: u16, extra: Option<&str>) -> Session {
    zenoh::open(zconf::client(port, extra).unwrap()).wait().unwrap()
}

/// Waits (at most 20 s) until `prefix/config` answers; returns the config.
pub fn wait_ready(session: &Session, prefix: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        if let Ok(Ok(v)) = get_json(session, &format!("{prefix}/config"), None) {
            return v;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("{prefix}/config did not answer within 20 s");
}

/// A get with an optional JSON payload: Ok(Ok(reply)) for a reply, Ok(Err(body)) for an error reply,
/// Err(()) for no reply within 5 s.
pub fn get_json(session: &Session, key: &str, payload: Option<&str>) -> Result<Result<Value, Value>, ()> {
    let mut get = session.get(key).timeout(Duration::from_secs(5));
    if let Some(p) = payload {
        get = get.payload(p.to_string()).encoding(Encoding::APPLICATION_JSON);
    }
    let replies = get.wait().unwrap();
    let reply = replies.recv().map_err(|_| ())?;
    Ok(match reply.result() {
        Ok(sample) => {
            let (_, time_ns, source) =
                read_attachment(&sample.attachment().expect("config and reset replies carry an attachment").to_bytes()).unwrap();
            assert!(time_ns > 1_600_000_000_000_000_000, "the attachment's time is wall-clock ns");
            let body: Value = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
            assert!(is_session_id(&source), "attachment source '{source}'");
            if let Some(id) = body.get("session_id") {
                assert_eq!(id.as_str(), Some(source.as_str()), "the config reply's session_id is its attachment's source");
            }
            Ok(body)
        }
        Err(e) => Err(serde_json::from_slice(&e.payload().to_bytes()).unwrap_or(Value::String(format!("{e:?}")))),
    })
}

/// Whether `s` reads as a Zenoh session id (hex digits, at most 32).
pub fn is_session_id(s: &str) -> bool {
    !s.is_empty() && s.len() <= 32 && s.chars().all(|c| c.is_ascii_hexdigit())
}

/// One `step` query: the command, or the error body.
pub fn step(session: &Session, prefix: &str, state: &JointState, format: Format) -> Result<Command, Value> {
    step_raw(session, prefix, state.encode(format), format.encoding())
}

/// A `step` query with raw bytes.
pub fn step_raw(session: &Session, prefix: &str, bytes: Vec<u8>, encoding: Encoding) -> Result<Command, Value> {
    let replies = session.get(format!("{prefix}/step")).payload(bytes).encoding(encoding).timeout(Duration::from_secs(10)).wait().unwrap();
    let reply = replies.recv().expect("a step query is always answered");
    match reply.result() {
        Ok(sample) => {
            let format = Format::of(Some(sample.encoding())).unwrap();
            let command = Command::decode(format, &sample.payload().to_bytes()).unwrap();
            let (seq, stamp, source) = read_attachment(&sample.attachment().expect("a reply carries an attachment").to_bytes()).unwrap();
            assert_eq!((seq, stamp), (command.seq, command.stamp_ns), "attachment = payload seq and stamp");
            assert!(is_session_id(&source), "attachment source '{source}'");
            Ok(command)
        }
        Err(e) => {
            assert_eq!(e.encoding(), &Encoding::APPLICATION_JSON, "error replies are JSON");
            Err(serde_json::from_slice(&e.payload().to_bytes()).unwrap())
        }
    }
}
