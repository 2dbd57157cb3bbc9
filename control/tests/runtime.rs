//! The controller runtime: closed loop against `simulate`, idempotence, snapshot/restore, reset,
//! tunables, switches, the safety layer, bad input, the generated interface page.

use brace_control::controllers::Method;
use brace_control::plant::Plant;
use brace_control::runtime::{
    interface_markdown, rotation_to_quaternion, Causality, ExternalReference, Runtime, RuntimeError, RuntimeOptions, RuntimeSnapshot,
    SafetyOptions, Status, Variability,
};
use brace_control::scenario::{ControllerSetup, Scenario};
use brace_control::simulation::simulate;
use nalgebra::DVector;

const SCENARIOS: [&str; 3] = ["heavy-lift", "blasting-a", "blasting-b"];

fn scenario(name: &str) -> Scenario {
    Scenario::load(format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// The scenario cut to `duration` seconds and recorded at every control step.
fn short(name: &str, duration: f64) -> Scenario {
    let mut s = scenario(name);
    s.duration = duration;
    s.record_rate = s.control_rate;
    s
}

/// One closed-loop run of the runtime on the built-in plant: per step the physical torques, and
/// the virtual joint positions after it.
fn runtime_loop(s: &Scenario, rt: &mut Runtime, steps: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let model = &s.model;
    let n = model.nv();
    let zeros = vec![0.0; n];
    let mut plant = Plant::new(&s.plant_model, &s.q0, &zeros, s.plant_wrench, s.integrator, s.plant_rate).unwrap();
    let dt = 1.0 / s.control_rate;
    let physical = rt.physical_indices().to_vec();
    let mut tau = DVector::zeros(n);
    let mut rows = Vec::new();
    for k in 0..steps {
        let time = k as f64 * dt;
        let q: Vec<f64> = physical.iter().map(|&i| plant.q[i]).collect();
        let qd: Vec<f64> = physical.iter().map(|&i| plant.qd[i]).collect();
        rt.set_state(&q, &qd).unwrap();
        let out = rt.outputs(time).unwrap();
        for (k, &i) in physical.iter().enumerate() {
            tau[i] = out.tau[k];
        }
        let row_tau = out.tau.clone();
        plant.advance(&s.plant_model, &tau, dt).unwrap();
        rt.advance(time, dt).unwrap();
        plant.set_virtual_positions(&s.plant_model, &rt.virtual_state().q).unwrap();
        rows.push((row_tau, rt.virtual_state().q.clone()));
    }
    rows
}

#[test]
fn closed_loop_reproduces_simulate_bit_for_bit() {
    for name in SCENARIOS {
        let s = short(name, 0.25);
        for method in Method::ALL {
            let reference = simulate(&s, method, |_| {}).unwrap();
            let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
            let rows = runtime_loop(&s, &mut rt, reference.records.len());
            let virtual_index = rt.virtual_indices().to_vec();
            let physical = rt.physical_indices().to_vec();
            for (k, (record, (tau, _))) in reference.records.iter().zip(&rows).enumerate() {
                for (j, &i) in physical.iter().enumerate() {
                    assert_eq!(
                        tau[j].to_bits(),
                        record.outputs.tau[j].to_bits(),
                        "{name} {method} step {k} joint {i}: {} vs {}",
                        tau[j],
                        record.outputs.tau[j]
                    );
                }
                // The virtual joints the runtime integrated are where simulate's plant had them.
                if k > 0 {
                    for (v, &i) in virtual_index.iter().enumerate() {
                        assert_eq!(rows[k - 1].1[v].to_bits(), record.q[i].to_bits(), "{name} {method} step {k} virtual joint {i}");
                    }
                }
            }
        }
    }
}

/// `qd_virtual` is the runtime's own virtual-joint velocity at the outputs' time: the value
/// `simulate` records as `qd_<joint>`, bit for bit, and the table's `qd_virtual.<joint>`. It is
/// not the backward difference of `q_virtual` (the integrator moves `q` with the new velocity
/// and, for RK4, with the held acceleration): the two agree only to O(h qdd).
#[test]
fn qd_virtual_is_the_runtime_virtual_velocity_that_simulate_records() {
    let mut moving = 0;
    for name in ["blasting-a", "blasting-b"] {
        let s = short(name, 0.25);
        for method in Method::ALL {
            let reference = simulate(&s, method, |_| {}).unwrap();
            let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
            let virtual_index = rt.virtual_indices().to_vec();
            assert!(!virtual_index.is_empty(), "{name} has virtual joints");
            let physical = rt.physical_indices().to_vec();
            let vr: Vec<u32> =
                rt.virtual_joints().iter().map(|j| rt.variables().get(&format!("qd_virtual.{j}")).unwrap().value_reference).collect();
            let mut plant =
                Plant::new(&s.plant_model, &s.q0, &vec![0.0; s.model.nv()], s.plant_wrench, s.integrator, s.plant_rate).unwrap();
            let dt = 1.0 / s.control_rate;
            let mut tau = DVector::zeros(s.model.nv());
            let mut previous_q: Option<Vec<f64>> = None;
            let (mut largest_gap, mut largest_velocity) = (0.0f64, 0.0f64);
            for (k, record) in reference.records.iter().enumerate() {
                let time = k as f64 * dt;
                let q: Vec<f64> = physical.iter().map(|&i| plant.q[i]).collect();
                let qd: Vec<f64> = physical.iter().map(|&i| plant.qd[i]).collect();
                rt.set_state(&q, &qd).unwrap();
                let out = rt.outputs(time).unwrap().clone();
                assert_eq!(out.qd_virtual, rt.virtual_state().qd, "{name} {method} step {k}: the runtime's own state");
                for (v, &i) in virtual_index.iter().enumerate() {
                    assert_eq!(
                        out.qd_virtual[v].to_bits(),
                        record.qd[i].to_bits(),
                        "{name} {method} step {k} virtual joint {i}: simulate's qd"
                    );
                    assert_eq!(
                        out.q_virtual[v].to_bits(),
                        record.q[i].to_bits(),
                        "{name} {method} step {k} virtual joint {i}: simulate's q"
                    );
                    assert_eq!(rt.value(vr[v]), Some(out.qd_virtual[v]), "{name} {method}: the table's qd_virtual");
                    if let Some(p) = &previous_q {
                        let backward = (out.q_virtual[v] - p[v]) / dt;
                        largest_gap = largest_gap.max((out.qd_virtual[v] - backward).abs());
                        largest_velocity = largest_velocity.max(out.qd_virtual[v].abs());
                    }
                }
                previous_q = Some(out.q_virtual.clone());
                for (j, &i) in physical.iter().enumerate() {
                    tau[i] = out.tau[j];
                }
                plant.advance(&s.plant_model, &tau, dt).unwrap();
                rt.advance(time, dt).unwrap();
                plant.set_virtual_positions(&s.plant_model, &rt.virtual_state().q).unwrap();
            }
            // Where the virtual joints move, the difference tracks the velocity, and is not it.
            eprintln!(
                "{name} {method}: largest |qd_virtual| {largest_velocity:e} rad/s, largest gap to the backward difference {largest_gap:e}"
            );
            if largest_velocity < 1e-3 {
                continue;
            }
            moving += 1;
            assert!(largest_gap > 1e-9, "{name} {method}: qd_virtual is not the backward difference (gap {largest_gap:e})");
            assert!(
                largest_gap < 0.05 * largest_velocity,
                "{name} {method}: the backward difference approximates it (gap {largest_gap:e}, |qd| {largest_velocity:e})"
            );
        }
    }
    assert!(moving >= 4, "the virtual joints move in {moving} of 8 runs");
}

#[test]
fn outputs_are_idempotent_and_only_advance_commits() {
    let s = short("blasting-b", 0.05);
    for method in Method::ALL {
        let mut a = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
        let mut b = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
        let q = a.start_q().to_vec();
        let qd: Vec<f64> = (0..q.len()).map(|i| 0.02 * (i as f64 - 2.0)).collect();
        for k in 0..20 {
            let t = k as f64 * 1e-3;
            a.set_state(&q, &qd).unwrap();
            b.set_state(&q, &qd).unwrap();
            // a: computed three times, b: only by advance.
            let first = a.outputs(t).unwrap().clone();
            a.set_state(&q, &qd).unwrap(); // same inputs, stale flag: recomputed, same answer
            let second = a.outputs(t).unwrap().clone();
            let third = a.outputs(t).unwrap().clone();
            assert_eq!(first, second, "{method} step {k}");
            assert_eq!(first, third);
            a.advance(t, 1e-3).unwrap();
            b.advance(t, 1e-3).unwrap();
            assert_eq!(a.snapshot().memory, b.snapshot().memory, "{method} step {k}");
            assert_eq!(a.virtual_state(), b.virtual_state());
            // After advance the outputs keep their values.
            assert_eq!(a.last_outputs(), &first);
        }
        assert_eq!(a.steps(), 20);
        assert!((a.time() - 0.02).abs() < 1e-15);
    }
}

#[test]
fn snapshot_restore_and_reset_give_identical_continuations() {
    let s = short("blasting-b", 0.1);
    for method in Method::ALL {
        let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
        let first_run = runtime_loop(&s, &mut rt, 30);
        rt.reset();
        let second_run = runtime_loop(&s, &mut rt, 30);
        assert_eq!(first_run, second_run, "{method}: reset is not a fresh start");

        // Snapshot mid-run (through bytes), continue, restore, continue again: identical.
        let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
        let q = rt.start_q().to_vec();
        let qd = vec![0.01; q.len()];
        let continuation = |rt: &mut Runtime, from: usize| -> Vec<Vec<f64>> {
            (from..from + 10)
                .map(|k| {
                    let t = k as f64 * 1e-3;
                    let mut qk = q.clone();
                    qk[1] += 1e-3 * k as f64;
                    rt.set_state(&qk, &qd).unwrap();
                    let tau = rt.outputs(t).unwrap().tau.clone();
                    rt.advance(t, 1e-3).unwrap();
                    tau
                })
                .collect()
        };
        continuation(&mut rt, 0);
        rt.set_tunable("kp.x", 350.0).unwrap();
        let bytes = rt.snapshot().to_bytes();
        let after = continuation(&mut rt, 10);
        let snapshot = RuntimeSnapshot::from_bytes(&bytes).unwrap();
        rt.set_tunable("kp.x", 100.0).unwrap();
        rt.restore(&snapshot).unwrap();
        assert_eq!(rt.tunable("kp.x"), Some(350.0));
        assert_eq!(continuation(&mut rt, 10), after, "{method}: restore is not the saved state");
        // Into a fresh runtime too.
        let mut fresh = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
        fresh.restore(&snapshot).unwrap();
        assert_eq!(continuation(&mut fresh, 10), after, "{method}: restore into a new runtime");
    }
}

#[test]
fn foreign_or_corrupt_snapshots_are_refused_and_change_nothing() {
    let s = short("heavy-lift", 0.01);
    let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    let q = rt.start_q().to_vec();
    rt.set_state(&q, &vec![0.0; q.len()]).unwrap();
    rt.advance(0.0, 1e-3).unwrap();
    let before = rt.snapshot();
    let other = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Mke)).unwrap().snapshot();
    assert!(matches!(rt.restore(&other), Err(RuntimeError::Snapshot(m)) if m.contains("mke")));
    let blast = Runtime::new(&short("blasting-b", 0.01).controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap().snapshot();
    assert!(rt.restore(&blast).is_err());
    let mut bad = before.clone();
    bad.tunables.push(("kp.x".into(), -1.0));
    assert!(matches!(rt.restore(&bad), Err(RuntimeError::Snapshot(m)) if m.contains("kp.x")));
    let mut bad = before.clone();
    bad.state.q[2] = f64::NAN;
    assert!(rt.restore(&bad).is_err());
    let bytes = before.to_bytes();
    assert!(RuntimeSnapshot::from_bytes(&bytes[..bytes.len() - 5]).is_err());
    assert!(RuntimeSnapshot::from_bytes(b"not a snapshot at all").is_err());
    let mut wrong_version = bytes.clone();
    wrong_version[8] = 9;
    assert!(matches!(RuntimeSnapshot::from_bytes(&wrong_version), Err(RuntimeError::Snapshot(m)) if m.contains("version 9")));
    assert_eq!(rt.snapshot(), before, "a refused restore changed the runtime");
}

#[test]
fn tunables_are_bounded_atomic_and_take_effect() {
    let s = short("heavy-lift", 0.01);
    let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::ProposedDescent)).unwrap();
    let q: Vec<f64> = rt.start_q().iter().map(|x| x + 0.01).collect();
    let qd = vec![0.0; q.len()];
    rt.set_state(&q, &qd).unwrap();
    let base = rt.outputs(0.0).unwrap().tau.clone();
    for (name, value) in [("kp.x", -1.0), ("kp.x", f64::NAN), ("kp.x", f64::INFINITY), ("dls_max", 2.0), ("joint_limit_gamma", 0.0)] {
        let err = rt.set_tunable(name, value).unwrap_err();
        assert!(matches!(&err, RuntimeError::OutOfBounds { name: n, .. } if n == name), "{name}={value}: {err}");
    }
    assert!(matches!(rt.set_tunable("method", 1.0), Err(RuntimeError::NotSettable { .. })));
    assert!(matches!(rt.set_tunable("virtual_inertia", 1e-3), Err(RuntimeError::NotSettable { .. })));
    assert!(matches!(rt.set_tunable("tau.right_j0", 1.0), Err(RuntimeError::NotSettable { .. })));
    assert!(matches!(rt.set_tunable("no_such", 1.0), Err(RuntimeError::Unknown(_))));
    assert_eq!(rt.outputs(0.0).unwrap().tau, base, "a refused change altered the controller");
    let kp = rt.tunable("kp.x").unwrap();
    rt.set_tunable("kp.x", 2.0 * kp).unwrap();
    assert_eq!(rt.tunable("kp.x"), Some(2.0 * kp));
    let changed = rt.outputs(0.0).unwrap().tau.clone();
    assert_ne!(changed, base, "kp.x did not change the torque off target");
    rt.set_tunable("kp.x", kp).unwrap();
    assert_eq!(rt.outputs(0.0).unwrap().tau, base);
    // Overrides at construction go through the same bounds.
    let mut options = RuntimeOptions::new(Method::Proposed);
    options.overrides = vec![("beta".into(), -3.0)];
    assert!(matches!(Runtime::new(&s.controller_setup(), options), Err(RuntimeError::OutOfBounds { .. })));
    let mut options = RuntimeOptions::new(Method::Proposed);
    options.overrides = vec![("method".into(), 1.0), ("kp.y".into(), 123.0), ("safety.torque_rate_limit".into(), 1000.0)];
    let rt = Runtime::new(&s.controller_setup(), options).unwrap();
    assert_eq!(rt.method(), Method::Mke);
    assert_eq!(rt.tunable("kp.y"), Some(123.0));
    assert_eq!(rt.options().safety.torque_rate_limit, Some(1000.0));
}

#[test]
fn bad_inputs_name_the_joint_and_change_nothing() {
    let s = short("heavy-lift", 0.01);
    let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    let q = rt.start_q().to_vec();
    let qd = vec![0.0; q.len()];
    rt.set_state(&q, &qd).unwrap();
    let before = rt.outputs(0.0).unwrap().clone();
    let mut nan = q.clone();
    nan[3] = f64::NAN;
    let err = rt.set_state(&nan, &qd).unwrap_err();
    assert!(err.to_string().contains("q.right_j3"), "{err}");
    let err = rt.set_state(&q[..6], &qd).unwrap_err();
    assert!(matches!(err, RuntimeError::WrongLength { expected: 7, actual: 6, .. }), "{err}");
    let err = rt.set_wrench(&[0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(err.to_string().contains("wrench.force.z"), "{err}");
    let err = rt.set_reference(&ExternalReference::hold([0.5, 0.0, 0.2], [2.0, 0.0, 0.0, 0.0])).unwrap_err();
    assert!(err.to_string().contains("reference.orientation"), "{err}");
    assert!(rt.outputs_current(0.0), "a refused input marked the outputs stale");
    assert_eq!(rt.outputs(0.0).unwrap(), &before);
    let vr = rt.variables().get("qd.right_j5").unwrap().value_reference;
    let err = rt.set_input(vr, f64::NAN).unwrap_err();
    assert!(err.to_string().contains("qd.right_j5"), "{err}");
    assert!(matches!(rt.advance(0.0, 0.0), Err(RuntimeError::BadTime { .. })));
    assert!(matches!(rt.advance(0.0, f64::NAN), Err(RuntimeError::BadTime { .. })));
    assert!(matches!(rt.advance(0.0, 1e9), Err(RuntimeError::BadTime { .. })));
    assert!(matches!(rt.outputs(f64::NAN), Err(RuntimeError::BadTime { .. })));
    assert_eq!(rt.steps(), 0);
    // A reference quaternion set component by component is checked when used.
    let mut options = RuntimeOptions::new(Method::Proposed);
    options.external_reference = true;
    let mut rt = Runtime::new(&s.controller_setup(), options).unwrap();
    let w = rt.variables().get("reference.orientation.w").unwrap().value_reference;
    rt.set_input(w, 0.2).unwrap();
    let err = rt.outputs(0.0).unwrap_err();
    assert!(err.to_string().contains("reference.orientation"), "{err}");
    assert_eq!(rt.last_outputs().status, Status::Failed);
    assert!(rt.advance(0.0, 1e-3).is_err());
    assert_eq!(rt.steps(), 0);
}

#[test]
fn external_reference_and_wrench_switches() {
    let s = short("heavy-lift", 0.01);
    let q: Vec<f64> = scenario("heavy-lift").q0.iter().map(|x| x + 0.02).collect();
    let qd = vec![0.05; q.len()];
    let mut internal = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    let mut options = RuntimeOptions::new(Method::Proposed);
    options.external_reference = true;
    options.external_wrench = true;
    let mut external = Runtime::new(&s.controller_setup(), options).unwrap();
    let t = 0.6;
    let r = s.trajectory.sample(t);
    let reference = ExternalReference {
        position: r.position.into(),
        orientation: rotation_to_quaternion(&r.rotation),
        twist: r.twist.as_slice().try_into().unwrap(),
        acceleration: r.acceleration.as_slice().try_into().unwrap(),
    };
    let w = s.params.wrench;
    let nu = [w.force.x, w.force.y, w.force.z, w.moment.x, w.moment.y, w.moment.z];
    internal.set_state(&q, &qd).unwrap();
    external.set_state(&q, &qd).unwrap();
    external.set_reference(&reference).unwrap();
    external.set_wrench(&nu).unwrap();
    let a = internal.outputs(t).unwrap().clone();
    let b = external.outputs(t).unwrap().clone();
    for (x, y) in a.tau.iter().zip(&b.tau) {
        assert!((x - y).abs() < 1e-9, "the trajectory given from outside differs: {x} vs {y}");
    }
    // A measured wrench twice the nominal doubles tau_R; alpha1 stays the scenario's.
    let alpha1 = external.tunable("alpha1").unwrap();
    external.set_wrench(&nu.map(|x| 2.0 * x)).unwrap();
    let c = external.outputs(t).unwrap().clone();
    for (x, y) in a.tau_external.iter().zip(&c.tau_external) {
        assert!((2.0 * x - y).abs() < 1e-9 * (1.0 + x.abs()), "tau_R {x} -> {y}");
    }
    assert_eq!(external.tunable("alpha1"), Some(alpha1));
    // With the switch off, set_wrench is stored but not used.
    internal.set_wrench(&nu.map(|x| 2.0 * x)).unwrap();
    assert_eq!(internal.outputs(t).unwrap().tau_external, a.tau_external);
}

#[test]
fn safety_layer_is_off_by_default_and_reports_when_it_acts() {
    let s = short("heavy-lift", 0.5);
    let q0: Vec<f64> = s.q0.clone();
    let qd = vec![0.0; q0.len()];
    let mut plain = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::ProposedDescent)).unwrap();
    plain.set_state(&q0, &qd).unwrap();
    let start_tau = plain.outputs(0.0).unwrap().tau.clone();
    // Give right_j1 an effort limit of half its holding torque: off by default, nothing is clipped.
    let j1 = plain.physical_joints().iter().position(|j| j == "right_j1").unwrap();
    let limit = 0.5 * start_tau[j1].abs();
    // The runtime runs the setup's model with the actuator facts of its parameters: both must
    // agree, and a setup where they differ is refused naming the joint.
    let mut setup = s.controller_setup();
    setup.model.joints[plain.physical_indices()[j1]].limits.effort = limit;
    let e = Runtime::new(&setup, RuntimeOptions::new(Method::ProposedDescent)).unwrap_err().to_string();
    assert!(e.contains("right_j1") && e.contains("actuators"), "{e}");
    setup.params.actuators[j1].effort = limit;
    let mut plain = Runtime::new(&setup, RuntimeOptions::new(Method::ProposedDescent)).unwrap();
    plain.set_state(&q0, &qd).unwrap();
    let out = plain.outputs(0.0).unwrap();
    assert_eq!(out.tau, start_tau);
    assert_eq!(out.status, Status::Ok);
    assert!(!out.safety.acted());

    let mut options = RuntimeOptions::new(Method::ProposedDescent);
    options.safety = SafetyOptions { saturate_effort: true, torque_rate_limit: Some(1000.0), ..Default::default() };
    let mut safe = Runtime::new(&setup, options).unwrap();
    let mut previous: Option<Vec<f64>> = None;
    let (mut saturated, mut rate_limited) = (0, 0);
    for k in 0..40 {
        let t = k as f64 * 1e-3;
        // A jump of the measured state at step 20 asks for a torque step.
        let q: Vec<f64> = q0.iter().enumerate().map(|(i, x)| if k >= 20 && i == 3 { x + 0.2 } else { *x }).collect();
        safe.set_state(&q, &qd).unwrap();
        let out = safe.outputs(t).unwrap().clone();
        for (i, &tau) in out.tau.iter().enumerate() {
            let e = setup.model.joints[safe.physical_indices()[i]].limits.effort;
            assert!(tau.abs() <= e, "joint {i}: {tau} past {e}");
            if let Some(p) = &previous {
                assert!((tau - p[i]).abs() <= 1.0 + 1e-9, "joint {i} changed by {} in 1 ms", tau - p[i]);
            }
        }
        assert_eq!(out.tau[j1].abs(), limit, "right_j1 not held at its limit");
        saturated += out.safety.saturated[j1] as usize;
        rate_limited += out.safety.rate_limited.iter().any(|&b| b) as usize;
        // A plain clamp (no null-space saturation here) takes task acceleration, J M^-1 (u - tau*):
        // reported as task_degraded with that shortfall; a layer that changed nothing is ok.
        let tolerance = brace_control::runtime::step::SHORTFALL_TOLERANCE;
        let expected = match (out.safety.acted(), out.position_shortfall > tolerance || out.orientation_shortfall > tolerance) {
            (false, _) => Status::Ok,
            (true, true) => Status::TaskDegraded,
            (true, false) => Status::SafetyActive,
        };
        assert_eq!(out.status, expected, "step {k}: shortfalls {} {}", out.position_shortfall, out.orientation_shortfall);
        assert!(!out.safety.acted() || out.position_shortfall > 0.0, "step {k}: a clamp of right_j1 costs the task");
        previous = Some(out.tau.clone());
        safe.advance(t, 1e-3).unwrap();
    }
    assert_eq!(saturated, 40, "right_j1 was not reported saturated at every step");
    assert!(rate_limited > 0, "the torque step was never rate-limited");
}

#[test]
fn variable_table_is_complete_and_consistent() {
    for name in SCENARIOS {
        let s = scenario(name);
        let rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
        let t = rt.variables();
        for (i, v) in t.iter().enumerate() {
            assert_eq!(v.value_reference as usize, i);
            assert_eq!(t.get(&v.name), Some(v));
            assert_eq!(t.by_reference(v.value_reference), Some(v));
            if v.causality == Causality::Output {
                assert!(v.start.is_none(), "{}", v.name);
            } else {
                let start = v.start.unwrap_or_else(|| panic!("{} has no start", v.name));
                assert!(v.min.is_none_or(|m| start >= m) && v.max.is_none_or(|m| start <= m), "{} start {start} outside bounds", v.name);
                assert_eq!(rt.value(v.value_reference), Some(start), "{}", v.name);
            }
        }
        for (k, j) in rt.physical_joints().iter().enumerate() {
            assert_eq!(t.get(&format!("q.{j}")).unwrap().start, Some(rt.start_q()[k]));
            for prefix in ["qd", "tau", "tau_R"] {
                assert!(t.get(&format!("{prefix}.{j}")).is_some(), "{prefix}.{j}");
            }
        }
        for j in rt.virtual_joints() {
            assert!(t.get(&format!("q_virtual.{j}")).is_some());
            let qd = t.get(&format!("qd_virtual.{j}")).unwrap_or_else(|| panic!("qd_virtual.{j}"));
            assert_eq!((qd.causality, qd.unit), (Causality::Output, Some("rad/s")), "qd_virtual.{j}");
            assert!(t.get(&format!("q.{j}")).is_none(), "virtual joint {j} is an input");
        }
        let alpha1 = t.get("alpha1").unwrap();
        assert_eq!(alpha1.variability, Variability::Tunable);
        assert_eq!(alpha1.start, Some(s.params.alpha1));
        assert_eq!(t.get("method").unwrap().variability, Variability::Fixed);
        for p in [
            "kp.x",
            "kd.rz",
            "null_space_gain",
            "alpha2",
            "beta",
            "joint_limit_gamma",
            "dls_threshold",
            "dls_max",
            "use_external_reference",
            "use_measured_wrench",
            "safety.saturate_effort",
            "safety.torque_rate_limit",
        ] {
            assert!(t.get(p).is_some(), "{p}");
        }
        for o in [
            "h",
            "sum_abs_tau",
            "position_error",
            "orientation_error",
            "null_space_velocity",
            "min_singular_value",
            "singularity_damping",
            "status",
        ] {
            assert_eq!(t.get(o).unwrap().causality, Causality::Output, "{o}");
        }
    }
}

#[test]
fn interface_page() {
    let setups: Vec<(String, ControllerSetup)> =
        SCENARIOS.iter().map(|n| (format!("robots/scenarios/{n}.toml"), scenario(n).controller_setup())).collect();
    let refs: Vec<(&str, &ControllerSetup)> = setups.iter().map(|(f, s)| (f.as_str(), s)).collect();
    let page = interface_markdown(&refs).unwrap();
    let path = format!("{}/../docs/interface.md", env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("BRACE_WRITE_DOCS").is_some() {
        std::fs::write(&path, &page).unwrap();
    }
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        on_disk == page,
        "docs/interface.md is stale: run `BRACE_WRITE_DOCS=1 cargo test -p brace-control --test runtime interface_page`"
    );
}

#[test]
fn a_failed_transactional_step_is_rolled_back() {
    // `Runtime::step` on a state that is refused (velocities of 1e200 rad/s) or whose answer is
    // (1000 rad/s on every joint gives torques of millions of N m) leaves the runtime answering as if the call never happened: same time, steps,
    // last outputs, and the same torques afterwards, bit for bit, as a runtime that never saw it.
    for name in SCENARIOS {
        let s = scenario(name);
        for method in [Method::Proposed, Method::MkeDamped] {
            let (mut a, mut b) = (
                Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap(),
                Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap(),
            );
            let q0 = a.start_q().to_vec();
            let t = |k: usize| k as f64 * 1e-3;
            let state = |k: usize| -> (Vec<f64>, Vec<f64>) {
                let t = t(k);
                (q0.iter().enumerate().map(|(j, q)| q + 0.01 * (t * (1.0 + j as f64)).sin()).collect(), vec![0.01; q0.len()])
            };
            for k in 0..10 {
                let (q, qd) = state(k);
                let from = (k > 0).then(|| t(k - 1));
                a.step(from, t(k), &q, &qd, None).unwrap();
                b.step(from, t(k), &q, &qd, None).unwrap();
            }
            let tau_before = b.last_outputs().tau.clone();
            for bad in [1e200, -1e300, 1e3] {
                if bad == 1e3 && name == "blasting-b" {
                    continue; // its light arm answers 1000 rad/s with a plausible 1.5e5 N m
                }
                let (q, _) = state(10);
                let e = b.step(Some(t(9)), t(10), &q, &vec![bad; q.len()], None).unwrap_err();
                let expected =
                    if bad == 1e3 { matches!(e, RuntimeError::Implausible { .. }) } else { matches!(e, RuntimeError::Input { .. }) };
                assert!(expected, "{name} {method}: {e}");
                assert_eq!((b.time(), b.steps()), (a.time(), a.steps()), "{name} {method}: time and steps put back");
                assert_eq!(b.last_outputs().tau, tau_before, "{name} {method}: last outputs put back");
                assert_eq!(b.virtual_state(), a.virtual_state(), "{name} {method}: virtual joints put back");
            }
            for k in 11..25 {
                let (q, qd) = state(k);
                let from = Some(t(if k == 11 { 9 } else { k - 1 }));
                let ta = a.step(from, t(k), &q, &qd, None).unwrap().tau.clone();
                let tb = b.step(from, t(k), &q, &qd, None).unwrap().tau.clone();
                assert_eq!(ta, tb, "{name} {method} step {k}: torques differ after a rolled-back step");
            }
        }
    }
}

#[test]
fn a_failed_step_undoes_the_controller_commit_for_every_method() {
    // [ok, ok, failures, ok x 50] against [ok, ok, ok x 50], for every method and scenario
    // (heavy-lift-payload runs the null-space integral, whose state is in the controller memory).
    // Every failure comes after the advance over [t1, t2] has committed the answer at t1: input
    // errors (NaN, wrong lengths, a velocity outside its plausibility bounds) and an answer outside
    // its own bounds (1000 rad/s on every joint). After them the whole snapshot (controller memory included) equals the
    // one of the runtime that never saw them, and the next 50 steps give the same torques and
    // memory, bit for bit. Second variant: a measured wrench per step and a tunable changed
    // between the failures and the next step (the answer at t1 is then computed again with it,
    // as in the runtime that never failed).
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    let memory = |rt: &Runtime| serde_json::to_string(&rt.snapshot().memory).unwrap();
    for name in ["heavy-lift", "heavy-lift-payload", "blasting-a", "blasting-b"] {
        let s = scenario(name);
        for method in Method::ALL {
            for variant in ["plain", "wrench+tunable"] {
                let external = variant != "plain";
                let make = || {
                    let mut options = RuntimeOptions::new(method);
                    options.external_wrench = external;
                    Runtime::new(&s.controller_setup(), options).unwrap()
                };
                let (mut a, mut b) = (make(), make());
                let q0 = a.start_q().to_vec();
                let np = q0.len();
                let t = |k: usize| k as f64 * 1e-3;
                let state = |k: usize| -> (Vec<f64>, Vec<f64>) {
                    let t = t(k);
                    let w = |j: usize| 2.0 + j as f64;
                    (
                        q0.iter().enumerate().map(|(j, q)| q + 0.02 * (w(j) * t).sin()).collect(),
                        (0..np).map(|j| 0.02 * w(j) * (w(j) * t).cos()).collect(),
                    )
                };
                let wrench = |k: usize| [1.0, -2.0, 30.0 + 0.5 * (10.0 * t(k)).sin(), 0.1, 0.0, 0.05];
                let step = |rt: &mut Runtime, k: usize| -> Vec<f64> {
                    let (q, qd) = state(k);
                    let w = wrench(k);
                    let from = (k > 0).then(|| t(k - 1));
                    rt.step(from, t(k), &q, &qd, external.then_some(&w)).unwrap().tau.clone()
                };
                let what = format!("{name} {method} {variant}");
                for k in 0..2 {
                    assert_eq!(bits(&step(&mut a, k)), bits(&step(&mut b, k)), "{what} step {k}");
                }
                let before = a.snapshot().to_bytes();
                assert!(b.snapshot().to_bytes() == before, "{what}: identical before the failures");
                let (q, qd) = state(2);
                let w = wrench(2);
                let mut nan_q = q.clone();
                nan_q[1] = f64::NAN;
                let mut failures: Vec<(&str, Vec<f64>, Vec<f64>)> = vec![
                    ("NaN q", nan_q, qd.clone()),
                    ("short q", q[..np - 1].to_vec(), qd.clone()),
                    ("long qd", q.clone(), [qd.clone(), vec![0.0]].concat()),
                    ("overflowing qd", q.clone(), vec![1e200; np]),
                ];
                // An answer outside its bounds, after the state was accepted: 1000 rad/s on every
                // joint (the light arm of blasting-b answers it with a plausible 1.5e5 N m).
                if name != "blasting-b" {
                    failures.push(("spinning qd", q.clone(), vec![1e3; np]));
                }
                for (kind, q, qd) in &failures {
                    let e = b.step(Some(t(1)), t(2), q, qd, external.then_some(&w)).unwrap_err();
                    let expected = match *kind {
                        "NaN q" => matches!(&e, RuntimeError::Input { input, .. } if input.starts_with("q.")),
                        "overflowing qd" => matches!(&e, RuntimeError::Input { input, .. } if input.starts_with("qd.")),
                        "short q" | "long qd" => matches!(e, RuntimeError::WrongLength { .. }),
                        _ => matches!(e, RuntimeError::Implausible { .. }),
                    };
                    assert!(expected, "{what} {kind}: {e}");
                    assert!(b.snapshot().to_bytes() == before, "{what} {kind}: the runtime (controller memory included) is put back");
                    assert_eq!(memory(&b), memory(&a), "{what} {kind}: controller memory put back");
                    assert_eq!((b.time().to_bits(), b.steps()), (a.time().to_bits(), a.steps()), "{what} {kind}");
                    // The answer at t1 is current again and the same.
                    assert_eq!(bits(&b.outputs(t(1)).unwrap().tau), bits(&a.outputs(t(1)).unwrap().tau), "{what} {kind}: outputs at t1");
                }
                if external {
                    for rt in [&mut a, &mut b] {
                        let kp = rt.tunable("kp.x").unwrap();
                        rt.set_tunable("kp.x", 1.1 * kp).unwrap();
                    }
                }
                let mut integral = 0.0_f64;
                for k in 2..52 {
                    let (ta, tb) = (step(&mut a, k), step(&mut b, k));
                    assert_eq!(bits(&ta), bits(&tb), "{what} step {k}: torques differ after the rolled-back step");
                    assert_eq!(memory(&a), memory(&b), "{what} step {k}: controller memory differs");
                    integral = integral.max(a.snapshot().memory.previous_null_integral.iter().fold(0.0, |m, z| m.max(z.abs())));
                }
                assert!(a.snapshot().to_bytes() == b.snapshot().to_bytes(), "{what}: whole state after 50 steps");
                // The payload scenario's proposed methods carry a non-zero null-space integral.
                let integrating = name == "heavy-lift-payload" && matches!(method, Method::Proposed | Method::ProposedDescent);
                assert_eq!(integral > 0.0, integrating, "{what}: null-space integral {integral}");
            }
        }
    }
}

/// A fixed-seed generator of values in `[-1, 1]` (no dependency for a sweep).
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[test]
fn implausible_inputs_are_refused_and_implausible_answers_fail_changing_nothing() {
    let s = short("heavy-lift", 0.01);
    let mut options = RuntimeOptions::new(Method::Proposed);
    options.external_wrench = true;
    options.external_reference = true;
    let mut rt = Runtime::new(&s.controller_setup(), options).unwrap();
    let q = rt.start_q().to_vec();
    let qd = vec![0.0; q.len()];
    rt.step(None, 0.0, &q, &qd, None).unwrap();
    let before = rt.snapshot().to_bytes();
    let vr = |rt: &Runtime, name: &str| rt.variables().get(name).unwrap().value_reference;
    // The faults an outsider found: finite garbage taken as input.
    let mut fast = qd.clone();
    fast[6] = 3.16e154;
    let e = rt.step(Some(0.0), 1e-3, &q, &fast, None).unwrap_err().to_string();
    assert!(e.contains("qd.right_j6") && e.contains("outside its plausible range [-1000, 1000]"), "{e}");
    let mut far = q.clone();
    far[0] = 1e308;
    assert!(rt.set_state(&far, &qd).unwrap_err().to_string().contains("q.right_j0"));
    let e = rt.set_reference(&ExternalReference::hold([1e300, 0.0, 0.2], [1.0, 0.0, 0.0, 0.0])).unwrap_err().to_string();
    assert!(e.contains("reference.position.x") && e.contains("1e300"), "{e}");
    let mut twist = ExternalReference::hold([0.5, 0.0, 0.2], [1.0, 0.0, 0.0, 0.0]);
    twist.twist[4] = 1e300;
    assert!(rt.set_reference(&twist).unwrap_err().to_string().contains("reference.angular_velocity.y"));
    for (name, value) in
        [("reference.position.x", 1e300), ("reference.acceleration.z", -1e300), ("qd.right_j6", 3.16e154), ("wrench.force.x", 1e7)]
    {
        let e = rt.set_input(vr(&rt, name), value).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains("plausible"), "{name}: {e}");
        let e = rt.set_inputs(&[vr(&rt, name)], |_| value).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains("plausible"), "{name}: {e}");
    }
    assert!(rt.set_wrench(&[0.0, 0.0, 0.0, 0.0, 2e6, 0.0]).unwrap_err().to_string().contains("wrench.moment.y"));
    assert!(rt.snapshot().to_bytes() == before, "a refused input changed the runtime");
    // A normalised quaternion may have a component of 1 plus an ulp: it is no garbage.
    rt.set_reference(&ExternalReference::hold([0.5, 0.0, 0.2], [1.0000000000000002, 0.0, 0.0, 0.0])).unwrap();
    rt.set_reference(&ExternalReference::hold(
        s.trajectory.sample(0.0).position.into(),
        rotation_to_quaternion(&s.trajectory.sample(0.0).rotation),
    ))
    .unwrap();
    rt.outputs(0.0).unwrap();
    let before = rt.snapshot().to_bytes();
    // Inputs within their bounds whose answer is not: 1000 rad/s on every joint gives torques of
    // millions of N m. The step fails naming the output and the runtime is as it was.
    let spin = vec![1e3; q.len()];
    let e = rt.step(Some(0.0), 1e-3, &q, &spin, None).unwrap_err();
    assert!(matches!(&e, RuntimeError::Implausible { name, value, .. } if name.starts_with("tau.") && value.abs() > 1e6), "{e}");
    assert!(e.to_string().contains("outside its plausible range [-1000000, 1000000]"), "{e}");
    assert!(rt.snapshot().to_bytes() == before, "a refused step changed the runtime");
    // Without the transaction (the FMU's path): the outputs hold no half-computed torque.
    rt.set_state(&q, &spin).unwrap();
    assert!(matches!(rt.outputs(0.0).unwrap_err(), RuntimeError::Implausible { .. }));
    assert_eq!(rt.last_outputs().status, Status::Failed);
    assert!(rt.last_outputs().tau.iter().all(|&t| t == 0.0), "{:?}", rt.last_outputs().tau);
    // A scenario whose start values are garbage is refused before any step.
    let mut garbage = short("heavy-lift", 0.01);
    garbage.params.wrench.force.z = 1e9;
    let e = Runtime::new(&garbage.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap_err().to_string();
    assert!(e.contains("wrench.force.z") && e.contains("plausible"), "{e}");
}

#[test]
fn every_answer_to_inputs_within_their_bounds_is_plausible_or_a_refusal_that_changes_nothing() {
    let mut rng = Lcg(0x5eed);
    for name in SCENARIOS {
        let s = short(name, 0.01);
        for method in Method::ALL {
            let mut options = RuntimeOptions::new(method);
            options.external_wrench = true;
            options.external_reference = true;
            let mut rt = Runtime::new(&s.controller_setup(), options).unwrap();
            let bounds = |rt: &Runtime, name: &str| {
                let v = rt.variables().get(name).unwrap();
                (v.min.unwrap(), v.max.unwrap())
            };
            let joints = rt.physical_joints().to_vec();
            let (mut ok, mut refused) = (0, 0);
            for k in 0..40 {
                // Half the draws near the start state, half anywhere within the bounds.
                let scale = if k % 2 == 0 { 1e-3 } else { 1.0 };
                let q: Vec<f64> =
                    joints.iter().zip(rt.start_q()).map(|(j, q0)| q0 + scale * bounds(&rt, &format!("q.{j}")).1 * rng.unit()).collect();
                let qd: Vec<f64> = joints.iter().map(|j| scale * bounds(&rt, &format!("qd.{j}")).1 * rng.unit()).collect();
                let w: [f64; 6] = std::array::from_fn(|_| scale * 1e6 * rng.unit());
                let p = [scale * 1e3 * rng.unit(), scale * 1e3 * rng.unit(), scale * 1e3 * rng.unit()];
                let (x, y, z) = (rng.unit(), rng.unit(), rng.unit());
                let n = (1.0 + x * x + y * y + z * z).sqrt();
                let mut r = ExternalReference::hold(p, [1.0 / n, x / n, y / n, z / n]);
                r.twist = std::array::from_fn(|i| scale * if i < 3 { 1e2 } else { 1e3 } * rng.unit());
                r.acceleration = std::array::from_fn(|i| scale * if i < 3 { 1e4 } else { 1e5 } * rng.unit());
                rt.set_reference(&r).unwrap();
                let before = rt.snapshot().to_bytes();
                match rt.step(None, 0.0, &q, &qd, Some(&w)) {
                    Ok(_) => {
                        ok += 1;
                        for v in rt.variables().outputs().filter(|v| v.min.is_some()) {
                            let x = rt.value(v.value_reference).unwrap();
                            assert!(
                                x.is_finite() && x >= v.min.unwrap() && x <= v.max.unwrap(),
                                "{name} {method} draw {k}: {} = {x}",
                                v.name
                            );
                        }
                    }
                    Err(e) => {
                        refused += 1;
                        assert!(
                            matches!(e, RuntimeError::Implausible { .. } | RuntimeError::Control { .. }),
                            "{name} {method} draw {k}: {e}"
                        );
                        assert!(rt.snapshot().to_bytes() == before, "{name} {method} draw {k}: {e}: the runtime changed");
                    }
                }
            }
            // Near the start every answer is plausible; far out some are refused.
            assert!(ok >= 20 && refused > 0, "{name} {method}: {ok} answered, {refused} refused");
        }
    }
}
