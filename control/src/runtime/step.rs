//! One control period: the answer to the inputs (`outputs`), the commit and the virtual joints'
//! integration (`advance`), both as one transaction (`step`), and the reset.

use super::error::RuntimeError;
use super::outputs::{RuntimeOutputs, Status};
use super::{safety, virtual_joints, Runtime, MAX_SUB_STEPS, MAX_TIME};
use crate::controllers::ControlInput;
use crate::observer;
use nalgebra::{Vector3, Vector6};

/// A shortfall above this (m/s^2 or rad/s^2) makes the status `task_degraded`; below it the task
/// counts as kept (rounding, and the damping of directions that are nearly lost).
pub const SHORTFALL_TOLERANCE: f64 = 1e-6;

impl Runtime {
    /// The last outputs computed (or restored), whether or not they still answer the inputs.
    pub fn last_outputs(&self) -> &RuntimeOutputs {
        &self.state.outputs
    }

    /// Whether [`Runtime::last_outputs`] answer the current inputs at `time`.
    pub fn outputs_current(&self, time: f64) -> bool {
        self.state.outputs_valid && self.state.outputs_time.to_bits() == time.to_bits()
    }

    /// The controller's answer to the current inputs at `time` (s since the start): computed once
    /// per set of inputs, idempotent, never advances the memory. Allocation-free.
    pub fn outputs(&mut self, time: f64) -> Result<&RuntimeOutputs, RuntimeError> {
        if !self.outputs_current(time) {
            self.compute(time)?;
        }
        Ok(&self.state.outputs)
    }

    fn compute(&mut self, time: f64) -> Result<(), RuntimeError> {
        if !(time.is_finite() && time.abs() <= MAX_TIME) {
            return Err(RuntimeError::BadTime { what: "time", value: time, problem: "must be finite and within 1e10 s of the start" });
        }
        match self.compute_inner(time) {
            Ok(()) => {
                self.state.outputs_valid = true;
                self.pending = true;
                self.state.outputs_time = time;
                Ok(())
            }
            Err(e) => {
                // No torque is given: the outputs hold no half-computed (maybe absurd) values.
                self.state.outputs.clear();
                self.fill_virtual_outputs();
                self.state.outputs_valid = false;
                self.pending = false;
                self.state.outputs.status = Status::Failed;
                Err(e)
            }
        }
    }

    fn compute_inner(&mut self, time: f64) -> Result<(), RuntimeError> {
        let reference = if self.options.external_reference {
            match self.reference_checked {
                Some(r) => r,
                None => {
                    let r = self.state.reference.to_task_reference()?;
                    self.reference_checked = Some(r);
                    r
                }
            }
        } else {
            self.trajectory.sample(time)
        };
        if self.options.external_wrench {
            let [fx, fy, fz, mx, my, mz] = self.state.wrench;
            self.controller
                .set_wrench(Vector3::new(fx, fy, fz), Vector3::new(mx, my, mz))
                .map_err(|source| RuntimeError::Control { time, source })?;
        }
        let s = &mut self.state;
        for (v, &i) in self.virtual_index.iter().enumerate() {
            s.q[i] = s.virtual_joints.q[v];
            s.qd[i] = s.virtual_joints.qd[v];
        }
        let input = ControlInput { time, q: &s.q, qd: &s.qd, reference: &reference };
        self.controller.compute(&self.model, &input, &mut self.control_out).map_err(|source| RuntimeError::Control { time, source })?;
        let out = &mut self.control_out;
        let previous = s.previous_tau_time.map(|t| (s.previous_tau.as_slice(), time - t));
        // The observer's estimate from the plant's answer to the torque committed last; the
        // command then holds -r, before the bounds (which may move it onto other joints).
        let observer_limited = observer::estimate(
            &self.options.observer,
            &s.observer,
            &s.qd,
            previous.map_or(0.0, |(_, dt)| dt),
            &out.torque_slope,
            &self.physical,
            &self.observer_bound,
            &mut s.outputs.disturbance,
        );
        for (k, &i) in self.physical.iter().enumerate() {
            out.tau[i] -= s.outputs.disturbance[k];
        }
        let safety_options = &self.options.safety;
        let mut shortfall = Vector6::zeros();
        let through_null_space = safety_options.null_space_saturation && self.options.method.minimises_torque();
        if through_null_space {
            safety::bounds(safety_options, &self.effort, previous, &mut self.physical_lower, &mut self.physical_upper);
            for (k, &i) in self.physical.iter().enumerate() {
                self.lower[i] = self.physical_lower[k];
                self.upper[i] = self.physical_upper[k];
            }
            shortfall = self
                .saturation
                .apply(&out.jacobian, &out.torque_slope, &self.lower, &self.upper, out.tau.as_mut_slice(), out.qdd.as_mut_slice())
                .shortfall;
        }
        let o = &mut s.outputs;
        for (k, &i) in self.physical.iter().enumerate() {
            o.tau[k] = out.tau[i];
            o.tau_external[k] = out.tau_external[i];
        }
        safety::apply(safety_options, &self.effort, previous, &mut o.tau, &mut o.safety);
        if through_null_space {
            // A joint held on a bound counts as changed by the layer, whichever bound it was.
            for (k, &i) in self.physical.iter().enumerate() {
                if self.saturation.held(i) {
                    let e = self.effort[k];
                    if safety_options.saturate_effort && e.is_finite() && o.tau[k].abs() == e {
                        o.safety.saturated[k] = true;
                    } else {
                        o.safety.rate_limited[k] = true;
                    }
                }
            }
        }
        // What the model's torque for the commanded qdd was and what is sent differ by this.
        for (k, &i) in self.physical.iter().enumerate() {
            self.observer_gap[k] = out.tau[i] + o.disturbance[k] - o.tau[k];
        }
        // What the last clamp (all of the bounds' work for the MKE methods, a rounding's worth
        // after the null-space saturation) takes from the task acceleration.
        if o.safety.acted() {
            self.clamp_change.fill(0.0);
            for (k, &i) in self.physical.iter().enumerate() {
                self.clamp_change[i] = o.tau[k] - out.tau[i];
            }
            shortfall += self.saturation.clamp_shortfall(&out.jacobian, &out.torque_slope, &self.clamp_change);
        }
        o.position_shortfall = shortfall.fixed_rows::<3>(0).norm();
        o.orientation_shortfall = shortfall.fixed_rows::<3>(3).norm();
        o.sum_abs_tau = o.tau.iter().map(|t| t.abs()).sum();
        o.torque_cost = out.torque_cost;
        o.position_error = out.position_error;
        o.orientation_error = out.orientation_error;
        o.null_space_velocity = out.null_space_velocity;
        o.min_singular_value = out.min_singular_value;
        o.singularity_damping = out.singularity_damping;
        o.status = if o.position_shortfall > SHORTFALL_TOLERANCE || o.orientation_shortfall > SHORTFALL_TOLERANCE {
            Status::TaskDegraded
        } else if observer_limited {
            Status::ObserverLimited
        } else if o.safety.acted() {
            Status::SafetyActive
        } else {
            Status::Ok
        };
        self.fill_virtual_outputs();
        // Nothing non-finite or absurd leaves the step (the declarations' plausibility bounds).
        self.plausible.outputs(&self.variables, &self.state.outputs)
    }

    pub(crate) fn fill_virtual_outputs(&mut self) {
        let s = &mut self.state;
        for (v, &i) in self.virtual_index.iter().enumerate() {
            let q = s.virtual_joints.q[v];
            let limits = &self.model.joints[i].limits;
            s.outputs.q_virtual[v] = q;
            s.outputs.qd_virtual[v] = s.virtual_joints.qd[v];
            s.outputs.virtual_limit_excursion[v] = virtual_joints::limit_excursion(limits.lower, limits.upper, q);
        }
    }

    /// Commits the memory of the answer at `time` (computing it if stale) and integrates the
    /// virtual joints over `[time, time + h]`. On error nothing changes. Allocation-free. The
    /// outputs keep their values ([`Runtime::last_outputs`]) but no longer count as current.
    pub fn advance(&mut self, time: f64, h: f64) -> Result<(), RuntimeError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(RuntimeError::BadTime { what: "step", value: h, problem: "must be finite and > 0" });
        }
        if h / self.plant_step > MAX_SUB_STEPS {
            return Err(RuntimeError::BadTime { what: "step", value: h, problem: "needs more than 1e7 virtual-joint sub-steps" });
        }
        if !(self.outputs_current(time) && self.pending) {
            self.compute(time)?;
        }
        self.virtual_scratch.copy_from(&self.state.virtual_joints);
        virtual_joints::integrate(
            &self.model,
            &self.virtual_index,
            &mut self.virtual_scratch,
            self.control_out.qdd.as_slice(),
            self.integrator,
            self.plant_step,
            h,
        );
        if let Some(v) = self.virtual_scratch.q.iter().chain(self.virtual_scratch.qd.iter()).position(|x| !x.is_finite()) {
            let joint = self.virtual_names[v % self.virtual_names.len().max(1)].clone();
            return Err(RuntimeError::NonFiniteState { joint, time });
        }
        self.controller.commit();
        self.pending = false;
        let s = &mut self.state;
        s.virtual_joints.copy_from(&self.virtual_scratch);
        s.previous_tau.copy_from_slice(&s.outputs.tau);
        s.previous_tau_time = Some(time);
        let observer = &mut s.observer;
        observer.estimate.copy_from_slice(&s.outputs.disturbance);
        observer.previous_qd.copy_from_slice(&s.qd);
        observer.previous_qdd.copy_from_slice(self.control_out.qdd.as_slice());
        observer.previous_gap.copy_from_slice(&self.observer_gap);
        observer.has_previous = true;
        s.outputs_valid = false;
        s.time = time + h;
        s.steps += 1;
        Ok(())
    }

    /// One closed-loop step as a transaction: when `from` is given, [`Runtime::advance`] over
    /// `[from, time]`; then the measured wrench (if given) and state; then the answer at `time`.
    /// Allocation-free (an error allocates only its message).
    ///
    /// On any error the runtime and its controller are put back as before the call: the whole run
    /// state and the controller memory, so the commit of the answer at `from` done by the advance
    /// is undone too. The next `step(Some(from), ..)` then advances from `from` exactly as if the
    /// failed call never came: same torques, bit for bit, as a runtime that never saw it. One
    /// thing is not kept: the controller's uncommitted answer at `from` (its scratch may have been
    /// overwritten by the failed compute), so that advance computes the answer at `from` again
    /// (the same one, from the same inputs and memory) before committing it.
    pub fn step(
        &mut self,
        from: Option<f64>,
        time: f64,
        q: &[f64],
        qd: &[f64],
        wrench: Option<&[f64; 6]>,
    ) -> Result<&RuntimeOutputs, RuntimeError> {
        self.save_undo(from.is_some());
        let advanced = match from {
            Some(t0) => {
                // On error advance changes nothing.
                self.advance(t0, time - t0)?;
                Some(t0)
            }
            None => None,
        };
        let result = match wrench {
            Some(w) => self.set_wrench(w),
            None => Ok(()),
        }
        .and_then(|_| self.set_state(q, qd))
        .and_then(|_| self.compute(time));
        match result {
            Ok(()) => Ok(&self.state.outputs),
            Err(e) => {
                self.undo_step(advanced);
                Err(e)
            }
        }
    }

    /// Saves the run state into the preallocated undo record; the controller memory only when the
    /// step advances (only an advance commits).
    fn save_undo(&mut self, advances: bool) {
        let u = &mut self.undo;
        if advances {
            self.controller.memory_into(&mut u.controller);
        }
        u.state.copy_from(&self.state);
        u.qdd.copy_from_slice(self.control_out.qdd.as_slice());
        u.pending = self.pending;
    }

    /// Puts back what [`Runtime::save_undo`] saved. `advanced`: the advance from this time
    /// succeeded (and committed its answer).
    fn undo_step(&mut self, advanced: Option<f64>) {
        let u = &self.undo;
        self.state.copy_from(&u.state);
        self.control_out.qdd.as_mut_slice().copy_from_slice(&u.qdd);
        self.reference_checked = None;
        if self.options.external_wrench {
            // A failed compute may have handed the new wrench to the controller; the saved one is
            // finite (it was accepted), so this cannot fail.
            let [fx, fy, fz, mx, my, mz] = u.state.wrench;
            let _ = self.controller.set_wrench(Vector3::new(fx, fy, fz), Vector3::new(mx, my, mz));
        }
        match advanced {
            Some(t0) => {
                // Undo the advance's commit. The memory was written by this controller into a
                // buffer of its sizes, so the restore passes its checks and allocates nothing.
                let restored = self.controller.restore(&u.controller);
                debug_assert!(restored.is_ok(), "restoring the saved controller memory: {restored:?}");
                // The restored outputs answer the restored inputs at t0 if they did before the
                // call. The controller no longer holds that answer uncommitted (restore drops
                // it), so the next advance from t0 computes it again.
                self.state.outputs_valid = u.state.outputs_valid && u.state.outputs_time.to_bits() == t0.to_bits();
                self.pending = false;
            }
            None => {
                // The failed compute dropped whatever the controller had pending.
                self.state.outputs_valid = u.state.outputs_valid && !u.pending;
                self.pending = false;
            }
        }
    }

    /// Back to the start: controller memory, virtual joints, safety memory, time, and the inputs
    /// at their start values. Tunables and options are kept.
    pub fn reset(&mut self) {
        self.controller.reset();
        self.state.copy_from(&self.start);
        self.virtual_scratch.copy_from(&self.start.virtual_joints);
        self.reference_checked = self.state.reference.to_task_reference().ok();
        self.pending = false;
    }
}
