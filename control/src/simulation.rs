//! Closed loop: the controller runtime on the built-in plant, following a scenario's trajectory.
//!
//! The controller runs at `control_rate` through [`crate::runtime::Runtime`], the same code path
//! the FMU and the service use: each step the plant's physical state goes in, the torque comes out,
//! the runtime advances (and integrates the virtual joints, its own state). Between steps the
//! torque is held (zero-order hold) and the plant integrates at `plant_rate`.

use crate::controllers::{ControlError, Method};
use crate::limits;
use crate::plant::Plant;
use crate::runtime::{Runtime, RuntimeError, RuntimeOptions, RuntimeOutputs, Status};
use crate::scenario::Scenario;
use crate::torque_rate::TorqueRateMeter;
use crate::trajectory::orientation_error;
use crate::{forward_kinematics, frame_pose, Data};
use serde::Serialize;
use std::time::Instant;

/// One recorded instant: the closed loop's joint state and the runtime's outputs at a control step.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Time (s).
    pub time: f64,
    /// Joint positions, every joint of the model: the plant's physical joints, the runtime's
    /// virtual joints.
    pub q: Vec<f64>,
    /// Joint velocities, as `q`.
    pub qd: Vec<f64>,
    /// What the runtime answered at this step (torques of the physical joints, diagnostics).
    pub outputs: RuntimeOutputs,
}

/// A joint that went past a limit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NamedViolation {
    /// Joint name.
    pub joint: String,
    /// Largest excursion (rad) or excess torque (N m).
    pub amount: f64,
}

/// A joint and a time (s).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NamedDuration {
    /// Joint name.
    pub joint: String,
    /// Seconds.
    pub seconds: f64,
}

/// The figures of one run (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Method name.
    pub method: String,
    /// Mean over control steps of sum |tau| (N m).
    pub mean_sum_abs_tau: f64,
    /// Integral of sum |tau| over time (N m s).
    pub integral_sum_abs_tau: f64,
    /// sum |tau| at the first control step (N m).
    pub initial_sum_abs_tau: f64,
    /// sum |tau| at the last control step (N m).
    pub final_sum_abs_tau: f64,
    /// Peak |tau_i| per joint (N m).
    pub peak_abs_tau: Vec<f64>,
    /// Joints whose torque exceeded its limit, with the largest excess (N m).
    pub torque_limit_violations: Vec<NamedViolation>,
    /// Joints that went past a position limit, with the largest excursion (rad).
    pub joint_limit_violations: Vec<NamedViolation>,
    /// Joints whose applied torque the plant clamped at the effort limit (`[plant] clamp_effort`),
    /// with the time clamped (s); empty without the clamp.
    pub plant_saturation: Vec<NamedDuration>,
    /// Largest task position error (m).
    pub max_position_error_m: f64,
    /// Largest task orientation error (rad).
    pub max_orientation_error_rad: f64,
    /// Largest |N qd| (rad/s).
    pub max_null_space_velocity: f64,
    /// Largest commanded torque rate `|tau_k,i - tau_k-1,i| / dt` over joints and every control step
    /// from the second on (N m/s), whatever the record rate ([`TorqueRateMeter`]).
    pub max_torque_rate: f64,
    /// The joint where it happened (`None` for a run of one step).
    pub max_torque_rate_joint: Option<String>,
    /// When it happened (s).
    pub max_torque_rate_time: Option<f64>,
    /// Largest torque rate of each joint (N m/s).
    pub peak_torque_rate: Vec<f64>,
    /// Control steps with a joint over 1000 N m/s ([`crate::torque_rate::TORQUE_RATE_LIMIT`]).
    pub torque_rate_steps_over_limit: usize,
    /// Time the safety layer held a torque on a bound or clamped one (s), whatever the status.
    pub safety_active_s: f64,
    /// Time the status said `task_degraded`: the bounds left part of the task unmet (s).
    pub task_degraded_s: f64,
    /// Largest linear task acceleration given up to the bounds (m/s^2).
    pub max_position_shortfall: f64,
    /// Largest angular task acceleration given up to the bounds (rad/s^2).
    pub max_orientation_shortfall: f64,
    /// Time the status said `observer_limited`: an observer estimate on its bound (s).
    pub observer_limited_s: f64,
    /// Largest |disturbance estimate| per joint (N m; zero for virtual joints and without the
    /// observer).
    pub peak_disturbance: Vec<f64>,
    /// Control steps taken.
    pub steps: usize,
    /// Wall-clock time of the run (s).
    pub wall_time_s: f64,
}

/// A run's summary and a bounded copy of its time series.
#[derive(Clone, Debug)]
pub struct SimulationResult {
    /// Figures.
    pub summary: Summary,
    /// Rows for plots: the recorded rows decimated (by a power of two) to at most
    /// [`limits::MAX_PLOT_ROWS`] (+ the last row), whatever the run length. Every recorded row goes
    /// to the sink of [`simulate_with`] as it is made.
    pub records: Vec<Record>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    /// The run is longer or denser than the limits allow.
    #[error("field `{field}`: {problem}")]
    Limits {
        /// Scenario field to change.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The controller refused a step.
    #[error("{method} at step {step} (t = {time:.4} s): {source}{diagnosis}")]
    Control {
        /// Method.
        method: Method,
        /// Control step (0-based).
        step: usize,
        /// When.
        time: f64,
        /// Why.
        source: ControlError,
        /// Which joint and the likely cause, from the last good state ("" when none applies).
        diagnosis: String,
    },
    /// The torque-rate meter refused a command (cannot happen with a finite controller output and
    /// increasing time; reported, never a panic).
    #[error("{method} at step {step} (t = {time:.4} s): {source}")]
    TorqueRate {
        /// Method.
        method: Method,
        /// Control step (0-based).
        step: usize,
        /// When.
        time: f64,
        /// Why.
        source: crate::torque_rate::TorqueRateError,
    },
    /// The plant failed (non-finite state).
    #[error("{method}: plant at step {step} (t = {time:.4} s): {source}{diagnosis}")]
    Plant {
        /// Method.
        method: Method,
        /// Control step (0-based).
        step: usize,
        /// When.
        time: f64,
        /// Why.
        source: crate::ModelError,
        /// Which joint and the likely cause, from the last good state.
        diagnosis: String,
    },
    /// The runtime refused a call for another reason than the controller: the plant's state left
    /// the inputs' plausibility bounds, or an output would have left its own (the loop
    /// diverged); anything else cannot happen for a loaded scenario (reported, never a panic).
    #[error("{method} at step {step} (t = {time:.4} s): {source}{diagnosis}")]
    Runtime {
        /// Method.
        method: Method,
        /// Control step (0-based).
        step: usize,
        /// When.
        time: f64,
        /// Why.
        source: RuntimeError,
        /// Which joint and the likely cause, from the last good state ("" when none applies).
        diagnosis: String,
    },
    /// The record sink refused a row (e.g. the disk is full).
    #[error("{method} at t = {time:.4} s: {message}")]
    Sink {
        /// Method.
        method: Method,
        /// When.
        time: f64,
        /// The sink's message.
        message: String,
    },
}

/// Runs `scenario` under `method`. `progress` gets the fraction done now and then. The rows go
/// nowhere but the bounded plot copy; see [`simulate_with`] to stream them.
pub fn simulate(scenario: &Scenario, method: Method, progress: impl FnMut(f64)) -> Result<SimulationResult, SimulationError> {
    simulate_with(scenario, method, progress, |_| Ok::<(), std::convert::Infallible>(()))
}

/// Decimated copy of the recorded rows: every `stride`-th row, the stride doubling (and every
/// other kept row dropped) whenever [`limits::MAX_PLOT_ROWS`] are held.
struct PlotRows {
    rows: Vec<Record>,
    stride: usize,
    seen: usize,
}

impl PlotRows {
    fn push(&mut self, record: &Record) {
        if self.seen % self.stride == 0 {
            if self.rows.len() == limits::MAX_PLOT_ROWS {
                let mut k = 0;
                self.rows.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride *= 2;
            }
            if self.seen % self.stride == 0 {
                self.rows.push(record.clone());
            }
        }
        self.seen += 1;
    }
}

/// What the last good step looked like, for saying why a later one failed: its row (every step's,
/// not only the recorded ones) and the reference position.
struct LastGood {
    row: Record,
    reference: nalgebra::Vector3<f64>,
}

/// The model index of the joint of this name.
fn model_joint(scenario: &Scenario, name: &str) -> Option<usize> {
    scenario.model.joints.iter().position(|j| j.name == name)
}

/// "; joint 'x' ...; likely cause: ..." from the failing joint (if known) and the last good state.
fn diagnose(scenario: &Scenario, physical: &[usize], joint: Option<usize>, last: &LastGood) -> String {
    let model = &scenario.model;
    let (q, qd, o) = (&last.row.q, &last.row.qd, &last.row.outputs);
    let mut out = String::new();
    if let Some(j) = joint.filter(|&j| j < model.nv()) {
        out.push_str(&format!("; joint '{}' (q = {:.4e}, qd = {:.4e} at the last good step)", model.joints[j].name, q[j], qd[j]));
    }
    let mut causes = Vec::new();
    // The load: tau_R against each real joint's effort limit.
    let overload = physical
        .iter()
        .zip(&o.tau_external)
        .map(|(&i, t)| (i, t.abs(), &model.joints[i]))
        .filter(|(_, _, jt)| jt.limits.effort > 0.0 && jt.limits.effort.is_finite())
        .map(|(i, t, jt)| (i, t, t / jt.limits.effort))
        .max_by(|a, b| a.2.total_cmp(&b.2));
    if let Some((i, needed, factor)) = overload.filter(|(_, _, f)| *f > 2.0) {
        causes.push(format!(
            "the load exceeds the joint torques: wrench.force needs |tau_R| = {needed:.4e} N m at joint '{}', {factor:.3e} times its effort limit {} N m",
            model.joints[i].name,
            model.joints[i].limits.effort
        ));
    }
    // The task: a reference beyond the arm's reach, or tracking lost at a singularity.
    let reach = model.reach_bound();
    let distance = last.reference.norm();
    if distance > reach {
        causes.push(format!("the task left the workspace: the reference is {distance:.4} m from the base, beyond the arm's reach of {reach:.4} m (waypoints)"));
    } else if o.position_error > 0.01 && o.min_singular_value < scenario.params.singularity_damping.threshold.max(1e-3) {
        causes.push(format!(
            "the task left the workspace: position error {:.4} m at a singularity (smallest singular value of J {:.3e}); a waypoint is probably out of reach",
            o.position_error, o.min_singular_value
        ));
    }
    // The motion: joints far beyond their velocity limits mean the loop diverged.
    let fastest = model
        .joints
        .iter()
        .enumerate()
        .filter(|(_, jt)| jt.limits.velocity.is_finite() && jt.limits.velocity > 0.0)
        .map(|(i, jt)| (i, qd[i].abs() / jt.limits.velocity))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((i, factor)) = fastest.filter(|(_, f)| *f > 10.0) {
        causes.push(format!(
            "the motion diverged: joint '{}' moved at {:.4e}, {factor:.3e} times its velocity limit; the control rate ({} Hz) or plant rate ({} Hz) may be too low for the gains, the damping and the load",
            model.joints[i].name, qd[i], scenario.control_rate, scenario.plant_rate
        ));
    }
    if causes.is_empty() {
        causes.push(
            "the state diverged; check wrench.force against the effort limits, the waypoints against the workspace, and the rates".into(),
        );
    }
    out.push_str("; likely cause: ");
    out.push_str(&causes.join("; "));
    out
}

/// Runs `scenario` under `method`, handing every recorded row to `sink` as it is made (at the
/// record rate, plus the last step): memory does not grow with the run. A sink error stops the
/// run. The run's size is checked against [`limits::run_size`] first.
pub fn simulate_with<E: std::fmt::Display>(
    scenario: &Scenario,
    method: Method,
    mut progress: impl FnMut(f64),
    mut sink: impl FnMut(&Record) -> Result<(), E>,
) -> Result<SimulationResult, SimulationError> {
    let started = Instant::now();
    let model = &scenario.model;
    // The plant's model carries the payload body; the controller's does on request (the runtime
    // builds it from the setup's `payload_model`).
    let plant_model = &scenario.plant_model;
    let n = model.nv();
    let size = limits::run_size(scenario.duration, scenario.control_rate, scenario.plant_rate, scenario.record_rate)
        .map_err(|e| SimulationError::Limits { field: e.field, problem: e.problem })?;
    let zeros = vec![0.0; n];
    let mut runtime = Runtime::new(&scenario.controller_setup(), RuntimeOptions::new(method)).map_err(|e| match e {
        RuntimeError::Control { source, .. } => SimulationError::Control { method, step: 0, time: 0.0, source, diagnosis: String::new() },
        other => SimulationError::Runtime { method, step: 0, time: 0.0, source: other, diagnosis: String::new() },
    })?;
    let physical = runtime.physical_indices().to_vec();
    let mut last = LastGood {
        row: Record { time: 0.0, q: scenario.q0.clone(), qd: zeros.clone(), outputs: runtime.last_outputs().clone() },
        reference: scenario.trajectory.sample(0.0).position,
    };
    let virtual_index = runtime.virtual_indices().to_vec();
    let mut plant = Plant::new(plant_model, &scenario.q0, &zeros, scenario.plant_wrench, scenario.integrator, scenario.plant_rate)
        .map_err(|source| SimulationError::Plant { method, step: 0, time: 0.0, source, diagnosis: String::new() })?
        .with_actuation(scenario.plant_actuation)
        .map_err(|problem| SimulationError::Limits { field: "plant.friction", problem: problem.into() })?;
    let dt = 1.0 / scenario.control_rate;
    let steps = size.control_steps as usize;
    let record_every = size.record_every as usize;
    let (mut q_in, mut qd_in) = (vec![0.0; physical.len()], vec![0.0; physical.len()]);
    let mut tau = nalgebra::DVector::zeros(n);
    let mut torque_rate = TorqueRateMeter::new(n);
    let mut plot = PlotRows { rows: Vec::new(), stride: 1, seen: 0 };
    let mut summary = Summary {
        method: method.name().to_string(),
        mean_sum_abs_tau: 0.0,
        integral_sum_abs_tau: 0.0,
        initial_sum_abs_tau: 0.0,
        final_sum_abs_tau: 0.0,
        peak_abs_tau: vec![0.0; n],
        torque_limit_violations: Vec::new(),
        plant_saturation: Vec::new(),
        joint_limit_violations: Vec::new(),
        max_position_error_m: 0.0,
        max_orientation_error_rad: 0.0,
        max_null_space_velocity: 0.0,
        max_torque_rate: 0.0,
        max_torque_rate_joint: None,
        max_torque_rate_time: None,
        peak_torque_rate: vec![0.0; n],
        torque_rate_steps_over_limit: 0,
        safety_active_s: 0.0,
        task_degraded_s: 0.0,
        max_position_shortfall: 0.0,
        max_orientation_shortfall: 0.0,
        observer_limited_s: 0.0,
        peak_disturbance: vec![0.0; n],
        steps,
        wall_time_s: 0.0,
    };
    let progress_every = (steps / 100).max(1);
    for k in 0..steps {
        let time = k as f64 * dt;
        let reference = scenario.trajectory.sample(time);
        for (j, &i) in physical.iter().enumerate() {
            q_in[j] = plant.q[i];
            qd_in[j] = plant.qd[i];
        }
        let answer = match runtime.set_state(&q_in, &qd_in) {
            Ok(()) => runtime.outputs(time).map(|_| ()),
            Err(e) => Err(e),
        };
        if let Err(e) = answer {
            let source = match e {
                RuntimeError::Control { source, .. } => source,
                // The plant's state or the answer left its plausibility bounds: the loop diverged.
                RuntimeError::Input { ref input, .. } | RuntimeError::Implausible { name: ref input, .. } => {
                    let joint = input.split_once('.').and_then(|(_, joint)| model_joint(scenario, joint));
                    last.reference = reference.position;
                    let diagnosis = diagnose(scenario, &physical, joint, &last);
                    return Err(SimulationError::Runtime { method, step: k, time, source: e, diagnosis });
                }
                other => return Err(SimulationError::Runtime { method, step: k, time, source: other, diagnosis: String::new() }),
            };
            // Joint indices of the controller's errors are the model's.
            let joint = match source {
                ControlError::NonFiniteOutput { joint, .. } => Some(joint),
                ControlError::Model(crate::ModelError::NonFinite { index, .. }) => Some(index),
                _ => None,
            };
            last.reference = reference.position;
            let diagnosis = diagnose(scenario, &physical, joint, &last);
            return Err(SimulationError::Control { method, step: k, time, source, diagnosis });
        }
        let out = runtime.last_outputs();
        // Virtual joints carry no torque.
        for (j, &i) in physical.iter().enumerate() {
            tau[i] = out.tau[j];
        }
        torque_rate.observe(time, tau.as_slice()).map_err(|source| SimulationError::TorqueRate { method, step: k, time, source })?;
        let sum_abs_tau = out.sum_abs_tau;
        if k == 0 {
            summary.initial_sum_abs_tau = sum_abs_tau;
        }
        summary.final_sum_abs_tau = sum_abs_tau;
        summary.mean_sum_abs_tau += sum_abs_tau;
        summary.integral_sum_abs_tau += sum_abs_tau * dt;
        for (peak, t) in summary.peak_abs_tau.iter_mut().zip(tau.iter()) {
            *peak = peak.max(t.abs());
        }
        summary.max_position_error_m = summary.max_position_error_m.max(out.position_error);
        summary.max_orientation_error_rad = summary.max_orientation_error_rad.max(out.orientation_error);
        summary.max_null_space_velocity = summary.max_null_space_velocity.max(out.null_space_velocity);
        summary.max_position_shortfall = summary.max_position_shortfall.max(out.position_shortfall);
        summary.max_orientation_shortfall = summary.max_orientation_shortfall.max(out.orientation_shortfall);
        if out.safety.acted() {
            summary.safety_active_s += dt;
        }
        match out.status {
            Status::TaskDegraded => summary.task_degraded_s += dt,
            Status::ObserverLimited => summary.observer_limited_s += dt,
            _ => {}
        }
        for (j, &i) in physical.iter().enumerate() {
            summary.peak_disturbance[i] = summary.peak_disturbance[i].max(out.disturbance[j].abs());
        }
        // The physical state from the plant, the virtual joints from the runtime.
        let virtual_state = runtime.virtual_state();
        let row = &mut last.row;
        row.time = time;
        row.q.copy_from_slice(plant.q.as_slice());
        row.qd.copy_from_slice(plant.qd.as_slice());
        for (v, &i) in virtual_index.iter().enumerate() {
            row.q[i] = virtual_state.q[v];
            row.qd[i] = virtual_state.qd[v];
        }
        row.outputs.copy_from(out);
        last.reference = reference.position;
        if k % record_every == 0 || k + 1 == steps {
            sink(&last.row).map_err(|e| SimulationError::Sink { method, time, message: e.to_string() })?;
            plot.push(&last.row);
        }
        let plant_step = plant.advance(plant_model, &tau, dt);
        if let Err(source) = plant_step {
            let joint = match source {
                crate::ModelError::NonFinite { index, .. } => Some(index),
                _ => None,
            };
            let diagnosis = diagnose(scenario, &physical, joint, &last);
            return Err(SimulationError::Plant { method, step: k, time, source, diagnosis });
        }
        runtime.advance(time, dt).map_err(|e| match e {
            RuntimeError::Control { source, .. } => SimulationError::Control { method, step: k, time, source, diagnosis: String::new() },
            other => SimulationError::Runtime { method, step: k, time, source: other, diagnosis: String::new() },
        })?;
        plant.set_virtual_positions(plant_model, &runtime.virtual_state().q).map_err(|source| SimulationError::Plant {
            method,
            step: k,
            time,
            source,
            diagnosis: String::new(),
        })?;
        if k % progress_every == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    if plot.rows.last().map(|r| r.time) != Some(last.row.time) {
        plot.rows.push(last.row.clone());
    }
    // The state the last torque led to counts too: a run of few long steps must not report the
    // (small) error it started with.
    let end = steps as f64 * dt;
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, plant.q.as_slice()).map_err(|source| SimulationError::Plant {
        method,
        step: steps,
        time: end,
        source,
        diagnosis: String::new(),
    })?;
    let pose = frame_pose(model, &data, scenario.params.task_frame);
    let reference = scenario.trajectory.sample(end);
    let point = pose.translation + pose.rotation * scenario.params.task_offset;
    summary.max_position_error_m = summary.max_position_error_m.max((reference.position - point).norm());
    summary.max_orientation_error_rad =
        summary.max_orientation_error_rad.max(orientation_error(&reference.rotation, &pose.rotation).norm());
    progress(1.0);
    summary.mean_sum_abs_tau /= steps.max(1) as f64;
    let name = |v: crate::plant::Violation| NamedViolation { joint: model.joints[v.joint].name.clone(), amount: v.amount };
    summary.torque_limit_violations = plant.torque_limit_violations().into_iter().map(name).collect();
    summary.plant_saturation = plant
        .saturated_time()
        .iter()
        .enumerate()
        .filter(|(_, t)| **t > 0.0)
        .map(|(i, &seconds)| NamedDuration { joint: model.joints[i].name.clone(), seconds })
        .collect();
    // Real joints from the plant, virtual joints from the runtime (their integrator), in joint order.
    let mut joint_limits = plant.joint_limit_violations();
    let excursions = &runtime.virtual_state().max_excursion;
    joint_limits.extend(
        virtual_index.iter().zip(excursions).filter(|(_, a)| **a > 0.0).map(|(&joint, &amount)| crate::plant::Violation { joint, amount }),
    );
    joint_limits.sort_by_key(|v| v.joint);
    summary.joint_limit_violations = joint_limits.into_iter().map(name).collect();
    if let Some(peak) = torque_rate.peak() {
        summary.max_torque_rate = peak.rate;
        summary.max_torque_rate_joint = Some(model.joints[peak.joint].name.clone());
        summary.max_torque_rate_time = Some(peak.time);
    }
    summary.peak_torque_rate.copy_from_slice(torque_rate.joint_peaks());
    summary.torque_rate_steps_over_limit = torque_rate.steps_over_limit();
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(SimulationResult { summary, records: plot.rows })
}
