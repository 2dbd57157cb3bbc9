//! The payload body (control/src/payload.rs) against an independent computation: the Newton-Euler
//! equations of one rigid body moved by the arm, from kinematics only (point Jacobian, `Jdot`),
//! never through RNEA or CRBA of the merged model.
//!
//! For a body of mass m, centre of mass c and inertia I_c (base axes I0 = R I_c R^T), with J_c the
//! Jacobian of c (rows [linear; angular]):
//!
//! ```text
//! tau_payload = J_c^T [ m (a_c - g) ; I0 alpha + omega x I0 omega ],
//! a_c = J_v qdd + Jdot_v qd,  alpha = J_w qdd + Jdot_w qd,  omega = J_w qd
//! M_payload   = m J_v^T J_v + J_w^T I0 J_w
//! ```

mod common;

use brace_control::controllers::{make_controller, ControlInput, ControlOutput, Method};
use brace_control::payload::PayloadBody;
use brace_control::scenario::Scenario;
use brace_control::trajectory::TaskReference;
use brace_control::*;
use common::Rng;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3};

fn box_payload(model: &Model, frame: &str) -> PayloadBody {
    // Off-axis centre of mass and a full inertia tensor, so every term is exercised.
    let r = *nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.7).matrix();
    let principal = Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.045));
    PayloadBody {
        frame: model.frame_id(frame).unwrap(),
        mass: 6.1,
        com: Vector3::new(0.03, -0.02, 0.08),
        inertia: r * principal * r.transpose(),
    }
}

/// The independent Newton-Euler torque of the body alone, and its mass-matrix contribution.
fn body_terms(model: &Model, p: &PayloadBody, q: &[f64], qd: &[f64], qdd: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    let n = model.nv();
    let mut data = Data::new(model);
    forward_velocities(model, &mut data, q, qd).unwrap();
    let j = frame_jacobian(model, &mut data, p.frame, &p.com).clone();
    let mut jdot = Matrix6xX::zeros(n);
    frame_jacobian_time_derivative(model, &data, p.frame, &p.com, &mut jdot);
    let r = frame_rotation(model, &data, p.frame);
    let i0 = r * p.inertia * r.transpose();
    let (qd, qdd) = (DVector::from_column_slice(qd), DVector::from_column_slice(qdd));
    let velocity = &j * &qd;
    let acceleration = &j * &qdd + &jdot * &qd;
    let omega = velocity.fixed_rows::<3>(3).into_owned();
    let a_c = acceleration.fixed_rows::<3>(0).into_owned();
    let alpha = acceleration.fixed_rows::<3>(3).into_owned();
    let force = p.mass * (a_c - model.gravity);
    let moment = i0 * alpha + omega.cross(&(i0 * omega));
    let wrench = DVector::from_iterator(6, force.iter().chain(moment.iter()).copied());
    let jv = j.fixed_rows::<3>(0).into_owned();
    let jw = j.fixed_rows::<3>(3).into_owned();
    let mass = p.mass * jv.transpose() * &jv + jw.transpose() * i0 * &jw;
    (j.transpose() * wrench, mass)
}

#[test]
fn attached_body_matches_the_newton_euler_equations_of_the_body() {
    for (name, model, frame) in
        [("sawyer", common::sawyer(), "right_hand"), ("sawyer l4", common::sawyer(), "right_l4"), ("arm6", common::arm6(), "frame6")]
    {
        let p = box_payload(&model, frame);
        let carrying = p.attach(&model).unwrap();
        assert!((carrying.total_mass() - model.total_mass() - p.mass).abs() < 1e-12, "{name}");
        let (mut a, mut b) = (Data::new(&model), Data::new(&carrying));
        let mut rng = Rng(71);
        for _ in 0..20 {
            let (q, qd, qdd) = rng.state(&model);
            let (expected_tau, expected_mass) = body_terms(&model, &p, &q, &qd, &qdd);
            let tau = rnea(&carrying, &mut b, &q, &qd, &qdd).unwrap() - rnea(&model, &mut a, &q, &qd, &qdd).unwrap();
            let err = (&tau - &expected_tau).amax();
            assert!(err < 1e-9 * expected_tau.amax().max(1.0), "{name}: RNEA differs by {err:e}: {tau} vs {expected_tau}");
            let mass = crba(&carrying, &mut b, &q).unwrap() - crba(&model, &mut a, &q).unwrap();
            let err = (&mass - &expected_mass).amax();
            assert!(err < 1e-9 * expected_mass.amax().max(1.0), "{name}: CRBA differs by {err:e}");
            // Gravity alone: the body's weight at its centre of mass, J_v^T (-m g).
            let weight = gravity_torque(&carrying, &mut b, &q).unwrap() - gravity_torque(&model, &mut a, &q).unwrap();
            let (static_tau, _) = body_terms(&model, &p, &q, &vec![0.0; q.len()], &vec![0.0; q.len()]);
            assert!((&weight - &static_tau).amax() < 1e-9 * static_tau.amax().max(1.0), "{name}: gravity");
        }
    }
}

#[test]
fn holding_wrench_and_weight_are_the_bodys_gravity() {
    let model = common::sawyer();
    let p = box_payload(&model, "right_hand");
    let carrying = p.attach(&model).unwrap();
    let (mut a, mut b) = (Data::new(&model), Data::new(&carrying));
    let mut rng = Rng(72);
    for _ in 0..10 {
        let (q, qd, qdd) = rng.state(&model);
        // The robot model plus the holding wrench holds the same static load as the carrying model.
        let held = rnea_with_wrench(&model, &mut a, &q, &[0.0; 7], &[0.0; 7], &p.holding_wrench(&model)).unwrap().clone();
        let carried = rnea(&carrying, &mut b, &q, &[0.0; 7], &[0.0; 7]).unwrap().clone();
        assert!((&held - &carried).amax() < 1e-9 * carried.amax(), "{held} vs {carried}");
        // Carrying model with the weight cancelled = robot dynamics + the body's inertia only.
        let cancelled = rnea_with_wrench(&carrying, &mut b, &q, &qd, &qdd, &p.weight(&model)).unwrap().clone();
        let (body, _) = body_terms(&model, &p, &q, &qd, &qdd);
        let (body_weight, _) = body_terms(&model, &p, &q, &[0.0; 7], &[0.0; 7]);
        let expected = rnea(&model, &mut a, &q, &qd, &qdd).unwrap() + body - body_weight;
        assert!((&cancelled - &expected).amax() < 1e-9 * expected.amax(), "{cancelled} vs {expected}");
    }
}

#[test]
fn bad_payloads_are_refused_naming_the_field() {
    let model = common::sawyer();
    let good = box_payload(&model, "right_hand");
    let field = |p: PayloadBody| p.validate(&model).unwrap_err().field;
    assert_eq!(field(PayloadBody { mass: 0.0, ..good }), "mass");
    assert_eq!(field(PayloadBody { mass: f64::NAN, ..good }), "mass");
    assert_eq!(field(PayloadBody { com: Vector3::new(0.0, f64::INFINITY, 0.0), ..good }), "com");
    let mut asymmetric = good.inertia;
    asymmetric[(0, 1)] += 0.01;
    assert_eq!(field(PayloadBody { inertia: asymmetric, ..good }), "inertia");
    assert_eq!(field(PayloadBody { inertia: Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, -0.01)), ..good }), "inertia");
    // 0.01 + 0.01 < 0.05: no rigid body has these principal moments.
    assert_eq!(field(PayloadBody { inertia: Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.05)), ..good }), "inertia");
    assert_eq!(field(PayloadBody { frame: model.base, ..good }), "frame");
    let ball = common::arm6_ball();
    let on_virtual = PayloadBody { frame: ball.frame_id("virtual_ee").unwrap(), ..good };
    let e = on_virtual.validate(&ball).unwrap_err();
    assert!(e.field == "frame" && e.problem.contains("virtual"), "{e}");
    assert!(good.validate(&model).is_ok());
}

fn scenario_dir() -> String {
    format!("{}/../robots/scenarios", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn payload_scenario_puts_the_body_in_the_plant_and_not_the_wrench() {
    let path = format!("{}/heavy-lift-payload.toml", scenario_dir());
    let text = std::fs::read_to_string(&path).unwrap();
    let s = Scenario::from_str(&text, std::path::Path::new(&path)).unwrap();
    let body = s.payload.expect("heavy-lift-payload has a [payload]");
    assert_eq!(body.mass, 6.1);
    assert!((s.plant_model.total_mass() - s.model.total_mass() - 6.1).abs() < 1e-12);
    // No double counting: the plant applies no wrench; the controllers keep F_R = 60 N (eq. 35).
    assert_eq!(s.plant_wrench.force, Vector3::zeros());
    assert_eq!(s.params.wrench.force, Vector3::new(0.0, 0.0, 60.0));
    assert!(s.params.carried_weight.is_none());
    assert!((s.controller_model.total_mass() - s.model.total_mass()).abs() < 1e-12);
    // The 6.1 kg weight is the 60 N wrench's within 0.3%.
    assert!((6.1 * 9.81 - 60.0f64).abs() / 60.0 < 3e-3);

    // The inertia option: the controllers' model carries the body, its weight cancelled.
    let inertia = text.replace("payload_model = \"wrench\"", "payload_model = \"inertia\"");
    let si = Scenario::from_str(&inertia, std::path::Path::new(&path)).unwrap();
    assert!((si.controller_model.total_mass() - si.plant_model.total_mass()).abs() < 1e-12);
    let w = si.params.carried_weight.expect("carried weight");
    assert!((w.force - 6.1 * si.model.gravity).norm() < 1e-12);
    // At rest on target, holding: both controller options ask for the same torque (weight once).
    let hand = {
        let mut d = Data::new(&s.model);
        forward_kinematics(&s.model, &mut d, &s.q0).unwrap();
        frame_pose(&s.model, &d, s.model.tip)
    };
    let hold = TaskReference::hold(hand.translation, hand.rotation);
    let zeros = vec![0.0; 7];
    for method in Method::ALL {
        let (mut wrench_out, mut inertia_out) = (ControlOutput::new(7), ControlOutput::new(7));
        let input = ControlInput { time: 0.0, q: &s.q0, qd: &zeros, reference: &hold };
        make_controller(method, &s.controller_model, s.params.clone()).unwrap().step(&s.controller_model, &input, &mut wrench_out).unwrap();
        make_controller(method, &si.controller_model, si.params.clone())
            .unwrap()
            .step(&si.controller_model, &input, &mut inertia_out)
            .unwrap();
        // The null-space accelerations differ (different M), so compare the static part: the
        // torque minus M qdd of each controller's own model.
        let static_part = |m: &Model, out: &ControlOutput| {
            let mut d = Data::new(m);
            let dynamic = crba(m, &mut d, &s.q0).unwrap() * &out.qdd;
            let damping =
                DVector::from_iterator(7, m.joints.iter().enumerate().map(|(i, j)| j.damping * 0.5 * s.params.control_period * out.qdd[i]));
            &out.tau - dynamic - damping
        };
        let a = static_part(&s.controller_model, &wrench_out);
        let b = static_part(&si.controller_model, &inertia_out);
        assert!((&a - &b).amax() < 1e-9 * a.amax(), "{method}: {a} vs {b}");
    }

    // Without a [payload], "inertia" is refused, naming the field.
    let bad = text.replace("payload_model = \"wrench\"", "payload_model = \"inertia\"");
    let start = bad.find("[payload]").unwrap();
    let end = bad[start..].find("[start]").unwrap() + start;
    let without = format!("{}{}", &bad[..start], &bad[end..]);
    let e = Scenario::from_str(&without, std::path::Path::new(&path)).unwrap_err().to_string();
    assert!(e.contains("controller.payload_model"), "{e}");
    let e = Scenario::from_str(&text.replace("mass = 6.1", "mass = -1.0"), std::path::Path::new(&path)).unwrap_err().to_string();
    assert!(e.contains("payload.mass"), "{e}");
}

/// `payload_model` is a fixed parameter of the runtime: overriding it gives the runtime the
/// scenario would give with that choice in its file, and `inertia` without a body is refused
/// naming the parameter.
#[test]
fn payload_model_is_a_runtime_parameter() {
    use brace_control::runtime::{Runtime, RuntimeError, RuntimeOptions};
    let path = format!("{}/../robots/scenarios/heavy-lift-payload.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let wrench = Scenario::from_str(&text, std::path::Path::new(&path)).unwrap();
    let inertia_text = text.replace("payload_model = \"wrench\"", "payload_model = \"inertia\"");
    let inertia = Scenario::from_str(&inertia_text, std::path::Path::new(&path)).unwrap();
    let method = Method::ProposedDescent;
    let rt = Runtime::new(&wrench.controller_setup(), RuntimeOptions::new(method)).unwrap();
    assert_eq!(rt.tunable("payload_model"), Some(1.0));
    assert_eq!(rt.variables().get("payload_model").unwrap().start, Some(1.0));

    let mut options = RuntimeOptions::new(method);
    options.overrides = vec![("payload_model".into(), 2.0)];
    let mut overridden = Runtime::new(&wrench.controller_setup(), options).unwrap();
    let mut from_file = Runtime::new(&inertia.controller_setup(), RuntimeOptions::new(method)).unwrap();
    assert_eq!(from_file.tunable("payload_model"), Some(2.0));
    assert!((overridden.model().total_mass() - inertia.plant_model.total_mass()).abs() < 1e-12);
    assert_eq!(overridden.params().carried_weight, inertia.params.carried_weight);
    let (q, qd) = (from_file.start_q().to_vec(), vec![0.0; from_file.start_q().len()]);
    for rt in [&mut overridden, &mut from_file] {
        rt.set_state(&q, &qd).unwrap();
    }
    assert_eq!(overridden.outputs(0.0).unwrap().tau, from_file.outputs(0.0).unwrap().tau);

    // Back to the paper's model: the robot alone, nothing cancelled.
    let mut options = RuntimeOptions::new(method);
    options.overrides = vec![("payload_model".into(), 1.0)];
    let back = Runtime::new(&inertia.controller_setup(), options).unwrap();
    assert!((back.model().total_mass() - inertia.model.total_mass()).abs() < 1e-12);
    assert!(back.params().carried_weight.is_none());

    // No body to model: refused, naming the parameter.
    let mut setup = wrench.controller_setup();
    setup.payload = None;
    let mut options = RuntimeOptions::new(method);
    options.overrides = vec![("payload_model".into(), 2.0)];
    match Runtime::new(&setup, options) {
        Err(e @ RuntimeError::BadParameter { .. }) => assert!(e.to_string().contains("payload_model"), "{e}"),
        other => panic!("expected a refusal naming payload_model, got {other:?}"),
    }
}
