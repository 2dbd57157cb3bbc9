//! Times `Runtime::step` (what the service calls per state: advance, set the state, the answer)
//! on the heavy-lift scenario, per method, and prints one JSON object of median nanoseconds per
//! step, and the cost of the copy of the controller memory that the transaction saves each step
//! (`Controller::memory_into`, `<method>_memory_into_ns`). Run it release, against a baseline
//! build in the same session:
//! `cargo run --release -p brace-control --example runtime_step_bench [-- BATCHES]`.

use brace_control::controllers::{make_controller, ControlInput, ControlOutput, Method};
use brace_control::runtime::{Runtime, RuntimeOptions};
use brace_control::scenario::Scenario;
use std::hint::black_box;
use std::time::Instant;

/// Steps per timed batch.
const BATCH: usize = 1000;

fn main() {
    let batches: usize = std::env::args().nth(1).map(|a| a.parse().expect("BATCHES: a count")).unwrap_or(41).clamp(1, 10_000);
    let scenario =
        Scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/scenarios/heavy-lift.toml")).expect("heavy-lift scenario");
    let mut fields = Vec::new();
    for method in [Method::Proposed, Method::Mke] {
        let mut rt = Runtime::new(&scenario.controller_setup(), RuntimeOptions::new(method)).expect("runtime");
        let q0 = rt.start_q().to_vec();
        // A smooth motion around the start, one state per millisecond, made outside the timing.
        let states: Vec<(Vec<f64>, Vec<f64>)> = (0..BATCH)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let w = |j: usize| 2.0 + j as f64;
                (
                    q0.iter().enumerate().map(|(j, q)| q + 0.02 * (w(j) * t).sin()).collect(),
                    (0..q0.len()).map(|j| 0.02 * w(j) * (w(j) * t).cos()).collect(),
                )
            })
            .collect();
        let mut k = 0usize;
        let mut step = |rt: &mut Runtime| {
            let (q, qd) = &states[k % BATCH];
            let time = k as f64 * 1e-3;
            let from = (k > 0).then_some(time - 1e-3);
            black_box(rt.step(from, time, black_box(q), qd, None).expect("step").tau[0]);
            k += 1;
        };
        for _ in 0..BATCH {
            step(&mut rt);
        }
        let mut per_step: Vec<f64> = (0..batches)
            .map(|_| {
                let start = Instant::now();
                for _ in 0..BATCH {
                    step(&mut rt);
                }
                start.elapsed().as_nanos() as f64 / BATCH as f64
            })
            .collect();
        per_step.sort_by(f64::total_cmp);
        fields.push(format!("\"{}_runtime_step_ns\": {:.1}", method.name().replace('-', "_"), per_step[per_step.len() / 2]));
    }
    // The extra work of a successful step: saving the memory of a controller that has one.
    for method in [Method::Proposed, Method::Mke] {
        let model = &scenario.controller_model;
        let mut controller = make_controller(method, model, scenario.params.clone()).expect("controller");
        let mut out = ControlOutput::new(model.nv());
        let reference = scenario.trajectory.sample(0.0);
        let qd = vec![0.01; model.nv()];
        for k in 0..3 {
            let input = ControlInput { time: k as f64 * 1e-3, q: &scenario.q0, qd: &qd, reference: &reference };
            controller.step(model, &input, &mut out).expect("controller step");
        }
        let mut saved = controller.memory();
        let mut per_call: Vec<f64> = (0..batches)
            .map(|_| {
                let start = Instant::now();
                for _ in 0..BATCH {
                    controller.memory_into(black_box(&mut saved));
                }
                start.elapsed().as_nanos() as f64 / BATCH as f64
            })
            .collect();
        per_call.sort_by(f64::total_cmp);
        fields.push(format!("\"{}_memory_into_ns\": {:.1}", method.name().replace('-', "_"), per_call[per_call.len() / 2]));
    }
    println!("{{{}}}", fields.join(", "));
}
