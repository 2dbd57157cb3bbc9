//! The FMU's per-step path (fmi2SetReal, fmi2GetReal, fmi2DoStep) allocates nothing: the
//! exported functions called in process through the rlib, under a counting allocator.

mod common;

use brace_control::controllers::Method;
use std::ffi::CString;

#[global_allocator]
static GLOBAL: brace_testkit::Counting = brace_testkit::Counting;

#[test]
fn fmu_step_allocates_nothing() {
    for (scenario, method) in [("heavy-lift", Method::Proposed), ("blasting-b", Method::ProposedDescent), ("blasting-b", Method::MkeDamped)]
    {
        let fmu = common::Unpacked::new(scenario, method);
        let s = &fmu.contents.scenario;
        let physical: Vec<usize> = (0..s.model.nv()).filter(|&i| !s.model.joints[i].is_virtual).collect();
        let names = |p: &str| physical.iter().map(|&i| fmu.vr(&format!("{p}.{}", s.model.joints[i].name))).collect::<Vec<u32>>();
        let mut inputs = names("q");
        inputs.extend(names("qd"));
        let mut outputs = names("tau");
        outputs.push(fmu.vr("h"));
        let callbacks = brace_fmu::ffi::CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let (name, guid, uri) =
            (CString::new("a").unwrap(), CString::new(fmu.contents.guid.clone()).unwrap(), CString::new(fmu.resource_uri()).unwrap());
        unsafe {
            let c = brace_fmu::fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), uri.as_ptr(), &callbacks, 0, 0);
            assert!(!c.is_null());
            assert_eq!(brace_fmu::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
            assert_eq!(brace_fmu::fmi2EnterInitializationMode(c), 0);
            assert_eq!(brace_fmu::fmi2ExitInitializationMode(c), 0);
            let mut x: Vec<f64> = physical.iter().map(|&i| s.q0[i]).collect();
            x.extend(physical.iter().map(|_| 0.01));
            let mut out = vec![0.0; outputs.len()];
            let dt = 1.0 / s.control_rate;
            let step = |k: usize, x: &mut Vec<f64>, out: &mut Vec<f64>| {
                x[0] += 1e-5;
                assert_eq!(brace_fmu::fmi2SetReal(c, inputs.as_ptr(), inputs.len(), x.as_ptr()), 0);
                assert_eq!(brace_fmu::fmi2GetReal(c, outputs.as_ptr(), outputs.len(), out.as_mut_ptr()), 0);
                assert_eq!(brace_fmu::fmi2DoStep(c, k as f64 * dt, dt, 0), 0);
            };
            step(0, &mut x, &mut out);
            let before = brace_testkit::allocations();
            for k in 1..20 {
                step(k, &mut x, &mut out);
            }
            let count = brace_testkit::allocations() - before;
            assert_eq!(count, 0, "{scenario} {method}: the FMU step allocated {count} times");
            assert!(out.iter().all(|v| v.is_finite()));
            brace_fmu::fmi2FreeInstance(c);
        }
    }
}
