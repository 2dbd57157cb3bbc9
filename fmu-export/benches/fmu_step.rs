//! One control period through the FMU's C ABI (fmi2SetReal q, qd; fmi2GetReal tau; fmi2DoStep),
//! in process, against the runtime's own step (set_state, outputs, advance) in the same run.
//! `cargo bench -p brace-fmu-export --bench fmu_step` prints one JSON line per method.
//!
//! Four loops walk the same recorded states of a heavy-lift run side by side: the runtime, the
//! FMU loaded from the built .so (libloading), the same FMI 2.0 functions linked into this program
//! (the rlib), which tells the FMI layer's own cost from that of a separately linked library, and
//! the FMI 3.0 face linked the same way (fmi3SetFloat64 of the q and qd arrays, fmi3GetFloat64 of
//! the tau array, fmi3DoStep).
//! Every step of every loop is timed on its own, the loops take turns going first, and each
//! figure is the median over all steps of all rounds: a preemption (the machine is shared) hits a
//! few steps and not the median. The torques of the three loops must agree bit for bit.

#[path = "../tests/common/mod.rs"]
mod common;

use brace_control::controllers::Method;
use brace_control::runtime::{Runtime, RuntimeOptions};
use brace_control::simulation::simulate;
use common::{Fmi, Instance, Unpacked, OK};
use std::ffi::CString;
use std::time::Instant;

const STEPS: usize = 2000;
const ROUNDS: usize = 10;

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
        let states: Vec<Vec<f64>> =
            records.iter().map(|r| physical.iter().map(|&i| r.q[i]).chain(physical.iter().map(|&i| r.qd[i])).collect()).collect();
        let np = physical.len();
        let names = |p: &str| physical.iter().map(|&i| fmu.vr(&format!("{p}.{}", s.model.joints[i].name))).collect::<Vec<u32>>();
        let mut inputs = names("q");
        inputs.extend(names("qd"));
        let tau_vrs = names("tau");
        let dt = 1.0 / s.control_rate;
        let mut times: [Vec<f64>; 4] = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
        let mut sums = [0.0f64; 4];
        let table = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
        let vars3 = brace_fmu_package::fmi3::variables(table.variables());
        let vr3 = |name: &str| vars3.iter().find(|v| v.name == name).unwrap().vr;
        let (in3, tau3) = ([vr3("q"), vr3("qd")], [vr3("tau")]);
        let token = CString::new(fmu.contents.instantiation_token.clone()).unwrap();
        let resources = CString::new(format!("{}/", fmu.dir.path().join("resources").display())).unwrap();
        let callbacks = brace_fmu::ffi::CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let (guid, uri) = (CString::new(fmu.contents.guid.clone()).unwrap(), CString::new(fmu.resource_uri()).unwrap());
        for round in 0..ROUNDS {
            let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(method)).unwrap();
            let loaded = Instance::new(&fmi, &fmu, "bench");
            loaded.initialise(0.0);
            // SAFETY: valid strings and callbacks; arrays of the lengths passed below.
            let linked = unsafe { brace_fmu::fmi2Instantiate(c"linked".as_ptr(), 1, guid.as_ptr(), uri.as_ptr(), &callbacks, 0, 0) };
            assert!(!linked.is_null());
            brace_fmu::fmi2SetupExperiment(linked, 0, 0.0, 0.0, 0, 0.0);
            brace_fmu::fmi2EnterInitializationMode(linked);
            brace_fmu::fmi2ExitInitializationMode(linked);
            // SAFETY: valid strings; no callbacks.
            let linked3 = unsafe {
                brace_fmu::fmi3::fmi3InstantiateCoSimulation(
                    c"linked3".as_ptr(),
                    token.as_ptr(),
                    resources.as_ptr(),
                    false,
                    false,
                    false,
                    false,
                    std::ptr::null(),
                    0,
                    std::ptr::null_mut(),
                    None,
                    std::ptr::null(),
                )
            };
            assert!(!linked3.is_null());
            assert_eq!(brace_fmu::fmi3::fmi3EnterInitializationMode(linked3, false, 0.0, 0.0, false, 0.0), OK);
            assert_eq!(brace_fmu::fmi3::fmi3ExitInitializationMode(linked3), OK);
            let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
            let mut tau = vec![0.0; tau_vrs.len()];
            for (k, x) in states.iter().enumerate() {
                let time = k as f64 * dt;
                for j in 0..4 {
                    let which = (round + k + j) % 4;
                    let t0 = Instant::now();
                    let first = match which {
                        0 => {
                            rt.set_state(&x[..np], &x[np..]).unwrap();
                            let t = rt.outputs(time).unwrap().tau[0];
                            rt.advance(time, dt).unwrap();
                            t
                        }
                        1 => unsafe {
                            assert_eq!((fmi.set_real)(loaded.c, inputs.as_ptr(), inputs.len(), x.as_ptr()), OK);
                            assert_eq!((fmi.get_real)(loaded.c, tau_vrs.as_ptr(), tau_vrs.len(), tau.as_mut_ptr()), OK);
                            assert_eq!((fmi.do_step)(loaded.c, time, dt, 0), OK);
                            tau[0]
                        },
                        2 => unsafe {
                            assert_eq!(brace_fmu::fmi2SetReal(linked, inputs.as_ptr(), inputs.len(), x.as_ptr()), OK);
                            assert_eq!(brace_fmu::fmi2GetReal(linked, tau_vrs.as_ptr(), tau_vrs.len(), tau.as_mut_ptr()), OK);
                            assert_eq!(brace_fmu::fmi2DoStep(linked, time, dt, 0), OK);
                            tau[0]
                        },
                        _ => unsafe {
                            use brace_fmu::fmi3::*;
                            assert_eq!(fmi3SetFloat64(linked3, in3.as_ptr(), 2, x.as_ptr(), x.len()), OK);
                            assert_eq!(fmi3GetFloat64(linked3, tau3.as_ptr(), 1, tau.as_mut_ptr(), tau.len()), OK);
                            assert_eq!(fmi3DoStep(linked3, time, dt, true, &mut event, &mut terminate, &mut early, &mut last), OK);
                            tau[0]
                        },
                    };
                    times[which].push(t0.elapsed().as_nanos() as f64);
                    sums[which] += first;
                }
            }
            unsafe { brace_fmu::fmi2FreeInstance(linked) };
            unsafe { brace_fmu::fmi3::fmi3FreeInstance(linked3) };
        }
        assert!(sums.iter().all(|&x| x == sums[0]), "the loops computed different torques: {sums:?}");
        let [r, f, l, l3] = times.map(median);
        println!(
            "{{\"scenario\": \"{scenario}\", \"method\": \"{method}\", \"runtime_step_ns\": {r:.0}, \"fmu_step_ns\": {f:.0}, \"fmu_linked_step_ns\": {l:.0}, \"fmu3_linked_step_ns\": {l3:.0}, \"fmi_overhead\": {:.3}, \"fmi_overhead_linked\": {:.3}, \"fmi3_overhead_linked\": {:.3}, \"steps\": {}}}",
            f / r - 1.0,
            l / r - 1.0,
            l3 / r - 1.0,
            ROUNDS * STEPS
        );
    }
}
