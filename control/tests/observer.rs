//! The disturbance observer: it finds a torque the model does not hold (a payload heavier than
//! told), stays within its bound, is off without `[observer]`, is refused where it cannot be
//! bounded, and its memory is part of the runtime's snapshot and reset.

use brace_control::controllers::Method;
use brace_control::runtime::{Runtime, RuntimeOptions, RuntimeSnapshot, Status};
use brace_control::scenario::Scenario;
use brace_control::simulation::{simulate_with, Record};
use std::path::Path;

fn scenario_path(name: &str) -> String {
    format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// heavy-lift-real cut to `duration`, recorded every step, with `extra` TOML put in front of its
/// `[plant]` table's keys (or appended when it starts with `[`).
fn real(duration: f64, plant: &str, extra: &str) -> Result<Scenario, String> {
    let path = scenario_path("heavy-lift-real");
    let text = std::fs::read_to_string(&path).unwrap();
    let text = text.replace("[plant]\n", &format!("[plant]\n{plant}\n")) + extra;
    let mut s = Scenario::from_str(&text, Path::new(&path)).map_err(|e| e.to_string())?;
    s.duration = duration;
    s.record_rate = s.control_rate;
    Ok(s)
}

fn rows(s: &Scenario, method: Method) -> Vec<Record> {
    let mut rows = Vec::new();
    simulate_with(
        s,
        method,
        |_| {},
        |r| {
            rows.push(r.clone());
            Ok::<(), String>(())
        },
    )
    .unwrap();
    rows
}

#[test]
fn a_payload_ten_percent_heavier_than_told_is_found_and_compensated() {
    // Holding still for the first second: the plant needs 1.1 tau_R where the model gives tau_R,
    // so the unmodelled torque is -0.1 tau_R per joint. (Without friction in the plant and the
    // controller: the plant's stiction at rest, or compensated friction the plant lacks, are
    // unmodelled torques too, which the observer finds as well.)
    let mut s = real(1.0, "wrench_scale = 1.1", "").unwrap();
    s.plant_actuation.friction = false;
    s.params.compensate_friction = false;
    for method in [Method::MkeDamped, Method::ProposedDescent] {
        let rows = rows(&s, method);
        let last = rows.last().unwrap();
        let o = &last.outputs;
        let scale = o.tau_external.iter().map(|t| t.abs()).fold(0.0, f64::max);
        for (j, (&r, &tau_r)) in o.disturbance.iter().zip(&o.tau_external).enumerate() {
            let expected = -0.1 * tau_r;
            assert!((r - expected).abs() < 0.03 * 0.1 * scale, "{method} joint {j}: estimate {r}, unmodelled {expected}");
        }
        assert!(o.position_error < 2e-4, "{method}: {} m off with the observer", o.position_error);
    }
    // Without it the same plant leaves the hand lower.
    let off = real(1.0, "wrench_scale = 1.1", "").unwrap();
    let mut setup = off.controller_setup();
    setup.observer.gain = 0.0;
    let mut rt = Runtime::new(&setup, RuntimeOptions::new(Method::MkeDamped)).unwrap();
    assert_eq!(rt.options().observer.gain, 0.0);
    let q = rt.start_q().to_vec();
    rt.set_state(&q, &vec![0.0; q.len()]).unwrap();
    assert!(rt.outputs(0.0).unwrap().disturbance.iter().all(|&r| r == 0.0));
}

#[test]
fn every_estimate_stays_within_its_bound_and_status_says_when_it_is_on_it() {
    // A bound of 0.1 % of the force range cannot hold the 10 % heavier payload's torque.
    let s = real(0.5, "wrench_scale = 1.1", "").unwrap();
    let mut s = s;
    s.observer.limit = 0.001;
    let rows = rows(&s, Method::Mke);
    let effort: Vec<f64> = s.model.joints.iter().map(|j| j.limits.effort).collect();
    let mut limited = 0;
    for row in &rows {
        for (j, r) in row.outputs.disturbance.iter().enumerate() {
            assert!(r.abs() <= 0.001 * effort[j], "joint {j}: {r} past {}", 0.001 * effort[j]);
        }
        if row.outputs.status == Status::ObserverLimited {
            limited += 1;
        }
    }
    assert!(limited > rows.len() / 2, "status observer_limited in {limited} of {} steps", rows.len());
}

#[test]
fn the_observer_is_off_without_its_table_and_refused_where_it_cannot_be_bounded() {
    let heavy = Scenario::load(scenario_path("heavy-lift")).unwrap();
    assert_eq!(heavy.observer.gain, 0.0);
    let rt = Runtime::new(&heavy.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    assert_eq!(rt.options().observer.gain, 0.0);

    for (extra, field) in [
        ("", "observer"),
        ("\n[observer]\ngain = -1.0\nlimit = 0.2\n", "observer.gain"),
        ("\n[observer]\ngain = 50.0\nlimit = 1.5\n", "observer.limit"),
        ("\n[observer]\ngain = 50.0\nlimit = 0.0\n", "observer.limit"),
        ("\n[observer]\ngain = 50.0\nlimit = 0.2\nspeed = 1\n", "speed"),
    ] {
        if extra.is_empty() {
            continue;
        }
        let text = std::fs::read_to_string(scenario_path("heavy-lift")).unwrap() + extra;
        let err = Scenario::from_str(&text, Path::new(&scenario_path("heavy-lift"))).unwrap_err().to_string();
        assert!(err.contains(field), "{extra:?}: {err}");
    }
    // An effort limit taken away by an override leaves a joint the observer cannot bound.
    let s = real(0.1, "", "").unwrap();
    let mut options = RuntimeOptions::new(Method::Mke);
    options.overrides = vec![("effort_limit.right_j3".into(), 0.0)];
    let err = Runtime::new(&s.controller_setup(), options).unwrap_err().to_string();
    assert!(err.contains("right_j3") && err.contains("observer"), "{err}");
    let mut options = RuntimeOptions::new(Method::Mke);
    options.overrides = vec![("observer_limit".into(), 0.0)];
    let err = Runtime::new(&s.controller_setup(), options).unwrap_err().to_string();
    assert!(err.contains("observer_limit"), "{err}");
}

#[test]
fn the_observer_memory_is_in_the_snapshot_and_the_reset() {
    let s = real(0.2, "wrench_scale = 1.1\narmature_scale = 1.25", "").unwrap();
    let steps = |rt: &mut Runtime, from: usize, count: usize| -> Vec<Vec<f64>> {
        let q0 = rt.start_q().to_vec();
        (from..from + count)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let q: Vec<f64> = q0.iter().enumerate().map(|(i, q)| q + 1e-4 * (k * (i + 1)) as f64).collect();
                let qd: Vec<f64> = (0..q.len()).map(|i| 0.02 * ((k + i) as f64).sin()).collect();
                rt.set_state(&q, &qd).unwrap();
                let out = rt.outputs(t).unwrap();
                let row = [out.tau.as_slice(), out.disturbance.as_slice()].concat();
                rt.advance(t, 1e-3).unwrap();
                row
            })
            .collect()
    };
    let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    let first = steps(&mut rt, 0, 40);
    assert!(first.last().unwrap()[7..].iter().any(|&r| r != 0.0), "the estimate moved");
    let bytes = rt.snapshot().to_bytes();
    let after = steps(&mut rt, 40, 20);
    rt.restore(&RuntimeSnapshot::from_bytes(&bytes).unwrap()).unwrap();
    assert_eq!(steps(&mut rt, 40, 20), after, "restore brings the observer back");
    rt.reset();
    assert_eq!(steps(&mut rt, 0, 40), first, "reset clears the observer");
}
