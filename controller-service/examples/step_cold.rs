//! Why the controller step the service runs, one per state at 1 kHz, costs about twice the step
//! timed back to back: the step (`Engine::accept` on the states of a closed-loop heavy-lift run,
//! `proposed-descent`) timed under five conditions, in rounds, each round running every condition
//! for an equal share of the states, so that machine drift hits all alike:
//! - `back-to-back`: one step after the other;
//! - `sleep`: one per period (1 ms), the thread asleep in between, as the service's thread waits
//!   for the next state;
//! - `spin`: one per period, the thread spinning in between (the CPU never idles);
//! - `evicted`: back to back, 4 MiB written between steps (data caches evicted, CPU never idles);
//! - `sleep+code-warm`: asleep, then the same step on a second engine just before the timed one
//!   (code, branch predictors and the shared model warm, this engine's data cold).
//!
//! Reading: `sleep` far above `back-to-back` while `sleep+code-warm` is close to it means the
//! paced cost comes from the CPU idling between states with the code going cold (on a virtual
//! machine the idle vCPU halts), not from the step's own work.
//!
//! `cargo run --release -p brace-service --example step_cold [-- ROUNDS]` (default 3)
use brace_control::controllers::Method;
use brace_control::plant::Plant;
use brace_control::runtime::RuntimeOptions;
use brace_control::scenario::Scenario;
use brace_service::codec::JointState;
use brace_service::engine::Engine;
use nalgebra::DVector;
use std::hint::black_box;
use std::time::{Duration, Instant};

const CONDITIONS: [&str; 5] = ["back-to-back", "sleep", "spin", "evicted", "sleep+code-warm"];

fn main() -> Result<(), String> {
    let rounds: usize = match std::env::args().nth(1) {
        Some(a) => a.parse().map_err(|e| format!("ROUNDS {a:?}: {e}"))?,
        None => 3,
    };
    if !(1..=100).contains(&rounds) {
        return Err(format!("ROUNDS {rounds}: expected 1..=100"));
    }
    let scenario =
        Scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/scenarios/heavy-lift.toml")).map_err(|e| e.to_string())?;
    let s = &scenario;
    let model = &s.model;
    let n = model.nv();
    let physical: Vec<usize> = (0..n).filter(|&i| !model.joints[i].is_virtual).collect();
    let names: Vec<String> = physical.iter().map(|&i| model.joints[i].name.clone()).collect();
    let options = || RuntimeOptions::new(Method::ProposedDescent);
    let setup = s.controller_setup();

    // The states of a closed loop with the built-in plant, 1 ms apart.
    let dt = 1e-3;
    let count = (s.duration / dt).floor() as usize;
    let mut plant =
        Plant::new(&s.plant_model, &s.q0, &vec![0.0; n], s.plant_wrench, s.integrator, s.plant_rate).map_err(|e| e.to_string())?;
    let mut engine = Engine::new(&setup, options())?;
    let mut tau = DVector::zeros(n);
    let mut states = Vec::with_capacity(count);
    for k in 0..count {
        let state = JointState {
            stamp_ns: k as i64 * 1_000_000,
            seq: k as u64,
            name: names.clone(),
            position: physical.iter().map(|&i| plant.q[i]).collect(),
            velocity: physical.iter().map(|&i| plant.qd[i]).collect(),
            wrench: None,
        };
        let effort = &engine.accept(&state, false).map_err(|e| e.to_string())?.outputs.tau;
        for (c, &i) in physical.iter().enumerate() {
            tau[i] = effort[c];
        }
        plant.advance(&s.plant_model, &tau, dt).map_err(|e| e.to_string())?;
        states.push(state);
    }

    let per_share = states.len() / (rounds * CONDITIONS.len());
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(rounds * per_share); CONDITIONS.len()];
    let mut evict = vec![0u8; 4 << 20];
    let mut engine = Engine::new(&setup, options())?;
    let mut warm = Engine::new(&setup, options())?;
    let mut k = 0;
    for _ in 0..rounds {
        for (c, time) in times.iter_mut().enumerate() {
            let start = Instant::now();
            for j in 0..per_share {
                let at = start + Duration::from_micros(1000 * (j as u64 + 1));
                match c {
                    1 | 4 => std::thread::sleep(at.saturating_duration_since(Instant::now())),
                    2 => {
                        while Instant::now() < at {
                            std::hint::spin_loop();
                        }
                    }
                    3 => {
                        for b in evict.iter_mut().step_by(64) {
                            *b = b.wrapping_add(1);
                        }
                        black_box(&evict);
                    }
                    _ => {}
                }
                if c == 4 {
                    let _ = black_box(warm.accept(&states[k], false));
                }
                let t = Instant::now();
                black_box(engine.accept(&states[k], false).map_err(|e| e.to_string())?);
                time.push(t.elapsed().as_secs_f64() * 1e6);
                k += 1;
            }
        }
    }
    println!("controller step (Engine::accept), heavy-lift proposed-descent, {rounds} rounds of {per_share} steps per condition, us:");
    for (name, t) in CONDITIONS.iter().zip(&mut times) {
        t.sort_by(f64::total_cmp);
        let q = |p: f64| t[((p * (t.len() - 1) as f64).round() as usize).min(t.len() - 1)];
        println!("{name:>16}: median {:6.2}  p90 {:6.2}  p99 {:6.2}  (n {})", q(0.5), q(0.9), q(0.99), t.len());
    }
    Ok(())
}
