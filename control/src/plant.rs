//! A built-in plant: the physical robot, integrated in time.
//!
//! Real joints follow the forward dynamics `M qdd = tau - c - g - J^T nu - D qd` (the environment
//! pushes back with `-nu` on the robot, which must exert `nu`; `D` is the model's joint damping).
//! Virtual joints (Sec. 6.2) are not part of the physical robot: they are the controller's own
//! state, integrated by the controller runtime ([`crate::runtime::virtual_joints`]). The plant
//! holds them still where [`Plant::set_virtual_positions`] puts them (their links are massless, so
//! where they are changes no real joint's motion). The plant records joint-limit (real joints;
//! the runtime reports the virtual ones) and torque-limit violations; it never clips a position.
//!
//! Its actuators ([`PlantActuation`]): `M` holds each joint's armature (the model's), `D` its
//! damping; optionally the applied torque is clamped at each joint's effort limit, as a motor
//! does (the time each joint spends clamped is recorded), and Coulomb friction acts with
//! stiction: a velocity-level friction impulse per joint, bounded by `h F_c`, solved for all
//! joints together by projected Gauss-Seidel on `(M + h D)^-1` (the friction cone of a joint is
//! the interval `[-h F_c, h F_c]`). A joint whose torque is within its friction stays at rest
//! (to the convergence of the sweeps), as with MuJoCo's `frictionloss` (semi-implicit Euler only).

use crate::data::Data;
use crate::dynamics::{crba, rnea_with_wrench};
use crate::error::ModelError;
use crate::linalg::CholeskyFactor;
use crate::model::Model;
use crate::wrench::ExternalWrench;
use nalgebra::{DMatrix, DVector};

/// Time integration scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit Euler with the damping implicit: `(M + h D) qd' = M qd + h (tau - b)`,
    /// `q' = q + h qd'`. Stable for the stiff damping of light wrists at any step.
    SemiImplicitEuler,
    /// Classical fourth-order Runge-Kutta, damping explicit (needs a step well below `M_ii / D_ii`).
    Rk4,
}

impl Integrator {
    /// Every integrator and its name (scenario files, `FromStr`).
    pub const NAMES: [(&'static str, Integrator); 2] = [("semi-implicit-euler", Integrator::SemiImplicitEuler), ("rk4", Integrator::Rk4)];
}

impl std::str::FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Integrator::NAMES
            .iter()
            .find(|(name, _)| *name == s)
            .map(|&(_, integrator)| integrator)
            .ok_or_else(|| format!("unknown integrator \"{s}\", expected \"semi-implicit-euler\" or \"rk4\""))
    }
}

/// How the plant's actuators apply the commanded torque (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlantActuation {
    /// Coulomb friction of each joint (the model's `friction`), with stiction.
    pub friction: bool,
    /// The applied torque is clamped at each joint's effort limit.
    pub clamp_effort: bool,
}

/// Projected Gauss-Seidel sweeps of the friction impulses per plant step.
const FRICTION_SWEEPS: usize = 30;

/// The largest excursion past a limit seen for one joint.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Violation {
    /// Joint index.
    pub joint: usize,
    /// Largest amount past the limit (rad, m, N m or N).
    pub amount: f64,
}

/// The simulated robot.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Joint positions.
    pub q: DVector<f64>,
    /// Joint velocities.
    pub qd: DVector<f64>,
    /// Simulated time (s).
    pub time: f64,
    /// The wrench the robot must exert on its environment (the environment applies `-nu`).
    pub wrench: ExternalWrench,
    integrator: Integrator,
    step: f64,
    dynamics: ForwardDynamics,
    joint_excess: Vec<f64>,
    torque_excess: Vec<f64>,
    actuation: PlantActuation,
    saturated_time: Vec<f64>,
    applied: DVector<f64>,
    // RK4 stages.
    k_q: [DVector<f64>; 4],
    k_qd: [DVector<f64>; 4],
    q_stage: DVector<f64>,
    qd_stage: DVector<f64>,
}

/// Workspace of the forward dynamics.
#[derive(Clone, Debug)]
struct ForwardDynamics {
    data: Data,
    real: Vec<usize>,
    real_mass: DMatrix<f64>,
    factor: CholeskyFactor,
    bias_acceleration: DVector<f64>,
    rhs: DVector<f64>,
    qdd: DVector<f64>,
    // Friction: (M + h D)^-1 of the real joints, the impulses, a column.
    mobility: DMatrix<f64>,
    impulse: DVector<f64>,
    column: DVector<f64>,
}

impl Plant {
    /// A plant at rest at `q0` (or moving with `qd0`), stepping `rate` times per second. The
    /// virtual joints are held at their `q0` with zero velocity (`qd0` is ignored for them).
    pub fn new(
        model: &Model,
        q0: &[f64],
        qd0: &[f64],
        wrench: ExternalWrench,
        integrator: Integrator,
        rate: f64,
    ) -> Result<Self, ModelError> {
        model.check_vector("q0", q0)?;
        model.check_vector("qd0", qd0)?;
        if !(rate.is_finite() && rate > 0.0) {
            return Err(ModelError::NonFinite { what: "plant rate", index: 0, value: rate });
        }
        let n = model.nv();
        let real = model.physical_joints();
        let nr = real.len();
        let zeros = || DVector::zeros(n);
        let mut qd = DVector::from_column_slice(qd0);
        for (i, joint) in model.joints.iter().enumerate() {
            if joint.is_virtual {
                qd[i] = 0.0;
            }
        }
        Ok(Self {
            q: DVector::from_column_slice(q0),
            qd,
            time: 0.0,
            wrench,
            integrator,
            step: 1.0 / rate,
            dynamics: ForwardDynamics {
                data: Data::new(model),
                real,
                real_mass: DMatrix::zeros(nr, nr),
                factor: CholeskyFactor::new(nr),
                bias_acceleration: zeros(),
                rhs: DVector::zeros(nr),
                qdd: zeros(),
                mobility: DMatrix::zeros(nr, nr),
                impulse: DVector::zeros(nr),
                column: DVector::zeros(nr),
            },
            joint_excess: vec![0.0; n],
            torque_excess: vec![0.0; n],
            actuation: PlantActuation::default(),
            saturated_time: vec![0.0; n],
            applied: zeros(),
            k_q: [zeros(), zeros(), zeros(), zeros()],
            k_qd: [zeros(), zeros(), zeros(), zeros()],
            q_stage: zeros(),
            qd_stage: zeros(),
        })
    }

    /// The same plant with these actuators. Friction needs the semi-implicit Euler integrator
    /// (stiction is a velocity-level constraint).
    pub fn with_actuation(mut self, actuation: PlantActuation) -> Result<Self, &'static str> {
        if actuation.friction && self.integrator != Integrator::SemiImplicitEuler {
            return Err("plant Coulomb friction needs the semi-implicit-euler integrator (stiction is a velocity-level constraint)");
        }
        self.actuation = actuation;
        Ok(self)
    }

    /// Puts the virtual joints (in chain order) where the controller has them; they stay there
    /// during [`Plant::advance`].
    pub fn set_virtual_positions(&mut self, model: &Model, q_virtual: &[f64]) -> Result<(), ModelError> {
        let count = model.joints.iter().filter(|j| j.is_virtual).count();
        if q_virtual.len() != count {
            return Err(ModelError::WrongLength { what: "q_virtual", expected: count, actual: q_virtual.len() });
        }
        if let Some(index) = q_virtual.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite { what: "q_virtual", index, value: q_virtual[index] });
        }
        let virtual_joints = model.joints.iter().enumerate().filter(|(_, j)| j.is_virtual).map(|(i, _)| i);
        for (i, &q) in virtual_joints.zip(q_virtual) {
            self.q[i] = q;
        }
        Ok(())
    }

    /// Advances by `duration` (s) under constant `tau` (zero-order hold); virtual joints stay where
    /// they are. Records violations.
    pub fn advance(&mut self, model: &Model, tau: &DVector<f64>, duration: f64) -> Result<(), ModelError> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(ModelError::NonFinite { what: "plant advance duration (must be > 0)", index: 0, value: duration });
        }
        model.check_vector("tau", tau.as_slice())?;
        self.applied.copy_from(tau);
        for (i, joint) in model.joints.iter().enumerate() {
            if !joint.is_virtual && joint.limits.effort > 0.0 {
                let excess = tau[i].abs() - joint.limits.effort;
                self.torque_excess[i] = self.torque_excess[i].max(excess);
                if self.actuation.clamp_effort && excess > 0.0 {
                    self.applied[i] = tau[i].clamp(-joint.limits.effort, joint.limits.effort);
                    self.saturated_time[i] += duration;
                }
            }
        }
        // Moved out and back (no allocation) so the integration can borrow the plant mutably.
        let applied = std::mem::replace(&mut self.applied, DVector::zeros(0));
        let result = self.integrate(model, &applied, duration);
        self.applied = applied;
        result
    }

    fn integrate(&mut self, model: &Model, tau: &DVector<f64>, duration: f64) -> Result<(), ModelError> {
        let substeps = (duration / self.step).round();
        if substeps > crate::limits::MAX_PLANT_STEPS as f64 {
            return Err(ModelError::TooLarge {
                what: "plant steps in one advance",
                value: substeps,
                limit: crate::limits::MAX_PLANT_STEPS as f64,
            });
        }
        let steps = (substeps as usize).max(1);
        let h = duration / steps as f64;
        for _ in 0..steps {
            match self.integrator {
                Integrator::SemiImplicitEuler => {
                    self.dynamics.accelerations(model, &self.wrench, &self.q, &self.qd, tau, h)?;
                    self.qd.axpy(h, &self.dynamics.qdd, 1.0);
                    if self.actuation.friction {
                        self.dynamics.friction_impulses(model, &mut self.qd, h);
                    }
                    self.q.axpy(h, &self.qd, 1.0);
                }
                Integrator::Rk4 => self.rk4_step(model, tau, h)?,
            }
            self.time += h;
            for &i in &self.dynamics.real {
                let joint = &model.joints[i];
                let excess = (joint.limits.lower - self.q[i]).max(self.q[i] - joint.limits.upper);
                self.joint_excess[i] = self.joint_excess[i].max(excess);
            }
        }
        for (what, state) in [("plant q", &self.q), ("plant qd", &self.qd)] {
            if let Some((index, &value)) = state.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(ModelError::NonFinite { what, index, value });
            }
        }
        Ok(())
    }

    fn rk4_step(&mut self, model: &Model, tau: &DVector<f64>, h: f64) -> Result<(), ModelError> {
        let weights = [0.0, 0.5, 0.5, 1.0];
        for s in 0..4 {
            self.q_stage.copy_from(&self.q);
            self.qd_stage.copy_from(&self.qd);
            if s > 0 {
                self.q_stage.axpy(weights[s] * h, &self.k_q[s - 1], 1.0);
                self.qd_stage.axpy(weights[s] * h, &self.k_qd[s - 1], 1.0);
            }
            self.dynamics.accelerations(model, &self.wrench, &self.q_stage, &self.qd_stage, tau, 0.0)?;
            self.k_q[s].copy_from(&self.qd_stage);
            self.k_qd[s].copy_from(&self.dynamics.qdd);
        }
        for s in 0..4 {
            let w = if s == 0 || s == 3 { h / 6.0 } else { h / 3.0 };
            self.q.axpy(w, &self.k_q[s], 1.0);
            self.qd.axpy(w, &self.k_qd[s], 1.0);
        }
        Ok(())
    }

    /// Real joints that went past a position limit, with the largest excursion (rad or m).
    pub fn joint_limit_violations(&self) -> Vec<Violation> {
        violations(&self.joint_excess)
    }

    /// Joints whose commanded torque exceeded the effort limit, with the largest excess (N m or N).
    pub fn torque_limit_violations(&self) -> Vec<Violation> {
        violations(&self.torque_excess)
    }

    /// Time (s) each joint's applied torque was clamped at its effort limit (every joint, chain
    /// order; zeros without [`PlantActuation::clamp_effort`]).
    pub fn saturated_time(&self) -> &[f64] {
        &self.saturated_time
    }
}

impl ForwardDynamics {
    /// Joint accelerations at `(q, qd)` under `tau`, into `self.qdd`; `implicit_step` adds `h D` to
    /// the real-joint mass matrix (semi-implicit damping).
    #[allow(clippy::too_many_arguments)]
    fn accelerations(
        &mut self,
        model: &Model,
        wrench: &ExternalWrench,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &DVector<f64>,
        implicit_step: f64,
    ) -> Result<(), ModelError> {
        // Virtual joints are held (zero velocity and acceleration); their links are massless.
        self.bias_acceleration.fill(0.0);
        rnea_with_wrench(model, &mut self.data, q.as_slice(), qd.as_slice(), self.bias_acceleration.as_slice(), wrench)?;
        crba(model, &mut self.data, q.as_slice())?;
        for (r, &i) in self.real.iter().enumerate() {
            let joint = &model.joints[i];
            self.rhs[r] = tau[i] - self.data.tau[i] - joint.damping * qd[i];
            for (c, &j) in self.real.iter().enumerate() {
                self.real_mass[(r, c)] = self.data.mass_matrix[(i, j)];
            }
            self.real_mass[(r, r)] += implicit_step * joint.damping;
        }
        self.factor.factor(&self.real_mass, "M (plant)")?;
        self.factor.solve_mut(&mut self.rhs);
        self.qdd.copy_from(&self.bias_acceleration);
        for (r, &i) in self.real.iter().enumerate() {
            self.qdd[i] = self.rhs[r];
        }
        Ok(())
    }
}

impl ForwardDynamics {
    /// Coulomb friction with stiction on the velocities `qd` just integrated: impulses
    /// `lambda_r` in `[-h F_r, h F_r]` that bring each joint's velocity towards zero, coupled
    /// through `(M + h D)^-1` (the factor of the last [`ForwardDynamics::accelerations`]), by
    /// projected Gauss-Seidel. Each sweep lowers the kinetic energy, so it converges; a fixed
    /// number of sweeps bounds the time.
    fn friction_impulses(&mut self, model: &Model, qd: &mut DVector<f64>, h: f64) {
        let nr = self.real.len();
        for c in 0..nr {
            self.column.fill(0.0);
            self.column[c] = 1.0;
            self.factor.solve_mut(&mut self.column);
            self.mobility.set_column(c, &self.column);
        }
        self.impulse.fill(0.0);
        for _ in 0..FRICTION_SWEEPS {
            for r in 0..nr {
                let i = self.real[r];
                let bound = h * model.joints[i].friction;
                let a = self.mobility[(r, r)];
                if bound <= 0.0 || a.is_nan() || a <= 0.0 {
                    continue;
                }
                let new = (self.impulse[r] - qd[i] / a).clamp(-bound, bound);
                let change = new - self.impulse[r];
                if change != 0.0 {
                    self.impulse[r] = new;
                    for (c, &j) in self.real.iter().enumerate() {
                        qd[j] += self.mobility[(c, r)] * change;
                    }
                }
            }
        }
    }
}

fn violations(excess: &[f64]) -> Vec<Violation> {
    excess.iter().enumerate().filter(|(_, a)| **a > 0.0).map(|(joint, &amount)| Violation { joint, amount }).collect()
}
