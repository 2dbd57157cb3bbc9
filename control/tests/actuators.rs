//! Actuator facts: the armature in M and in the inverse dynamics, the scenario's
//! `[actuators.<joint>]` and `[plant]`, the runtime parameters, friction compensation, and the
//! plant's stiction and torque clamp.

mod common;

use brace_control::actuators::{actuators_of, smooth_coulomb, with_actuators, Actuator};
use brace_control::controllers::Method;
use brace_control::plant::{Integrator, Plant, PlantActuation};
use brace_control::runtime::{Runtime, RuntimeOptions};
use brace_control::scenario::Scenario;
use brace_control::*;
use common::{sawyer, Rng};
use nalgebra::DVector;
use std::path::Path;

fn with_armature(model: &Model, armature: &[f64]) -> Model {
    let mut facts = actuators_of(model);
    for (a, &v) in facts.iter_mut().zip(armature) {
        a.armature = v;
    }
    with_actuators(model, &facts).unwrap()
}

const ARMATURE: [f64; 7] = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4];

#[test]
fn armature_adds_to_the_diagonal_of_m_and_nothing_else() {
    let model = sawyer();
    let geared = with_armature(&model, &ARMATURE);
    let mut rng = Rng(7);
    for _ in 0..8 {
        let q: Vec<f64> = model.joints.iter().map(|j| rng.uniform(j.limits.lower, j.limits.upper)).collect();
        let m0 = crba(&model, &mut Data::new(&model), &q).unwrap().clone();
        let m1 = crba(&geared, &mut Data::new(&geared), &q).unwrap().clone();
        let diff = &m1 - &m0;
        for i in 0..7 {
            for j in 0..7 {
                let expected = if i == j { ARMATURE[i] } else { 0.0 };
                assert!((diff[(i, j)] - expected).abs() < 1e-14, "M[{i},{j}] changed by {}", diff[(i, j)]);
            }
        }
    }
}

#[test]
fn rnea_with_armature_is_m_qdd_plus_c_plus_g() {
    let model = with_armature(&sawyer(), &ARMATURE);
    let mut data = Data::new(&model);
    let mut rng = Rng(11);
    for _ in 0..8 {
        let q: Vec<f64> = model.joints.iter().map(|j| rng.uniform(j.limits.lower, j.limits.upper)).collect();
        let qd: Vec<f64> = (0..7).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let qdd: Vec<f64> = (0..7).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let tau = rnea(&model, &mut data, &q, &qd, &qdd).unwrap().clone();
        let m = crba(&model, &mut data, &q).unwrap().clone();
        let c = coriolis(&model, &mut data, &q, &qd).unwrap().clone();
        let g = gravity_torque(&model, &mut data, &q).unwrap().clone();
        let expected = m * DVector::from_column_slice(&qdd) + c + g;
        let err = (tau - expected).amax();
        assert!(err < 1e-10, "rnea - (M qdd + c + g) = {err}");
    }
}

#[test]
fn smooth_coulomb_friction_is_within_one_percent_beyond_2_65_vs() {
    for &v in &[0.0265, 0.1, 1.0] {
        let f = smooth_coulomb(0.3, v, 0.01);
        assert!(f > 0.297 && f <= 0.3, "{f}");
    }
    assert_eq!(smooth_coulomb(0.3, 0.0, 0.01), 0.0);
}

fn scenario_dir() -> String {
    format!("{}/../robots/scenarios", env!("CARGO_MANIFEST_DIR"))
}

fn heavy_lift_with(extra: &str) -> Result<Scenario, String> {
    let path = format!("{}/heavy-lift.toml", scenario_dir());
    let text = std::fs::read_to_string(&path).unwrap() + extra;
    Scenario::from_str(&text, Path::new(&path)).map_err(|e| e.to_string())
}

#[test]
fn scenario_actuators_override_the_urdf_per_joint() {
    let s = heavy_lift_with(
        "\n[actuators.right_j4]\narmature = 1.0\ndamping = 0.1\nfriction = 0.1\neffort = 8.5\n[actuators.right_j0]\narmature = 0.5\n",
    )
    .unwrap();
    let urdf = sawyer();
    let j4 = &s.model.joints[4];
    assert_eq!((j4.armature, j4.damping, j4.friction, j4.limits.effort), (1.0, 0.1, 0.1, 8.5));
    let j0 = &s.model.joints[0];
    // Only the armature is given for right_j0: the rest stays the URDF's.
    assert_eq!((j0.armature, j0.damping, j0.friction, j0.limits.effort), (0.5, urdf.joints[0].damping, urdf.joints[0].friction, 80.0));
    // The controller's parameters and the plant carry the same facts.
    assert_eq!(s.params.actuators[4], Actuator { armature: 1.0, damping: 0.1, friction: 0.1, effort: 8.5 });
    assert_eq!(s.plant_model.joints[4].armature, 1.0);
    assert_eq!(s.controller_setup().model.joints[4].armature, 1.0);
}

#[test]
fn a_bad_actuator_entry_is_refused_naming_the_joint_and_key() {
    let cases: &[(&str, &[&str])] = &[
        ("[actuators.right_j9]\narmature = 1.0\n", &["actuators.right_j9", "right_j0", "right_j6"]),
        ("[actuators.right_j4]\narmature = -1.0\n", &["actuators.right_j4.armature", ">= 0", "-1"]),
        ("[actuators.right_j4]\neffort = 0.0\n", &["actuators.right_j4.effort", "> 0"]),
        ("[actuators.right_j4]\nfriction = nan\n", &["actuators.right_j4.friction", "finite"]),
        ("[actuators.right_j4]\ninertia = 1.0\n", &["inertia", "armature"]),
        ("[plant]\narmature_scale = -0.5\n", &["plant.armature_scale", ">= 0"]),
        ("[plant]\nclamp = true\n", &["clamp", "clamp_effort"]),
        ("[actuators.right_j4]\narmature = 1e5\n", &["actuators.right_j4.armature", "at most"]),
        ("friction_velocity = 20.0\n", &["controller.friction_velocity", "at most"]),
    ];
    for (extra, words) in cases {
        let e = heavy_lift_with(&format!("\n{extra}")).expect_err(extra);
        for w in *words {
            assert!(e.contains(w), "{extra}: expected `{w}` in: {e}");
        }
    }
    heavy_lift_with("\n[plant]\nfriction = true\n").expect("friction with semi-implicit Euler is accepted");
    let text = std::fs::read_to_string(format!("{}/heavy-lift.toml", scenario_dir()))
        .unwrap()
        .replace("integrator = \"semi-implicit-euler\"", "integrator = \"rk4\"")
        + "\n[plant]\nfriction = true\n";
    let e = Scenario::from_str(&text, Path::new(&format!("{}/heavy-lift.toml", scenario_dir()))).unwrap_err().to_string();
    assert!(e.contains("plant.friction") && e.contains("semi-implicit-euler"), "{e}");
}

#[test]
fn a_wrench_scale_with_a_payload_body_is_refused() {
    let path = format!("{}/heavy-lift-payload.toml", scenario_dir());
    let text = std::fs::read_to_string(&path).unwrap() + "\n[plant]\nwrench_scale = 1.1\n";
    let e = Scenario::from_str(&text, Path::new(&path)).unwrap_err().to_string();
    assert!(e.contains("plant.wrench_scale") && e.contains("payload"), "{e}");
}

#[test]
fn the_plant_section_scales_only_the_plant() {
    let s = heavy_lift_with(
        "\n[actuators.right_j4]\narmature = 1.0\nfriction = 0.1\n[plant]\narmature_scale = 0.8\nfriction_scale = 2.0\ndamping_scale = 3.0\nwrench_scale = 1.1\nfriction = true\nclamp_effort = true\n",
    )
    .unwrap();
    assert_eq!(s.model.joints[4].armature, 1.0);
    assert!((s.plant_model.joints[4].armature - 0.8).abs() < 1e-15);
    assert!((s.plant_model.joints[4].friction - 0.2).abs() < 1e-15);
    assert!((s.plant_model.joints[0].damping - 3.0 * s.model.joints[0].damping).abs() < 1e-12);
    assert!((s.plant_wrench.force.z - 66.0).abs() < 1e-12);
    assert_eq!(s.params.wrench.force.z, 60.0);
    assert_eq!(s.plant_actuation, PlantActuation { friction: true, clamp_effort: true });
    // The controller never sees the plant's numbers.
    assert_eq!(s.controller_setup().model.joints[4].armature, 1.0);
}

fn runtime(s: &Scenario, method: Method, overrides: &[(&str, f64)]) -> Runtime {
    let mut options = RuntimeOptions::new(method);
    options.overrides = overrides.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    Runtime::new(&s.controller_setup(), options).unwrap()
}

fn tau_at(rt: &mut Runtime, qd: &[f64]) -> Vec<f64> {
    let q = rt.start_q().to_vec();
    rt.set_state(&q, qd).unwrap();
    rt.outputs(0.0).unwrap().tau.as_slice().to_vec()
}

#[test]
fn actuator_facts_are_runtime_parameters_with_units_and_bounds() {
    let s = heavy_lift_with("\n[actuators.right_j4]\narmature = 1.0\nfriction = 0.1\n").unwrap();
    let rt = runtime(&s, Method::Mke, &[]);
    let table = rt.variables();
    for (name, unit, value) in [
        ("armature.right_j4", Some("kg.m2"), 1.0),
        ("friction.right_j4", Some("N.m"), 0.1),
        ("damping.right_j0", Some("N.m.s/rad"), 10.0),
        ("effort_limit.right_j4", Some("N.m"), 9.0),
        ("compensate_friction", None, 0.0),
        ("friction_velocity", Some("rad/s"), 0.01),
    ] {
        let v = table.get(name).unwrap_or_else(|| panic!("{name} is not a variable"));
        assert_eq!(v.unit, unit, "{name}");
        assert_eq!(rt.value(v.value_reference).unwrap(), value, "{name}");
    }
    // Out of bounds: refused at construction naming the parameter.
    let mut options = RuntimeOptions::new(Method::Mke);
    options.overrides = vec![("armature.right_j4".into(), -1.0)];
    let e = Runtime::new(&s.controller_setup(), options).unwrap_err().to_string();
    assert!(e.contains("armature.right_j4"), "{e}");
    // Fixed: not settable while running.
    let mut rt = runtime(&s, Method::Mke, &[]);
    let e = rt.set_tunable("armature.right_j4", 2.0).unwrap_err().to_string();
    assert!(e.contains("fixed"), "{e}");
}

#[test]
fn an_armature_override_reaches_the_controllers_model() {
    let s = heavy_lift_with("").unwrap();
    let qd = [0.2, -0.1, 0.3, 0.1, -0.2, 0.3, 0.1];
    let base = tau_at(&mut runtime(&s, Method::MkeDamped, &[]), &qd);
    let mut rt = runtime(&s, Method::MkeDamped, &[("armature.right_j6", 0.0)]);
    assert_eq!(tau_at(&mut rt, &qd), base, "a zero armature changes nothing, bit for bit");
    let geared = tau_at(&mut runtime(&s, Method::MkeDamped, &[("armature.right_j6", 1.0)]), &qd);
    assert!(geared.iter().zip(&base).any(|(a, b)| (a - b).abs() > 1e-6), "{geared:?} vs {base:?}");
}

#[test]
fn friction_compensation_adds_the_smooth_coulomb_torque() {
    let s = heavy_lift_with("\n[actuators.right_j4]\nfriction = 0.1\n").unwrap();
    // Fast joints: tanh(v / v_s) is 1 to the last bit, whatever qdd.
    let qd = [1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0];
    for method in Method::ALL {
        let off = tau_at(&mut runtime(&s, method, &[]), &qd);
        let on = tau_at(&mut runtime(&s, method, &[("compensate_friction", 1.0)]), &qd);
        for i in 0..7 {
            let expected = smooth_coulomb(s.model.joints[i].friction, qd[i], 0.01);
            assert!((on[i] - off[i] - expected).abs() < 1e-9, "{method:?} joint {i}: {} vs {expected}", on[i] - off[i]);
        }
    }
}

/// A plant with no gravity effect on a joint is hard to build; instead hold the arm with its
/// gravity torque and add a push `extra` on one joint.
fn push(model: &Model, q0: &[f64], joint: usize, extra: f64, actuation: PlantActuation) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut data = Data::new(model);
    let mut tau = gravity_torque(model, &mut data, q0).unwrap().clone();
    tau[joint] += extra;
    let wrench = ExternalWrench::force_at(model.tip, WrenchAxes::Base, nalgebra::Vector3::zeros());
    let mut plant =
        Plant::new(model, q0, &[0.0; 7], wrench, Integrator::SemiImplicitEuler, 2000.0).unwrap().with_actuation(actuation).unwrap();
    for _ in 0..200 {
        plant.advance(model, &tau, 1e-3).unwrap();
    }
    (plant.q.as_slice().to_vec(), plant.qd.as_slice().to_vec(), plant.saturated_time().to_vec())
}

#[test]
fn plant_friction_holds_a_joint_whose_torque_is_within_it() {
    let model = sawyer();
    let mut facts = actuators_of(&model);
    for a in &mut facts {
        a.friction = 0.3;
        a.armature = 1.0;
    }
    let model = with_actuators(&model, &facts).unwrap();
    let q0 = [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161];
    let friction = PlantActuation { friction: true, clamp_effort: false };
    // Within the friction: nothing moves (to rounding).
    let (q, qd, _) = push(&model, &q0, 6, 0.25, friction);
    assert!(qd.iter().all(|v| v.abs() < 1e-15), "{qd:?}");
    assert!(q.iter().zip(&q0).all(|(a, b)| (a - b).abs() < 1e-15), "{q:?}");
    // Beyond it: joint 6 turns, the way it is pushed; without friction it turns further.
    let (q, _, _) = push(&model, &q0, 6, 0.6, friction);
    let (q_free, _, _) = push(&model, &q0, 6, 0.6, PlantActuation::default());
    assert!(q[6] > q0[6] && q_free[6] > q[6], "{} {} {}", q0[6], q[6], q_free[6]);
}

#[test]
fn the_plant_clamps_at_the_effort_limit_and_times_it() {
    let model = sawyer();
    let q0 = [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161];
    let clamp = PlantActuation { friction: false, clamp_effort: true };
    // 50 N m more than gravity on the 9 N m wrist: the plant applies at most 9 N m.
    let (q_clamped, _, saturated) = push(&model, &q0, 6, 50.0, clamp);
    let mut data = Data::new(&model);
    let g6 = gravity_torque(&model, &mut data, &q0).unwrap()[6];
    let (q_at_limit, _, _) = push(&model, &q0, 6, 9.0 - g6, PlantActuation::default());
    assert!((q_clamped[6] - q_at_limit[6]).abs() < 1e-12, "{} vs {}", q_clamped[6], q_at_limit[6]);
    assert!((saturated[6] - 0.2).abs() < 1e-9, "{saturated:?}");
    assert!(saturated[..6].iter().all(|t| *t == 0.0), "{saturated:?}");
}

#[test]
fn the_scenarios_safety_layer_is_the_runtimes_start_and_a_shell_can_only_tighten_it() {
    use brace_control::runtime::SafetyOptions;
    let s = heavy_lift_with("\n[safety]\nsaturate_effort = true\ntorque_rate_limit = 1000.0\n").unwrap();
    assert_eq!(s.safety, SafetyOptions { saturate_effort: true, torque_rate_limit: Some(1000.0), null_space_saturation: false });
    let rt = runtime(&s, Method::Mke, &[]);
    assert_eq!(rt.options().safety, s.safety);
    let value = |rt: &Runtime, name: &str| rt.value(rt.variables().get(name).unwrap().value_reference).unwrap();
    assert_eq!(value(&rt, "safety.saturate_effort"), 1.0);
    assert_eq!(value(&rt, "safety.torque_rate_limit"), 1000.0);
    // A caller's stricter rate wins; a looser one does not loosen the scenario's.
    for (asked, got) in [(500.0, 500.0), (5000.0, 1000.0)] {
        let mut options = RuntimeOptions::new(Method::Mke);
        options.safety.torque_rate_limit = Some(asked);
        assert_eq!(Runtime::new(&s.controller_setup(), options).unwrap().options().safety.torque_rate_limit, Some(got));
    }
    // An override sets it outright (0 = off).
    let rt = runtime(&s, Method::Mke, &[("safety.torque_rate_limit", 0.0), ("safety.saturate_effort", 0.0)]);
    assert_eq!(rt.options().safety, SafetyOptions::default());
    // A bad value is refused naming the key; none is off.
    let e = heavy_lift_with("\n[safety]\ntorque_rate_limit = -1.0\n").unwrap_err();
    assert!(e.contains("safety.torque_rate_limit"), "{e}");
    let e = heavy_lift_with("\n[safety]\nclamp = true\n").unwrap_err();
    assert!(e.contains("clamp") && e.contains("saturate_effort"), "{e}");
    assert_eq!(heavy_lift_with("").unwrap().safety, SafetyOptions::default());
}
