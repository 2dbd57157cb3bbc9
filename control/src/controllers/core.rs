//! What every method computes each step: dynamics terms, the task Jacobian and its derivative,
//! the task-space acceleration command, `J^+` and the final torque.

use super::{ControlError, ControlInput, ControlOutput, ControllerParams};
use crate::actuators::smooth_coulomb;
use crate::data::Data;
use crate::dynamics::{coriolis, crba, rnea, rnea_with_wrench};
use crate::error::ModelError;
use crate::kinematics::{forward_velocities, frame_jacobian, frame_jacobian_time_derivative, frame_pose};
use crate::linalg::{CholeskyFactor, FactoredPseudoInverse, Weighting};
use crate::model::Model;
use crate::trajectory::orientation_error;
use crate::wrench::{torque_cost, torque_cost_gradient};
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector6};

/// Workspace shared by the methods; sized once for a model.
#[derive(Clone, Debug)]
pub(crate) struct Core {
    pub params: ControllerParams,
    pub data: Data,
    /// Task Jacobian J (6 x n).
    pub jacobian: Matrix6xX<f64>,
    /// Its time derivative Jdot (6 x n).
    pub jacobian_dot: Matrix6xX<f64>,
    /// Jdot qd.
    pub jdot_qd: Vector6<f64>,
    /// Task twist J qd.
    pub twist: Vector6<f64>,
    /// Commanded task acceleration xdd = xdd_d + Kd (xd_d - xd) + Kp e.
    pub task_acceleration: Vector6<f64>,
    /// M(q), the true (possibly singular) mass matrix.
    pub mass: DMatrix<f64>,
    /// M with `virtual_inertia` on the virtual joints' diagonal, for inversion.
    pub mass_regularised: DMatrix<f64>,
    /// Cholesky factor of `mass_regularised`.
    pub mass_factor: CholeskyFactor,
    /// c(q, qd), when asked for.
    pub coriolis: DVector<f64>,
    pub tau_external: DVector<f64>,
    /// grad h (only filled when asked).
    pub gradient: DVector<f64>,
    pub torque_cost: f64,
    /// Unweighted (damped) J^+, factored.
    pub pinv: FactoredPseudoInverse,
    /// qd as a vector.
    pub joint_velocity: DVector<f64>,
    /// Scratch vector (n).
    pub scratch: DVector<f64>,
}

impl Core {
    /// See [`super::Controller::set_params`].
    pub fn set_params(&mut self, model: &Model, params: ControllerParams) -> Result<(), ControlError> {
        params.validate(model)?;
        self.params = params;
        Ok(())
    }

    /// See [`super::Controller::set_wrench`].
    pub fn set_wrench(&mut self, force: nalgebra::Vector3<f64>, moment: nalgebra::Vector3<f64>) -> Result<(), ControlError> {
        if let Some(index) = force.iter().chain(moment.iter()).position(|v| !v.is_finite()) {
            let value = if index < 3 { force[index] } else { moment[index - 3] };
            return Err(ModelError::NonFinite { what: "wrench", index, value }.into());
        }
        self.params.wrench.force = force;
        self.params.wrench.moment = moment;
        Ok(())
    }

    pub fn new(model: &Model, params: ControllerParams) -> Self {
        let n = model.nv();
        Self {
            params,
            data: Data::new(model),
            jacobian: Matrix6xX::zeros(n),
            jacobian_dot: Matrix6xX::zeros(n),
            jdot_qd: Vector6::zeros(),
            twist: Vector6::zeros(),
            task_acceleration: Vector6::zeros(),
            mass: DMatrix::zeros(n, n),
            mass_regularised: DMatrix::zeros(n, n),
            mass_factor: CholeskyFactor::new(n),
            coriolis: DVector::zeros(n),
            tau_external: DVector::zeros(n),
            gradient: DVector::zeros(n),
            torque_cost: 0.0,
            pinv: FactoredPseudoInverse::new(n),
            joint_velocity: DVector::zeros(n),
            scratch: DVector::zeros(n),
        }
    }

    /// Fills every shared quantity for this step. `with_gradient` also computes grad h (eqs. 29-30),
    /// `with_coriolis` the vector c(q, qd).
    pub fn prepare(
        &mut self,
        model: &Model,
        input: &ControlInput<'_>,
        out: &mut ControlOutput,
        with_gradient: bool,
        with_coriolis: bool,
    ) -> Result<(), ControlError> {
        let (q, qd) = (input.q, input.qd);
        let n = self.joint_velocity.len();
        if model.nv() != n {
            return Err(ControlError::WrongModel { expected: n, actual: model.nv() });
        }
        model.check_vector("q", q)?;
        model.check_vector("qd", qd)?;
        if !input.time.is_finite() {
            return Err(ModelError::NonFinite { what: "time", index: 0, value: input.time }.into());
        }
        for (what, len) in [("out.tau", out.tau.len()), ("out.qdd", out.qdd.len()), ("out.tau_external", out.tau_external.len())] {
            if len != n {
                return Err(ModelError::WrongLength { what, expected: n, actual: len }.into());
            }
        }
        let p = &self.params;
        // tau_R (eq. 11) and, for the proposed methods, h and grad h (eqs. 28-30).
        if with_gradient {
            self.torque_cost = torque_cost_gradient(model, &mut self.data, q, &p.wrench, &p.torque_weight)?;
            self.gradient.copy_from(&self.data.torque_cost_gradient);
        } else {
            self.torque_cost = torque_cost(model, &mut self.data, q, &p.wrench, &p.torque_weight)?;
        }
        self.tau_external.copy_from(&self.data.external_torque);

        // Task kinematics (eqs. 2-3).
        forward_velocities(model, &mut self.data, q, qd)?;
        frame_jacobian(model, &mut self.data, p.task_frame, &p.task_offset);
        self.jacobian.copy_from(&self.data.jacobian);
        frame_jacobian_time_derivative(model, &self.data, p.task_frame, &p.task_offset, &mut self.jacobian_dot);
        self.joint_velocity.copy_from_slice(qd);
        self.jdot_qd.gemv(1.0, &self.jacobian_dot, &self.joint_velocity, 0.0);
        self.twist.gemv(1.0, &self.jacobian, &self.joint_velocity, 0.0);

        // Task-space tracking: xdd = xdd_d + Kd (xd_d - xd) + Kp e, e = [p_d - p; log(R_d R^T)].
        let pose = frame_pose(model, &self.data, p.task_frame);
        let position = pose.transform_point(&p.task_offset);
        let reference = input.reference;
        let position_error = reference.position - position;
        let rotation_error = orientation_error(&reference.rotation, &pose.rotation);
        let error =
            Vector6::new(position_error.x, position_error.y, position_error.z, rotation_error.x, rotation_error.y, rotation_error.z);
        self.task_acceleration = reference.acceleration + p.kd.component_mul(&(reference.twist - self.twist)) + p.kp.component_mul(&error);
        out.position_error = position_error.norm();
        out.orientation_error = rotation_error.norm();

        // Dynamics (eq. 8).
        crba(model, &mut self.data, q)?;
        self.mass.copy_from(&self.data.mass_matrix);
        self.mass_regularised.copy_from(&self.mass);
        for (i, joint) in model.joints.iter().enumerate() {
            if joint.is_virtual {
                self.mass_regularised[(i, i)] += p.virtual_inertia;
            }
        }
        self.mass_factor.factor(&self.mass_regularised, "M")?;
        if with_coriolis {
            coriolis(model, &mut self.data, q, qd)?;
            self.coriolis.copy_from(&self.data.coriolis);
        }

        // Unweighted, damped J^+ (eqs. 5-7 with W = I); |N qd| as a diagnostic.
        self.pinv.compute(&self.jacobian, Weighting::Identity, p.singularity_damping)?;
        self.pinv.project_null(&self.jacobian, &self.joint_velocity, &mut self.scratch);
        out.null_space_velocity = self.scratch.norm();
        out.min_singular_value = self.pinv.min_singular_value;
        out.singularity_damping = self.pinv.damping;
        out.torque_cost = self.torque_cost;
        out.tau_external.copy_from(&self.tau_external);
        Ok(())
    }

    /// `tau = M qdd + c + g + tau_R (+ D v + F_c tanh(v / v_s), v = qd + qdd T/2)` (eq. 8 with
    /// the actuator terms of [`crate::actuators`]; `M` holds the armature) into `out.tau`, `qdd` taken from
    /// `out.qdd`; `M qdd + c + g` in one RNEA pass. Refuses non-finite results.
    pub fn finish(&mut self, model: &Model, q: &[f64], qd: &[f64], out: &mut ControlOutput) -> Result<(), ControlError> {
        if let Some(joint) = out.qdd.iter().position(|v| !v.is_finite()) {
            return Err(ControlError::NonFiniteOutput { what: "qdd", joint });
        }
        match &self.params.carried_weight {
            // The model carries a payload body whose weight F_R (tau_external) already holds.
            Some(weight) => rnea_with_wrench(model, &mut self.data, q, qd, out.qdd.as_slice(), weight)?,
            None => rnea(model, &mut self.data, q, qd, out.qdd.as_slice())?,
        };
        out.tau.copy_from(&self.data.tau);
        out.tau += &self.tau_external;
        out.jacobian.copy_from(&self.jacobian);
        out.torque_slope.copy_from(&self.mass);
        // The torque is held for one period while the velocity changes by about qdd T: damping
        // and friction use the mid-period velocity, else light joints with strong damping see an
        // error of D qdd T / M_ii.
        let half = 0.5 * self.params.control_period;
        if self.params.compensate_damping {
            for (i, joint) in model.joints.iter().enumerate() {
                out.tau[i] += joint.damping * (qd[i] + half * out.qdd[i]);
                out.torque_slope[(i, i)] += joint.damping * half;
            }
        }
        if self.params.compensate_friction {
            let smoothing = self.params.friction_velocity;
            // Virtual joints have no actuator (Sec. 6.2).
            for (i, joint) in model.joints.iter().enumerate().filter(|(_, j)| !j.is_virtual) {
                let v = qd[i] + half * out.qdd[i];
                out.tau[i] += smooth_coulomb(joint.friction, v, smoothing);
                if joint.friction != 0.0 {
                    // d/dqdd of F tanh(v / v_s): F T / (2 v_s) sech^2(v / v_s).
                    let t = (v / smoothing).tanh();
                    out.torque_slope[(i, i)] += joint.friction * half / smoothing * (1.0 - t * t);
                }
            }
        }
        if let Some(joint) = out.tau.iter().position(|v| !v.is_finite()) {
            return Err(ControlError::NonFiniteOutput { what: "tau", joint });
        }
        Ok(())
    }
}
