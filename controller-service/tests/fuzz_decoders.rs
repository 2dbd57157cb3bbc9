//! Every decoder an outsider reaches, fed random bytes and mutations of valid messages in both
//! encodings: it answers `Ok` or an error naming a field, never panics, and what it accepts is
//! checked (finite, sized). Behind the decoders, the engine: a decoded state (the payload of a
//! pub/sub state and of a `step` query) is answered with a plausible command or refused with the
//! controller exactly as it was; a decoded config change is applied within bounds or refused
//! changing nothing. 64 cases per property by default; `PROPTEST_CASES=5000` runs more.

mod common;

use brace_control::controllers::Method;
use brace_control::runtime::RuntimeOptions;
use brace_control::scenario::ControllerSetup;
use brace_control::scenario::Scenario;
use brace_service::codec::{config_change, Format, JointState, ReferenceMsg, WrenchMsg};
use brace_service::command::Command;
use brace_service::engine::Engine;
use proptest::prelude::*;
use std::sync::OnceLock;

/// The controller setup every case builds its engine from (loading the scenario once).
fn setup() -> &'static ControllerSetup {
    static SETUP: OnceLock<ControllerSetup> = OnceLock::new();
    SETUP.get_or_init(|| Scenario::load(common::scenario("heavy-lift")).unwrap().controller_setup())
}

/// A fresh engine with every input switched on.
fn engine() -> Engine {
    let mut options = RuntimeOptions::new(Method::ProposedDescent);
    options.external_reference = true;
    options.external_wrench = true;
    Engine::new(setup(), options).unwrap()
}

fn config() -> Vec<u8> {
    br#"{"set": {"kp.x": 350.0, "kd.y": 40.5, "null_space_gain": 8}}"#.to_vec()
}

fn state() -> JointState {
    JointState {
        stamp_ns: 1_000_000,
        seq: 7,
        name: (0..7).map(|i| format!("right_j{i}")).collect(),
        position: vec![0.1, -0.2, 0.3, 1.5, -0.4, 0.5, 3.0],
        velocity: vec![0.0; 7],
        wrench: None,
    }
}

fn reference() -> ReferenceMsg {
    ReferenceMsg {
        stamp_ns: 5,
        position: vec![0.5, -0.3, 0.1],
        quaternion: vec![1.0, 0.0, 0.0, 0.0],
        twist: Some(vec![0.0; 6]),
        acceleration: None,
    }
}

fn wrench() -> WrenchMsg {
    WrenchMsg { stamp_ns: 5, force: vec![0.0, 0.0, 60.0], moment: Some(vec![0.0; 3]) }
}

/// `bytes` with `edits` applied: (position, new byte) overwrites, position taken modulo the length.
fn mutate(mut bytes: Vec<u8>, edits: &[(usize, u8)], cut: Option<usize>) -> Vec<u8> {
    if !bytes.is_empty() {
        for &(at, b) in edits {
            let n = bytes.len();
            bytes[at % n] = b;
        }
    }
    if let Some(c) = cut {
        bytes.truncate(c % (bytes.len() + 1));
    }
    bytes
}

fn formats() -> impl Strategy<Value = Format> {
    prop_oneof![Just(Format::Json), Just(Format::ZenohExt)]
}

fn check_state(format: Format, bytes: &[u8]) {
    let mut s = state();
    match s.decode_into(format, bytes) {
        Ok(()) => {
            assert_eq!(s.position.len(), s.name.len());
            assert_eq!(s.velocity.len(), s.name.len());
            assert!(s.position.iter().chain(&s.velocity).all(|v| v.is_finite()), "accepted a non-finite state");
        }
        Err(e) => assert!(!e.field.is_empty() && !e.message.is_empty(), "{e:?}"),
    }
    // The seq of a refused payload is read without panicking too.
    let _ = JointState::seq_of(format, bytes);
}

proptest! {
    #[test]
    fn state_decoder_survives_random_bytes(format in formats(), bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        check_state(format, &bytes);
    }

    #[test]
    fn state_decoder_survives_mutated_states(format in formats(), edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8), cut in proptest::option::of(any::<usize>())) {
        check_state(format, &mutate(state().encode(format), &edits, cut));
    }

    #[test]
    fn reference_and_wrench_decoders_survive_mutations(format in formats(), edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8), cut in proptest::option::of(any::<usize>())) {
        match ReferenceMsg::decode(format, &mutate(reference().encode(format), &edits, cut)) {
            Ok(r) => { let _ = r.checked(); }
            Err(e) => prop_assert!(!e.field.is_empty()),
        }
        match WrenchMsg::decode(format, &mutate(wrench().encode(format), &edits, cut)) {
            Ok(_) => {}
            Err(e) => prop_assert!(!e.field.is_empty()),
        }
    }

    #[test]
    fn command_decoder_survives_random_bytes(format in formats(), bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        if let Err(e) = Command::decode(format, &bytes) {
            prop_assert!(!e.field.is_empty());
        }
    }

    #[test]
    fn states_through_the_engine_are_answered_plausibly_or_change_nothing(format in formats(), edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8), cut in proptest::option::of(any::<usize>())) {
        let mut s = state();
        if s.decode_into(format, &mutate(state().encode(format), &edits, cut)).is_ok() {
            // One accepted state first, so that the fuzzed one advances (and a refusal undoes it).
            let mut engine = engine();
            let mut first = state();
            first.stamp_ns = 1;
            first.seq = 1;
            engine.accept(&first, false).unwrap();
            let before = engine.runtime().snapshot().to_bytes();
            match engine.accept(&s, false) {
                Ok(command) => {
                    let effort = &command.outputs.tau;
                    prop_assert!(effort.iter().all(|t| t.is_finite() && t.abs() <= 1e6), "{effort:?}");
                }
                Err(e) => {
                    prop_assert!(!e.field().is_empty());
                    prop_assert!(engine.runtime().snapshot().to_bytes() == before, "{e}: the controller changed");
                }
            }
        }
    }

    #[test]
    fn config_changes_are_applied_within_bounds_or_change_nothing(edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6), cut in proptest::option::of(any::<usize>()), random in proptest::collection::vec(any::<u8>(), 0..256), raw in any::<bool>()) {
        let bytes = if raw { random } else { mutate(config(), &edits, cut) };
        match config_change(&bytes) {
            Ok(changes) => {
                let mut engine = engine();
                let before = engine.tunables();
                match engine.set_tunables(&changes) {
                    Ok(()) => {
                        for (name, value) in engine.tunables() {
                            let v = engine.runtime().variables().get(&name).unwrap();
                            prop_assert!(value.is_finite() && value >= v.min.unwrap() && value <= v.max.unwrap(), "{name} = {value}");
                        }
                    }
                    Err(e) => {
                        prop_assert!(!e.field.is_empty());
                        prop_assert_eq!(engine.tunables(), before);
                    }
                }
            }
            Err(e) => prop_assert!(!e.field.is_empty() && !e.message.is_empty(), "{e:?}"),
        }
    }
}

/// A broadcaster's JointState in CDR: the state's joints reversed, with two that are not ours.
fn ros_state() -> Vec<u8> {
    let s = state();
    let mut msg = brace_service::ros2::cdr::RosJointState { stamp: (1, 500), frame_id: "base".into(), ..Default::default() };
    msg.name.push("head_pan".into());
    msg.position.push(0.0);
    msg.velocity.push(0.0);
    for i in (0..s.name.len()).rev() {
        msg.name.push(s.name[i].clone());
        msg.position.push(s.position[i]);
        msg.velocity.push(s.velocity[i]);
    }
    msg.name.push("gripper".into());
    msg.position.push(f64::NAN);
    msg.velocity.push(0.0);
    msg.encode()
}

fn check_ros_state(bytes: &[u8]) {
    let joints = state().name;
    let mut picker = brace_service::ros2::cdr::JointStatePicker::new(&joints);
    let mut s = JointState::default();
    match picker.decode_into(bytes, 3, &mut s) {
        Ok(()) => {
            assert_eq!(s.name, joints, "our joints, chain order");
            assert_eq!((s.position.len(), s.velocity.len()), (joints.len(), joints.len()));
            assert!(s.position.iter().chain(&s.velocity).all(|v| v.is_finite()), "accepted a non-finite state");
            // What the picker accepts, the engine answers plausibly or refuses by name.
            match engine().accept(&s, false) {
                Ok(c) => assert!(c.outputs.tau.iter().all(|t| t.is_finite())),
                Err(e) => assert!(!e.field().is_empty()),
            }
        }
        Err(e) => assert!(!e.field.is_empty() && !e.message.is_empty(), "{e:?}"),
    }
}

proptest! {
    #[test]
    fn ros2_joint_state_decoder_survives_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..2048), header in any::<bool>()) {
        // With a valid little-endian header half of the time, so that the fields are reached.
        let mut bytes = bytes;
        if header && bytes.len() >= 4 {
            bytes[..4].copy_from_slice(&brace_service::ros2::cdr::HEADER_LE);
        }
        check_ros_state(&bytes);
    }

    #[test]
    fn ros2_joint_state_decoder_survives_mutations(edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8), cut in proptest::option::of(any::<usize>())) {
        check_ros_state(&mutate(ros_state(), &edits, cut));
    }
}

#[test]
fn a_made_up_field_name_names_the_payload() {
    // Found by the mutation property above: a key "`" gave an error with an empty field.
    for bytes in [&br#"{"`": 1}"#[..], br#"{"": 1}"#, br#"{"stamp_ns": 5, "force": [0, 0, 1], "a`b": 2}"#] {
        let e = WrenchMsg::decode(Format::Json, bytes).unwrap_err();
        assert_eq!(e.field, "payload", "{e:?}");
    }
}
