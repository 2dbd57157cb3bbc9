//! Lock-step closed loop through `.../step` against the built-in plant: the service's torques are
//! `brace simulate`'s (the library's `simulate`) to 1e-9 on the three case studies. A debug build
//! runs the first 2 s of each (the loop is causal, so a prefix is the same as the full run's first
//! 2 s) with one method each; a release build (`cargo test --release -p brace-service --test
//! lockstep`) the whole runs with all four methods.

mod common;

use brace_control::controllers::Method;
use brace_control::plant::Plant;
use brace_control::scenario::Scenario;
use brace_control::simulation::simulate;
use brace_service::codec::{Format, JointState};
use common::{client, scenario, step, wait_ready, Service};
use nalgebra::DVector;

fn lockstep(name: &str, method: Method) {
    let path = scenario(name);
    let mut scenario = Scenario::load(&path).unwrap();
    if cfg!(debug_assertions) {
        scenario.duration = scenario.duration.min(2.0);
    }
    let reference = simulate(&scenario, method, |_| {}).unwrap();
    let service = Service::start(&["--scenario", path.to_str().unwrap(), "--method", method.name(), "--robot-id", "r1"]);
    let session = client(service.port, None);
    wait_ready(&session, "brace/r1");

    let model = &scenario.model;
    let n = model.nv();
    let physical: Vec<usize> = (0..n).filter(|&i| !model.joints[i].is_virtual).collect();
    let names: Vec<String> = physical.iter().map(|&i| model.joints[i].name.clone()).collect();
    let mut plant =
        Plant::new(&scenario.plant_model, &scenario.q0, &vec![0.0; n], scenario.plant_wrench, scenario.integrator, scenario.plant_rate)
            .unwrap()
            .with_actuation(scenario.plant_actuation)
            .unwrap();
    let dt = 1.0 / scenario.control_rate;
    let period_ns = (1e9 / scenario.control_rate).round() as i64;
    let steps = (scenario.duration * scenario.control_rate).round() as usize;
    let record_every = ((scenario.control_rate / scenario.record_rate).round() as usize).max(1);
    // Any origin: a wall-clock-like stamp.
    let origin: i64 = 1_765_000_000_000_000_000;
    let mut tau = DVector::zeros(n);
    let mut state = JointState { name: names.clone(), ..Default::default() };
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        state.stamp_ns = origin + k as i64 * period_ns;
        state.seq = k as u64;
        state.position = physical.iter().map(|&i| plant.q[i]).collect();
        state.velocity = physical.iter().map(|&i| plant.qd[i]).collect();
        // Every 7th state lists the joints in reverse order: the service reorders by name.
        let mut sent = state.clone();
        if k % 7 == 3 {
            sent.name.reverse();
            sent.position.reverse();
            sent.velocity.reverse();
        }
        let format = if k % 2 == 0 { Format::ZenohExt } else { Format::Json };
        let command = step(&session, "brace/r1", &sent, format).unwrap_or_else(|e| panic!("{name} step {k}: {e}"));
        assert_eq!(command.seq, k as u64);
        assert_eq!(command.name, names);
        for (c, &i) in physical.iter().enumerate() {
            tau[i] = command.outputs.tau[c];
        }
        if k % record_every == 0 || k + 1 == steps {
            let record = reference.records.iter().find(|r| (r.time - k as f64 * dt).abs() < 0.25 * dt).expect("a record at this step");
            for c in 0..physical.len() {
                let d = (record.outputs.tau[c] - command.outputs.tau[c]).abs();
                worst = worst.max(d);
                assert!(
                    d <= 1e-9,
                    "{name} {method} t = {:.3} joint {}: service {} vs simulate {}",
                    record.time,
                    names[c],
                    command.outputs.tau[c],
                    record.outputs.tau[c]
                );
                assert!((record.outputs.tau_external[c] - command.outputs.tau_external[c]).abs() <= 1e-9);
            }
            assert!((record.outputs.torque_cost - command.outputs.torque_cost).abs() <= 1e-9 * record.outputs.torque_cost.abs().max(1.0));
            compared += 1;
        }
        plant.advance(&scenario.plant_model, &tau, dt).unwrap();
    }
    assert_eq!(compared, reference.records.len());
    eprintln!("{name} {method}: {steps} lock-step queries, {compared} records within {worst:.2e} N m");
}

/// One method per scenario in a debug build; all four in release.
fn methods(debug: Method) -> Vec<Method> {
    if cfg!(debug_assertions) {
        vec![debug]
    } else {
        Method::ALL.to_vec()
    }
}

#[test]
fn heavy_lift() {
    for m in methods(Method::ProposedDescent) {
        lockstep("heavy-lift", m);
    }
}

/// The heavy lift on real actuators: the service started from the scenario has its actuator
/// facts; the plant clamps and sticks as `brace simulate`'s does. The MKE methods only: the
/// service's time comes from nanosecond stamps, so its torques differ from simulate's by about
/// 1e-12 N m, and under the proposed methods a wrist joint that sticks and breaks away turns that
/// into millimetres (stiction is a threshold); the FMU, whose time is simulate's, matches all four
/// to the last bit (fmu-export/tests/c_abi.rs).
#[test]
fn heavy_lift_real() {
    let methods = if cfg!(debug_assertions) { vec![Method::MkeDamped] } else { vec![Method::Mke, Method::MkeDamped] };
    for m in methods {
        lockstep("heavy-lift-real", m);
    }
}

#[test]
fn blasting_b() {
    for m in methods(Method::Proposed) {
        lockstep("blasting-b", m);
    }
}

#[test]
fn blasting_a() {
    for m in methods(Method::MkeDamped) {
        lockstep("blasting-a", m);
    }
}
