//! `brace bench`: median nanoseconds per call of the library's kernels, timed in this process.
//!
//! Method: inputs are made before timing; each kernel runs in batches sized to about 2 ms after a
//! warm-up, and the median over the batches of (batch time / batch size) is reported. An empty
//! loop over the same inputs is timed the same way as a floor (`empty_ns`).
//!
//! With `--scenario`, every control step of a closed-loop run of each method on the scenario's
//! built-in plant is timed on its own (the runtime's answer and commit, the plant excluded):
//! median, 99.9th percentile and maximum, and the same with the null-space saturation and the
//! observer off as the baseline of the same run. The run is repeated (it is deterministic: the
//! same steps with the same inputs) and each step counts with its fastest repetition, so a step
//! is slow in the figures only if its computation is, not because the OS preempted it once.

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
    /// Also time every control step of a closed-loop run of this scenario (TOML), each method.
    #[arg(long, value_name = "SCENARIO")]
    scenario: Option<PathBuf>,
}

/// Repetitions of a closed-loop run; each step's time is its fastest.
const LOOP_REPEATS: usize = 9;

/// Median, 99.9th percentile and maximum (ns) over every control step of a closed-loop run of
/// `method` on `scenario`'s built-in plant, with `overrides`, each step's fastest of
/// [`LOOP_REPEATS`] identical runs, and the time (s) of the slowest step; only the runtime's
/// calls are timed.
fn closed_loop_step_ns(
    scenario: &brace_control::scenario::Scenario,
    method: Method,
    overrides: &[(&str, f64)],
) -> Result<[f64; 4], String> {
    let mut best: Vec<f64> = Vec::new();
    for _ in 0..LOOP_REPEATS {
        let times = closed_loop_run_ns(scenario, method, overrides)?;
        if best.is_empty() {
            best = times;
        } else {
            best.iter_mut().zip(times).for_each(|(b, t)| *b = b.min(t));
        }
    }
    let slowest = best.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(k, _)| k);
    best.sort_by(f64::total_cmp);
    let at = |p: f64| best[((p * (best.len() - 1) as f64).round() as usize).min(best.len() - 1)];
    Ok([at(0.5), at(0.999), best[best.len() - 1], slowest as f64 / scenario.control_rate])
}

/// The time (ns) of each control step of one closed-loop run.
fn closed_loop_run_ns(scenario: &brace_control::scenario::Scenario, method: Method, overrides: &[(&str, f64)]) -> Result<Vec<f64>, String> {
    use brace_control::plant::Plant;
    use brace_control::runtime::{Runtime, RuntimeOptions};
    let mut options = RuntimeOptions::new(method);
    options.overrides = overrides.iter().map(|(k, v)| (k.to_string(), *v)).collect();
    let mut runtime = Runtime::new(&scenario.controller_setup(), options).map_err(|e| e.to_string())?;
    let n = scenario.model.nv();
    let zeros = vec![0.0; n];
    let plant_model = &scenario.plant_model;
    let mut plant = Plant::new(plant_model, &scenario.q0, &zeros, scenario.plant_wrench, scenario.integrator, scenario.plant_rate)
        .map_err(|e| e.to_string())?
        .with_actuation(scenario.plant_actuation)
        .map_err(str::to_string)?;
    let physical = runtime.physical_indices().to_vec();
    let dt = 1.0 / scenario.control_rate;
    let steps = (scenario.duration * scenario.control_rate).round() as usize;
    let (mut q, mut qd) = (vec![0.0; physical.len()], vec![0.0; physical.len()]);
    let mut tau = nalgebra::DVector::zeros(n);
    let mut times = Vec::with_capacity(steps);
    for k in 0..steps {
        let time = k as f64 * dt;
        for (j, &i) in physical.iter().enumerate() {
            q[j] = plant.q[i];
            qd[j] = plant.qd[i];
        }
        let start = Instant::now();
        runtime.set_state(black_box(&q), &qd).map_err(|e| e.to_string())?;
        let out = runtime.outputs(time).map_err(|e| format!("step {k}: {e}"))?;
        for (j, &i) in physical.iter().enumerate() {
            tau[i] = out.tau[j];
        }
        runtime.advance(time, dt).map_err(|e| e.to_string())?;
        times.push(start.elapsed().as_secs_f64() * 1e9);
        plant.advance(plant_model, &tau, dt).map_err(|e| e.to_string())?;
    }
    Ok(times)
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
        robot: Some(args.robot.clone().unwrap_or(default_robot)),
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
    let mut results = vec![
        ("fk_jacobian_ns", fk_jacobian_ns),
        ("rnea_ns", rnea_ns),
        ("crba_ns", crba_ns),
        ("grad_h_ns", grad_h_ns),
        ("proposed_step_ns", proposed_step_ns),
        ("mke_step_ns", mke_step_ns),
        ("empty_ns", empty_ns),
    ];
    let mut closed_loop: Vec<(String, f64)> = Vec::new();
    if let Some(path) = &args.scenario {
        let scenario = brace_control::scenario::Scenario::load(path).map_err(|e| e.to_string())?;
        let baseline = [("safety.null_space_saturation", 0.0), ("observer_gain", 0.0)];
        for method in Method::ALL {
            for (suffix, overrides) in [("", &[][..]), ("_baseline", &baseline[..])] {
                let [median, p999, max, slowest] = closed_loop_step_ns(&scenario, method, overrides)?;
                let key = method.name().replace('-', "_");
                closed_loop.push((format!("{key}{suffix}_loop_median_ns"), median));
                closed_loop.push((format!("{key}{suffix}_loop_p999_ns"), p999));
                closed_loop.push((format!("{key}{suffix}_loop_max_ns"), max));
                closed_loop.push((format!("{key}{suffix}_loop_max_at_s"), slowest));
            }
        }
    }
    let results: Vec<(&str, f64)> = results.drain(..).chain(closed_loop.iter().map(|(k, v)| (k.as_str(), *v))).collect();
    let mut text = String::new();
    if args.json {
        let object: serde_json::Map<String, serde_json::Value> = results
            .iter()
            .map(|(k, v)| {
                (k.to_string(), serde_json::json!(if k.ends_with("_s") { (v * 1e3).round() / 1e3 } else { (v * 10.0).round() / 10.0 }))
            })
            .collect();
        outln!(text, "{}", serde_json::Value::Object(object));
    } else {
        outln!(text, "robot '{}', {} joints; median ns per call over {} batches", model.name, n, args.batches);
        for (k, v) in results {
            outln!(text, "{k:<36} {v:>10.1}");
        }
    }
    output::print(&text)
}
