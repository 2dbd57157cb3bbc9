//! Closed loop: a controller on the built-in plant, following a scenario's trajectory.
//!
//! The controller runs at `control_rate`; between its steps the torque is held (zero-order hold)
//! and the plant integrates at `plant_rate`.

use crate::controllers::{make_controller, ControlError, ControlInput, ControlOutput, Method};
use crate::plant::Plant;
use crate::scenario::Scenario;
use crate::torque_rate::TorqueRateMeter;
use serde::Serialize;
use std::time::Instant;

/// One recorded instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Time (s).
    pub time: f64,
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Joint torques.
    pub tau: Vec<f64>,
    /// tau_R (eq. 11).
    pub tau_external: Vec<f64>,
    /// h (eq. 28).
    pub torque_cost: f64,
    /// sum_i |tau_i|.
    pub sum_abs_tau: f64,
    /// Task position error (m).
    pub position_error: f64,
    /// Task orientation error (rad).
    pub orientation_error: f64,
    /// |N qd| (rad/s).
    pub null_space_velocity: f64,
    /// Smallest singular value of the task Jacobian.
    pub min_singular_value: f64,
}

/// A joint that went past a limit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NamedViolation {
    /// Joint name.
    pub joint: String,
    /// Largest excursion (rad) or excess torque (N m).
    pub amount: f64,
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
    /// Control steps taken.
    pub steps: usize,
    /// Wall-clock time of the run (s).
    pub wall_time_s: f64,
}

/// A run's summary and its recorded time series.
#[derive(Clone, Debug)]
pub struct SimulationResult {
    /// Figures.
    pub summary: Summary,
    /// Rows at the scenario's record rate.
    pub records: Vec<Record>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    /// The controller refused a step.
    #[error("{method} at t = {time:.4} s: {source}")]
    Control {
        /// Method.
        method: Method,
        /// When.
        time: f64,
        /// Why.
        source: ControlError,
    },
    /// The torque-rate meter refused a command (cannot happen with a finite controller output and
    /// increasing time; reported, never a panic).
    #[error("{method} at t = {time:.4} s: {source}")]
    TorqueRate {
        /// Method.
        method: Method,
        /// When.
        time: f64,
        /// Why.
        source: crate::torque_rate::TorqueRateError,
    },
    /// The plant failed (non-finite state).
    #[error("{method}: plant at t = {time:.4} s: {source}")]
    Plant {
        /// Method.
        method: Method,
        /// When.
        time: f64,
        /// Why.
        source: crate::ModelError,
    },
}

/// Runs `scenario` under `method`. `progress` gets the fraction done now and then.
pub fn simulate(scenario: &Scenario, method: Method, mut progress: impl FnMut(f64)) -> Result<SimulationResult, SimulationError> {
    let started = Instant::now();
    let model = &scenario.model;
    // The controller's and the plant's models differ when a payload body is attached.
    let (controller_model, plant_model) = (&scenario.controller_model, &scenario.plant_model);
    let n = model.nv();
    let mut controller = make_controller(method, controller_model, scenario.params.clone())
        .map_err(|source| SimulationError::Control { method, time: 0.0, source })?;
    let zeros = vec![0.0; n];
    let mut plant = Plant::new(plant_model, &scenario.q0, &zeros, scenario.plant_wrench, scenario.integrator, scenario.plant_rate)
        .map_err(|source| SimulationError::Plant { method, time: 0.0, source })?;
    let dt = 1.0 / scenario.control_rate;
    let steps = (scenario.duration * scenario.control_rate).round() as usize;
    let record_every = ((scenario.control_rate / scenario.record_rate).round() as usize).max(1);
    let mut out = ControlOutput::new(n);
    let mut torque_rate = TorqueRateMeter::new(n);
    let mut records = Vec::with_capacity(steps / record_every + 2);
    let mut summary = Summary {
        method: method.name().to_string(),
        mean_sum_abs_tau: 0.0,
        integral_sum_abs_tau: 0.0,
        initial_sum_abs_tau: 0.0,
        final_sum_abs_tau: 0.0,
        peak_abs_tau: vec![0.0; n],
        torque_limit_violations: Vec::new(),
        joint_limit_violations: Vec::new(),
        max_position_error_m: 0.0,
        max_orientation_error_rad: 0.0,
        max_null_space_velocity: 0.0,
        max_torque_rate: 0.0,
        max_torque_rate_joint: None,
        max_torque_rate_time: None,
        peak_torque_rate: vec![0.0; n],
        torque_rate_steps_over_limit: 0,
        steps,
        wall_time_s: 0.0,
    };
    let progress_every = (steps / 100).max(1);
    for k in 0..steps {
        let time = k as f64 * dt;
        let reference = scenario.trajectory.sample(time);
        let input = ControlInput { time, q: plant.q.as_slice(), qd: plant.qd.as_slice(), reference: &reference };
        controller.step(controller_model, &input, &mut out).map_err(|source| SimulationError::Control { method, time, source })?;
        torque_rate
            .observe(time, out.tau.as_slice())
            .map_err(|source| SimulationError::TorqueRate { method, time, source })?;
        let sum_abs_tau: f64 = out.tau.iter().map(|t| t.abs()).sum();
        if k == 0 {
            summary.initial_sum_abs_tau = sum_abs_tau;
        }
        summary.final_sum_abs_tau = sum_abs_tau;
        summary.mean_sum_abs_tau += sum_abs_tau;
        summary.integral_sum_abs_tau += sum_abs_tau * dt;
        for (peak, t) in summary.peak_abs_tau.iter_mut().zip(out.tau.iter()) {
            *peak = peak.max(t.abs());
        }
        summary.max_position_error_m = summary.max_position_error_m.max(out.position_error);
        summary.max_orientation_error_rad = summary.max_orientation_error_rad.max(out.orientation_error);
        summary.max_null_space_velocity = summary.max_null_space_velocity.max(out.null_space_velocity);
        if k % record_every == 0 || k + 1 == steps {
            records.push(Record {
                time,
                q: plant.q.as_slice().to_vec(),
                qd: plant.qd.as_slice().to_vec(),
                tau: out.tau.as_slice().to_vec(),
                tau_external: out.tau_external.as_slice().to_vec(),
                torque_cost: out.torque_cost,
                sum_abs_tau,
                position_error: out.position_error,
                orientation_error: out.orientation_error,
                null_space_velocity: out.null_space_velocity,
                min_singular_value: out.min_singular_value,
            });
        }
        plant.advance(plant_model, &out.tau, &out.qdd, dt).map_err(|source| SimulationError::Plant { method, time, source })?;
        if k % progress_every == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    progress(1.0);
    summary.mean_sum_abs_tau /= steps.max(1) as f64;
    let name = |v: crate::plant::Violation| NamedViolation { joint: model.joints[v.joint].name.clone(), amount: v.amount };
    summary.torque_limit_violations = plant.torque_limit_violations().into_iter().map(name).collect();
    summary.joint_limit_violations = plant.joint_limit_violations().into_iter().map(name).collect();
    if let Some(peak) = torque_rate.peak() {
        summary.max_torque_rate = peak.rate;
        summary.max_torque_rate_joint = Some(model.joints[peak.joint].name.clone());
        summary.max_torque_rate_time = Some(peak.time);
    }
    summary.peak_torque_rate.copy_from_slice(torque_rate.joint_peaks());
    summary.torque_rate_steps_over_limit = torque_rate.steps_over_limit();
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(SimulationResult { summary, records })
}
