//! One control period through the FMU's C ABI (fmi2SetReal q, qd; fmi2GetReal tau; fmi2DoStep),
//! in process, against the runtime's own step (set_state, outputs, advance) in the same run,
//! interleaved round by round. `cargo bench -p brace-fmu-export --bench fmu_step` prints the
//! medians and the ratio per method.

#[path = "../tests/common/mod.rs"]
mod common;

use brace_control::controllers::Method;
use brace_control::runtime::{Runtime, RuntimeOptions};
use brace_control::simulation::simulate;
use common::{Fmi, Instance, Unpacked, OK};
use std::time::Instant;

const STEPS: usize = 2000;
const ROUNDS: usize = 21;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let fmi = Fmi::load();
    let scenario = std::env::var("BRACE_BENCH_SCENARIO").unwrap_or_else(|_| "heavy-lift".into());
    for method in [Method::Proposed, Method::Mke] {
        let fmu = Unpacked::new(&scenario, method);
        let s = &fmu.contents.scenario;
        let mut short = s.clone();
        short.duration = STEPS as f64 / s.control_rate;
        short.record_rate = s.control_rate;
        let records = simulate(&short, method, |_| {}).unwrap().records;
        let physical: Vec<usize> = (0..s.model.nv()).filter(|&i| !s.model.joints[i].is_virtual).collect();
        let states: Vec<(Vec<f64>, Vec<f64>)> =
            records.iter().map(|r| (physical.iter().map(|&i| r.q[i]).collect(), physical.iter().map(|&i| r.qd[i]).collect())).collect();
        let names = |p: &str| physical.iter().map(|&i| fmu.vr(&format!("{p}.{}", s.model.joints[i].name))).collect::<Vec<u32>>();
        let mut inputs = names("q");
        inputs.extend(names("qd"));
        let tau_vrs = names("tau");
        let dt = 1.0 / s.control_rate;
        let (mut runtime_ns, mut fmu_ns) = (Vec::new(), Vec::new());
        let mut check = 0.0;
        for round in 0..ROUNDS {
            let run_runtime = |check: &mut f64| {
                let mut rt = Runtime::new(s, RuntimeOptions::new(method)).unwrap();
                let t0 = Instant::now();
                for (k, (q, qd)) in states.iter().enumerate() {
                    let time = k as f64 * dt;
                    rt.set_state(q, qd).unwrap();
                    *check += rt.outputs(time).unwrap().tau[0];
                    rt.advance(time, dt).unwrap();
                }
                t0.elapsed().as_nanos() as f64 / STEPS as f64
            };
            let run_fmu = |check: &mut f64| {
                let inst = Instance::new(&fmi, &fmu, "bench");
                inst.initialise(0.0);
                let mut x = vec![0.0; inputs.len()];
                let mut tau = vec![0.0; tau_vrs.len()];
                let t0 = Instant::now();
                for (k, (q, qd)) in states.iter().enumerate() {
                    x[..q.len()].copy_from_slice(q);
                    x[q.len()..].copy_from_slice(qd);
                    // SAFETY: arrays of the lengths passed, a live instance.
                    unsafe {
                        assert_eq!((fmi.set_real)(inst.c, inputs.as_ptr(), inputs.len(), x.as_ptr()), OK);
                        assert_eq!((fmi.get_real)(inst.c, tau_vrs.as_ptr(), tau_vrs.len(), tau.as_mut_ptr()), OK);
                        assert_eq!((fmi.do_step)(inst.c, k as f64 * dt, dt, 0), OK);
                    }
                    *check -= tau[0];
                }
                t0.elapsed().as_nanos() as f64 / STEPS as f64
            };
            // Alternate which goes first, so drift in machine load falls on both.
            if round % 2 == 0 {
                runtime_ns.push(run_runtime(&mut check));
                fmu_ns.push(run_fmu(&mut check));
            } else {
                fmu_ns.push(run_fmu(&mut check));
                runtime_ns.push(run_runtime(&mut check));
            }
        }
        assert!(check.abs() < 1e-6 * ROUNDS as f64 * STEPS as f64, "the two loops computed different torques");
        let (r, f) = (median(runtime_ns), median(fmu_ns));
        println!(
            "{{\"scenario\": \"{scenario}\", \"method\": \"{method}\", \"runtime_step_ns\": {r:.0}, \"fmu_step_ns\": {f:.0}, \"fmi_overhead\": {:.3}, \"rounds\": {ROUNDS}, \"steps_per_round\": {STEPS}}}",
            f / r - 1.0
        );
    }
}
