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
        "inspect", "--robot", "robots/sawyer.urdf", "--tip", "right_hand",
        "--q", &join(&state["q"]), "--qd", &join(&state["qd"]), "--qdd", &join(&state["qdd"]), "--json",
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
    let mut input: Vec<Value> = states
        .iter()
        .map(|s| serde_json::json!({"q": s["q"], "qd": s["qd"], "qdd": s["qdd"]}))
        .collect();
    input.push(serde_json::json!({"q": states[2]["q"]}));
    let path = std::env::temp_dir().join(format!("brace-states-{}.json", std::process::id()));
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
    std::fs::remove_file(path).ok();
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
fn bench_json_has_the_kernel_keys() {
    let out = brace(&["bench", "--json", "--batches", "3"]);
    let json = stdout_json(&out);
    for key in ["fk_jacobian_ns", "rnea_ns", "crba_ns", "grad_h_ns"] {
        let v = json[key].as_f64().unwrap_or_else(|| panic!("missing {key}"));
        assert!(v > 0.0 && v.is_finite(), "{key} = {v}");
    }
}
