//! After `Data::new`, the kernels allocate nothing on the heap. A counting global allocator
//! counts allocations made by the current thread while the kernels run.

mod common;

use brace_control::linalg::*;
use brace_control::*;
use brace_testkit::allocations_during;
use nalgebra::{DMatrix, Vector3};

#[global_allocator]
static GLOBAL: brace_testkit::Counting = brace_testkit::Counting;

#[test]
fn kernels_allocate_nothing() {
    for (name, model) in common::all_models() {
        let n = model.nv();
        let mut data = Data::new(&model);
        let q: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 0.2).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.3 - 0.05 * i as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|i| 0.2 * (i as f64).sin()).collect();
        let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Frame(model.tip), Vector3::new(0.0, 0.0, 30.0));
        let weight = TorqueWeight::Identity;
        let mut factor = CholeskyFactor::new(n);
        let mut pinv = PseudoInverse::new(n);
        let mut projector = DMatrix::zeros(n, n);
        let spd = DMatrix::<f64>::identity(n, n) * 2.0;
        let count = allocations_during(|| {
            for _ in 0..3 {
                forward_velocities(&model, &mut data, &q, &qd).unwrap();
                frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros());
                frame_jdot_qd(&model, &mut data, model.tip, &Vector3::zeros());
                frame_jacobian_derivatives(&model, &mut data, model.tip, &Vector3::zeros());
                rnea(&model, &mut data, &q, &qd, &qdd).unwrap();
                rnea_with_wrench(&model, &mut data, &q, &qd, &qdd, &nu).unwrap();
                crba(&model, &mut data, &q).unwrap();
                gravity_torque(&model, &mut data, &q).unwrap();
                coriolis(&model, &mut data, &q, &qd).unwrap();
                external_torque(&model, &mut data, &q, &nu).unwrap();
                torque_cost_gradient(&model, &mut data, &q, &nu, &weight).unwrap();
                factor.factor(&spd, "W").unwrap();
                forward_kinematics(&model, &mut data, &q).unwrap();
                frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros());
                weighted_pseudoinverse(&data.jacobian, Weighting::Factored(&factor), Damping { threshold: 0.05, max: 0.01 }, &mut pinv)
                    .unwrap();
                null_space_projector(&pinv.matrix, &data.jacobian, &mut projector);
                let _ = factor.factor(&-&spd, "W"); // the error path keeps its storage
                factor.factor(&spd, "W").unwrap();
            }
        });
        // The negated matrix above is built outside the kernels by `-&spd`: count it separately.
        let negation = allocations_during(|| {
            let _ = -&spd;
        });
        assert_eq!(count, 3 * negation, "{name}: kernels allocated {} times", count - 3 * negation);
    }
}

#[test]
fn control_steps_allocate_nothing() {
    use brace_control::controllers::{make_controller, ControlInput, ControlOutput, ControllerParams, Method};
    use brace_control::trajectory::{Trajectory, Waypoint};
    for (name, model) in [("sawyer", common::sawyer()), ("arm6-ball", common::arm6_ball())] {
        let n = model.nv();
        let q: Vec<f64> = if n == 7 {
            vec![0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0]
        } else {
            vec![-0.47, -0.49, -0.32, 2.53, -0.99, -0.38, -2.76, -0.09, 0.41]
        };
        let qd: Vec<f64> = (0..n).map(|i| 0.05 * i as f64 - 0.1).collect();
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, &q).unwrap();
        let pose = frame_pose(&model, &data, model.tip);
        let start = Waypoint { time: 0.0, position: pose.translation, rotation: nalgebra::Rotation3::from_matrix_unchecked(pose.rotation) };
        let end = Waypoint { time: 1.0, position: pose.translation + Vector3::new(0.0, 0.05, 0.02), ..start };
        let trajectory = Trajectory::new(vec![start, end]).unwrap();
        let frame = if n == 9 { model.frame_id("frame6").unwrap() } else { model.tip };
        let nu = ExternalWrench::force_at(frame, WrenchAxes::Frame(frame), Vector3::new(0.0, 0.0, 30.0));
        let capacity = TorqueWeight::diagonal(nalgebra::DVector::from_iterator(
            n,
            model.joints.iter().map(|j| if j.limits.effort > 0.0 { 1.0 / (j.limits.effort * j.limits.effort) } else { 1.0 }),
        ))
        .unwrap();
        // The Sawyer also runs with a payload body in its model, the weight cancelled (payload_model = "inertia").
        let payload = brace_control::payload::PayloadBody {
            frame: model.tip,
            mass: 6.1,
            com: Vector3::new(0.0, 0.0, 0.05),
            inertia: nalgebra::Matrix3::from_diagonal(&Vector3::new(0.017, 0.025, 0.032)),
        };
        let carrying = if n == 7 { payload.attach(&model).unwrap() } else { model.clone() };
        for (method, carried) in Method::ALL.into_iter().map(|m| (m, false)).chain(Method::ALL.into_iter().map(|m| (m, n == 7))) {
            let model = if carried { &carrying } else { &model };
            let mut params = ControllerParams::new(model, nu);
            if carried {
                params.carried_weight = Some(payload.weight(model));
            }
            // The paper's on/off eq. (34) switch for one method, the smooth blend (default) for the rest.
            if method == Method::Proposed {
                params.limit_switch = brace_control::controllers::LimitSwitch::Literal;
            }
            params.null_velocity_limit = Some(0.3);
            // A band wider than half of every range puts every joint in it: the guard always runs.
            params.limit_guard = Some(brace_control::controllers::LimitGuard { band: 10.0, speed: 0.5 });
            params.adaptive_alphas = method == Method::ProposedDescent;
            // The null-space integral (and its anti-windup clamp) runs on every proposed step.
            params.null_space_integral_gain = 50.0;
            params.torque_weight = capacity.clone();
            // A huge threshold forces the eigenvalue path of the damping decision.
            params.singularity_damping = brace_control::linalg::Damping { threshold: 10.0, max: 0.01 };
            let mut controller = make_controller(method, model, params).unwrap();
            let mut out = ControlOutput::new(n);
            let mut meter = brace_control::torque_rate::TorqueRateMeter::new(n);
            let mut qd = qd.clone();
            let count = allocations_during(|| {
                for k in 0..5 {
                    let time = 0.1 + k as f64 * 1e-3;
                    let reference = trajectory.sample(time);
                    // Velocities change sign between steps: the eq. (34) pattern switches.
                    qd.iter_mut().for_each(|v| *v = -*v);
                    let input = ControlInput { time, q: &q, qd: &qd, reference: &reference };
                    controller.step(model, &input, &mut out).unwrap();
                    meter.observe(time, out.tau.as_slice()).unwrap();
                }
            });
            assert_eq!(
                count, 0,
                "{name} {method} (payload body {carried}): a control step or the torque-rate meter allocated {count} times"
            );
            // Saving the memory into a buffer made by memory() and restoring it (what a failed
            // Runtime::step does) allocates nothing; the round trip changes nothing.
            let mut saved = controller.memory();
            let count = allocations_during(|| {
                controller.memory_into(&mut saved);
                controller.restore(&saved).unwrap();
                controller.memory_into(&mut saved);
            });
            assert_eq!(count, 0, "{name} {method} (payload body {carried}): memory_into + restore allocated {count} times");
            assert_eq!(saved, controller.memory(), "{name} {method}: memory_into writes what memory() gives");
            assert_eq!(saved.previous_null_integral.len(), if matches!(method, Method::Mke | Method::MkeDamped) { 0 } else { n });
        }
    }
}

#[test]
fn runtime_steps_allocate_nothing() {
    use brace_control::controllers::Method;
    use brace_control::runtime::{ExternalReference, Runtime, RuntimeError, RuntimeOptions, SafetyOptions};
    use brace_control::scenario::Scenario;
    let mut implausible = 0;
    for file in ["heavy-lift", "blasting-b", "heavy-lift-overload"] {
        let scenario = Scenario::load(format!("{}/../robots/scenarios/{file}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
        for method in Method::ALL {
            for external in [false, true] {
                let mut options = RuntimeOptions::new(method);
                options.external_reference = external;
                options.external_wrench = external;
                options.safety = SafetyOptions { saturate_effort: true, torque_rate_limit: Some(1000.0), null_space_saturation: true };
                let mut rt = Runtime::new(&scenario.controller_setup(), options).unwrap();
                let mut q = rt.start_q().to_vec();
                let qd: Vec<f64> = (0..q.len()).map(|i| 0.01 * i as f64).collect();
                let reference = scenario.trajectory.sample(0.0);
                let r =
                    ExternalReference::hold(reference.position.into(), brace_control::runtime::rotation_to_quaternion(&reference.rotation));
                let wrench = [0.0, 0.0, 30.0, 0.0, 0.0, 0.1];
                // One step outside the count warms any lazily sized state.
                rt.set_state(&q, &qd).unwrap();
                rt.outputs(0.0).unwrap();
                rt.advance(0.0, 1e-3).unwrap();
                let count = allocations_during(|| {
                    for k in 1..6 {
                        let time = k as f64 * 1e-3;
                        q[0] += 1e-4;
                        rt.set_state(&q, &qd).unwrap();
                        rt.set_wrench(&wrench).unwrap();
                        rt.set_reference(&r).unwrap();
                        let tau0 = rt.outputs(time).unwrap().tau[0];
                        assert!(tau0.is_finite());
                        rt.outputs(time).unwrap();
                        rt.set_input(0, q[0]).unwrap();
                        rt.set_inputs(&[0, 1], |i| q[i]).unwrap();
                        rt.advance(time, 1e-3).unwrap();
                    }
                });
                assert_eq!(count, 0, "{file} {method} external={external}: the runtime step allocated {count} times");
                // The transactional step (what the service calls) allocates nothing either.
                rt.step(None, 6e-3, &q, &qd, Some(&wrench)).unwrap();
                let count = transactional_steps(&mut rt, &mut q, &qd, &wrench, 7..12);
                assert_eq!(count, 0, "{file} {method} external={external}: Runtime::step allocated {count} times");
                // Failing steps, after their advance (which they undo, controller commit included):
                // an input error allocates only its message, exactly what the setter alone
                // allocates for the same error; an answer outside its plausibility bounds (1000
                // rad/s on every joint) allocates only the name of the output in its message.
                let from = Some(11e-3);
                // (With the effort clamp on, not every arm's answer to it is implausible: one that is
                // not is put back from a snapshot, outside the count.)
                let spin = vec![1e3; qd.len()];
                let saved = rt.snapshot();
                let mut answer = Ok(());
                let count = allocations_during(|| answer = rt.step(from, 12e-3, &q, &spin, Some(&wrench)).map(|_| ()));
                match answer {
                    Err(RuntimeError::Implausible { .. }) => {
                        implausible += 1;
                        assert_eq!(
                            count, 1,
                            "{file} {method} external={external}: a step with an implausible answer allocated {count} times"
                        );
                    }
                    Ok(()) => {
                        assert_eq!(count, 0, "{file} {method} external={external}: a step allocated {count} times");
                        rt.restore(&saved).unwrap();
                    }
                    Err(e) => panic!("{file} {method} external={external}: {e}"),
                }
                let mut nan_q = q.clone();
                nan_q[1] = f64::NAN;
                let overflow = vec![1e200; qd.len()];
                for (what, bad_q, bad_qd) in
                    [("NaN q", nan_q, qd.clone()), ("short q", q[1..].to_vec(), qd.clone()), ("overflowing qd", q.clone(), overflow)]
                {
                    let message = allocations_during(|| {
                        assert!(rt.set_state(&bad_q, &bad_qd).is_err());
                    });
                    let count = allocations_during(|| {
                        assert!(rt.step(from, 12e-3, &bad_q, &bad_qd, Some(&wrench)).is_err());
                    });
                    assert!(message > 0, "{what}: the error names the joints");
                    assert_eq!(
                        count, message,
                        "{file} {method} external={external} {what}: a failed step allocated {count} times, its error {message}"
                    );
                }
                // The steps after the failures (the first one computes the answer at 11 ms again).
                let count = transactional_steps(&mut rt, &mut q, &qd, &wrench, 12..16);
                assert_eq!(count, 0, "{file} {method} external={external}: a step after failed ones allocated {count} times");
            }
        }
    }
    assert!(implausible > 0, "no step had an implausible answer: that path was not measured");
}

/// Allocations of `Runtime::step` over the steps `ks` (ms), each from the previous millisecond,
/// `q[0]` moved a little each time; every torque finite.
fn transactional_steps(
    rt: &mut brace_control::runtime::Runtime,
    q: &mut [f64],
    qd: &[f64],
    wrench: &[f64; 6],
    ks: std::ops::Range<usize>,
) -> usize {
    allocations_during(|| {
        for k in ks {
            let time = k as f64 * 1e-3;
            q[0] += 1e-4;
            assert!(rt.step(Some(time - 1e-3), time, q, qd, Some(wrench)).unwrap().tau[0].is_finite());
        }
    })
}
