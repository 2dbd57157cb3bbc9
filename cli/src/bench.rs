//! `brace bench`: median nanoseconds per call of the library's kernels, timed in this process.
//!
//! Method: inputs are made before timing; each kernel runs in batches sized to about 2 ms after a
//! warm-up, and the median over the batches of (batch time / batch size) is reported. An empty
//! loop over the same inputs is timed the same way as a floor (`empty_ns`).

use crate::outln;
use crate::output::{self, Failure};
use crate::robot_args::RobotArgs;
use brace_control::controllers::{make_controller, ControlInput, ControlOutput, ControllerParams, Method};
use brace_control::trajectory::TaskReference;
use brace_control::*;
use clap::Args;
use nalgebra::Vector3;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `brace bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// URDF file (default: robots/sawyer.urdf, base right_arm_base_link, tip right_hand).
    #[arg(long, value_name = "URDF")]
    robot: Option<PathBuf>,
    /// Base frame.
    #[arg(long)]
    base: Option<String>,
    /// Tip frame.
    #[arg(long)]
    tip: Option<String>,
    /// Number of timed batches per kernel.
    #[arg(long, default_value_t = 41)]
    batches: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Median ns per call of `f`, cycling through `states` inputs.
fn time_per_call(batches: usize, mut f: impl FnMut(usize)) -> f64 {
    let warm = Instant::now();
    let mut calls = 0usize;
    while warm.elapsed() < Duration::from_millis(50) {
        f(calls);
        calls += 1;
    }
    let per_call = warm.elapsed().as_secs_f64() / calls as f64;
    let batch = ((2e-3 / per_call) as usize).clamp(10, 1_000_000);
    let mut samples: Vec<f64> = (0..batches.max(1))
        .map(|_| {
            let start = Instant::now();
            for i in 0..batch {
                f(i);
            }
            start.elapsed().as_secs_f64() * 1e9 / batch as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// Runs `brace bench`.
pub fn run(args: &BenchArgs) -> Result<(), Failure> {
    let default_robot = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"));
    let robot_args = RobotArgs {
        robot: args.robot.clone().unwrap_or(default_robot),
        base: args.base.clone().or_else(|| args.robot.is_none().then(|| "right_arm_base_link".into())),
        tip: args.tip.clone().or_else(|| args.robot.is_none().then(|| "right_hand".into())),
        gravity: "0,0,-9.81".into(),
    };
    if !(1..=10_000).contains(&args.batches) {
        return Err(format!("--batches is {}; expected 1 to 10000 (each batch takes about 2 ms per kernel)", args.batches).into());
    }
    let model = robot_args.load()?;
    let n = model.nv();
    let mut data = Data::new(&model);
    // 16 fixed states inside the limits, so no kernel sees the same input twice in a row.
    let states: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = model
        .spread_configurations(16)
        .into_iter()
        .enumerate()
        .map(|(s, q)| {
            let qd = (0..n).map(|i| ((s + 2 * i) as f64).cos()).collect();
            let qdd = (0..n).map(|i| ((3 * s + i) as f64).sin()).collect();
            (q, qd, qdd)
        })
        .collect();
    let wrench = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
    let weight = TorqueWeight::Identity;
    let pick = |i: usize| &states[i % states.len()];

    let empty_ns = time_per_call(args.batches, |i| {
        black_box(pick(black_box(i)));
    });
    let fk_jacobian_ns = time_per_call(args.batches, |i| {
        let (q, _, _) = pick(i);
        forward_kinematics(&model, &mut data, black_box(q)).ok();
        black_box(frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()));
    });
    let rnea_ns = time_per_call(args.batches, |i| {
        let (q, qd, qdd) = pick(i);
        black_box(rnea(&model, &mut data, black_box(q), qd, qdd).ok());
    });
    let crba_ns = time_per_call(args.batches, |i| {
        let (q, _, _) = pick(i);
        black_box(crba(&model, &mut data, black_box(q)).ok());
    });
    let grad_h_ns = time_per_call(args.batches, |i| {
        let (q, _, _) = pick(i);
        black_box(torque_cost_gradient(&model, &mut data, black_box(q), &wrench, &weight).ok());
    });
    // One control step of each method on the heavy-lift load (eq. 35), tracking a moving target.
    let mut step_ns = |method: Method| -> Result<f64, String> {
        let params = ControllerParams::new(&model, wrench);
        let mut controller = make_controller(method, &model, params).map_err(|e| e.to_string())?;
        let mut out = ControlOutput::new(n);
        let q0 = &states[0].0;
        forward_kinematics(&model, &mut data, q0).map_err(|e| e.to_string())?;
        let pose = frame_pose(&model, &data, model.tip);
        let mut reference = TaskReference::hold(pose.translation, pose.rotation);
        reference.twist[2] = 0.1;
        let mut time = 0.0;
        Ok(time_per_call(args.batches, |i| {
            time += 1e-3;
            let (q, qd, _) = pick(i);
            let input = ControlInput { time, q, qd, reference: &reference };
            black_box(controller.step(&model, black_box(&input), &mut out).ok());
        }))
    };
    let proposed_step_ns = step_ns(Method::Proposed)?;
    let mke_step_ns = step_ns(Method::Mke)?;
    let results = [
        ("fk_jacobian_ns", fk_jacobian_ns),
        ("rnea_ns", rnea_ns),
        ("crba_ns", crba_ns),
        ("grad_h_ns", grad_h_ns),
        ("proposed_step_ns", proposed_step_ns),
        ("mke_step_ns", mke_step_ns),
        ("empty_ns", empty_ns),
    ];
    let mut text = String::new();
    if args.json {
        let object: serde_json::Map<String, serde_json::Value> =
            results.iter().map(|(k, v)| (k.to_string(), serde_json::json!((v * 10.0).round() / 10.0))).collect();
        outln!(text, "{}", serde_json::Value::Object(object));
    } else {
        outln!(text, "robot '{}', {} joints; median ns per call over {} batches", model.name, n, args.batches);
        for (k, v) in results {
            outln!(text, "{k:<16} {v:>10.1}");
        }
    }
    output::print(&text)
}
