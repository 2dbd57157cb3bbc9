//! A state the controller fails on leaves the controller unchanged: the next valid state gets
//! the torques it would have got had the failed one never come (docs/protocol.md, "On error or
//! stale input nothing is invented"), for the three scenarios. The failing state is finite (so it
//! passes the input checks) but makes the controller's torque overflow, which the controller
//! refuses after the runtime has advanced.

mod common;

use brace_control::controllers::Method;
use brace_control::runtime::RuntimeOptions;
use brace_control::scenario::Scenario;
use brace_service::codec::JointState;
use brace_service::engine::{Engine, EngineError};

struct Case {
    scenario: Scenario,
    names: Vec<String>,
    physical: Vec<usize>,
}

impl Case {
    fn new(name: &str) -> Case {
        let scenario = Scenario::load(common::scenario(name)).unwrap();
        let m = &scenario.model;
        let physical: Vec<usize> = (0..m.nv()).filter(|&i| !m.joints[i].is_virtual).collect();
        let names = physical.iter().map(|&i| m.joints[i].name.clone()).collect();
        Case { scenario, names, physical }
    }

    /// A smooth, plausible state at step `k` (1 ms apart).
    fn state(&self, k: i64) -> JointState {
        let t = k as f64 * 1e-3;
        JointState {
            stamp_ns: 5_000_000_000 + k * 1_000_000,
            seq: k as u64,
            name: self.names.clone(),
            position: self.physical.iter().enumerate().map(|(j, &i)| self.scenario.q0[i] + 0.02 * (t * (1.0 + j as f64)).sin()).collect(),
            velocity: self.physical.iter().enumerate().map(|(j, _)| 0.02 * (1.0 + j as f64) * (t * (1.0 + j as f64)).cos()).collect(),
            wrench: None,
        }
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn a_failed_step_changes_nothing() {
    for (name, method) in [("heavy-lift", Method::ProposedDescent), ("blasting-b", Method::Proposed), ("blasting-a", Method::MkeDamped)] {
        let case = Case::new(name);
        let mut reference = Engine::new(&case.scenario.controller_setup(), RuntimeOptions::new(method)).unwrap();
        let mut tested = Engine::new(&case.scenario.controller_setup(), RuntimeOptions::new(method)).unwrap();
        for k in 0..20 {
            reference.accept(&case.state(k), false).unwrap();
            tested.accept(&case.state(k), false).unwrap();
        }
        // Refused after the runtime has advanced over [t19, t20], four in a row: finite but absurd
        // velocities (outside their plausibility bounds: the error names the payload's entry),
        // and, where the arm's answer to it is implausible, 1000 rad/s on every joint (the light
        // arm of blasting-b answers it with a plausible 1.5e5 N m).
        for value in [1e200, -1e300, 1e160, 1e3] {
            if value == 1e3 && name == "blasting-b" {
                continue;
            }
            let mut bad = case.state(20);
            bad.velocity.iter_mut().for_each(|v| *v = value);
            let e = tested.accept(&bad, false).unwrap_err();
            let expected = if value == 1e3 {
                matches!(&e, EngineError::Controller(m) if m.contains("outside its plausible range"))
            } else {
                matches!(&e, EngineError::Input(f) if f.field.starts_with("velocity["))
            };
            assert!(expected, "{name} {method} velocity {value}: {e}");
            assert_eq!(tested.last_stamp(), reference.last_stamp(), "{name}: the failed stamp was not accepted");
            assert_eq!(tested.last_time().to_bits(), reference.last_time().to_bits());
        }
        // The next valid states: the same torques as the engine that never saw the failures.
        for k in 21..40 {
            let a = reference.accept(&case.state(k), false).unwrap().clone();
            let b = tested.accept(&case.state(k), false).unwrap().clone();
            let d = max_diff(&a.outputs.tau, &b.outputs.tau);
            assert!(d <= 1e-12, "{name} {method} step {k}: torques differ by {d:e} after a failed step");
            assert!(max_diff(&a.outputs.q_virtual, &b.outputs.q_virtual) <= 1e-12, "{name} step {k}: virtual joints differ");
            assert!((a.outputs.torque_cost - b.outputs.torque_cost).abs() <= 1e-12 * a.outputs.torque_cost.abs().max(1.0));
            assert!(b.outputs.tau.iter().all(|t| t.is_finite()));
        }
        // A failure right after a reset (no advance) changes nothing either.
        reference.reset();
        tested.reset();
        let mut bad = case.state(50);
        bad.velocity.iter_mut().for_each(|v| *v = 1e200);
        assert!(matches!(tested.accept(&bad, false), Err(EngineError::Input(_))));
        assert_eq!(tested.last_stamp(), None);
        for k in 51..55 {
            let a = reference.accept(&case.state(k), false).unwrap().clone();
            let b = tested.accept(&case.state(k), false).unwrap().clone();
            assert!(max_diff(&a.outputs.tau, &b.outputs.tau) <= 1e-12, "{name} after reset, step {k}");
        }
    }
}

#[test]
fn stamps_that_overflow_or_jump_are_refused_as_stamp_ns_and_the_clock_recovers() {
    // i64::MIN then i64::MAX, and a 9e9 s jump: each refused naming stamp_ns (never a controller
    // error after an overflowed subtraction), with nothing changed: the next plausible state is
    // answered as if they never came.
    let case = Case::new("heavy-lift");
    let mut reference = Engine::new(&case.scenario.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    let mut tested = Engine::new(&case.scenario.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    for k in 0..5 {
        reference.accept(&case.state(k), false).unwrap();
        tested.accept(&case.state(k), false).unwrap();
    }
    let mut bad = case.state(5);
    for stamp in [i64::MAX, 5_000_000_000 + 9_000_000_000_000_000_000, i64::MIN + 1] {
        bad.stamp_ns = stamp;
        for resume in [false, true] {
            match tested.accept(&bad, resume) {
                Err(e @ EngineError::Input(_)) => assert_eq!(e.field(), "stamp_ns", "stamp {stamp}: {e:?}"),
                other => panic!("stamp {stamp}: {:?}", other.map(|c| c.stamp_ns)),
            }
        }
    }
    let a = reference.accept(&case.state(5), false).unwrap().outputs.tau.clone();
    let b = tested.accept(&case.state(5), false).unwrap().outputs.tau.clone();
    assert_eq!(a, b);
    // From a fresh clock too: i64::MIN first, then i64::MAX (the difference overflows).
    let mut fresh = Engine::new(&case.scenario.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    let mut s = case.state(0);
    s.stamp_ns = i64::MIN;
    fresh.accept(&s, false).unwrap();
    s.stamp_ns = i64::MAX;
    match fresh.accept(&s, false) {
        Err(e @ EngineError::Input(_)) => assert_eq!(e.field(), "stamp_ns", "{e:?}"),
        other => panic!("{:?}", other.map(|c| c.stamp_ns)),
    }
}

#[test]
fn a_wrench_outside_its_bounds_names_its_entry() {
    let case = Case::new("heavy-lift");
    let mut options = RuntimeOptions::new(Method::Proposed);
    options.external_wrench = true;
    let mut engine = Engine::new(&case.scenario.controller_setup(), options).unwrap();
    for (at, value) in [(0, 1e300), (4, -2e6)] {
        let mut state = case.state(1);
        let mut wrench = vec![0.0, 0.0, 30.0, 0.0, 0.0, 0.0];
        wrench[at] = value;
        state.wrench = Some(wrench);
        let e = engine.accept(&state, false).unwrap_err();
        assert!(matches!(&e, EngineError::Input(f) if f.field == format!("wrench[{at}]") && f.message.contains("plausible range")), "{e}");
        assert_eq!(engine.last_stamp(), None, "nothing was accepted");
    }
    assert!(engine.accept(&case.state(1), false).is_ok());
}
