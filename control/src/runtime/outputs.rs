//! What the runtime answers each step: the torque and the diagnostics, sized once.
//!
//! Each field is the storage of one or more declared outputs ([`super::declare`]); the
//! declarations read them, so the shells list and encode them without naming them here.

use super::safety::SafetyReport;
use super::variables::{OutputKey, STATUS_ITEMS};
use serde::{Deserialize, Serialize};

/// What the status output says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Status {
    /// The torque is the controller's.
    Ok,
    /// The safety layer changed at least one torque, the task acceleration kept (through the
    /// null space, or by a change the task does not feel).
    SafetyActive,
    /// The last computation failed; there is no torque.
    Failed,
    /// The torque bounds left part of the task acceleration unmet this step
    /// (`position_shortfall`, `orientation_shortfall`): through the null-space saturation the
    /// orientation gives way first, then the position; a plain clamp takes `J M_e^-1 (u - tau*)`.
    TaskDegraded,
    /// A disturbance observer estimate is at its bound this step (the task is held otherwise).
    ObserverLimited,
}

impl Status {
    /// Its item of the `status` enumeration, numbered from 1 ([`STATUS_ITEMS`]).
    pub fn value(self) -> f64 {
        match self {
            Status::Ok => 1.0,
            Status::SafetyActive => 2.0,
            Status::Failed => 3.0,
            Status::TaskDegraded => 4.0,
            Status::ObserverLimited => 5.0,
        }
    }

    /// The status of an item number of the `status` enumeration; anything but 1, 2, 4 or 5 is
    /// `Failed`.
    pub fn from_value(value: f64) -> Status {
        match value {
            1.0 => Status::Ok,
            2.0 => Status::SafetyActive,
            4.0 => Status::TaskDegraded,
            5.0 => Status::ObserverLimited,
            _ => Status::Failed,
        }
    }

    /// The status of an item name of the `status` enumeration.
    pub fn from_name(name: &str) -> Option<Status> {
        STATUS_ITEMS.iter().position(|&item| item == name).map(|i| Status::from_value(i as f64 + 1.0))
    }

    /// Its name in [`STATUS_ITEMS`].
    pub fn name(self) -> &'static str {
        STATUS_ITEMS[self.value() as usize - 1]
    }
}

/// The controller's answer to the current inputs. Sized once.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuntimeOutputs {
    /// Joint torques of the physical joints (N m or N), after the safety layer.
    pub tau: Vec<f64>,
    /// `tau_R = J^T R nu` (eq. 11), physical joints.
    pub tau_external: Vec<f64>,
    /// Torque cost `h` (eq. 28).
    pub torque_cost: f64,
    /// `sum |tau|` over the physical joints.
    pub sum_abs_tau: f64,
    /// Task position error (m).
    pub position_error: f64,
    /// Task orientation error (rad).
    pub orientation_error: f64,
    /// `|N qd|` (rad/s).
    pub null_space_velocity: f64,
    /// Lower bound on the smallest singular value of the task Jacobian.
    pub min_singular_value: f64,
    /// DLS damping of `J^+` (eq. 7).
    pub singularity_damping: f64,
    /// Virtual joint positions (rad), the runtime's virtual-joint state at the outputs' time.
    pub q_virtual: Vec<f64>,
    /// Virtual joint velocities (rad/s), from the same state as `q_virtual` (what `brace
    /// simulate` records as `qd_<joint>`; not a difference of positions).
    pub qd_virtual: Vec<f64>,
    /// Amount each virtual joint is past its limit now (rad; 0 within).
    pub virtual_limit_excursion: Vec<f64>,
    /// Linear task acceleration given up to the torque bounds (m/s^2).
    pub position_shortfall: f64,
    /// Angular task acceleration given up to the torque bounds (rad/s^2).
    pub orientation_shortfall: f64,
    /// The disturbance observer's estimate `r` of the unmodelled torque, physical joints (N m or
    /// N; the command holds `-r`; zero while the observer is off).
    pub disturbance: Vec<f64>,
    /// What the safety layer changed this step.
    pub safety: SafetyReport,
    /// Ok, safety active, failed, task degraded or observer limited.
    pub status: Status,
}

impl RuntimeOutputs {
    /// Zero outputs (status ok) for this many physical and virtual joints.
    pub fn new(physical: usize, virtual_joints: usize) -> Self {
        Self {
            tau: vec![0.0; physical],
            tau_external: vec![0.0; physical],
            torque_cost: 0.0,
            sum_abs_tau: 0.0,
            position_error: 0.0,
            orientation_error: 0.0,
            null_space_velocity: 0.0,
            min_singular_value: 0.0,
            singularity_damping: 0.0,
            q_virtual: vec![0.0; virtual_joints],
            qd_virtual: vec![0.0; virtual_joints],
            virtual_limit_excursion: vec![0.0; virtual_joints],
            position_shortfall: 0.0,
            orientation_shortfall: 0.0,
            disturbance: vec![0.0; physical],
            safety: SafetyReport::new(physical),
            status: Status::Ok,
        }
    }

    /// Every value back to zero (status ok, no flag set), without allocating.
    pub fn clear(&mut self) {
        let RuntimeOutputs {
            tau,
            tau_external,
            torque_cost,
            sum_abs_tau,
            position_error,
            orientation_error,
            null_space_velocity,
            min_singular_value,
            singularity_damping,
            q_virtual,
            qd_virtual,
            virtual_limit_excursion,
            position_shortfall,
            orientation_shortfall,
            disturbance,
            safety,
            status,
        } = self;
        for v in [tau, tau_external, q_virtual, qd_virtual, virtual_limit_excursion, disturbance] {
            v.fill(0.0);
        }
        for x in [
            torque_cost,
            sum_abs_tau,
            position_error,
            orientation_error,
            null_space_velocity,
            min_singular_value,
            singularity_damping,
            position_shortfall,
            orientation_shortfall,
        ] {
            *x = 0.0;
        }
        safety.saturated.fill(false);
        safety.rate_limited.fill(false);
        *status = Status::Ok;
    }

    /// Copies `other` into `self` without allocating (same sizes).
    pub fn copy_from(&mut self, other: &RuntimeOutputs) {
        self.tau.copy_from_slice(&other.tau);
        self.tau_external.copy_from_slice(&other.tau_external);
        self.torque_cost = other.torque_cost;
        self.sum_abs_tau = other.sum_abs_tau;
        self.position_error = other.position_error;
        self.orientation_error = other.orientation_error;
        self.null_space_velocity = other.null_space_velocity;
        self.min_singular_value = other.min_singular_value;
        self.singularity_damping = other.singularity_damping;
        self.q_virtual.copy_from_slice(&other.q_virtual);
        self.qd_virtual.copy_from_slice(&other.qd_virtual);
        self.virtual_limit_excursion.copy_from_slice(&other.virtual_limit_excursion);
        self.position_shortfall = other.position_shortfall;
        self.orientation_shortfall = other.orientation_shortfall;
        self.disturbance.copy_from_slice(&other.disturbance);
        self.safety.saturated.copy_from_slice(&other.safety.saturated);
        self.safety.rate_limited.copy_from_slice(&other.safety.rate_limited);
        self.status = other.status;
    }

    /// The value of one output of the table (Booleans 0 or 1, `status` its 1-based item).
    pub fn value(&self, key: OutputKey) -> f64 {
        key.read(self)
    }
}
