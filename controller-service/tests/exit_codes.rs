//! `brace-service`'s command line and exit codes, as `brace`'s: 2 on a usage error (clap's message),
//! 1 on any other error (`error: ...` naming the file), 0 on `--help`. The shipped program has no
//! benchmark: that is the example `bench`. Every process is stopped by its PID after at most 30 s.

mod common;

use common::{free_port, scenario};
use std::io::Read;
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

/// Runs `brace-service ARGS` to its end (killed by PID after 30 s, which fails the test): exit
/// code, stdout, stderr.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let mut child = Process::new(env!("CARGO_BIN_EXE_brace-service"))
        .args(args)
        .env("RUST_LOG", "warn,zenoh=error")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("brace-service starts");
    // Readers on their own threads, so that a full pipe cannot stall the child.
    let pipe = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            let _ = r.read_to_string(&mut text);
            text
        })
    };
    let out = pipe(Box::new(child.stdout.take().unwrap()));
    let err = pipe(Box::new(child.stderr.take().unwrap()));
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = Process::new("kill").arg("-KILL").arg(child.id().to_string()).status();
            let _ = child.wait();
            panic!("brace-service {args:?} did not exit within 30 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    (status.code(), out.join().unwrap(), err.join().unwrap())
}

fn listen() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

#[test]
fn an_unknown_option_is_a_usage_error() {
    let (code, _, err) = run(&["--bogus"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--bogus"), "{err}");
}

#[test]
fn a_bad_option_value_is_a_usage_error_naming_the_option() {
    let heavy = scenario("heavy-lift");
    let heavy = heavy.to_str().unwrap();
    for (args, option) in [
        (vec!["--scenario", heavy, "--method", "fast", "--robot-id", "x"], "--method"),
        (vec!["--scenario", heavy, "--method", "mke", "--robot-id", "bad/id"], "--robot-id"),
        (vec!["--scenario", heavy, "--method", "mke", "--robot-id", "x", "--watchdog-ms", "0"], "--watchdog-ms"),
        (vec!["--scenario", heavy, "--method", "mke", "--robot-id", "x", "--watchdog-ms", "soon"], "--watchdog-ms"),
        (vec!["--scenario", heavy, "--method", "mke", "--robot-id", "x", "--key-prefix", "brace/*"], "--key-prefix"),
        (vec!["--scenario", heavy, "--method", "mke", "--robot-id", "x", "--torque-rate-limit=-1"], "--torque-rate-limit"),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(option), "{args:?}: {err}");
    }
}

#[test]
fn a_missing_option_is_a_usage_error() {
    let (code, _, err) = run(&["--method", "mke", "--robot-id", "x"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--scenario"), "{err}");
}

#[test]
fn a_missing_scenario_is_an_error_naming_the_file_and_its_cause() {
    let (code, _, err) = run(&["--scenario", "/nonexistent/scenario.toml", "--method", "mke", "--robot-id", "x", "--listen", &listen()]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains("/nonexistent/scenario.toml"), "{err}");
    assert!(err.contains("No such file"), "the cause is kept: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn unreadable_config_files_are_errors_naming_the_file() {
    let (code, _, err) = run(&["--config", "/nonexistent/service.toml"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("/nonexistent/service.toml") && err.contains("No such file"), "{err}");
    let heavy = scenario("heavy-lift");
    let args = ["--scenario", heavy.to_str().unwrap(), "--method", "mke", "--robot-id", "x", "--zenoh-config", "/nonexistent/z.json5"];
    let (code, _, err) = run(&args);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("/nonexistent/z.json5") && err.contains("No such file"), "{err}");
}

#[test]
fn a_config_file_that_cannot_be_used_is_an_error_naming_the_file_and_field() {
    let dir = brace_testkit::TempDir::new("service-exit-codes");
    let file = dir.join("service.toml");
    let text = format!("[[controller]]\nrobot_id = \"a\"\nscenario = \"{}\"\nmethod = \"fast\"\n", scenario("heavy-lift").display());
    std::fs::write(&file, text).unwrap();
    let (code, _, err) = run(&["--config", file.to_str().unwrap(), "--listen", &listen()]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains(file.to_str().unwrap()) && err.contains("controller[0].method"), "{err}");
}

#[test]
fn help_mentions_no_benchmark_and_no_echo() {
    let (code, out, err) = run(&["--help"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("--scenario"), "{out}");
    let lower = out.to_lowercase();
    assert!(!lower.contains("bench") && !lower.contains("echo"), "{out}");
}

#[test]
fn bench_and_echo_are_not_commands_of_the_shipped_program() {
    for args in [vec!["bench"], vec!["bench", "--duration", "1"], vec!["echo"], vec!["--bench-echo-bytes", "10"]] {
        let (code, _, err) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
    }
}

#[test]
fn config_files_that_are_not_regular_files_are_refused_before_they_are_read() {
    // /dev/zero would be read until memory runs out, a FIFO would block the open: both are
    // refused at once, naming the file and what it is (the run's 30 s deadline bounds a hang).
    let dir = brace_testkit::TempDir::new("service-special-files");
    let fifo = dir.join("config.fifo");
    assert!(Process::new("mkfifo").arg(&fifo).status().unwrap().success());
    let zero_link = dir.join("z.json5");
    std::os::unix::fs::symlink("/dev/zero", &zero_link).unwrap();
    let heavy = scenario("heavy-lift");
    for (file, what) in [("/dev/zero", "is a device"), (zero_link.to_str().unwrap(), "is a device"), (fifo.to_str().unwrap(), "is a FIFO")]
    {
        let started = Instant::now();
        let (code, _, err) = run(&["--config", file]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains(file) && err.contains(what), "{err}");
        let args = ["--scenario", heavy.to_str().unwrap(), "--method", "mke", "--robot-id", "x", "--zenoh-config", file];
        let (code, _, err) = run(&args);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains(file) && err.contains(what), "{err}");
        assert!(started.elapsed() < Duration::from_secs(20), "{file}: {:?}", started.elapsed());
    }
}

#[test]
fn the_log_is_plain_text_when_stderr_is_not_a_terminal() {
    // stderr to a file: the info lines carry no ANSI colour codes.
    use std::io::BufRead;
    let dir = brace_testkit::TempDir::new("service-log");
    let log = dir.join("stderr.log");
    let heavy = scenario("heavy-lift");
    let mut child = Process::new(env!("CARGO_BIN_EXE_brace-service"))
        .args(["--scenario", heavy.to_str().unwrap(), "--method", "mke", "--robot-id", "x", "--listen"])
        .arg(format!("tcp/127.0.0.1:{}", free_port()))
        .env("RUST_LOG", "info,zenoh=error")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in stdout.lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(line) if line.starts_with("serving") => break,
            Ok(_) => {}
            Err(_) => {
                let _ = child.kill();
                panic!("no serving line within 30 s");
            }
        }
    }
    Process::new("kill").arg("-TERM").arg(child.id().to_string()).status().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("brace-service did not stop within 10 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("SIGTERM"), "{text}");
    assert!(!text.contains('\u{1b}'), "ANSI escapes in a log file: {text:?}");
}
