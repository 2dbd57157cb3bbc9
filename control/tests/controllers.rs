//! The controllers: the facts docs/method.md states, memory save/restore, errors, and a short
//! closed loop on the plant.

mod common;

use brace_control::controllers::*;
use brace_control::linalg::*;
use brace_control::plant::{Integrator, Plant};
use brace_control::trajectory::TaskReference;
use brace_control::weighting::{weighting_matrix, WeightingRule};
use brace_control::*;
use common::Rng;
use nalgebra::{DMatrix, DVector, Vector3};

fn pseudoinverse_and_projector(j: &nalgebra::Matrix6xX<f64>, w: &DMatrix<f64>) -> (PseudoInverse, DMatrix<f64>, CholeskyFactor) {
    let n = w.nrows();
    let mut factor = CholeskyFactor::new(n);
    factor.factor(w, "W").unwrap();
    let mut pinv = PseudoInverse::new(n);
    weighted_pseudoinverse(j, Weighting::Factored(&factor), Damping::NONE, &mut pinv).unwrap();
    let mut projector = DMatrix::zeros(n, n);
    null_space_projector(&pinv.matrix, j, &mut projector);
    (pinv, projector, factor)
}

/// Fact (a) of docs/method.md: with the wrench at the task frame, `tau_R = J^T nu` and
/// `N_M M^-1 J^T = 0`, so the `tau_R` term of eq. (14) never reaches the null space.
#[test]
fn mke_null_space_ignores_a_wrench_at_the_task_frame() {
    let model = common::sawyer();
    let mut data = Data::new(&model);
    let mut rng = Rng(21);
    let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
    for _ in 0..10 {
        let (q, _, _) = rng.state(&model);
        let tau_r = external_torque(&model, &mut data, &q, &nu).unwrap().clone();
        let j = data.jacobian.clone();
        let m = crba(&model, &mut data, &q).unwrap().clone();
        let (_, n_m, factor) = pseudoinverse_and_projector(&j, &m);
        let mut m_inv_tau = tau_r.clone();
        factor.solve_mut(&mut m_inv_tau);
        let leak = (&n_m * &m_inv_tau).amax();
        assert!(leak < 1e-9 * m_inv_tau.amax(), "N_M M^-1 tau_R = {leak:e}");
        // A wrench at another frame does reach the null space.
        let mid = model.frame_id("right_l3").unwrap();
        let elsewhere = ExternalWrench::force_at(mid, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
        let mut other = external_torque(&model, &mut data, &q, &elsewhere).unwrap().clone();
        factor.solve_mut(&mut other);
        assert!((&n_m * &other).amax() > 1e-3 * other.amax());
    }
}

/// Fact (c) and the point of proposed-descent: `grad h^T N_W W^-1 grad h >= 0` for every W, while
/// `grad h^T N_W grad h` can be negative when W is not the identity.
#[test]
fn descent_direction_descends_and_the_literal_one_need_not() {
    let model = common::sawyer();
    let mut data = Data::new(&model);
    let mut rng = Rng(22);
    let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
    let mut literal_ascends = 0;
    let mut weight = DMatrix::zeros(7, 7);
    let mut approaching = [false; 7];
    for _ in 0..200 {
        let (q, qd, _) = rng.state(&model);
        torque_cost_gradient(&model, &mut data, &q, &nu, &TorqueWeight::Identity).unwrap();
        let grad = data.torque_cost_gradient.clone();
        forward_kinematics(&model, &mut data, &q).unwrap();
        let j = frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()).clone();
        let m = crba(&model, &mut data, &q).unwrap().clone();
        weighting_matrix(&model, WeightingRule::InertiaAndLimits, &q, &qd, &m, 1.0, &mut weight, &mut approaching);
        let (_, n_w, factor) = pseudoinverse_and_projector(&j, &weight);
        let mut w_inv_grad = grad.clone();
        factor.solve_mut(&mut w_inv_grad);
        let descent = grad.dot(&(&n_w * &w_inv_grad));
        assert!(descent >= -1e-9 * grad.norm_squared(), "N_W W^-1 grad h is not a descent direction: {descent}");
        if grad.dot(&(&n_w * &grad)) < 0.0 {
            literal_ascends += 1;
        }
    }
    assert!(literal_ascends > 0, "expected states where N_W grad h ascends h");
    eprintln!("N_W grad h ascended h in {literal_ascends} of 200 random states");
}

fn reference_at(model: &Model, q: &[f64]) -> TaskReference {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    let pose = frame_pose(model, &data, model.tip);
    TaskReference::hold(pose.translation, pose.rotation)
}

fn blasting_params(model: &Model) -> ControllerParams {
    let frame6 = model.frame_id("frame6").unwrap();
    let nu = ExternalWrench::force_at(frame6, WrenchAxes::Frame(frame6), Vector3::new(0.0, 0.0, 30.0));
    let mut p = ControllerParams::new(model, nu);
    p.alpha1 = -4.0 / 900.0;
    p.alpha2 = 0.0;
    p.null_space_gain = 5.0;
    p.beta = 2.0;
    p
}

#[test]
fn every_method_holds_a_pose_with_zero_acceleration_torque_balance() {
    // At rest on the reference, the task command is zero; each method's torque must then satisfy
    // tau = M qdd + c + g + tau_R with the qdd it reports (eq. 8).
    for (name, model) in [("sawyer", common::sawyer()), ("arm6-ball", common::arm6_ball())] {
        // Well away from singularities, so the DLS damping (eq. 7) stays off.
        let q: Vec<f64> = if name == "sawyer" {
            vec![0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0]
        } else {
            vec![-0.47, -0.49, -0.32, 2.53, -0.99, -0.38, -2.76, -0.09, 0.41]
        };
        let reference = reference_at(&model, &q);
        let qd = vec![0.0; model.nv()];
        let params = if name == "sawyer" {
            ControllerParams::new(&model, ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0)))
        } else {
            blasting_params(&model)
        };
        for method in Method::ALL {
            let mut controller = make_controller(method, &model, params.clone()).unwrap();
            let mut out = ControlOutput::new(model.nv());
            let input = ControlInput { time: 0.0, q: &q, qd: &qd, reference: &reference };
            controller.step(&model, &input, &mut out).unwrap();
            assert_eq!(out.singularity_damping, 0.0, "{name}: pick a configuration further from a singularity");
            assert!(out.position_error < 1e-12 && out.orientation_error < 1e-9, "{name} {method}");
            let mut data = Data::new(&model);
            let mut expected = rnea_with_wrench(&model, &mut data, &q, &qd, out.qdd.as_slice(), &params.wrench).unwrap().clone();
            // Damping compensation at the mid-period velocity, qd + qdd T / 2.
            for (i, joint) in model.joints.iter().enumerate() {
                expected[i] += joint.damping * (qd[i] + 0.5 * params.control_period * out.qdd[i]);
            }
            let err = (&out.tau - &expected).amax();
            assert!(err < 1e-9 * expected.amax().max(1.0), "{name} {method}: tau - (M qdd + c + g + tau_R) = {err:e}");
            // The commanded acceleration does not disturb the task: J qdd + Jdot qd = 0 here.
            forward_kinematics(&model, &mut data, &q).unwrap();
            let j = frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()).clone();
            assert!((j * &out.qdd).amax() < 1e-8, "{name} {method}: task acceleration leaked");
            for (i, joint) in model.joints.iter().enumerate() {
                if joint.is_virtual {
                    assert_eq!(out.tau[i], 0.0, "{name} {method}: torque on a virtual joint");
                }
            }
        }
    }
}

#[test]
fn memory_round_trips_and_restores_identical_steps() {
    let model = common::arm6_ball();
    let q0: Vec<f64> = vec![-0.47, -0.49, -0.32, 2.53, -0.99, -0.38, -2.76, -0.09, 0.41];
    let reference = reference_at(&model, &q0);
    // Without and with the null-space integral (its state z_N is part of the memory).
    for integral_gain in [0.0, 50.0] {
        let mut params = blasting_params(&model);
        params.null_space_integral_gain = integral_gain;
        for method in Method::ALL {
            let mut a = make_controller(method, &model, params.clone()).unwrap();
            let mut out_a = ControlOutput::new(9);
            let mut qd = vec![0.0; 9];
            for k in 0..5 {
                qd[0] = 0.01 * k as f64;
                let input = ControlInput { time: k as f64 * 1e-3, q: &q0, qd: &qd, reference: &reference };
                a.step(&model, &input, &mut out_a).unwrap();
            }
            let saved = serde_json::to_string(&a.memory()).unwrap();
            let restored_memory: ControllerMemory = serde_json::from_str(&saved).unwrap();
            let z = &restored_memory.previous_null_integral;
            match method {
                Method::Mke | Method::MkeDamped => assert!(z.is_empty()),
                _ if integral_gain > 0.0 => assert!(z.len() == 9 && z.iter().any(|v| v.abs() > 1e-9), "{method}: z_N {z:?}"),
                _ => assert!(z.iter().all(|&v| v == 0.0), "{method}: z_N {z:?} with the integral off"),
            }
            let mut b = make_controller(method, &model, params.clone()).unwrap();
            b.restore(&restored_memory).unwrap();
            let input = ControlInput { time: 5e-3, q: &q0, qd: &qd, reference: &reference };
            let mut out_b = ControlOutput::new(9);
            a.step(&model, &input, &mut out_a).unwrap();
            b.step(&model, &input, &mut out_b).unwrap();
            assert_eq!(out_a, out_b, "{method}: restored controller differs");
            // Reset forgets: the next step equals a fresh controller's.
            a.reset();
            let mut fresh = make_controller(method, &model, params.clone()).unwrap();
            let mut out_f = ControlOutput::new(9);
            a.step(&model, &input, &mut out_a).unwrap();
            fresh.step(&model, &input, &mut out_f).unwrap();
            assert_eq!(out_a, out_f, "{method}: reset controller differs from a fresh one");
            // Memory of another method or size is refused.
            let other = if method == Method::Mke { Method::Proposed } else { Method::Mke };
            let foreign = make_controller(other, &model, params.clone()).unwrap().memory();
            assert!(matches!(b.restore(&foreign), Err(ControlError::BadMemory(_))));
            // A non-finite integral is refused.
            if !matches!(method, Method::Mke | Method::MkeDamped) {
                let mut broken = restored_memory.clone();
                broken.previous_null_integral[2] = f64::NAN;
                assert!(matches!(b.restore(&broken), Err(ControlError::BadMemory(_))));
            }
        }
    }
}

#[test]
fn bad_inputs_are_errors_not_nan_torques() {
    let model = common::sawyer();
    let params = ControllerParams::new(&model, ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0)));
    let q = vec![0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0];
    let reference = reference_at(&model, &q);
    for method in Method::ALL {
        let mut c = make_controller(method, &model, params.clone()).unwrap();
        let mut out = ControlOutput::new(7);
        let short = [0.0; 6];
        let err = c.step(&model, &ControlInput { time: 0.0, q: &short, qd: &q, reference: &reference }, &mut out).unwrap_err();
        assert_eq!(err.to_string(), "q has length 6, expected 7");
        let mut nan_qd = vec![0.0; 7];
        nan_qd[2] = f64::NAN;
        let err = c.step(&model, &ControlInput { time: 0.0, q: &q, qd: &nan_qd, reference: &reference }, &mut out).unwrap_err();
        assert!(err.to_string().contains("qd[2] is NaN"), "{err}");
    }
    let mut bad = params.clone();
    bad.joint_limit_gamma = -1.0;
    let err = make_controller(Method::Proposed, &model, bad).err().unwrap();
    assert!(err.to_string().contains("joint_limit_gamma"), "{err}");
    let mut bad = params;
    bad.kp[2] = f64::NAN;
    assert!(make_controller(Method::Mke, &model, bad).is_err());
}

#[test]
fn plant_follows_the_commanded_acceleration_under_the_inverse_dynamics_torque() {
    // tau = M qdd + c + g + J^T nu + D qd makes the plant's real joints accelerate at qdd; the
    // virtual joints follow qdd kinematically, integrated by the controller runtime (the plant
    // holds them).
    let model = common::arm6_ball();
    let frame6 = model.frame_id("frame6").unwrap();
    let nu = ExternalWrench::force_at(frame6, WrenchAxes::Frame(frame6), Vector3::new(0.0, 0.0, 30.0));
    let mut rng = Rng(23);
    let (q, qd, qdd) = rng.state(&model);
    let mut data = Data::new(&model);
    let mut tau = rnea_with_wrench(&model, &mut data, &q, &qd, &qdd, &nu).unwrap().clone();
    for (i, j) in model.joints.iter().enumerate() {
        tau[i] += j.damping * qd[i];
    }
    let h = 1e-6;
    let mut plant = Plant::new(&model, &q, &qd, nu, Integrator::Rk4, 1.0 / h).unwrap();
    // The plant's virtual joints stand still, at the velocity the runtime gives them.
    let virtual_index: Vec<usize> = (0..model.nv()).filter(|&i| model.joints[i].is_virtual).collect();
    let virtual_q: Vec<f64> = virtual_index.iter().map(|&i| q[i]).collect();
    let mut virtual_state = brace_control::runtime::VirtualJointState::at_rest(&virtual_q);
    for (v, &i) in virtual_index.iter().enumerate() {
        virtual_state.qd[v] = qd[i];
        plant.qd[i] = qd[i];
    }
    plant.advance(&model, &tau, h).unwrap();
    brace_control::runtime::virtual_joints::integrate(&model, &virtual_index, &mut virtual_state, &qdd, Integrator::Rk4, h, h);
    for (v, &i) in virtual_index.iter().enumerate() {
        plant.qd[i] = virtual_state.qd[v];
    }
    for i in 0..model.nv() {
        let achieved = (plant.qd[i] - qd[i]) / h;
        assert!((achieved - qdd[i]).abs() < 1e-3 * qdd[i].abs().max(1.0), "joint {i}: {achieved} vs {}", qdd[i]);
    }
}

#[test]
fn plant_records_limit_violations_without_clipping() {
    let model = common::arm6();
    let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::zeros());
    let mut q = vec![0.0; 6];
    q[0] = 1.5; // limit is pi/2
    let mut plant = Plant::new(&model, &q, &[0.0; 6], nu, Integrator::SemiImplicitEuler, 1000.0).unwrap();
    let mut data = Data::new(&model);
    let mut tau = gravity_torque(&model, &mut data, &q).unwrap().clone();
    tau[0] += 9.0; // within joint 1's 10 N m; against damping 10 it turns at about 0.9 rad/s
    tau[1] += 25.0; // past joint 2's 20 N m
    plant.advance(&model, &tau, 0.1).unwrap();
    assert!(plant.q[0] > std::f64::consts::FRAC_PI_2, "the plant must not clip positions");
    let joints = plant.joint_limit_violations();
    assert_eq!(joints.len(), 1);
    assert_eq!(joints[0].joint, 0);
    assert!(joints[0].amount > 0.0);
    let torques = plant.torque_limit_violations();
    assert_eq!(torques.len(), 1);
    assert_eq!(torques[0].joint, 1);
    assert!((torques[0].amount - (tau[1].abs() - 20.0)).abs() < 1e-12);
}

#[test]
fn a_wrench_on_a_link_moved_by_a_virtual_joint_is_refused() {
    let model = common::arm6_ball();
    let nu =
        ExternalWrench { moment: Vector3::new(1.0, 0.0, 0.0), ..ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::zeros()) };
    let err = make_controller(Method::Proposed, &model, ControllerParams::new(&model, nu)).err().unwrap();
    assert!(err.to_string().contains("virtual joint 'virtual_joint7' moves"), "{err}");
    // At the nozzle (frame6, before the virtual joints) it is accepted, and virtual joints carry nothing.
    let frame6 = model.frame_id("frame6").unwrap();
    let nu = ExternalWrench {
        moment: Vector3::new(1.0, 0.5, 0.0),
        ..ExternalWrench::force_at(frame6, WrenchAxes::Frame(model.tip), Vector3::new(3.0, 0.0, 30.0))
    };
    let q = vec![-0.47, -0.49, -0.32, 2.53, -0.99, -0.38, -2.76, -0.09, 0.41];
    let mut c = make_controller(Method::MkeDamped, &model, ControllerParams::new(&model, nu)).unwrap();
    let mut out = ControlOutput::new(9);
    let reference = reference_at(&model, &q);
    c.step(&model, &ControlInput { time: 0.0, q: &q, qd: &[0.1; 9], reference: &reference }, &mut out).unwrap();
    assert_eq!(out.tau.rows(6, 3).amax(), 0.0);
    assert_eq!(out.tau_external.rows(6, 3).amax(), 0.0);
}

#[test]
fn wrong_sizes_and_times_are_refused_without_panicking() {
    let model = common::sawyer();
    let params = ControllerParams::new(&model, ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0)));
    let q = vec![0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0];
    let reference = reference_at(&model, &q);
    let mut c = make_controller(Method::Proposed, &model, params).unwrap();
    let input = ControlInput { time: 0.0, q: &q, qd: &[0.0; 7], reference: &reference };
    let mut small = ControlOutput::new(6);
    assert!(matches!(c.step(&model, &input, &mut small), Err(ControlError::Model(ModelError::WrongLength { what: "out.tau", .. }))));
    let other = common::arm6();
    let mut out = ControlOutput::new(7);
    assert!(matches!(c.step(&other, &input, &mut out), Err(ControlError::WrongModel { expected: 7, actual: 6 })));
    let nan_time = ControlInput { time: f64::NAN, ..input };
    assert!(c.step(&model, &nan_time, &mut out).unwrap_err().to_string().contains("time[0] is NaN"));
    // A repeated time (an FMI event iteration) gives no impulse: same output as the first call.
    c.step(&model, &input, &mut out).unwrap();
    let first = out.clone();
    c.step(&model, &input, &mut out).unwrap();
    assert_eq!(out, first);
}

/// The closed form used for eq. (17): (Jdot^+ + J^+ Jdot J^+) s = Jdot^T w - J^+ (J Jdot^T w),
/// w = G^-1 s, against a central difference of the damped J^+ along qd.
#[test]
fn closed_form_of_eq_17_matches_a_finite_difference_of_the_pseudoinverse() {
    let model = common::sawyer();
    let mut rng = Rng(24);
    let damping = Damping { threshold: 0.3, max: 0.01 }; // large threshold: damping active too
    let pinv_at = |q: &[f64]| {
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, q).unwrap();
        let j = frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()).clone();
        let mut p = PseudoInverse::new(7);
        weighted_pseudoinverse(&j, Weighting::Identity, damping, &mut p).unwrap();
        (j, p)
    };
    for _ in 0..10 {
        let (q, qd, _) = rng.state(&model);
        let h = 1e-6;
        let along = |t: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + t * b).collect() };
        let (j, p) = pinv_at(&q);
        let (_, p_plus) = pinv_at(&along(h));
        let (_, p_minus) = pinv_at(&along(-h));
        let mut data = Data::new(&model);
        forward_velocities(&model, &mut data, &q, &qd).unwrap();
        let mut jdot = nalgebra::Matrix6xX::zeros(7);
        frame_jacobian_time_derivative(&model, &data, model.tip, &Vector3::zeros(), &mut jdot);
        let s = nalgebra::Vector6::new(0.2, -0.1, 0.3, 0.05, 0.1, -0.2);
        // The FD holds lambda fixed only if it does not change along qd; compare where it is constant.
        if (pinv_at(&along(h)).1.damping - p.damping).abs() > 1e-12 {
            continue;
        }
        let pdot = (&p_plus.matrix - &p_minus.matrix) / (2.0 * h);
        let expected = &pdot * s + &p.matrix * (&jdot * (&p.matrix * s));
        let mut factored = FactoredPseudoInverse::new(7);
        factored.compute(&j, Weighting::Identity, damping).unwrap();
        let w = factored.gram_solve(&s);
        let jdot_t_w = jdot.transpose() * w;
        let mut closed = DVector::zeros(7);
        factored.apply(-1.0, &(&j * &jdot_t_w), 0.0, &mut closed);
        closed += &jdot_t_w;
        let err = (&closed - &expected).amax();
        assert!(err < 1e-6 * expected.amax().max(1.0), "closed form differs by {err:e}");
    }
}

#[test]
fn compute_is_idempotent_and_only_commit_advances_the_memory() {
    let model = common::arm6_ball();
    let q0: Vec<f64> = vec![-0.47, -0.49, -0.32, 2.53, -0.99, -0.38, -2.76, -0.09, 0.41];
    let reference = reference_at(&model, &q0);
    for integral_gain in [0.0, 50.0] {
        let mut params = blasting_params(&model);
        params.null_space_integral_gain = integral_gain;
        for method in Method::ALL {
            let mut a = make_controller(method, &model, params.clone()).unwrap();
            let mut b = make_controller(method, &model, params.clone()).unwrap();
            let (mut out_a, mut out_b, mut again) = (ControlOutput::new(9), ControlOutput::new(9), ControlOutput::new(9));
            let mut qd = vec![0.0; 9];
            for k in 0..6 {
                qd[0] = 0.02 * k as f64;
                qd[3] = -0.01 * k as f64;
                let input = ControlInput { time: k as f64 * 1e-3, q: &q0, qd: &qd, reference: &reference };
                let before = a.memory();
                a.compute(&model, &input, &mut out_a).unwrap();
                // A second compute at the same input: same answer, memory untouched until commit.
                a.compute(&model, &input, &mut again).unwrap();
                assert_eq!(out_a, again, "{method} step {k}: compute is not idempotent");
                assert_eq!(a.memory(), before, "{method} step {k}: compute changed the memory");
                a.commit();
                a.commit(); // a second commit without a compute does nothing
                b.step(&model, &input, &mut out_b).unwrap();
                assert_eq!(out_a, out_b, "{method} step {k}: compute + commit differs from step");
                assert_eq!(a.memory(), b.memory(), "{method} step {k}");
            }
            // A failed compute leaves nothing to commit.
            let memory = a.memory();
            let bad = vec![f64::NAN; 9];
            let input = ControlInput { time: 7e-3, q: &bad, qd: &qd, reference: &reference };
            assert!(a.compute(&model, &input, &mut out_a).is_err());
            a.commit();
            assert_eq!(a.memory(), memory, "{method}: a failed compute was committed");
        }
    }
}

/// The cause of the literal switch's chatter at the controller: a joint near a limit whose velocity flips sign
/// every step flips the eq. (34) test. With the literal rule `W_ii` jumps by `|d(q_i)|` each time
/// and so does the torque; with the smooth blend (the default) the torque barely moves.
#[test]
fn smooth_limit_switch_removes_the_torque_jumps_of_the_literal_rule() {
    let model = common::sawyer();
    let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
    // right_j1 at 85% of the way from mid-range to its upper limit (2.2736): |d| >> M_11.
    let mut q = vec![0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0];
    let (lo, hi) = (model.joints[1].limits.lower, model.joints[1].limits.upper);
    q[1] = 0.5 * (lo + hi) + 0.85 * 0.5 * (hi - lo);
    let reference = reference_at(&model, &q);
    let largest_jump = |method: Method, switch: LimitSwitch| {
        let mut params = ControllerParams::new(&model, nu);
        params.joint_limit_gamma = 10.0;
        params.limit_switch = switch;
        let mut controller = make_controller(method, &model, params).unwrap();
        let mut out = ControlOutput::new(7);
        let mut previous: Option<DVector<f64>> = None;
        let mut jump: f64 = 0.0;
        for k in 0..400 {
            let mut qd = vec![0.0; 7];
            qd[1] = if k % 2 == 0 { 1e-3 } else { -1e-3 };
            let input = ControlInput { time: k as f64 * 1e-3, q: &q, qd: &qd, reference: &reference };
            controller.step(&model, &input, &mut out).unwrap();
            if let Some(p) = &previous {
                if k >= 300 {
                    jump = jump.max((&out.tau - p).amax());
                }
            }
            previous = Some(out.tau.clone());
        }
        jump
    };
    let literal = largest_jump(Method::ProposedDescent, LimitSwitch::Literal);
    let smooth = largest_jump(Method::ProposedDescent, LimitSwitch::default());
    // The velocity feedback alone (Kd, K_N, damping) moves the torque a little when qd flips;
    // mke-damped, which has no eq. (34) test, shows that floor.
    let floor = largest_jump(Method::MkeDamped, LimitSwitch::default());
    // 1 ms steps: a jump of 1 N m is 1000 N m/s.
    assert!(literal > 1.0 && literal > 10.0 * floor, "literal rule: largest step-to-step torque change {literal} N m (floor {floor})");
    assert!(smooth < 0.1 * literal && smooth < 2.0 * floor, "smooth blend: {smooth} N m against {literal} N m (floor {floor})");
}
