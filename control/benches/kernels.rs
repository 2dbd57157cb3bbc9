//! Criterion benchmarks of the kernels. Robot: `BRACE_BENCH_ROBOT` = sawyer (default), arm6 or
//! arm6-ball. Inputs are made outside the timed closures; `empty` times the input selection alone
//! as a floor.

use brace_control::*;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use std::hint::black_box;

fn fixture() -> (Model, Vec<Vec<f64>>, ExternalWrench) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/");
    let which = std::env::var("BRACE_BENCH_ROBOT").unwrap_or_else(|_| "sawyer".into());
    let (file, base, tip) = match which.as_str() {
        "arm6" => ("arm6.urdf", "base_link", "frame6"),
        "arm6-ball" => ("arm6-ball.urdf", "base_link", "virtual_ee"),
        _ => ("sawyer.urdf", "right_arm_base_link", "right_hand"),
    };
    let model = Model::from_urdf_file(format!("{root}{file}"), base, tip).unwrap();
    let states = model.spread_configurations(16);
    let wrench = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
    (model, states, wrench)
}

fn kernels(c: &mut Criterion) {
    let (model, states, wrench) = fixture();
    let n = model.nv();
    let mut data = Data::new(&model);
    let qd: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
    let qdd: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
    let mut i = 0usize;
    let mut next = move || {
        i = (i + 1) % 16;
        i
    };
    c.bench_function("empty", |b| b.iter(|| black_box(&states[next()])));
    c.bench_function("fk_jacobian", |b| {
        b.iter(|| {
            forward_kinematics(&model, &mut data, black_box(&states[next()])).unwrap();
            black_box(frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()));
        })
    });
    c.bench_function("rnea", |b| b.iter(|| black_box(rnea(&model, &mut data, black_box(&states[next()]), &qd, &qdd).unwrap()[0])));
    c.bench_function("crba", |b| b.iter(|| black_box(crba(&model, &mut data, black_box(&states[next()])).unwrap()[(0, 0)])));
    c.bench_function("grad_h", |b| {
        b.iter(|| black_box(torque_cost_gradient(&model, &mut data, black_box(&states[next()]), &wrench, &TorqueWeight::Identity).unwrap()))
    });
}

fn control_steps(c: &mut Criterion) {
    use brace_control::controllers::{make_controller, ControlInput, ControlOutput, ControllerParams, Method};
    use brace_control::trajectory::TaskReference;
    let (model, states, wrench) = fixture();
    let n = model.nv();
    let qd: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64).cos()).collect();
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &states[0]).unwrap();
    let pose = frame_pose(&model, &data, model.tip);
    let mut reference = TaskReference::hold(pose.translation, pose.rotation);
    reference.twist[2] = 0.1;
    for method in Method::ALL {
        let mut controller = make_controller(method, &model, ControllerParams::new(&model, wrench)).unwrap();
        let mut out = ControlOutput::new(n);
        let mut k = 0usize;
        c.bench_function(&format!("{}_step", method.name()), |b| {
            b.iter(|| {
                k += 1;
                let input = ControlInput { time: k as f64 * 1e-3, q: &states[k % 16], qd: &qd, reference: &reference };
                controller.step(&model, black_box(&input), &mut out).unwrap();
                black_box(out.tau[0])
            })
        });
    }
}

/// Null-space saturation of the torque bounds: one joint over its bound (the task kept), three
/// (the orientation gives way), and none (the check alone).
fn saturation(c: &mut Criterion) {
    use brace_control::saturation::NullSpaceSaturation;
    let (model, states, _) = fixture();
    let n = model.nv();
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &states[3]).unwrap();
    let jacobian = frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()).clone();
    let mass = crba(&model, &mut data, &states[3]).unwrap().clone();
    let tau: Vec<f64> = (0..n).map(|i| 10.0 * ((i + 1) as f64).sin()).collect();
    let qdd: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
    let mut sns = NullSpaceSaturation::new(n);
    let (mut t, mut a) = (tau.clone(), qdd.clone());
    // tau_i = 10 sin(i + 1): joint 4 asks -9.6, joints 4-6 all pass 1.
    for (name, bound, first) in [("none", 100.0, n), ("one", 9.3, n - 3), ("three", 1.0, n - 3)] {
        let upper: Vec<f64> = (0..n).map(|i| if i >= first && (name == "three" || i == first) { bound } else { 100.0 }).collect();
        let lower: Vec<f64> = upper.iter().map(|u| -u).collect();
        c.bench_function(&format!("null_space_saturation_{name}"), |b| {
            b.iter(|| {
                t.copy_from_slice(&tau);
                a.copy_from_slice(&qdd);
                black_box(sns.apply(&jacobian, &mass, &lower, &upper, black_box(&mut t), &mut a).saturated)
            })
        });
    }
}

criterion_group!(benches, kernels, control_steps, saturation);
criterion_main!(benches);
