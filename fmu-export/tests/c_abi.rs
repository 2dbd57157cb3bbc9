//! The built FMU library through its C ABI (libloading): the closed loop against `brace simulate`,
//! state save/restore, reset, independent instances, direct feedthrough, variable steps, the
//! exported symbols, and every bad input of docs/fmu.md, "Bad input and failures".

mod common;

use brace_control::controllers::Method;
use brace_control::plant::Plant;
use brace_control::scenario::Scenario;
use brace_control::simulation::{simulate_with, Record};
use common::*;
use nalgebra::DVector;
use std::ffi::{c_int, CString};

/// The case studies, and the heavy lift on real actuators (its FMU carries the actuator facts as
/// parameter start values; the plant clamps and sticks as `brace simulate`'s does).
const SCENARIOS: [&str; 4] = ["heavy-lift", "blasting-a", "blasting-b", "heavy-lift-real"];

/// The value references of q.*, qd.* and tau.* of the physical joints.
struct Io {
    inputs: Vec<u32>,
    tau: Vec<u32>,
    physical: Vec<usize>,
}

fn io(fmu: &Unpacked) -> Io {
    let s = &fmu.contents.scenario;
    let physical: Vec<usize> = (0..s.model.nv()).filter(|&i| !s.model.joints[i].is_virtual).collect();
    let names = |p: &str| physical.iter().map(|&i| fmu.vr(&format!("{p}.{}", s.model.joints[i].name))).collect::<Vec<_>>();
    let mut inputs = names("q");
    inputs.extend(names("qd"));
    Io { inputs, tau: names("tau"), physical }
}

/// Closes the loop: built-in plant <- tau (FMU) <- q, qd (plant), `steps` control steps from `start`.
/// The plant knows nothing of the virtual joints (it holds them at the start; their links are
/// massless), as an external plant would not.
fn fmu_loop(inst: &Instance, io: &Io, s: &Scenario, start: f64, steps: usize) -> Vec<Vec<f64>> {
    let n = s.model.nv();
    let zeros = vec![0.0; n];
    let mut plant = Plant::new(&s.plant_model, &s.q0, &zeros, s.plant_wrench, s.integrator, s.plant_rate)
        .unwrap()
        .with_actuation(s.plant_actuation)
        .unwrap();
    let dt = 1.0 / s.control_rate;
    let mut tau = DVector::zeros(n);
    let mut rows = Vec::with_capacity(steps);
    for k in 0..steps {
        let mut x: Vec<f64> = io.physical.iter().map(|&i| plant.q[i]).collect();
        x.extend(io.physical.iter().map(|&i| plant.qd[i]));
        assert_eq!(inst.set_real(&io.inputs, &x), OK);
        let (status, out) = inst.get_real(&io.tau);
        assert_eq!(status, OK, "{:?}", inst.take_log());
        for (j, &i) in io.physical.iter().enumerate() {
            tau[i] = out[j];
        }
        plant.advance(&s.plant_model, &tau, dt).unwrap();
        assert_eq!(inst.do_step(start + k as f64 * dt, dt), OK, "{:?}", inst.take_log());
        rows.push(out);
    }
    rows
}

/// `brace simulate`'s every recorded row (the returned records are decimated for plots).
fn every_row(s: &Scenario, method: Method) -> Vec<Record> {
    let mut records: Vec<Record> = Vec::new();
    simulate_with(
        s,
        method,
        |_| {},
        |r: &Record| {
            records.push(r.clone());
            Ok::<(), std::convert::Infallible>(())
        },
    )
    .unwrap();
    records
}

fn reproduces_simulate(duration: Option<f64>) {
    let fmi = Fmi::load();
    for name in SCENARIOS {
        for method in Method::ALL {
            let fmu = Unpacked::new(name, method);
            let io = io(&fmu);
            let mut s = fmu.contents.scenario.clone();
            s.duration = duration.unwrap_or(s.duration);
            s.record_rate = s.control_rate;
            let records = every_row(&s, method);
            let inst = Instance::new(&fmi, &fmu, "loop");
            inst.initialise(0.0);
            let rows = fmu_loop(&inst, &io, &s, 0.0, records.len());
            let mut worst: f64 = 0.0;
            assert_eq!(records.len(), (s.duration * s.control_rate).round() as usize);
            for (k, (record, row)) in records.iter().zip(&rows).enumerate() {
                for (j, &i) in io.physical.iter().enumerate() {
                    let e = (record.outputs.tau[j] - row[j]).abs();
                    assert!(e <= 1e-9, "{name} {method} step {k} joint {i}: simulate {} FMU {}", record.outputs.tau[j], row[j]);
                    worst = worst.max(e);
                }
            }
            eprintln!("{name} {method}: {} steps, largest |tau_FMU - tau_simulate| = {worst:e}", rows.len());
        }
    }
}

#[test]
fn closed_loop_reproduces_simulate_short() {
    reproduces_simulate(Some(0.2));
}

#[test]
#[cfg_attr(debug_assertions, ignore = "whole runs are slow in debug; scripts/test.sh runs it with --release")]
fn closed_loop_reproduces_simulate_whole_runs() {
    reproduces_simulate(None);
}

/// `qd_virtual.*` is the runtime's virtual-joint velocity: in the closed loop the FMU gives, at
/// every step, the `qd_<virtual>` (and `q_<virtual>`) that `brace simulate` records, and that is
/// not the backward difference of `q_virtual` (the difference lags by O(h qdd)).
#[test]
fn qd_virtual_outputs_are_simulates_virtual_velocities() {
    let fmi = Fmi::load();
    let method = Method::Proposed;
    let fmu = Unpacked::new("blasting-b", method);
    let io = io(&fmu);
    let mut s = fmu.contents.scenario.clone();
    s.duration = 0.3;
    s.record_rate = s.control_rate;
    let records = every_row(&s, method);
    let virtual_index: Vec<usize> = (0..s.model.nv()).filter(|&i| s.model.joints[i].is_virtual).collect();
    assert!(!virtual_index.is_empty());
    let q_vr: Vec<u32> = virtual_index.iter().map(|&i| fmu.vr(&format!("q_virtual.{}", s.model.joints[i].name))).collect();
    let qd_vr: Vec<u32> = virtual_index.iter().map(|&i| fmu.vr(&format!("qd_virtual.{}", s.model.joints[i].name))).collect();
    let inst = Instance::new(&fmi, &fmu, "qd_virtual");
    inst.initialise(0.0);
    let n = s.model.nv();
    let mut plant = Plant::new(&s.plant_model, &s.q0, &vec![0.0; n], s.plant_wrench, s.integrator, s.plant_rate).unwrap();
    let dt = 1.0 / s.control_rate;
    let mut tau = DVector::zeros(n);
    let (mut worst, mut largest_gap, mut largest_velocity) = (0.0f64, 0.0f64, 0.0f64);
    let mut previous_q: Option<Vec<f64>> = None;
    for (k, record) in records.iter().enumerate() {
        let mut x: Vec<f64> = io.physical.iter().map(|&i| plant.q[i]).collect();
        x.extend(io.physical.iter().map(|&i| plant.qd[i]));
        assert_eq!(inst.set_real(&io.inputs, &x), OK);
        let (status, out) = inst.get_real(&io.tau);
        assert_eq!(status, OK, "{:?}", inst.take_log());
        let (_, qv) = inst.get_real(&q_vr);
        let (status, qdv) = inst.get_real(&qd_vr);
        assert_eq!(status, OK);
        for (v, &i) in virtual_index.iter().enumerate() {
            let e = (qdv[v] - record.qd[i]).abs().max((qv[v] - record.q[i]).abs());
            assert!(
                e <= 1e-12,
                "step {k} virtual joint {i}: FMU (q {}, qd {}) simulate (q {}, qd {})",
                qv[v],
                qdv[v],
                record.q[i],
                record.qd[i]
            );
            worst = worst.max(e);
            if let Some(p) = &previous_q {
                largest_gap = largest_gap.max((qdv[v] - (qv[v] - p[v]) / dt).abs());
            }
            largest_velocity = largest_velocity.max(qdv[v].abs());
        }
        previous_q = Some(qv);
        for (j, &i) in io.physical.iter().enumerate() {
            tau[i] = out[j];
        }
        plant.advance(&s.plant_model, &tau, dt).unwrap();
        assert_eq!(inst.do_step(k as f64 * dt, dt), OK, "{:?}", inst.take_log());
    }
    eprintln!("qd_virtual vs simulate: largest difference {worst:e}; |qd_virtual| up to {largest_velocity:e} rad/s, backward difference off by up to {largest_gap:e}");
    assert!(largest_velocity > 1e-3, "the virtual joints move");
    assert!(largest_gap > 1e-6, "qd_virtual is not the backward difference of q_virtual");
}

#[test]
fn communication_points_are_checked_against_the_previous_point_not_relative_to_t() {
    // startTime = 1.7e9 s: a master's `t += h` passes for 3000 steps (ulp(1.7e9) = 2.4e-7 s, so
    // its t drifts from start + k h), while a repeated step, a step 0.5 s off and one 1e-4 s
    // off are refused (a tolerance of 1e-9 |t| was 1.7 s).
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Mke);
    let io = io(&fmu);
    let s = &fmu.contents.scenario;
    let inst = Instance::new(&fmi, &fmu, "t");
    let start = 1.7e9;
    inst.initialise(start);
    let dt = 1.0 / s.control_rate;
    let x: Vec<f64> = io.physical.iter().map(|&i| s.q0[i]).chain(io.physical.iter().map(|_| 0.0)).collect();
    let mut t = start;
    for k in 0..3000 {
        assert_eq!(inst.set_real(&io.inputs, &x), OK);
        assert_eq!(inst.do_step(t, dt), OK, "step {k} at t = {t}: {:?}", inst.take_log());
        t += dt;
    }
    assert!((t - (start + 3000.0 * dt)).abs() > 1e-7, "the master's sum drifted (else the test proves nothing)");
    for bad in [t - dt, t + 0.5, t - 0.5, t + 1e-4] {
        assert_eq!(inst.do_step(bad, dt), ERROR, "t = {bad}");
        error_logged(&inst, ERROR, "expected");
    }
    assert_eq!(inst.do_step(t, dt), OK, "{:?}", inst.take_log());
}

#[test]
fn start_time_offsets_the_clock_only() {
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::ProposedDescent);
    let io = io(&fmu);
    let s = &fmu.contents.scenario;
    let a = Instance::new(&fmi, &fmu, "a");
    a.initialise(0.0);
    let b = Instance::new(&fmi, &fmu, "b");
    b.initialise(100.0);
    let ra = fmu_loop(&a, &io, s, 0.0, 100);
    let rb = fmu_loop(&b, &io, s, 100.0, 100);
    // The trajectory is sampled at t - startTime.
    for (x, y) in ra.iter().zip(&rb) {
        for (p, q) in x.iter().zip(y) {
            assert!((p - q).abs() < 1e-9, "{p} vs {q}");
        }
    }
}

#[test]
fn state_save_restore_serialize_and_reset_continue_identically() {
    let fmi = Fmi::load();
    for name in ["heavy-lift", "blasting-b"] {
        let fmu = Unpacked::new(name, Method::Proposed);
        let io = io(&fmu);
        let s = &fmu.contents.scenario;
        let inst = Instance::new(&fmi, &fmu, "state");
        inst.initialise(0.0);
        let dt = 1.0 / s.control_rate;
        // Open loop from recorded states so the continuation does not depend on a plant.
        let state_at = |k: usize| -> Vec<f64> {
            let mut x: Vec<f64> = io.physical.iter().map(|&i| s.q0[i] + 1e-4 * k as f64).collect();
            x.extend(io.physical.iter().map(|_| 0.01));
            x
        };
        let run = |from: usize, to: usize| -> Vec<Vec<f64>> {
            (from..to)
                .map(|k| {
                    assert_eq!(inst.set_real(&io.inputs, &state_at(k)), OK);
                    let (st, out) = inst.get_real(&io.tau);
                    assert_eq!(st, OK);
                    assert_eq!(inst.do_step(k as f64 * dt, dt), OK);
                    out
                })
                .collect()
        };
        let first = run(0, 40);
        let saved = inst.get_state();
        let bytes = inst.serialize(saved);
        let after = run(40, 70);
        assert_eq!(inst.set_state(saved), OK);
        assert_eq!(run(40, 70), after, "{name}: fmi2SetFMUstate continuation differs");
        let (status, restored) = inst.deserialize(&bytes);
        assert_eq!(status, OK);
        assert_eq!(inst.set_state(restored), OK);
        assert_eq!(run(40, 70), after, "{name}: deserialized state continuation differs");
        // Into a second instance of the same FMU.
        let other = Instance::new(&fmi, &fmu, "other");
        let (status, there) = other.deserialize(&bytes);
        assert_eq!(status, OK);
        assert_eq!(other.set_state(there), OK);
        assert_eq!(other.free_state(there), OK);
        assert_eq!(inst.free_state(saved), OK);
        assert_eq!(inst.free_state(restored), OK);
        // fmi2Reset: a bit-identical second run.
        unsafe { assert_eq!((fmi.reset)(inst.c), OK) };
        inst.initialise(0.0);
        assert_eq!(run(0, 40), first, "{name}: fmi2Reset run differs");
    }
}

#[test]
fn two_interleaved_instances_equal_two_alone() {
    let fmi = Fmi::load();
    let fa = Unpacked::new("heavy-lift", Method::ProposedDescent);
    let fb = Unpacked::new("blasting-b", Method::Proposed);
    let (ia, ib) = (io(&fa), io(&fb));
    let alone = |fmu: &Unpacked, io: &Io| {
        let inst = Instance::new(&fmi, fmu, "alone");
        inst.initialise(0.0);
        fmu_loop(&inst, io, &fmu.contents.scenario, 0.0, 60)
    };
    let (ra, rb) = (alone(&fa, &ia), alone(&fb, &ib));
    // Interleaved: both open, stepped alternately on the same recorded loops.
    let a = Instance::new(&fmi, &fa, "a");
    let b = Instance::new(&fmi, &fb, "b");
    a.initialise(0.0);
    b.initialise(0.0);
    let (sa, sb) = (&fa.contents.scenario, &fb.contents.scenario);
    let mut pa = Plant::new(&sa.plant_model, &sa.q0, &vec![0.0; sa.model.nv()], sa.plant_wrench, sa.integrator, sa.plant_rate).unwrap();
    let mut pb = Plant::new(&sb.plant_model, &sb.q0, &vec![0.0; sb.model.nv()], sb.plant_wrench, sb.integrator, sb.plant_rate).unwrap();
    let step = |inst: &Instance, io: &Io, s: &Scenario, plant: &mut Plant, k: usize| -> Vec<f64> {
        let n = s.model.nv();
        let mut x: Vec<f64> = io.physical.iter().map(|&i| plant.q[i]).collect();
        x.extend(io.physical.iter().map(|&i| plant.qd[i]));
        assert_eq!(inst.set_real(&io.inputs, &x), OK);
        let (_, out) = inst.get_real(&io.tau);
        let mut tau = DVector::zeros(n);
        for (j, &i) in io.physical.iter().enumerate() {
            tau[i] = out[j];
        }
        let dt = 1.0 / s.control_rate;
        plant.advance(&s.plant_model, &tau, dt).unwrap();
        assert_eq!(inst.do_step(k as f64 * dt, dt), OK);
        out
    };
    for k in 0..60 {
        assert_eq!(step(&a, &ia, sa, &mut pa, k), ra[k], "instance a at step {k}");
        assert_eq!(step(&b, &ib, sb, &mut pb, k), rb[k], "instance b at step {k}");
    }
}

#[test]
fn direct_feedthrough_and_outputs_held_after_do_step() {
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "feedthrough");
    inst.initialise(0.0);
    let s = &fmu.contents.scenario;
    let mut x: Vec<f64> = io.physical.iter().map(|&i| s.q0[i]).collect();
    x.extend(io.physical.iter().map(|_| 0.0));
    assert_eq!(inst.set_real(&io.inputs, &x), OK);
    let (_, before) = inst.get_real(&io.tau);
    // Same inputs read twice: same answer (nothing advanced).
    assert_eq!(inst.get_real(&io.tau).1, before);
    assert_eq!(inst.do_step(0.0, 1e-3), OK);
    // After doStep: the last values until an input is set.
    assert_eq!(inst.get_real(&io.tau).1, before);
    x[0] += 0.05;
    assert_eq!(inst.set_real(&io.inputs, &x), OK);
    let (_, moved) = inst.get_real(&io.tau);
    assert_ne!(moved, before, "an input change did not reach the outputs at once");
    // Zero delay: the answer equals a fresh instance's answer to the same inputs at the same time.
    let fresh = Instance::new(&fmi, &fmu, "fresh");
    fresh.initialise(0.0);
    let mut first: Vec<f64> = io.physical.iter().map(|&i| s.q0[i]).collect();
    first.extend(io.physical.iter().map(|_| 0.0));
    assert_eq!(fresh.set_real(&io.inputs, &first), OK);
    assert_eq!(fresh.get_real(&io.tau).1, before);
}

#[test]
fn variable_communication_steps_are_accepted_and_time_checked() {
    let fmi = Fmi::load();
    let fmu = Unpacked::new("blasting-b", Method::Proposed);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "variable");
    inst.initialise(0.0);
    let s = &fmu.contents.scenario;
    let mut x: Vec<f64> = io.physical.iter().map(|&i| s.q0[i]).collect();
    x.extend(io.physical.iter().map(|_| 0.0));
    let mut t = 0.0;
    let q_virtual = fmu.vr(&format!("q_virtual.{}", s.model.joints.iter().find(|j| j.is_virtual).unwrap().name));
    for (k, h) in [1e-3, 2e-3, 5e-4, 1e-3, 3e-3].into_iter().enumerate() {
        assert_eq!(inst.set_real(&io.inputs, &x), OK);
        let (st, tau) = inst.get_real(&io.tau);
        assert_eq!(st, OK);
        assert!(tau.iter().all(|v| v.is_finite()));
        assert_eq!(inst.do_step(t, h), OK, "step {k} h = {h}: {:?}", inst.take_log());
        t += h;
    }
    let mut last = f64::NAN;
    unsafe { assert_eq!((fmi.get_real_status)(inst.c, 2, &mut last), OK) };
    assert!((last - t).abs() < 1e-15, "{last} vs {t}");
    assert!(inst.get_real(&[q_virtual]).1[0].is_finite());
}

#[test]
fn every_fmi2_symbol_is_exported() {
    let out = std::process::Command::new("nm").args(["-D", "--defined-only"]).arg(library_path()).output().expect("nm (binutils) runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let defined: Vec<&str> =
        text.lines().filter_map(|l| l.split_whitespace().collect::<Vec<_>>().get(2..).and_then(|w| (w.len() == 1).then(|| w[0]))).collect();
    for name in brace_fmu::EXPORTED {
        assert!(text.lines().any(|l| l.ends_with(&format!(" T {name}"))), "{name} is not exported: {defined:?}");
    }
    let fmi2: Vec<&&str> = defined.iter().filter(|n| n.starts_with("fmi2")).collect();
    assert_eq!(fmi2.len(), brace_fmu::EXPORTED.len(), "{fmi2:?}");
    assert_eq!(brace_fmu::EXPORTED.len(), 34, "FMI 2.0 common + Co-Simulation functions");
    let fmi = Fmi::load();
    unsafe {
        assert_eq!(std::ffi::CStr::from_ptr((fmi.get_version)()).to_str().unwrap(), "2.0");
        assert_eq!(std::ffi::CStr::from_ptr((fmi.get_types_platform)()).to_str().unwrap(), "default");
    }
}

// ------------------------------------------------------------------------------------------
// Section 4: bad input. Each: an error status, a message naming what is wrong, the instance
// usable afterwards where the standard allows, and the test process alive.

fn error_logged(inst: &Instance, status: c_int, what: &str) {
    let m = inst.last_message(status);
    assert!(m.contains(what), "expected a message naming '{what}', got '{m}' (all: {:?})", inst.log.lock().unwrap());
}

#[test]
fn bad_instantiation_returns_null_with_a_message() {
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let guid = fmu.contents.guid.clone();
    let uri = fmu.resource_uri();
    let check = |guid: &str, uri: &str, ty: c_int, what: &str| match instantiate(&fmi, "bad", guid, uri, ty) {
        Ok(_) => panic!("instantiate accepted a bad call ({what})"),
        Err(log) => assert!(log.iter().any(|(s, _, m)| *s == ERROR && m.contains(what)), "no message naming '{what}': {log:?}"),
    };
    check("{00000000-0000-0000-0000-000000000000}", &uri, 1, "does not match");
    check(&guid, &uri, 0, "Co-Simulation");
    check(&guid, "http://example.invalid/resources", 1, "not a file: URI");
    check(&guid, "file:///nonexistent/brace/resources", 1, "brace-fmu.toml");
    check(&guid, &format!("{uri}%zz"), 1, "%-escape");
    // Corrupt resources: the scenario no longer parses; a changed URDF changes the GUID.
    let dir = fmu.dir.path().join("resources");
    let scenario = std::fs::read(dir.join("scenario.toml")).unwrap();
    std::fs::write(dir.join("scenario.toml"), b"name = [").unwrap();
    check(&guid, &uri, 1, "scenario.toml");
    std::fs::write(dir.join("scenario.toml"), &scenario).unwrap();
    let urdf = std::fs::read_to_string(dir.join("robot.urdf")).unwrap();
    std::fs::write(dir.join("robot.urdf"), urdf.replacen("effort=\"", "effort=\"1", 1)).unwrap();
    check(&guid, &uri, 1, "does not match");
    std::fs::write(dir.join("robot.urdf"), &urdf).unwrap();
    // A path with a space, percent-encoded, works.
    let spaced = brace_testkit::TempDir::new("fmu spaced");
    brace_fmu_package::write_unpacked(&fmu.contents, spaced.path()).unwrap();
    let spaced_uri = file_uri(&spaced.path().join("resources"));
    assert!(spaced_uri.contains("%20"));
    assert!(instantiate(&fmi, "spaced", &guid, &spaced_uri, 1).is_ok());
    // Null arguments.
    unsafe {
        let log = Box::new(std::sync::Mutex::new(Vec::new()));
        let cb = callbacks(&log);
        let g = CString::new(guid.clone()).unwrap();
        let u = CString::new(uri.clone()).unwrap();
        assert!((fmi.instantiate)(std::ptr::null(), 1, g.as_ptr(), u.as_ptr(), &*cb, 0, 1).is_null());
        assert!((fmi.instantiate)(c"x".as_ptr(), 1, std::ptr::null(), u.as_ptr(), &*cb, 0, 1).is_null());
        assert!((fmi.instantiate)(c"x".as_ptr(), 1, g.as_ptr(), std::ptr::null(), &*cb, 0, 1).is_null());
        assert!((fmi.instantiate)(c"x".as_ptr(), 1, g.as_ptr(), u.as_ptr(), std::ptr::null(), 0, 1).is_null());
        assert!(log.lock().unwrap().iter().any(|(_, _, m)| m.contains("fmuGUID is null")));
        // Functions on a null component.
        assert_eq!((fmi.do_step)(std::ptr::null_mut(), 0.0, 1e-3, 0), ERROR);
        assert_eq!((fmi.get_real)(std::ptr::null_mut(), std::ptr::null(), 0, std::ptr::null_mut()), ERROR);
        (fmi.free_instance)(std::ptr::null_mut());
    }
}

#[test]
fn bad_values_are_refused_and_the_instance_goes_on() {
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let io = io(&fmu);
    let s = &fmu.contents.scenario;
    let inst = Instance::new(&fmi, &fmu, "bad-values");
    let reference = Instance::new(&fmi, &fmu, "reference");
    // Parameters before initialisation: out of range, NaN, wrong type, fixed ones are accepted.
    let kp = fmu.vr("kp.x");
    assert_eq!(inst.set_real(&[kp], &[-5.0]), ERROR);
    error_logged(&inst, ERROR, "kp.x");
    assert_eq!(inst.set_real(&[kp], &[f64::NAN]), ERROR);
    error_logged(&inst, ERROR, "kp.x");
    let method = fmu.vr("method");
    assert_eq!(inst.set_integer(&[method], &[9]), ERROR);
    error_logged(&inst, ERROR, "method");
    assert_eq!(inst.set_real(&[method], &[1.0]), ERROR);
    error_logged(&inst, ERROR, "not of type Real");
    let flag = fmu.vr("use_measured_wrench");
    assert_eq!(inst.set_real(&[flag], &[1.0]), ERROR);
    assert_eq!(inst.set_boolean(&[flag], &[0]), OK);
    let inertia = fmu.vr("virtual_inertia");
    assert_eq!(inst.set_real(&[inertia], &[1e-4]), OK);
    // Calls out of order.
    unsafe {
        assert_eq!((fmi.exit_init)(inst.c), ERROR);
        error_logged(&inst, ERROR, "fmi2ExitInitializationMode is not allowed in state instantiated");
        assert_eq!(inst.do_step(0.0, 1e-3), ERROR);
        error_logged(&inst, ERROR, "fmi2DoStep is not allowed");
        assert_eq!(inst.get_real(&io.tau).0, ERROR);
        assert_eq!((fmi.terminate)(inst.c), ERROR);
        assert_eq!((fmi.setup_experiment)(inst.c, 0, 0.0, f64::NAN, 0, 0.0), ERROR);
        error_logged(&inst, ERROR, "startTime");
        assert_eq!((fmi.setup_experiment)(inst.c, 0, 0.0, 0.0, 1, -1.0), ERROR);
        error_logged(&inst, ERROR, "stopTime");
    }
    inst.initialise(0.0);
    reference.initialise(0.0);
    unsafe {
        assert_eq!((fmi.setup_experiment)(inst.c, 0, 0.0, 0.0, 0, 0.0), ERROR);
        assert_eq!((fmi.enter_init)(inst.c), ERROR);
    }
    // Inputs: NaN and Inf refused, naming the variable; nothing of the batch is set.
    let mut x: Vec<f64> = io.physical.iter().map(|&i| s.q0[i]).collect();
    x.extend(io.physical.iter().map(|_| 0.0));
    let mut bad = x.clone();
    bad[3] = f64::NAN;
    bad[0] += 1.0;
    assert_eq!(inst.set_real(&io.inputs, &bad), ERROR);
    error_logged(&inst, ERROR, "q.right_j3");
    bad[3] = f64::INFINITY;
    assert_eq!(inst.set_real(&io.inputs, &bad), ERROR);
    // Outputs cannot be set; unknown value references; null arrays.
    assert_eq!(inst.set_real(&[io.tau[0]], &[1.0]), ERROR);
    error_logged(&inst, ERROR, "tau.right_j0");
    assert_eq!(inst.set_real(&[100_000], &[1.0]), ERROR);
    error_logged(&inst, ERROR, "unknown value reference 100000");
    assert_eq!(inst.get_real(&[100_000]).0, ERROR);
    unsafe {
        assert_eq!((fmi.get_real)(inst.c, std::ptr::null(), 3, [0.0; 3].as_mut_ptr()), ERROR);
        error_logged(&inst, ERROR, "vr is a null pointer");
        assert_eq!((fmi.set_real)(inst.c, io.inputs.as_ptr(), 2, std::ptr::null()), ERROR);
        error_logged(&inst, ERROR, "value is a null pointer");
        assert_eq!((fmi.get_real)(inst.c, io.inputs.as_ptr(), usize::MAX, [0.0; 3].as_mut_ptr()), ERROR);
        let mut p: *const std::ffi::c_char = std::ptr::null();
        assert_eq!((fmi.get_string)(inst.c, io.inputs.as_ptr(), 1, &mut p), ERROR);
        assert_eq!((fmi.get_string)(inst.c, std::ptr::null(), 0, &mut p), OK);
    }
    // A fixed parameter after initialisation; a tunable one out of bounds; a good tunable works.
    assert_eq!(inst.set_real(&[inertia], &[2e-4]), ERROR);
    error_logged(&inst, ERROR, "fixed parameter");
    assert_eq!(inst.set_integer(&[method], &[1]), ERROR);
    assert_eq!(inst.set_real(&[fmu.vr("dls_max")], &[5.0]), ERROR);
    error_logged(&inst, ERROR, "dls_max");
    // Steps: h <= 0, NaN, the wrong time.
    assert_eq!(inst.do_step(0.0, 0.0), ERROR);
    error_logged(&inst, ERROR, "communicationStepSize = 0");
    assert_eq!(inst.do_step(0.0, -1e-3), ERROR);
    assert_eq!(inst.do_step(f64::NAN, 1e-3), ERROR);
    assert_eq!(inst.do_step(0.5, 1e-3), ERROR);
    error_logged(&inst, ERROR, "expected 0 s");
    // Logging: an unknown category (with a '%' that must reach the logger escaped).
    let cat = CString::new("50%").unwrap();
    unsafe { assert_eq!((fmi.set_debug_logging)(inst.c, 1, 1, &cat.as_ptr()), ERROR) };
    assert!(inst.log.lock().unwrap().iter().any(|(_, c, m)| c == "logStatusError" && m.contains("'50%%'")), "% not escaped");
    let all = CString::new("logAll").unwrap();
    unsafe { assert_eq!((fmi.set_debug_logging)(inst.c, 1, 1, &all.as_ptr()), OK) };
    // Unsupported functions refuse with a reason.
    unsafe {
        assert_eq!(
            (fmi.get_directional_derivative)(inst.c, std::ptr::null(), 0, std::ptr::null(), 0, std::ptr::null(), std::ptr::null_mut()),
            ERROR
        );
        error_logged(&inst, ERROR, "providesDirectionalDerivative");
        assert_eq!((fmi.set_real_input_derivatives)(inst.c, std::ptr::null(), 0, std::ptr::null(), std::ptr::null()), ERROR);
        assert_eq!((fmi.get_real_output_derivatives)(inst.c, std::ptr::null(), 0, std::ptr::null(), std::ptr::null_mut()), ERROR);
        assert_eq!((fmi.cancel_step)(inst.c), ERROR);
        let mut st = 0;
        assert_eq!((fmi.get_status)(inst.c, 0, &mut st), DISCARD);
        assert_eq!((fmi.get_boolean_status)(inst.c, 3, &mut st), OK);
        assert_eq!(st, 0);
    }
    // After all that, the instance steps exactly like one that never saw a bad call.
    let tunable = fmu.vr("kp.y");
    assert_eq!(inst.set_real(&[tunable], &[400.0]), OK);
    let a = fmu_loop(&inst, &io, s, 0.0, 30);
    let b = fmu_loop(&reference, &io, s, 0.0, 30);
    assert_eq!(a, b);
}

#[test]
fn mutated_serialized_states_never_crash_the_instance() {
    // 400 single- and multi-byte mutations and cuts of a real serialized state (a fixed-seed
    // generator: the same cases every run): each is refused with fmi2Error and a null pointer, or
    // restores; after either the instance still steps or refuses, and it never aborts.
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "fuzz");
    inst.initialise(0.0);
    let s = &fmu.contents.scenario;
    fmu_loop(&inst, &io, s, 0.0, 3);
    let saved = inst.get_state();
    let bytes = inst.serialize(saved);
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let (mut refused, mut restored) = (0, 0);
    for _ in 0..400 {
        let mut blob = bytes.clone();
        for _ in 0..1 + next() % 4 {
            let at = (next() as usize) % blob.len();
            blob[at] = next() as u8;
        }
        if next() % 4 == 0 {
            blob.truncate((next() as usize) % blob.len());
        }
        let (status, ptr) = inst.deserialize(&blob);
        if status == OK {
            restored += 1;
            let _ = inst.set_state(ptr);
            assert_eq!(inst.free_state(ptr), OK);
        } else {
            assert_eq!(status, ERROR);
            assert!(ptr.is_null());
            refused += 1;
        }
        let _ = inst.take_log();
    }
    assert!(refused > 200, "{refused} refused, {restored} restored");
    // The instance is still usable: back to the saved state, one more step.
    assert_eq!(inst.set_state(saved), OK);
    fmu_loop(&inst, &io, s, 3.0 / s.control_rate, 1);
}

#[test]
fn bad_states_are_refused() {
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let other = Unpacked::new("blasting-b", Method::Proposed);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "states");
    inst.initialise(0.0);
    let s = &fmu.contents.scenario;
    let run = fmu_loop(&inst, &io, s, 0.0, 5);
    let saved = inst.get_state();
    let bytes = inst.serialize(saved);
    // Corrupt, truncated, empty and foreign serialized states.
    let mut corrupt = bytes.clone();
    let mid = corrupt.len() / 2;
    corrupt[mid] = b'#';
    for (what, blob) in [
        ("corrupt", corrupt),
        ("truncated", bytes[..bytes.len() / 3].to_vec()),
        ("empty", Vec::new()),
        ("magic", b"BRACERT\0\x01\0\0\0{}".to_vec()),
    ] {
        let (status, ptr) = inst.deserialize(&blob);
        assert_eq!(status, ERROR, "{what}");
        assert!(ptr.is_null(), "{what}");
        error_logged(&inst, ERROR, "fmi2DeSerializeFMUstate");
    }
    let foreign_inst = Instance::new(&fmi, &other, "foreign");
    let foreign_state = foreign_inst.get_state();
    let foreign = foreign_inst.serialize(foreign_state);
    assert_eq!(inst.deserialize(&foreign).0, ERROR);
    error_logged(&inst, ERROR, "this FMU is");
    let mut wrong_version = bytes.clone();
    wrong_version[8] = 7;
    assert_eq!(inst.deserialize(&wrong_version).0, ERROR);
    error_logged(&inst, ERROR, "layout 7");
    // A state pointer that is not this instance's (another instance's, garbage, freed).
    assert_eq!(inst.set_state(foreign_state), ERROR);
    error_logged(&inst, ERROR, "not a state of this instance");
    assert_eq!(inst.set_state(0x1234usize as *mut _), ERROR);
    let extra = inst.get_state();
    assert_eq!(inst.free_state(extra), OK);
    assert_eq!(inst.set_state(extra), ERROR);
    assert_eq!(inst.free_state(extra), ERROR);
    unsafe {
        let mut size = 0usize;
        assert_eq!((fmi.serialized_size)(inst.c, saved, std::ptr::null_mut()), ERROR);
        assert_eq!((fmi.serialized_size)(inst.c, saved, &mut size), OK);
        let mut small = vec![0 as std::ffi::c_char; size - 1];
        assert_eq!((fmi.serialize)(inst.c, saved, small.as_mut_ptr(), small.len()), ERROR);
        error_logged(&inst, ERROR, "needs");
        assert_eq!((fmi.get_fmu_state)(inst.c, std::ptr::null_mut()), ERROR);
    }
    // Still usable: restore and continue as before.
    assert_eq!(inst.set_state(saved), OK);
    assert_eq!(inst.free_state(saved), OK);
    assert_eq!(run.len(), 5);
    let io2 = Io { inputs: io.inputs.clone(), tau: io.tau.clone(), physical: io.physical.clone() };
    let mut x: Vec<f64> = io2.physical.iter().map(|&i| s.q0[i]).collect();
    x.extend(io2.physical.iter().map(|_| 0.0));
    assert_eq!(inst.set_real(&io2.inputs, &x), OK);
    assert_eq!(inst.get_real(&io2.tau).0, OK);
    assert_eq!(inst.do_step(5e-3, 1e-3), OK);
    foreign_inst.free_state(foreign_state);
}

#[test]
fn a_failed_controller_step_gives_no_torque_and_reset_recovers() {
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "failing");
    let ext = fmu.vr("use_external_reference");
    assert_eq!(inst.set_boolean(&[ext], &[1]), OK);
    inst.initialise(0.0);
    // A reference quaternion that is not a rotation: accepted as a number, refused when used.
    assert_eq!(inst.set_real(&[fmu.vr("reference.orientation.w")], &[0.2]), OK);
    let (status, tau) = inst.get_real(&io.tau);
    assert_eq!(status, ERROR);
    assert!(tau.iter().all(|t| t.is_nan()), "a torque was written: {tau:?}");
    error_logged(&inst, ERROR, "reference.orientation");
    // State error: stepping is refused, reset is allowed.
    assert_eq!(inst.do_step(0.0, 1e-3), ERROR);
    unsafe { assert_eq!((fmi.reset)(inst.c), OK) };
    inst.initialise(0.0);
    assert_eq!(inst.get_real(&io.tau).0, OK);
    // In doStep without a prior read: fmi2Discard, state stepFailed, no torque.
    let inst = Instance::new(&fmi, &fmu, "failing-step");
    assert_eq!(inst.set_boolean(&[ext], &[1]), OK);
    inst.initialise(0.0);
    assert_eq!(inst.set_real(&[fmu.vr("reference.orientation.w")], &[0.2]), OK);
    assert_eq!(inst.do_step(0.0, 1e-3), DISCARD);
    error_logged(&inst, DISCARD, "no torque is given");
    let mut last = f64::NAN;
    unsafe { assert_eq!((fmi.get_real_status)(inst.c, 2, &mut last), OK) };
    assert_eq!(last, 0.0);
    let (status, _) = inst.get_real(&io.tau);
    assert_eq!(status, WARNING, "outputs after a failed step must be flagged");
    unsafe { assert_eq!((fmi.terminate)(inst.c), OK) };
}

#[test]
fn implausible_inputs_and_answers_return_fmi2error_and_give_no_torque() {
    // The attacks that were answered fmi2OK with Inf diagnostics and 1e306 N m torques.
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "implausible");
    assert_eq!(inst.set_boolean(&[fmu.vr("use_external_reference")], &[1]), OK);
    inst.initialise(0.0);
    let (status, tau0) = inst.get_real(&io.tau);
    assert_eq!(status, OK);
    for (name, value) in [
        ("qd.right_j6", 3.16e154),
        ("q.right_j0", 1e308),
        ("reference.position.x", 1e300),
        ("reference.angular_velocity.z", 1e300),
        ("wrench.moment.x", -1e7),
    ] {
        assert_eq!(inst.set_real(&[fmu.vr(name)], &[value]), ERROR, "{name} = {value} accepted");
        error_logged(&inst, ERROR, name);
        error_logged(&inst, ERROR, "outside its plausible range");
    }
    // Nothing was set: the answer is the one before.
    let (status, tau) = inst.get_real(&io.tau);
    assert_eq!((status, tau.clone()), (OK, tau0));
    // Inputs within their bounds whose answer is not: 1000 rad/s on every joint.
    let qd: Vec<u32> = io.inputs[io.physical.len()..].to_vec();
    assert_eq!(inst.set_real(&qd, &vec![1e3; qd.len()]), OK);
    let (status, tau) = inst.get_real(&io.tau);
    assert_eq!(status, ERROR);
    assert!(tau.iter().all(|t| t.is_nan()), "a torque was written: {tau:?}");
    error_logged(&inst, ERROR, "outside its plausible range [-1000000, 1000000]");
    error_logged(&inst, ERROR, "output tau.");
    assert_eq!(inst.do_step(0.0, 1e-3), ERROR, "a step after an implausible answer");
}

#[test]
fn crafted_serialized_states_are_refused_as_strictly_as_inputs() {
    // A serialized state is BRACEFMU, a version and JSON: an importer (or anyone handing one
    // over) can write any numbers into it. Each crafted field is refused with fmi2Error naming it;
    // the instance is unchanged and steps on.
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::Proposed);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "crafted");
    inst.initialise(0.0);
    let s = &fmu.contents.scenario;
    fmu_loop(&inst, &io, s, 0.0, 3);
    let saved = inst.get_state();
    let bytes = inst.serialize(saved);
    let json: serde_json::Value = serde_json::from_slice(&bytes[12..]).unwrap();
    let encode = |v: &serde_json::Value| [&bytes[..12], serde_json::to_vec(v).unwrap().as_slice()].concat();
    // The unchanged state, re-encoded, restores (the crafting itself changes nothing).
    let (status, ptr) = inst.deserialize(&encode(&json));
    assert_eq!(status, OK);
    assert_eq!(inst.free_state(ptr), OK);
    let cases: &[(&str, &[&str], serde_json::Value, &str)] = &[
        ("start time 1e308", &["start_time"], 1e308.into(), "startTime"),
        ("stop before start", &["stop_time"], (-1.0).into(), "stopTime"),
        ("stop before now", &["stop_time"], 1e-3.into(), "past stopTime"),
        ("stepCanceled", &["state"], "StepCanceled".into(), "stepCanceled"),
        ("clock 1e308", &["clock", "elapsed"], 1e308.into(), "elapsed"),
        ("clock not its steps", &["clock", "elapsed"], 0.5.into(), "elapsed"),
        ("last success 1e308", &["last_successful_time"], 1e308.into(), "lastSuccessfulTime"),
        ("runtime time 1e308", &["runtime", "state", "time"], 1e308.into(), "time"),
        ("runtime steps", &["runtime", "state", "steps"], 99.into(), "steps"),
        ("torque 1.7e308", &["runtime", "state", "outputs", "tau", "0"], 1.7e308.into(), "tau.right_j0"),
        ("velocity 3e154", &["runtime", "state", "qd", "6"], 3.16e154.into(), "qd.right_j6"),
        ("previous torque", &["runtime", "state", "previous_tau", "2"], (-1.7e308).into(), "previous_tau[2]"),
        ("observer estimate", &["runtime", "state", "observer", "estimate", "1"], 1e300.into(), "observer.estimate[1]"),
        ("memory time", &["runtime", "memory", "previous_time"], 1e308.into(), "memory.previous_time"),
        ("blend above 1", &["runtime", "memory", "previous_limit_blend", "0"], 7.0.into(), "memory.previous_limit_blend[0]"),
        ("blend rate", &["runtime", "memory", "previous_limit_blend_rate", "0"], 1e308.into(), "memory.previous_limit_blend_rate[0]"),
        ("observer qdd", &["runtime", "state", "observer", "previous_qdd", "3"], 1e308.into(), "observer.previous_qdd[3]"),
        ("observer gap", &["runtime", "state", "observer", "previous_gap", "0"], 1e308.into(), "observer.previous_gap[0]"),
        ("memory time after now", &["runtime", "memory", "previous_time"], 1.0.into(), "memory.previous_time"),
        ("duplicated tunable", &["runtime", "tunables", "1", "0"], "kp.x".into(), "given twice"),
    ];
    for (what, path, value, named) in cases {
        let mut crafted = json.clone();
        let mut at = &mut crafted;
        for key in *path {
            at = match key.parse::<usize>() {
                Ok(i) => &mut at[i],
                Err(_) => &mut at[*key],
            };
        }
        // `stop_time` is null until a stop time is set; every other field is there.
        assert!(!at.is_null() || *path == ["stop_time"], "{what}: no field {path:?}");
        *at = value.clone();
        let (status, ptr) = inst.deserialize(&encode(&crafted));
        assert_eq!(status, ERROR, "{what}: accepted");
        assert!(ptr.is_null(), "{what}");
        error_logged(&inst, ERROR, named);
    }
    // Fields that are not there, or more than there are.
    type Edit = fn(&mut serde_json::Value);
    let structural: [(&str, Edit, &str); 3] = [
        ("an unknown field", |j| j["runtime"]["state"]["surprise"] = 1.into(), "unknown field `surprise`"),
        ("no tunables", |j| j["runtime"]["tunables"] = serde_json::json!([]), "is missing"),
        ("an unknown field of the FMU", |j| j["extra"] = true.into(), "unknown field `extra`"),
    ];
    for (what, edit, named) in structural {
        let mut crafted = json.clone();
        edit(&mut crafted);
        let (status, ptr) = inst.deserialize(&encode(&crafted));
        assert_eq!(status, ERROR, "{what}: accepted");
        assert!(ptr.is_null(), "{what}");
        error_logged(&inst, ERROR, named);
    }
    // The instance is as it was: it steps on from where it stood.
    fmu_loop(&inst, &io, s, 3.0 / s.control_rate, 2);
    assert_eq!(inst.free_state(saved), OK);
}

#[test]
fn fuzzed_reference_and_wrench_inputs_give_a_plausible_torque_or_an_error() {
    // 300 fixed-seed draws of the reference and wrench inputs (any magnitude from 1e-300 to
    // 1e300, either sign, NaN and infinities among them) set through fmi2SetReal: each is refused
    // with fmi2Error naming an input, or accepted and then answered with finite torques within
    // their bounds, or refused when answered (fmi2Error, no torque written). The instance never
    // aborts and, reset, steps on.
    let fmi = Fmi::load();
    let fmu = Unpacked::new("heavy-lift", Method::ProposedDescent);
    let io = io(&fmu);
    let inst = Instance::new(&fmi, &fmu, "fuzz-inputs");
    let switches = [fmu.vr("use_external_reference"), fmu.vr("use_measured_wrench")];
    let start = |inst: &Instance| {
        assert_eq!(inst.set_boolean(&switches, &[1, 1]), OK);
        inst.initialise(0.0);
    };
    start(&inst);
    let rt = brace_control::runtime::Runtime::new(
        &fmu.contents.scenario.controller_setup(),
        brace_control::runtime::RuntimeOptions::new(Method::ProposedDescent),
    )
    .unwrap();
    let names: Vec<String> =
        rt.variables().inputs().map(|v| v.name.clone()).filter(|n| n.starts_with("reference.") || n.starts_with("wrench.")).collect();
    assert_eq!(names.len(), 3 + 4 + 3 * 4 + 6, "{names:?}");
    let vrs: Vec<u32> = names.iter().map(|n| fmu.vr(n)).collect();
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let (mut refused, mut answered, mut implausible) = (0, 0, 0);
    for _ in 0..300 {
        let k = 1 + (next() as usize) % 4;
        let picked: Vec<u32> = (0..k).map(|_| vrs[(next() as usize) % vrs.len()]).collect();
        let values: Vec<f64> = (0..k)
            .map(|_| match next() % 10 {
                0 => f64::NAN,
                1 => f64::INFINITY,
                2 => -f64::INFINITY,
                _ => {
                    let sign = if next() % 2 == 0 { 1.0 } else { -1.0 };
                    sign * 10f64.powi((next() % 601) as i32 - 300)
                }
            })
            .collect();
        let status = inst.set_real(&picked, &values);
        if status == ERROR {
            refused += 1;
            error_logged(&inst, ERROR, "fmi2SetReal");
            continue;
        }
        assert_eq!(status, OK);
        let (status, tau) = inst.get_real(&io.tau);
        if status == OK {
            answered += 1;
            assert!(tau.iter().all(|t| t.is_finite() && t.abs() <= 1e6), "{picked:?} = {values:?}: {tau:?}");
        } else {
            assert_eq!(status, ERROR);
            assert!(tau.iter().all(|t| t.is_nan()), "a torque was written: {tau:?}");
            implausible += 1;
            unsafe { assert_eq!((fmi.reset)(inst.c), OK) };
            start(&inst);
        }
        let _ = inst.take_log();
    }
    assert!(
        refused > 50 && answered > 20 && implausible > 0,
        "{refused} refused, {answered} answered, {implausible} refused when answered"
    );
    assert_eq!(inst.get_real(&io.tau).0, OK);
    assert_eq!(inst.do_step(0.0, 1e-3), OK);
}
