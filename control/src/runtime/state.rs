//! The run state: everything a step changes apart from the controller's memory, as one value.
//!
//! The snapshot carries one [`RunState`], the undo record of a transactional step saves one
//! (with the controller memory) and a reset copies the start state into it: a new field is saved,
//! restored and reset by all three, because [`RunState::copy_from`] destructures the value and
//! does not compile until the field is copied.

use super::inputs::ExternalReference;
use super::outputs::RuntimeOutputs;
use super::virtual_joints::VirtualJointState;
use crate::controllers::ControllerMemory;
use crate::observer::ObserverState;
use serde::{Deserialize, Serialize};

/// What the runtime changes as it runs, sized once.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunState {
    /// Joint positions, every joint of the model in chain order; the virtual entries are copied
    /// from `virtual_joints` before each computation.
    pub q: Vec<f64>,
    /// Joint velocities, as `q`.
    pub qd: Vec<f64>,
    /// The measured wrench input `[f; m]`.
    pub wrench: [f64; 6],
    /// The reference input.
    pub reference: ExternalReference,
    /// The virtual joints (the runtime integrates them).
    pub virtual_joints: VirtualJointState,
    /// The torque committed last (physical joints), for the rate limit.
    pub previous_tau: Vec<f64>,
    /// When it was committed; `None` before the first advance.
    pub previous_tau_time: Option<f64>,
    /// End of the last advance (s).
    pub time: f64,
    /// Advances since the start.
    pub steps: u64,
    /// The last outputs (what a shell shows until an input changes).
    pub outputs: RuntimeOutputs,
    /// The disturbance observer's memory.
    pub observer: ObserverState,
    /// Whether `outputs` answer the current inputs at `outputs_time`.
    pub outputs_valid: bool,
    /// The time of `outputs`.
    pub outputs_time: f64,
}

impl RunState {
    /// Copies `other` into `self` without allocating (same sizes).
    pub fn copy_from(&mut self, other: &RunState) {
        let RunState {
            q,
            qd,
            wrench,
            reference,
            virtual_joints,
            previous_tau,
            previous_tau_time,
            time,
            steps,
            outputs,
            observer,
            outputs_valid,
            outputs_time,
        } = self;
        q.copy_from_slice(&other.q);
        qd.copy_from_slice(&other.qd);
        *wrench = other.wrench;
        *reference = other.reference;
        virtual_joints.copy_from(&other.virtual_joints);
        previous_tau.copy_from_slice(&other.previous_tau);
        *previous_tau_time = other.previous_tau_time;
        *time = other.time;
        *steps = other.steps;
        outputs.copy_from(&other.outputs);
        observer.copy_from(&other.observer);
        *outputs_valid = other.outputs_valid;
        *outputs_time = other.outputs_time;
    }

    /// Why `self` cannot stand for a state shaped like `like` (sizes), or holds non-finite
    /// numbers; `None` when it can.
    pub fn misfit(&self, like: &RunState) -> Option<String> {
        let o = &self.outputs;
        let l = &like.outputs;
        let vj = &self.virtual_joints;
        let sizes = [
            ("q", self.q.len(), like.q.len()),
            ("qd", self.qd.len(), like.qd.len()),
            ("virtual_joints.q", vj.q.len(), like.virtual_joints.q.len()),
            ("virtual_joints.qd", vj.qd.len(), like.virtual_joints.qd.len()),
            ("virtual_joints.max_excursion", vj.max_excursion.len(), like.virtual_joints.max_excursion.len()),
            ("previous_tau", self.previous_tau.len(), like.previous_tau.len()),
            ("outputs.tau", o.tau.len(), l.tau.len()),
            ("outputs.tau_external", o.tau_external.len(), l.tau_external.len()),
            ("outputs.q_virtual", o.q_virtual.len(), l.q_virtual.len()),
            ("outputs.qd_virtual", o.qd_virtual.len(), l.qd_virtual.len()),
            ("outputs.virtual_limit_excursion", o.virtual_limit_excursion.len(), l.virtual_limit_excursion.len()),
            ("outputs.safety.saturated", o.safety.saturated.len(), l.safety.saturated.len()),
            ("outputs.safety.rate_limited", o.safety.rate_limited.len(), l.safety.rate_limited.len()),
            ("outputs.disturbance", o.disturbance.len(), l.disturbance.len()),
        ];
        if let Some((field, got, want)) = sizes.iter().find(|(_, got, want)| got != want) {
            return Some(format!("{field} has {got} entries, this robot needs {want}"));
        }
        if let Err(problem) = self.observer.fits(like.q.len(), like.previous_tau.len()) {
            return Some(problem.to_string());
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let numbers: [(&str, bool); 10] = [
            ("q", finite(&self.q)),
            ("qd", finite(&self.qd)),
            ("wrench", finite(&self.wrench)),
            ("virtual_joints", finite(&vj.q) && finite(&vj.qd) && finite(&vj.max_excursion)),
            ("previous_tau", finite(&self.previous_tau) && self.previous_tau_time.is_none_or(f64::is_finite)),
            ("time", self.time.is_finite()),
            ("outputs_time", self.outputs_time.is_finite()),
            ("outputs.tau", finite(&o.tau) && finite(&o.tau_external) && finite(&o.disturbance)),
            (
                "outputs",
                [o.torque_cost, o.sum_abs_tau, o.position_error, o.orientation_error, o.null_space_velocity, o.min_singular_value]
                    .iter()
                    .all(|x| x.is_finite())
                    && [o.singularity_damping, o.position_shortfall, o.orientation_shortfall].iter().all(|x| x.is_finite()),
            ),
            ("outputs.virtual", finite(&o.q_virtual) && finite(&o.qd_virtual) && finite(&o.virtual_limit_excursion)),
        ];
        numbers.iter().find(|(_, ok)| !ok).map(|(field, _)| format!("{field} holds a non-finite number"))
    }
}

/// What [`super::Runtime::step`] puts back when its step fails, in buffers allocated once: the
/// run state, the controller's memory (which the advance commits), the commanded accelerations
/// the advance integrates, and whether the controller held an uncommitted answer.
#[derive(Clone, Debug)]
pub(crate) struct StepUndo {
    pub(crate) state: RunState,
    pub(crate) controller: ControllerMemory,
    pub(crate) qdd: Vec<f64>,
    pub(crate) pending: bool,
}
