//! Our kinematics and dynamics against the reference vectors in `tests/data/`, computed by an
//! independent rigid-body library (Pinocchio 4.1) on the same robot facts. Tolerance: 1e-9
//! relative to the entry, with a floor of 1e-6 of the largest entry of the same quantity in the
//! same state (|ours - ref| <= 1e-9 max(|ref|, 1e-6 max|quantity|)), so a tiny entry of a large
//! matrix is not compared against its own round-off; a correct implementation agrees to ~1e-12.

mod common;

use brace_control::*;
use nalgebra::Vector3;
use serde_json::Value;

const TOLERANCE: f64 = 1e-9;

fn load(name: &str) -> Value {
    let path = format!("{}/tests/data/{}", env!("CARGO_MANIFEST_DIR"), name);
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vector).collect()
}

struct Worst(f64, String, f64);

impl Worst {
    /// Sets the scale (largest |entry|) of the quantity compared next.
    fn scale(&mut self, values: impl IntoIterator<Item = f64>) {
        self.2 = values.into_iter().fold(0.0, |a: f64, v| a.max(v.abs()));
    }

    fn check(&mut self, what: &str, ours: f64, reference: f64) {
        let err = (ours - reference).abs() / reference.abs().max(1e-6 * self.2).max(1e-300);
        assert!(err <= TOLERANCE, "{what}: ours {ours:e}, reference {reference:e}, relative error {err:e}");
        if err > self.0 {
            self.0 = err;
            self.1 = what.to_string();
        }
    }
}

/// Runs every reference state of one case through our library.
fn check_case(model: &Model, tip: &str, states: &[Value], label: &str) -> f64 {
    let tip = model.frame_id(tip).unwrap();
    let mut data = Data::new(model);
    let mut worst = Worst(0.0, String::new(), 1.0);
    assert!(!states.is_empty());
    for (s, state) in states.iter().enumerate() {
        let (q, qd, qdd) = (vector(&state["q"]), vector(&state["qd"]), vector(&state["qdd"]));
        let at = |name: &str| format!("{label} state {s} {name}");
        forward_velocities(model, &mut data, &q, &qd).unwrap();
        let pose = frame_pose(model, &data, tip);
        let fk = matrix(&state["fk"]);
        worst.scale(fk.iter().flatten().copied());
        for r in 0..3 {
            for c in 0..3 {
                worst.check(&at(&format!("fk[{r}][{c}]")), pose.rotation[(r, c)], fk[r][c]);
            }
            worst.check(&at(&format!("fk[{r}][3]")), pose.translation[r], fk[r][3]);
        }
        let jac = frame_jacobian(model, &mut data, tip, &Vector3::zeros()).clone();
        worst.scale(matrix(&state["jacobian"]).into_iter().flatten());
        for (r, row) in matrix(&state["jacobian"]).iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                worst.check(&at(&format!("jacobian[{r}][{c}]")), jac[(r, c)], v);
            }
        }
        let jdot = frame_jdot_qd(model, &mut data, tip, &Vector3::zeros());
        worst.scale(vector(&state["jdot_qd"]));
        for (r, &v) in vector(&state["jdot_qd"]).iter().enumerate() {
            worst.check(&at(&format!("jdot_qd[{r}]")), jdot[r], v);
        }
        let m = crba(model, &mut data, &q).unwrap().clone();
        worst.scale(matrix(&state["mass_matrix"]).into_iter().flatten());
        for (r, row) in matrix(&state["mass_matrix"]).iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                worst.check(&at(&format!("mass_matrix[{r}][{c}]")), m[(r, c)], v);
            }
        }
        let g = gravity_torque(model, &mut data, &q).unwrap().clone();
        let c = coriolis(model, &mut data, &q, &qd).unwrap().clone();
        let tau = rnea(model, &mut data, &q, &qd, &qdd).unwrap().clone();
        for (name, ours) in [("gravity", &g), ("coriolis", &c), ("rnea", &tau)] {
            worst.scale(vector(&state[name]));
            for (r, &v) in vector(&state[name]).iter().enumerate() {
                worst.check(&at(&format!("{name}[{r}]")), ours[r], v);
            }
        }
    }
    eprintln!("{label}: worst relative error {:.1e} at {}", worst.0, worst.1);
    worst.0
}

#[test]
fn sawyer_matches_reference() {
    let reference = load("sawyer-dynamics.json");
    let model = common::sawyer();
    assert_eq!(model.joint_names(), ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6"]);
    let states = reference["states"].as_array().unwrap();
    assert_eq!(states.len(), 6);
    check_case(&model, "right_hand", states, "sawyer");
}

#[test]
fn arm6_and_arm9_match_reference() {
    let reference = load("arm6-dynamics.json");
    let cases = reference["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let tip = case["tip_frame"].as_str().unwrap();
        let model = match name {
            "arm6" => common::arm6(),
            "arm9" => common::arm6_ball(),
            other => panic!("unexpected case {other}"),
        };
        assert_eq!(model.nv(), case["n"].as_u64().unwrap() as usize);
        check_case(&model, tip, case["states"].as_array().unwrap(), &format!("{name}/{tip}"));
    }
}
