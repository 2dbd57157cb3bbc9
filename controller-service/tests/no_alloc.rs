//! The service's hot path allocates nothing in steady state: decoding a zenoh-ext state into reused
//! buffers, `Engine::accept` (reorder by name, the runtime's advance and outputs), encoding the
//! command into a reused buffer. Counted with a counting global allocator.

mod common;

use brace_control::controllers::Method;
use brace_control::runtime::RuntimeOptions;
use brace_control::scenario::Scenario;
use brace_service::codec::{Format, JointState};
use brace_service::engine::Engine;

#[global_allocator]
static GLOBAL: brace_testkit::Counting = brace_testkit::Counting;

#[test]
fn decode_accept_encode_allocates_nothing() {
    for (name, method) in [("heavy-lift", Method::ProposedDescent), ("blasting-b", Method::Proposed), ("blasting-a", Method::MkeDamped)] {
        let scenario = Scenario::load(common::scenario(name)).unwrap();
        let mut engine = Engine::new(&scenario.controller_setup(), RuntimeOptions::new(method)).unwrap();
        let m = &scenario.model;
        let physical: Vec<usize> = (0..m.nv()).filter(|&i| !m.joints[i].is_virtual).collect();
        let mut names: Vec<String> = physical.iter().map(|&i| m.joints[i].name.clone()).collect();
        names.reverse(); // reordered by name (matched once per name layout, then compared)
        let wire: Vec<Vec<u8>> = (0..50)
            .map(|k| {
                JointState {
                    stamp_ns: k * 1_000_000,
                    seq: k as u64,
                    name: names.clone(),
                    position: physical.iter().rev().map(|&i| scenario.q0[i] + 1e-3 * k as f64).collect(),
                    velocity: vec![0.01; physical.len()],
                    wrench: None,
                }
                .encode(Format::ZenohExt)
            })
            .collect();
        let mut state = JointState::default();
        let mut out = Vec::new();
        // Warm-up: buffers reach their sizes.
        for bytes in &wire[..5] {
            state.decode_into(Format::ZenohExt, bytes).unwrap();
            engine.accept(&state, false).unwrap().encode_into(Format::ZenohExt, &mut out);
        }
        let before = brace_testkit::allocations();
        for bytes in &wire[5..] {
            state.decode_into(Format::ZenohExt, bytes).unwrap();
            engine.accept(&state, false).unwrap().encode_into(Format::ZenohExt, &mut out);
        }
        let after = brace_testkit::allocations();
        assert_eq!(after - before, 0, "{name} {method}: {} allocations in 45 steps", after - before);
        assert!(out.len() > 100);
        // States refused after the advance, three in a row: velocities outside their plausibility
        // bounds (the error names the entry), and, where the arm's answer to it is implausible,
        // 1000 rad/s on every joint (the light arm of blasting-b answers it with a plausible
        // 1.5e5 N m). The rolled-back step allocates nothing; only the error's field and message
        // are built, a bounded number of allocations. The next states again allocate
        // nothing.
        let last = state.clone();
        let mut failures = Vec::new();
        let mut answers = Vec::new();
        for value in [1e200, -1e300, 1e160] {
            let mut bad = last.clone();
            bad.stamp_ns += 1_000_000;
            bad.seq += 1;
            bad.velocity.iter_mut().for_each(|v| *v = value);
            failures.push(brace_testkit::allocations_during(|| {
                let e = engine.accept(&bad, false).err();
                assert!(matches!(&e, Some(brace_service::engine::EngineError::Input(f)) if f.field.starts_with("velocity[") && f.message.contains("outside its plausible range")), "{e:?}");
            }));
            if name != "blasting-b" {
                bad.velocity.iter_mut().for_each(|v| *v = 1e3);
                answers.push(brace_testkit::allocations_during(|| {
                    assert!(matches!(engine.accept(&bad, false), Err(brace_service::engine::EngineError::Controller(_))));
                }));
            }
        }
        // The messages: the runtime's error and its numbers formatted, the field named: a bounded
        // number of small allocations, on the error path only.
        assert!(failures.iter().all(|&c| c <= 24), "{name} {method}: failed steps allocated {failures:?}");
        assert!(answers.iter().all(|&c| c <= 24), "{name} {method}: implausible answers allocated {answers:?}");
        let next: Vec<JointState> = (1..6)
            .map(|k| {
                let mut s = last.clone();
                s.stamp_ns += k * 1_000_000;
                s.seq += k as u64;
                s.position.iter_mut().for_each(|p| *p += 1e-4 * k as f64);
                s
            })
            .collect();
        let count = brace_testkit::allocations_during(|| {
            for s in &next {
                engine.accept(s, false).unwrap().encode_into(Format::ZenohExt, &mut out);
            }
        });
        assert_eq!(count, 0, "{name} {method}: {count} allocations in the 5 steps after the failed ones");
    }
}

/// The ROS 2 path: a JointState (a superset of the arm's joints, in another order) read by the
/// picker, the engine's answer, the Float64MultiArray encoded into a reused buffer.
#[test]
fn ros2_decode_accept_encode_allocates_nothing() {
    use brace_service::ros2::cdr::{encode_commands, JointStatePicker, RosJointState};
    let scenario = Scenario::load(common::scenario("heavy-lift")).unwrap();
    let mut engine = Engine::new(&scenario.controller_setup(), RuntimeOptions::new(Method::ProposedDescent)).unwrap();
    let m = &scenario.model;
    let physical: Vec<usize> = (0..m.nv()).filter(|&i| !m.joints[i].is_virtual).collect();
    let mut names: Vec<String> = physical.iter().rev().map(|&i| m.joints[i].name.clone()).collect();
    names.insert(2, "gripper".into());
    let wire: Vec<Vec<u8>> = (0..50)
        .map(|k: i64| {
            let mut position: Vec<f64> = physical.iter().rev().map(|&i| scenario.q0[i] + 1e-3 * k as f64).collect();
            position.insert(2, 0.0);
            RosJointState {
                stamp: (1, (k * 1_000_000) as u32),
                frame_id: String::new(),
                name: names.clone(),
                position,
                velocity: vec![0.01; names.len()],
                effort: vec![],
            }
            .encode()
        })
        .collect();
    let mut picker = JointStatePicker::new(engine.joints());
    let mut state = JointState::default();
    let mut out = Vec::new();
    let mut step = |k: usize, state: &mut JointState, out: &mut Vec<u8>| {
        picker.decode_into(&wire[k], k as u64 + 1, state).unwrap();
        encode_commands(&engine.accept(state, false).unwrap().outputs.tau, out);
    };
    for k in 0..5 {
        step(k, &mut state, &mut out);
    }
    let count = brace_testkit::allocations_during(|| {
        for k in 5..50 {
            step(k, &mut state, &mut out);
        }
    });
    assert_eq!(count, 0, "{count} allocations in 45 ROS 2 steps");
    assert_eq!(out.len(), 4 + 32 + 8 * physical.len());
}
