//! The `brace` program end to end: its JSON against the reference vectors, its errors and warnings.

use serde_json::Value;
use std::process::{Command, Output};

fn brace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_brace"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(args)
        .output()
        .expect("brace runs")
}

fn stdout_json(out: &Output) -> Value {
    assert!(out.status.success(), "brace failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn reference() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../control/tests/data/sawyer-dynamics.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn join(v: &Value) -> String {
    v.as_array().unwrap().iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")
}

fn assert_close(ours: &Value, theirs: &Value, what: &str) {
    match (ours, theirs) {
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{what}: length");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert_close(x, y, &format!("{what}[{i}]"));
            }
        }
        _ => {
            let (x, y) = (ours.as_f64().unwrap(), theirs.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{what}: {x} vs {y}");
        }
    }
}

const KEYS: [&str; 7] = ["fk", "jacobian", "jdot_qd", "mass_matrix", "coriolis", "gravity", "rnea"];

#[test]
fn inspect_json_matches_reference_vectors() {
    let reference = reference();
    let state = &reference["states"][1];
    let out = brace(&[
        "inspect",
        "--robot",
        "robots/sawyer.urdf",
        "--tip",
        "right_hand",
        "--q",
        &join(&state["q"]),
        "--qd",
        &join(&state["qd"]),
        "--qdd",
        &join(&state["qdd"]),
        "--json",
    ]);
    let json = stdout_json(&out);
    for key in KEYS {
        assert_close(&json[key], &state[key], key);
    }
}

#[test]
fn inspect_states_file_echoes_each_state() {
    let reference = reference();
    let states = reference["states"].as_array().unwrap();
    let mut input: Vec<Value> = states.iter().map(|s| serde_json::json!({"q": s["q"], "qd": s["qd"], "qdd": s["qdd"]})).collect();
    input.push(serde_json::json!({"q": states[2]["q"]}));
    let dir = brace_testkit::TempDir::new("cli-states");
    let path = dir.join("states.json");
    std::fs::write(&path, serde_json::to_string(&input).unwrap()).unwrap();
    let out = brace(&["inspect", "--robot", "robots/sawyer.urdf", "--states", path.to_str().unwrap(), "--json"]);
    let json = stdout_json(&out);
    let list = json.as_array().unwrap();
    assert_eq!(list.len(), states.len() + 1);
    for (ours, theirs) in list.iter().zip(states) {
        for key in ["q", "qd", "qdd"].into_iter().chain(KEYS) {
            assert_close(&ours[key], &theirs[key], key);
        }
    }
    // No qdd: no rnea; qd defaults to zero, so coriolis is zero.
    let last = list.last().unwrap();
    assert!(last.get("rnea").is_none() && last.get("qdd").is_none());
    assert!(last["coriolis"].as_array().unwrap().iter().all(|c| c.as_f64().unwrap() == 0.0));
}

#[test]
fn inspect_rejects_wrong_lengths_and_unknown_frames_clearly() {
    let out = brace(&["inspect", "--robot", "robots/sawyer.urdf", "--q", "0,0,0", "--json"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--q has 3 values, but the chain has 7 joints (right_j0"), "{err}");
    let out = brace(&["inspect", "--robot", "robots/sawyer.urdf", "--tip", "right_gripper"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("no link named 'right_gripper'") && err.contains("right_hand"), "{err}");
    let out = brace(&["inspect", "--robot", "robots/sawyer.urdf", "--q", "0,0,x,0,0,0,0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--q: entry 3 is 'x'"), "{err}");
    let out = brace(&["inspect", "--robot", "robots/missing.urdf"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("robots/missing.urdf"), "{err}");
    // Several leaves in a tree would need --tip; our arms have one, so the default works.
    let out = brace(&["inspect", "--robot", "robots/arm6-ball.urdf", "--json"]);
    assert_eq!(stdout_json(&out)["jacobian"][0].as_array().unwrap().len(), 9);
}

#[test]
fn inspect_warns_outside_limits_but_computes() {
    let out = brace(&["inspect", "--robot", "robots/arm6.urdf", "--q", "0,0,2.5,0,0,0", "--json"]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("warning") && err.contains("joint3 = 2.5 is outside its limits"), "{err}");
    let json = stdout_json(&out);
    assert_eq!(json["mass_matrix"].as_array().unwrap().len(), 6);
}

#[test]
fn inspect_summary_is_readable() {
    let out = brace(&["inspect", "--robot", "robots/arm6-ball.urdf", "--q=-0.2,0.3,0.4,0,0.1,0,0,0.2,0"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("robot 'arm6-ball'") && text.contains("virtual_joint8") && text.contains("virtual"), "{text}");
    assert!(text.contains("tip virtual_ee"), "{text}");
}

#[test]
fn inspect_scenario_adds_the_actuators_to_the_model() {
    // heavy-lift-real gives every Sawyer joint 1 kg m^2 of armature: the scenario's mass matrix is
    // the URDF's plus the identity, and the inverse dynamics carries armature * qdd on each joint.
    let q = "0.1,-0.9,0.2,1.8,-0.3,0.6,3.0";
    let qdd = "0.5,-1,0.25,2,-0.5,1,-2";
    let plain = stdout_json(&brace(&[
        "inspect",
        "--robot",
        "robots/sawyer.urdf",
        "--base",
        "right_arm_base_link",
        "--tip",
        "right_hand",
        "--q",
        q,
        "--qdd",
        qdd,
        "--json",
    ]));
    let real = stdout_json(&brace(&["inspect", "--scenario", "robots/scenarios/heavy-lift-real.toml", "--q", q, "--qdd", qdd, "--json"]));
    let qdd: Vec<f64> = qdd.split(',').map(|x| x.parse().unwrap()).collect();
    for i in 0..7 {
        for j in 0..7 {
            let (a, b) = (real["mass_matrix"][i][j].as_f64().unwrap(), plain["mass_matrix"][i][j].as_f64().unwrap());
            let armature = if i == j { 1.0 } else { 0.0 };
            assert!((a - b - armature).abs() < 1e-12, "M[{i}][{j}]: {a} vs {b} + {armature}");
        }
        let (a, b) = (real["rnea"][i].as_f64().unwrap(), plain["rnea"][i].as_f64().unwrap());
        assert!((a - b - qdd[i]).abs() < 1e-9, "rnea[{i}]: {a} vs {b} + {}", qdd[i]);
        assert_eq!(real["gravity"][i], plain["gravity"][i], "gravity[{i}]");
    }
    let text = String::from_utf8_lossy(&brace(&["inspect", "--scenario", "robots/scenarios/heavy-lift-real.toml"]).stdout).into_owned();
    assert!(text.contains("armature") && text.contains("heavy-lift-real.toml"), "{text}");
    let out = brace(&["inspect", "--scenario", "robots/scenarios/heavy-lift-real.toml", "--robot", "robots/sawyer.urdf"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--robot"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = brace(&["inspect"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--robot"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn bench_json_has_the_kernel_keys() {
    let out = brace(&["bench", "--json", "--batches", "3"]);
    let json = stdout_json(&out);
    for key in ["fk_jacobian_ns", "rnea_ns", "crba_ns", "grad_h_ns"] {
        let v = json[key].as_f64().unwrap_or_else(|| panic!("missing {key}"));
        assert!(v > 0.0 && v.is_finite(), "{key} = {v}");
    }
}

/// A 1.5 s version of the poor-start blasting scenario, written to a temporary directory, and
/// the output folder in it. The directory lives (and is removed) with the returned guard.
fn short_scenario(tag: &str) -> (brace_testkit::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let text = std::fs::read_to_string(format!("{root}/robots/scenarios/blasting-b.toml")).unwrap();
    let robot = format!("{root}/robots/arm6-ball.urdf");
    let text = text.replace("robot = \"../arm6-ball.urdf\"", &format!("robot = {robot:?}")).replace("duration = 10.0", "duration = 1.5");
    let dir = brace_testkit::TempDir::new(&format!("cli-{tag}"));
    let path = dir.join("short.toml");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out");
    (dir, path, out)
}

fn is_png(path: &std::path::Path) -> bool {
    std::fs::read(path).map(|b| b.len() > 5000 && b.starts_with(b"\x89PNG\r\n\x1a\n")).unwrap_or(false)
}

const SUMMARY_KEYS: [&str; 17] = [
    "method",
    "mean_sum_abs_tau",
    "integral_sum_abs_tau",
    "final_sum_abs_tau",
    "peak_abs_tau",
    "torque_limit_violations",
    "joint_limit_violations",
    "max_position_error_m",
    "max_orientation_error_rad",
    "max_null_space_velocity",
    "steps",
    "wall_time_s",
    "max_torque_rate",
    "max_torque_rate_joint",
    "max_torque_rate_time",
    "peak_torque_rate",
    "torque_rate_steps_over_limit",
];

/// `max_torque_rate` in summary.json is what differencing every control step of the recorded
/// torques gives (record_rate = control rate), with its joint and time; the table prints it.
#[test]
fn summary_torque_rate_matches_the_recorded_torques() {
    let (_dir, scenario, out) = short_scenario("rate");
    let text = std::fs::read_to_string(&scenario).unwrap().replace("record_rate = 100.0", "record_rate = 1000.0");
    std::fs::write(&scenario, text).unwrap();
    let run =
        brace(&["simulate", scenario.to_str().unwrap(), "--method", "proposed-descent", "--out", out.to_str().unwrap(), "--no-plots"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let taus: Vec<usize> = (0..header.len()).filter(|&i| header[i].starts_with("tau.")).collect();
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 1500);
    let (mut best, mut joint, mut time) = (0.0, "", 0.0);
    for (a, b) in rows.iter().zip(rows.iter().skip(1)) {
        for &i in &taus {
            let rate = (b[i] - a[i]).abs() / (b[0] - a[0]);
            if rate > best {
                (best, joint, time) = (rate, &header[i][4..], b[0]);
            }
        }
    }
    let reported = summary["max_torque_rate"].as_f64().unwrap();
    // The CSV prints shortest round-trip decimals, so the difference is exact to a few ulps.
    assert!((reported - best).abs() < 1e-6 * best, "{reported} vs {best}");
    assert_eq!(summary["max_torque_rate_joint"], joint);
    assert!((summary["max_torque_rate_time"].as_f64().unwrap() - time).abs() < 1e-12);
    assert_eq!(summary["peak_torque_rate"].as_array().unwrap().len(), 9);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("dtau/dt N m/s") && stdout.contains(&format!("{reported:.1}")), "{stdout}");
}

#[test]
fn simulate_writes_timeseries_summary_and_plots() {
    let (_dir, scenario, out) = short_scenario("simulate");
    let run = brace(&["simulate", scenario.to_str().unwrap(), "--method", "proposed", "--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in SUMMARY_KEYS {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["method"], "proposed");
    assert_eq!(summary["steps"], 1500);
    assert_eq!(summary["peak_abs_tau"].as_array().unwrap().len(), 9);
    assert!(summary["max_position_error_m"].as_f64().unwrap() < 1e-3);
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t");
    for column in [
        "q.joint1",
        "qd_virtual.virtual_joint9",
        "tau.joint6",
        "tau_R.joint2",
        "h",
        "sum_abs_tau",
        "position_error",
        "orientation_error",
        "status",
    ] {
        assert!(header.contains(&column), "timeseries.csv lacks {column}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 151, "1.5 s at 100 Hz plus the last step");
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    for png in ["sum_abs_tau.png", "joint_torques.png", "joint_angles.png"] {
        assert!(is_png(&out.join(png)), "{png} missing or empty");
    }
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("proposed") && stdout.contains("mean|tau|"), "{stdout}");
}

#[test]
fn compare_writes_one_summary_per_method() {
    let (_dir, scenario, out) = short_scenario("compare");
    let run = brace(&["compare", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--methods", "mke-damped,proposed"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let comparison: Value = serde_json::from_str(&std::fs::read_to_string(out.join("comparison.json")).unwrap()).unwrap();
    let methods: Vec<&String> = comparison.as_object().unwrap().keys().collect();
    assert_eq!(methods, ["mke-damped", "proposed"]);
    for (name, summary) in comparison.as_object().unwrap() {
        assert_eq!(&summary["method"], name);
        for key in SUMMARY_KEYS {
            assert!(summary.get(key).is_some(), "{name} lacks {key}");
        }
        assert!(out.join(name).join("timeseries.csv").exists());
    }
    for png in ["sum_abs_tau.png", "joint_torques.png", "joint_angles.png"] {
        assert!(is_png(&out.join(png)), "{png} missing or empty");
    }
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(table.contains("ratio") && table.contains("1.000"), "{table}");
    // No progress bar when stderr is not a terminal.
    assert!(run.stderr.is_empty(), "stderr: {}", String::from_utf8_lossy(&run.stderr));
}

#[test]
fn simulate_and_compare_reject_bad_input_clearly() {
    let (_dir, scenario, out) = short_scenario("errors");
    let run = brace(&["simulate", scenario.to_str().unwrap(), "--method", "fastest", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("unknown method 'fastest'") && err.contains("proposed-descent"), "{err}");
    let run = brace(&["compare", "robots/scenarios/missing.toml", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("missing.toml: cannot read scenario"), "{err}");
    let text = std::fs::read_to_string(&scenario).unwrap().replace("kp = [", "kp = [1.0, ");
    std::fs::write(&scenario, text).unwrap();
    let run = brace(&["compare", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("field `controller.kp`: expected 6 numbers"), "{err}");
    let text = std::fs::read_to_string(&scenario).unwrap().replace("kp = [1.0, ", "kp = \"stiff\" #");
    std::fs::write(&scenario, text).unwrap();
    let run = brace(&["compare", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("line") && err.contains("kp"), "{err}");
}

#[test]
fn fmu_packs_the_fmu_and_cross_check_files() {
    let (_dir, scenario, out) = short_scenario("fmu");
    std::fs::create_dir_all(&out).unwrap();
    let fmu = out.join("short.fmu");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    // Missing library: says how to build it; nothing is written.
    let missing = brace(&["fmu", &s(&scenario), "-o", &s(&fmu), "--lib", "/nonexistent/libbrace_fmu.so"]);
    assert!(!missing.status.success());
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("cargo build --release -p brace-fmu-export"), "{err}");
    assert!(!fmu.exists());
    let not_elf = brace(&["fmu", &s(&scenario), "-o", &s(&fmu), "--lib", &s(&scenario)]);
    assert!(String::from_utf8_lossy(&not_elf.stderr).contains("not an ELF"));
    let wrong_name = brace(&["fmu", &s(&scenario), "-o", &s(&out.join("x.zip")), "--lib", "/bin/true"]);
    assert!(String::from_utf8_lossy(&wrong_name.stderr).contains("must end in .fmu"));
    // Any ELF file stands in for the library here (the FMU tests load the real one).
    let ok = brace(&["fmu", &s(&scenario), "-o", &s(&fmu), "--lib", "/bin/true", "--method", "mke-damped"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let stdout = String::from_utf8_lossy(&ok.stdout);
    assert!(stdout.contains("modelIdentifier blasting_b") && stdout.contains("1500 of 1500"), "{stdout}");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
    let mut names: Vec<String> = (0..zip.len()).map(|i| zip.by_index(i).unwrap().name().to_string()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "binaries/linux64/blasting_b.so",
            "documentation/index.html",
            "modelDescription.xml",
            "resources/brace-fmu.toml",
            "resources/robot.urdf",
            "resources/scenario.toml",
        ]
    );
    let mut md = String::new();
    std::io::Read::read_to_string(&mut zip.by_name("modelDescription.xml").unwrap(), &mut md).unwrap();
    assert!(md.contains("name=\"method\"") && md.contains("declaredType=\"Method\" start=\"2\""), "mke-damped is item 2");
    assert!(std::fs::read(&fmu).unwrap().len() > 1000);
    let input = std::fs::read_to_string(out.join("blasting_b_in.csv")).unwrap();
    let reference = std::fs::read_to_string(out.join("blasting_b_ref.csv")).unwrap();
    let opt = std::fs::read_to_string(out.join("blasting_b_ref.opt")).unwrap();
    assert!(input.starts_with("\"time\",\"q.joint1\""), "{}", &input[..80]);
    assert!(reference.starts_with("\"time\",\"tau.joint1\""));
    assert!(!input.contains("virtual_joint"), "virtual joints are not inputs");
    assert_eq!(input.lines().count(), 1501);
    assert_eq!(reference.lines().count(), 1501);
    assert!(opt.contains("StopTime, 1.499") && opt.contains("StepSize, 0.001"), "{opt}");
    // Round-trip precision: every number parses back and the reference times equal the inputs'.
    for (a, b) in input.lines().skip(1).zip(reference.lines().skip(1)) {
        assert_eq!(a.split(',').next(), b.split(',').next());
        assert!(b.split(',').all(|x| x.parse::<f64>().is_ok_and(f64::is_finite)));
    }
    assert!(!out.join("short.fmu.partial").exists());
}
