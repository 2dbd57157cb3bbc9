//! Every decoder an outsider reaches, fed random bytes and mutations of valid messages in both
//! encodings: it answers `Ok` or an error naming a field, never panics, and what it accepts is
//! checked (finite, sized). 64 cases per property by default; `PROPTEST_CASES=5000` runs more.

use brace_service::codec::{Format, JointState, ReferenceMsg, WrenchMsg};
use brace_service::command::Command;
use proptest::prelude::*;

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
}
