//! Hostile input end to end: `brace` against closed pipes, full devices, bad files and bad values.

use brace_testkit::TempDir;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn brace() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_brace"));
    c.current_dir(ROOT);
    c
}

fn run(args: &[&str]) -> Output {
    brace().args(args).output().expect("brace runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh directory for one test, removed when the guard drops (also if the test fails).
fn temp_dir(tag: &str) -> TempDir {
    TempDir::new(&format!("hardening-{tag}"))
}

/// blasting-b shortened to `duration` and edited, written into `dir`, robot path absolute.
fn scenario(dir: &Path, duration: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(format!("{ROOT}/robots/scenarios/blasting-b.toml")).unwrap();
    let robot = format!("{ROOT}/robots/arm6-ball.urdf");
    let text = text
        .replace("robot = \"../arm6-ball.urdf\"", &format!("robot = {robot:?}"))
        .replace("duration = 10.0", &format!("duration = {duration}"));
    let path = dir.join("scenario.toml");
    std::fs::write(&path, edit(text)).unwrap();
    path
}

fn assert_error(out: &Output, parts: &[&str]) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(1), "exit {:?}, stderr {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
    for part in parts {
        assert!(err.contains(part), "stderr lacks {part:?}: {err}");
    }
    err
}

/// Every subcommand and print path, with arguments that make it print.
fn print_paths(dir: &Path) -> Vec<(&'static str, Vec<String>)> {
    let states = dir.join("states.json");
    let list: Vec<String> = (0..300).map(|i| format!("{{\"q\": [0, {}, 0, 1, 0, 0.5, 0]}}", i as f64 * 1e-3)).collect();
    std::fs::write(&states, format!("[{}]", list.join(","))).unwrap();
    let scenario = scenario(dir, "1.2", |s| s).display().to_string();
    let out = |name: &str| dir.join(name).display().to_string();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    vec![
        ("inspect --json", s(&["inspect", "--robot", "robots/sawyer.urdf", "--tip", "right_hand", "--json"])),
        ("inspect table", s(&["inspect", "--robot", "robots/sawyer.urdf"])),
        ("inspect --states --json", s(&["inspect", "--robot", "robots/sawyer.urdf", "--states", &states.display().to_string(), "--json"])),
        ("inspect --states", s(&["inspect", "--robot", "robots/sawyer.urdf", "--states", &states.display().to_string()])),
        ("--help", s(&["--help"])),
        ("inspect --help", s(&["inspect", "--help"])),
        ("--version", s(&["--version"])),
        ("bench", s(&["bench", "--batches", "1"])),
        ("bench --json", s(&["bench", "--batches", "1", "--json"])),
        ("simulate", s(&["simulate", &scenario, "--method", "proposed", "--out", &out("sim"), "--no-plots"])),
        ("compare", s(&["compare", &scenario, "--methods", "mke-damped,proposed", "--out", &out("cmp"), "--no-plots"])),
    ]
}

#[test]
fn a_closed_stdout_ends_every_subcommand_quietly() {
    let tmp = temp_dir("pipe");
    let dir = tmp.path();
    for (name, args) in print_paths(dir) {
        // The pipe's only read end is closed before brace starts, so every write gets EPIPE
        // (closing it after the spawn would race with a fast child that writes first).
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = brace().args(&args).stdout(writer).stderr(Stdio::piped()).output().unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(141), "{name}: exit {:?}, stderr {err}", out.status);
        assert!(!err.contains("panicked") && !err.contains("error"), "{name}: {err}");
    }
}

#[test]
fn a_full_stdout_is_an_error_with_a_message() {
    let tmp = temp_dir("full");
    let dir = tmp.path();
    for (name, args) in print_paths(dir) {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let out = brace().args(&args).stdout(full).output().unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{name}: exit {:?}, stderr {err}", out.status);
        assert!(err.contains("stdout: cannot write") && err.contains("No space left"), "{name}: {err}");
    }
}

#[test]
fn a_zero_range_joint_is_refused_naming_it() {
    let tmp = temp_dir("zero-range");
    let dir = tmp.path();
    let text = std::fs::read_to_string(format!("{ROOT}/robots/arm6.urdf")).unwrap();
    let at = text.find("<joint name=\"joint3\"").unwrap();
    let limit = at + text[at..].find("<limit").unwrap();
    let end = limit + text[limit..].find("/>").unwrap() + 2;
    let urdf = dir.join("locked.urdf");
    std::fs::write(
        &urdf,
        format!("{}<limit lower=\"0.2\" upper=\"0.2\" velocity=\"3.0\" effort=\"10.0\"/>{}", &text[..limit], &text[end..]),
    )
    .unwrap();
    let out = run(&["inspect", "--robot", urdf.to_str().unwrap(), "--tip", "frame6"]);
    assert_error(&out, &["joint 'joint3'", "type=\"fixed\"", "locked.urdf:"]);
}

#[test]
fn unbounded_inputs_are_refused_with_the_limit() {
    let tmp = temp_dir("bounds");
    let dir = tmp.path();
    let out = run(&["inspect", "--robot", "/dev/zero"]);
    assert_error(&out, &["/dev/zero", "is a device"]);
    type Edit = Box<dyn Fn(String) -> String>;
    let cases: Vec<(Edit, &[&str])> = vec![
        (Box::new(|s| s.replace("plant_rate = 2000.0", "plant_rate = 1e8")), &["timing.plant_rate", "MAX_PLANT_STEPS"]),
        (Box::new(|s| s.replace("record_rate = 100.0", "record_rate = 300.0")), &["timing.record_rate", "3.3333"]),
        (Box::new(|s| s.replacen("robot = ", "robot = \"/dev/zero\" #", 1)), &["field `robot`", "is a device"]),
        (
            Box::new(|s| {
                s.replace("control_rate = 1000.0", "control_rate = 10.0")
                    .replace("plant_rate = 2000.0", "plant_rate = 10.0")
                    .replace("record_rate = 100.0", "record_rate = 10.0")
            }),
            &["timing.control_rate", "too slow"],
        ),
    ];
    for (edit, parts) in cases {
        let path = scenario(dir, "1.5", edit);
        let out = run(&["simulate", path.to_str().unwrap(), "--method", "proposed", "--out", dir.join("o").to_str().unwrap()]);
        assert_error(&out, parts);
    }
    let path = scenario(dir, "1e5", |s| s);
    assert_error(
        &run(&["compare", path.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]),
        &["timing.duration", "MAX_CONTROL_STEPS"],
    );
    // One long junk line: the error quotes a short excerpt.
    let junk = dir.join("junk.toml");
    std::fs::write(&junk, format!("name = {}", "junk ".repeat(150_000))).unwrap();
    let err = assert_error(
        &run(&["simulate", junk.to_str().unwrap(), "--method", "mke", "--out", dir.join("o").to_str().unwrap()]),
        &["junk.toml", "line 1"],
    );
    assert!(err.len() < 800, "{} bytes of error", err.len());
}

#[test]
fn inspect_refuses_computed_infinities() {
    let huge = "1e200,1e200,1e200,1e200,1e200,1e200,1e200";
    for args in [
        vec!["--qd", huge],
        vec!["--qdd", "1e308,1e308,1e308,1e308,1e308,1e308,1e308"],
        vec!["--gravity", "0,0,-1e308", "--qdd", "1,1,1,1,1,1,1"],
    ] {
        let mut all = vec!["inspect", "--robot", "robots/sawyer.urdf", "--json"];
        all.extend(args);
        let out = run(&all);
        assert_error(&out, &["computed", "not a finite number"]);
        assert!(out.stdout.is_empty(), "printed {}", String::from_utf8_lossy(&out.stdout));
    }
}

#[test]
fn compare_writes_nothing_when_every_method_fails_and_clears_stale_results() {
    let tmp = temp_dir("compare");
    let dir = tmp.path();
    let out_dir = dir.join("out");
    // A 1e9 N load is no load a run can have: refused before any step, naming the input.
    let garbage = scenario(dir, "1.5", |s| s.replace("force = [0.0, 0.0, 30.0]", "force = [0.0, 0.0, 1e9]"));
    let out = run(&["compare", garbage.to_str().unwrap(), "--methods", "proposed", "--out", out_dir.to_str().unwrap()]);
    assert_error(&out, &["wrench.force.z", "is 1000000000, outside its plausible range [-1000000, 1000000]"]);
    // A 1e5 N load: every method fails mid-run, naming step, joint and cause.
    let impossible = scenario(dir, "1.5", |s| s.replace("force = [0.0, 0.0, 30.0]", "force = [0.0, 0.0, 1e5]"));
    let out = run(&["compare", impossible.to_str().unwrap(), "--methods", "mke-damped,proposed", "--out", out_dir.to_str().unwrap()]);
    assert_error(&out, &["all 2 methods failed", "at step", "likely cause", "the load exceeds"]);
    assert!(!String::from_utf8_lossy(&out.stdout).contains("wrote"));
    for file in ["comparison.json", "sum_abs_tau.png", "joint_torques.png", "joint_angles.png", "proposed/timeseries.csv"] {
        assert!(!out_dir.join(file).exists(), "{file} written");
    }
    let leftovers: Vec<_> = walk(&out_dir);
    assert!(leftovers.iter().all(|p| !p.to_string_lossy().contains(".tmp-")), "temporary files left: {leftovers:?}");
    // A good run, then one with fewer methods: the other method's stale folder goes.
    let good = scenario(dir, "1.2", |s| s);
    let out =
        run(&["compare", good.to_str().unwrap(), "--methods", "mke-damped, proposed", "--out", out_dir.to_str().unwrap(), "--no-plots"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(out_dir.join("mke-damped/timeseries.csv").exists() && out_dir.join("proposed/summary.json").exists());
    let out = run(&["compare", good.to_str().unwrap(), "--methods", " proposed ", "--out", out_dir.to_str().unwrap(), "--no-plots"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!out_dir.join("mke-damped").exists(), "stale mke-damped results kept");
    assert!(stderr(&out).contains("removed") && stderr(&out).contains("mke-damped"), "{}", stderr(&out));
    let comparison: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("comparison.json")).unwrap()).unwrap();
    assert_eq!(comparison.as_object().unwrap().keys().collect::<Vec<_>>(), ["proposed"]);
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            }
            out.push(p);
        }
    }
    out
}

#[test]
fn a_failed_write_names_the_file_and_leaves_no_partial_file() {
    let tmp = temp_dir("write");
    let dir = tmp.path();
    let out_dir = dir.join("out");
    std::fs::create_dir_all(out_dir.join("summary.json")).unwrap(); // a directory where the file goes
    let path = scenario(dir, "1.2", |s| s);
    let out = run(&["simulate", path.to_str().unwrap(), "--method", "proposed", "--out", out_dir.to_str().unwrap(), "--no-plots"]);
    assert_error(&out, &["summary.json: cannot write"]);
    assert!(walk(&out_dir).iter().all(|p| !p.to_string_lossy().contains(".tmp-")), "{:?}", walk(&out_dir));
    // A plot whose target is a directory: the message names the PNG, not "backend error".
    std::fs::remove_dir_all(&out_dir).unwrap();
    std::fs::create_dir_all(out_dir.join("joint_angles.png")).unwrap();
    let out = run(&["simulate", path.to_str().unwrap(), "--method", "proposed", "--out", out_dir.to_str().unwrap()]);
    assert_error(&out, &["joint_angles.png: cannot write"]);
}

#[test]
fn scenario_mistakes_are_named_and_a_cut_run_is_said() {
    let tmp = temp_dir("scenario");
    let dir = tmp.path();
    let o = dir.join("o");
    let sim = |path: &Path| run(&["simulate", path.to_str().unwrap(), "--method", "proposed", "--out", o.to_str().unwrap(), "--no-plots"]);
    assert_error(&sim(&scenario(dir, "0.0004", |s| s)), &["timing.duration", "less than one control step"]);
    assert_error(&sim(&scenario(dir, "1.5", |s| s.replacen("time = 1.0", "time = -1.0", 1))), &["waypoints[0].time"]);
    assert_error(&sim(&scenario(dir, "1.5", |s| s.replace("dls_max = 0.01", "dls_max = -0.01"))), &["controller.dls_max", "-0.01"]);
    assert_error(
        &sim(&scenario(dir, "1.5", |s| s.replace("integrator = \"semi-implicit-euler\"", "integrator = \"rk4\""))),
        &["timing.integrator", "M_ii / D_ii"],
    );
    let out = sim(&scenario(dir, "1.5", |s| s));
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("note: the run stops at 1.5 s, before the last waypoint (7 s)"));
}

#[test]
fn a_symlinked_scenario_resolves_the_robot_beside_its_target() {
    let tmp = temp_dir("symlink");
    let dir = tmp.path();
    let link = dir.join("b.toml");
    std::os::unix::fs::symlink(format!("{ROOT}/robots/scenarios/blasting-b.toml"), &link).unwrap();
    // The link itself loads (its robot = "../arm6-ball.urdf" is beside the target, not the link).
    let out = run(&["compare", link.to_str().unwrap(), "--methods", "nonsense", "--out", dir.join("o").to_str().unwrap()]);
    assert!(stderr(&out).contains("unknown method 'nonsense'"), "{}", stderr(&out));
    let text = std::fs::read_to_string(&link).unwrap().replace("duration = 10.0", "duration = 1.2");
    let real = dir.join("real");
    std::fs::create_dir_all(real.join("scenarios")).unwrap();
    std::fs::copy(format!("{ROOT}/robots/arm6-ball.urdf"), real.join("arm6-ball.urdf")).unwrap();
    std::fs::write(real.join("scenarios/short.toml"), text).unwrap();
    let link2 = dir.join("short-link.toml");
    std::os::unix::fs::symlink(real.join("scenarios/short.toml"), &link2).unwrap();
    let out = run(&["simulate", link2.to_str().unwrap(), "--method", "proposed", "--out", dir.join("o").to_str().unwrap(), "--no-plots"]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn files_that_are_not_regular_files_are_refused_before_they_are_read() {
    // A scenario, robot or states file that is /dev/zero, a link to it or a FIFO: refused at
    // once naming what it is (a device would be read until memory runs out, a FIFO blocks).
    let tmp = temp_dir("special-files");
    let dir = tmp.path();
    let fifo = dir.join("scenario.fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let link = dir.join("zero.toml");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let robot_link = scenario(dir, "1.0", |s| s.replace(&format!("{ROOT}/robots/arm6-ball.urdf"), dir.join("zero.urdf").to_str().unwrap()));
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.urdf")).unwrap();
    let (fifo, link, robot_link) = (fifo.to_str().unwrap(), link.to_str().unwrap(), robot_link.to_str().unwrap());
    let output = dir.join("out.fmu");
    let output = output.to_str().unwrap();
    for (args, what) in [
        (vec!["fmu", "/dev/zero", "-o", output, "--lib", "/bin/true"], "is a device"),
        (vec!["fmu", link, "-o", output, "--lib", "/bin/true"], "is a device"),
        (vec!["fmu", fifo, "-o", output, "--lib", "/bin/true"], "is a FIFO"),
        (vec!["fmu", "robots/scenarios/heavy-lift.toml", "-o", output, "--lib", "/dev/zero"], "--lib /dev/zero: not a regular file"),
        (vec!["simulate", robot_link, "--method", "mke", "--out", output, "--no-plots"], "is a device"),
        (vec!["inspect", "--robot", "/dev/zero"], "is a device"),
        (vec!["inspect", "--robot", "robots/sawyer.urdf", "--states", fifo, "--json"], "is a FIFO"),
        (vec!["inspect", "--robot", "robots/sawyer.urdf", "--states", "/dev/zero", "--json"], "is a device"),
    ] {
        let mut child = brace().args(&args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
        while child.try_wait().unwrap().is_none() {
            if std::time::Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("{args:?} did not end within 20 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let out = child.wait_with_output().unwrap();
        assert_error(&out, &[what]);
        assert!(!Path::new(output).exists(), "{args:?} left {output}");
    }
}

#[test]
fn brace_fmu_writes_its_files_all_or_none() {
    // The FMU and its three cross-check files are renamed into place together: -o over a
    // directory, a CSV whose place is a directory, or a disk that is full while the FMU is
    // written (its partial file a link to /dev/full) leave no FMU, no CSV, no partial file, and
    // no stray message of the zip writer.
    let tmp = temp_dir("fmu-all-or-none");
    let dir = tmp.path();
    let path = scenario(dir, "1.5", |s| s);
    let path = path.to_str().unwrap();
    let good = dir.join("good");
    let fmu = good.join("b.fmu");
    // Any ELF file stands for the FMU library here (it is packed, not loaded).
    let out = run(&["fmu", path, "-o", fmu.to_str().unwrap(), "--lib", "/bin/true"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let set: Vec<String> = std::fs::read_dir(&good).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(set.len(), 4, "{set:?}");
    let csv = set.iter().find(|n| n.ends_with("_ref.csv")).unwrap().clone();

    type Setup<'a> = Box<dyn Fn(&Path) -> PathBuf + 'a>;
    let cases: Vec<(&str, Setup, &str)> = vec![
        (
            "-o a directory",
            Box::new(|d: &Path| {
                std::fs::create_dir_all(d.join("b.fmu")).unwrap();
                d.join("b.fmu")
            }),
            "is a directory",
        ),
        (
            "a CSV's place is a directory",
            Box::new(|d: &Path| {
                std::fs::create_dir_all(d.join(&csv)).unwrap();
                d.join("b.fmu")
            }),
            "is a directory",
        ),
        (
            "a full disk",
            Box::new(|d: &Path| {
                std::fs::create_dir_all(d).unwrap();
                std::os::unix::fs::symlink("/dev/full", d.join("b.fmu.partial")).unwrap();
                d.join("b.fmu")
            }),
            "No space left on device",
        ),
    ];
    for (k, (what, setup, message)) in cases.iter().enumerate() {
        let d = dir.join(format!("case{k}"));
        let before: Vec<PathBuf> = {
            let output = setup(&d);
            let out = run(&["fmu", path, "-o", output.to_str().unwrap(), "--lib", "/bin/true"]);
            let err = assert_error(&out, &[message]);
            assert!(!err.contains("ZipWriter"), "{what}: {err}");
            walk(&d)
        };
        for p in &before {
            let name = p.file_name().unwrap().to_string_lossy();
            assert!(!name.ends_with(".partial"), "{what}: left {p:?}");
            assert!(p.is_dir() || !(name.ends_with(".fmu") || name.ends_with(".csv") || name.ends_with(".opt")), "{what}: left {p:?}");
        }
    }
}
