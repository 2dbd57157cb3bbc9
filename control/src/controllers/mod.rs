//! The paper's controllers and its baselines, each one type behind [`Controller`].
//!
//! | method | type | equations |
//! |---|---|---|
//! | `mke` | [`Mke`] | minimum kinetic energy, eq. (14): `W = M`, `zdd = M^-1 (c + tau_R)` |
//! | `mke-damped` | [`MkeDamped`] | eq. (15): null-space damping `beta qd` (the paper's baseline) |
//! | `proposed` | [`Proposed`] | null-space velocity control (16)-(18) towards the WLN motion (24)-(25), `ydot = alpha1 grad h` (26), `ydd` from (31), `W` from (32)-(34) or (37), DLS (7) |
//! | `proposed-descent` | [`ProposedDescent`] | as `proposed` with `ydot = alpha1 W^-1 grad h`, a descent direction of `h` for any `W` |
//!
//! All produce `tau = M qdd + c + g + tau_R` (eq. 8), plus `D (qd + qdd T/2)` when the model's joint
//! damping is compensated. A controller is built for one model and owns its workspace: a step allocates nothing.
//! Its memory (the previous desired velocity, for the backward difference of eq. 25, the blend
//! of each joint's eq. 34 limit term, [`LimitSwitch`], and the optional null-space integral,
//! [`ControllerParams::null_space_integral_gain`]) is explicit, resettable and serialisable
//! ([`ControllerMemory`]).

mod core;
mod mke;
mod proposed;

pub use mke::{Mke, MkeDamped};
pub use proposed::{Proposed, ProposedDescent};

use crate::actuators::{actuators_of, Actuator};
use crate::error::ModelError;
use crate::linalg::Damping;
use crate::model::{FrameId, Model};
use crate::payload::PayloadModel;
use crate::trajectory::TaskReference;
pub use crate::weighting::LimitSwitch;
use crate::wrench::{ExternalWrench, TorqueWeight};
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// The controllers we ship.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Method {
    /// Eq. (14).
    #[serde(rename = "mke")]
    Mke,
    /// Eq. (15).
    #[serde(rename = "mke-damped")]
    MkeDamped,
    /// Sec. 5, literally.
    #[serde(rename = "proposed")]
    Proposed,
    /// Sec. 5 with `ydot = alpha1 W^-1 grad h`.
    #[serde(rename = "proposed-descent")]
    ProposedDescent,
}

impl Method {
    /// Every method, in the order reports list them.
    pub const ALL: [Method; 4] = [Method::Mke, Method::MkeDamped, Method::Proposed, Method::ProposedDescent];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Mke => "mke",
            Method::MkeDamped => "mke-damped",
            Method::Proposed => "proposed",
            Method::ProposedDescent => "proposed-descent",
        }
    }

    /// Whether the method's null-space law descends the torque cost (eqs. 17-18): the proposed
    /// methods. Only they steer the self-motion that a joint held on a torque bound forces
    /// towards postures where the load fits; the runtime meets the bounds through the null
    /// space for them and by the exact clamp alone for the MKE baselines (docs/method.md,
    /// "Torque bounds through the redundancy").
    pub fn minimises_torque(self) -> bool {
        matches!(self, Method::Proposed | Method::ProposedDescent)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown method '{s}'; methods are: {}", Method::ALL.map(Method::name).join(", ")))
    }
}

/// Every parameter of every controller. One table: the scenario files, the FMU and the service fill
/// it; a method ignores the entries it does not use.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerParams {
    /// Task frame (the end effector whose pose is tracked).
    pub task_frame: FrameId,
    /// Task point on the task frame, in its coordinates (m).
    pub task_offset: Vector3<f64>,
    /// The wrench the robot must exert (eqs. 11, 35, 38).
    pub wrench: ExternalWrench,
    /// Task stiffness `Kp` per axis `[x y z rx ry rz]` (1/s^2).
    pub kp: Vector6<f64>,
    /// Task damping `Kd` per axis (1/s).
    pub kd: Vector6<f64>,
    /// Null-space velocity gain `K_N` (1/s), eq. (17).
    pub null_space_gain: f64,
    /// Null-space integral gain `K_I` (1/s^2), beyond the paper (0 = off, the default): eq. (17)
    /// becomes `zdd_N = N (qdd_d + K_N e_N + K_I z_N)` with `z_N = N (z_N + e_N dt)` the integral of
    /// the null-space velocity error (18), so that a constant torque error (a wrong `F_R`) leaves
    /// no steady velocity error `a_N / K_N` and the joints do not drift from `qd_d`. Each
    /// `K_I |z_N,i|` is bounded by `K_N qd_max,i` (anti-windup). Proposed methods only.
    pub null_space_integral_gain: f64,
    /// `alpha_1` of eqs. (26) and (31) (negative to minimise `h`).
    pub alpha1: f64,
    /// `alpha_2` of eq. (31).
    pub alpha2: f64,
    /// Null-space damping `beta` (1/s) of eq. (15).
    pub beta: f64,
    /// Singularity damping of eq. (7).
    pub singularity_damping: Damping,
    /// `gamma` of eq. (32).
    pub joint_limit_gamma: f64,
    /// `A` of eq. (28).
    pub torque_weight: TorqueWeight,
    /// Scale `alpha_1`, `alpha_2` by the share of `||tau_R||` and `||c||` in the load (Sec. 7.1). Off by default.
    pub adaptive_alphas: bool,
    /// Add the model's joint damping to the torque, `D (qd + qdd T/2)`: the velocity expected at the
    /// middle of the control period `T` over which the torque is held. On by default: the plant has it.
    pub compensate_damping: bool,
    /// The actuator facts of each physical joint (chain order) the controller's model is built
    /// with: armature in `M`, damping and friction compensated, effort limits
    /// ([`crate::actuators`]). They must equal the model's ([`ControllerParams::validate`]); the
    /// runtime writes them into its model.
    pub actuators: Vec<Actuator>,
    /// Add the model's Coulomb friction, smoothed, `F_c tanh(v / v_s)` with the mid-period
    /// velocity `v = qd + qdd T/2` ([`crate::actuators::smooth_coulomb`]). Off by default: a URDF's
    /// `<dynamics friction>` is often a guess, and the built-in plant applies friction only when
    /// its scenario asks.
    pub compensate_friction: bool,
    /// `v_s` of the smooth Coulomb friction (rad/s or m/s, > 0).
    pub friction_velocity: f64,
    /// Control period `T` (s): the time a torque is held (zero-order hold) before the next step.
    pub control_period: f64,
    /// Bound on the null-space desired velocity `N_W ydot` (eq. 24) as a fraction of each joint's
    /// velocity limit: when a joint would exceed it, the whole vector is scaled down (its direction,
    /// hence the descent property, is kept). `None` (the default) leaves eq. (24) as the paper has it.
    pub null_velocity_limit: Option<f64>,
    /// Inertia (kg m^2) added to the diagonal of `M` for virtual joints where `M` must be inverted
    /// (the paper's "miniscule values", Sec. 6.2). Torques always use the true `M`.
    pub virtual_inertia: f64,
    /// How the eq. (34) test switches a joint's limit term in `W` (proposed methods). The default,
    /// [`LimitSwitch::Smooth`], blends it in and out over time; [`LimitSwitch::Literal`] is the
    /// paper's on/off rule, which chatters when a joint's velocity changes sign (docs/method.md).
    pub limit_switch: LimitSwitch,
    /// Time constant `T` of the smooth switch (s, > 0; [`LimitSwitch::Smooth`]).
    pub limit_blend_time: f64,
    /// The weight of a payload body that the controller's model carries (its inertia in `M` and
    /// `c`) while `wrench` (`F_R`) already holds that weight: `m g` at the body's centre of mass
    /// ([`crate::payload::PayloadBody::weight`]), cancelled in the torque so it is not counted
    /// twice. `None` (the default, the paper's model): the model has no payload body.
    pub carried_weight: Option<ExternalWrench>,
    /// Which model of a carried payload body the controller's model is: the robot alone (the
    /// default) or the robot carrying the body. The controllers step whatever model they are given;
    /// the runtime builds that model and `carried_weight` from this choice
    /// ([`crate::payload::PayloadModel::controller_model`]).
    pub payload_model: PayloadModel,
    /// A joint-limit guard on the joints' actual positions (proposed methods; beyond the paper,
    /// docs/method.md): within `band` of a limit, a null-space velocity pushes the joint back.
    /// `None` (the default) leaves eq. (24) as the paper has it.
    pub limit_guard: Option<LimitGuard>,
}

/// `v_s` of the smooth Coulomb friction by default (rad/s): `tanh` is within 1 % of the sign
/// beyond 0.027 rad/s, slow against the motions of a task, fast against the noise of a velocity
/// estimate at rest.
pub const DEFAULT_FRICTION_VELOCITY: f64 = 0.01;

/// The joint-limit guard of [`ControllerParams::limit_guard`]: the null-space velocity
/// `N_W g` is added to eq. (24), with `g_i = -speed qd_max_i (S(x_up) - S(x_low))`, where
/// `x = 1 - distance / band` clamped to `[0, 1]` measures how deep joint `i` is
/// in the band next to each limit and `S(x) = 6 x^5 - 15 x^4 + 10 x^3` is a C2 ramp (0 outside
/// the band, `speed` times the velocity limit at and past the limit). It acts on `q`, so it
/// holds the joints off their limits even when a model error makes `qd` drift from `qd_d`
/// (the eq. (32)-(34) weighting only shapes `qd_d`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitGuard {
    /// Width of the band next to each limit (rad or m, > 0; at most half the joint's range is used).
    pub band: f64,
    /// Push-back speed at the limit, as a fraction of the joint's velocity limit (> 0).
    pub speed: f64,
}

impl ControllerParams {
    /// Case-study defaults for a model: Table 2 gains where the paper gives them, our own otherwise.
    pub fn new(model: &Model, wrench: ExternalWrench) -> Self {
        Self {
            task_frame: model.tip,
            task_offset: Vector3::zeros(),
            wrench,
            kp: Vector6::repeat(400.0),
            kd: Vector6::repeat(40.0),
            null_space_gain: 4.0,
            null_space_integral_gain: 0.0,
            alpha1: -10.0 / wrench.force.norm_squared().max(1.0),
            alpha2: 0.05,
            beta: 1.0,
            singularity_damping: Damping { threshold: 0.04, max: 0.01 },
            joint_limit_gamma: 1.0,
            torque_weight: TorqueWeight::Identity,
            adaptive_alphas: false,
            compensate_damping: true,
            actuators: actuators_of(model),
            compensate_friction: false,
            friction_velocity: DEFAULT_FRICTION_VELOCITY,
            control_period: 1e-3,
            null_velocity_limit: None,
            virtual_inertia: 1e-4,
            limit_switch: LimitSwitch::default(),
            limit_blend_time: crate::weighting::DEFAULT_LIMIT_BLEND_TIME,
            carried_weight: None,
            payload_model: PayloadModel::Wrench,
            limit_guard: None,
        }
    }

    /// Checks sizes and signs against the model.
    pub fn validate(&self, model: &Model) -> Result<(), ControlError> {
        let bad = |field: &'static str, problem: String| Err(ControlError::BadParameter { field, problem });
        if self.task_frame.0 >= model.frames.len() {
            return bad("task_frame", format!("frame #{} does not exist", self.task_frame.0));
        }
        self.wrench.validate().map_err(ControlError::Model)?;
        for frame in [
            Some(self.wrench.at),
            match self.wrench.axes {
                crate::wrench::WrenchAxes::Frame(f) => Some(f),
                crate::wrench::WrenchAxes::Base => None,
            },
        ]
        .into_iter()
        .flatten()
        {
            if frame.0 >= model.frames.len() {
                return bad("wrench", format!("frame #{} does not exist", frame.0));
            }
        }
        // Virtual joints are torque-free (Sec. 6.2): a load on a link they move could not be held.
        if let Some(b) = model.frame(self.wrench.at).body {
            if let Some(j) = (0..=b).find(|&j| model.joints[j].is_virtual) {
                return bad(
                    "wrench",
                    format!(
                        "acts at frame '{}', which virtual joint '{}' moves; apply it at a frame of the last real link",
                        model.frame(self.wrench.at).name,
                        model.joints[j].name
                    ),
                );
            }
        }
        if let Some(weight) = &self.carried_weight {
            weight.validate().map_err(ControlError::Model)?;
            let frames = [Some(weight.at), if let crate::wrench::WrenchAxes::Frame(f) = weight.axes { Some(f) } else { None }];
            if frames.into_iter().flatten().any(|f| f.0 >= model.frames.len()) {
                return bad("carried_weight", "names a frame the model does not have".into());
            }
        }
        self.torque_weight.check(model).map_err(ControlError::Model)?;
        if self.kp.iter().chain(self.kd.iter()).any(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad("kp/kd", "gains must be finite and >= 0".into());
        }
        for (field, v) in [
            ("null_space_gain", self.null_space_gain),
            ("null_space_integral_gain", self.null_space_integral_gain),
            ("beta", self.beta),
            ("joint_limit_gamma", self.joint_limit_gamma),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("must be finite and >= 0, got {}", crate::limits::num(v)));
            }
        }
        if self.joint_limit_gamma == 0.0 {
            return bad("joint_limit_gamma", "must be > 0".into());
        }
        for (field, v) in [("alpha1", self.alpha1), ("alpha2", self.alpha2)] {
            if !v.is_finite() {
                return bad(field, format!("must be finite, got {}", crate::limits::num(v)));
            }
        }
        if let Some(f) = self.null_velocity_limit {
            if !(f.is_finite() && f > 0.0) {
                return bad("null_velocity_limit", format!("must be a positive fraction of the velocity limits, got {f}"));
            }
        }
        if let Some(g) = self.limit_guard {
            if !(g.band.is_finite() && g.band > 0.0) {
                return bad("limit_guard.band", format!("must be a width > 0 (rad or m), got {}", crate::limits::num(g.band)));
            }
            if !(g.speed.is_finite() && g.speed > 0.0) {
                return bad(
                    "limit_guard.speed",
                    format!("must be a positive fraction of the velocity limits, got {}", crate::limits::num(g.speed)),
                );
            }
        }
        if !(self.control_period.is_finite() && self.control_period > 0.0) {
            return bad("control_period", format!("must be > 0, got {}", crate::limits::num(self.control_period)));
        }
        if !(self.virtual_inertia.is_finite() && self.virtual_inertia > 0.0) {
            return bad("virtual_inertia", format!("must be > 0, got {}", crate::limits::num(self.virtual_inertia)));
        }
        if self.limit_switch == LimitSwitch::Smooth {
            let time = self.limit_blend_time;
            if !(time.is_finite() && time > 0.0) {
                return bad("limit_blend_time", format!("the blend time of limit_switch = smooth must be > 0 s, got {time}"));
            }
        }
        if !(self.friction_velocity.is_finite() && self.friction_velocity > 0.0) {
            return bad("friction_velocity", format!("must be > 0 (rad/s or m/s), got {}", crate::limits::num(self.friction_velocity)));
        }
        let physical = model.physical_joints();
        if self.actuators.len() != physical.len() {
            return bad("actuators", format!("{} given for {} physical joints", self.actuators.len(), physical.len()));
        }
        for (&i, a) in physical.iter().zip(&self.actuators) {
            let name = &model.joints[i].name;
            if let Some((field, value, range)) = a.invalid() {
                return bad(
                    "actuators",
                    format!("joint '{name}': {field} must be a finite number {range}, got {}", crate::limits::num(value)),
                );
            }
            if *a != Actuator::of(model, i) {
                return bad(
                    "actuators",
                    format!("joint '{name}': the facts differ from the model's; build the model with them (actuators::with_actuators)"),
                );
            }
        }
        let d = self.singularity_damping;
        if !(d.threshold.is_finite() && d.threshold >= 0.0 && d.max.is_finite() && d.max >= 0.0) {
            return bad("singularity_damping", "threshold and max must be finite and >= 0".into());
        }
        Ok(())
    }
}

/// What a controller reads each step.
#[derive(Clone, Copy, Debug)]
pub struct ControlInput<'a> {
    /// Time (s), finite; backward differences use the time since the previous step and are skipped
    /// when it is less than half a control period (a repeated or early step).
    pub time: f64,
    /// Joint positions (n).
    pub q: &'a [f64],
    /// Joint velocities (n).
    pub qd: &'a [f64],
    /// Desired pose, twist and acceleration of the task frame.
    pub reference: &'a TaskReference,
}

/// What a controller writes each step. Sized once by [`ControlOutput::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct ControlOutput {
    /// Joint torques `tau` (N m; 0 for virtual joints, whose links carry no load), eq. (8).
    pub tau: DVector<f64>,
    /// Commanded joint accelerations `qdd` (rad/s^2); the plant integrates virtual joints from these.
    pub qdd: DVector<f64>,
    /// `tau_R = J^T R_i nu_i` (eq. 11).
    pub tau_external: DVector<f64>,
    /// Torque cost `h` (eq. 28).
    pub torque_cost: f64,
    /// Task position error `|p_d - p|` (m).
    pub position_error: f64,
    /// Task orientation error `|log(R_d R^T)|` (rad).
    pub orientation_error: f64,
    /// `|N qd|`, the joint velocity in the null space of `J` (rad/s).
    pub null_space_velocity: f64,
    /// A lower bound on the smallest singular value of the task Jacobian, within a factor
    /// sqrt(6) of it; exact whenever it is below the DLS threshold (see
    /// [`crate::linalg::FactoredPseudoInverse`]).
    pub min_singular_value: f64,
    /// DLS damping applied to `J^+` (eq. 7).
    pub singularity_damping: f64,
    /// The task Jacobian `J` of this step (6 x n).
    pub jacobian: Matrix6xX<f64>,
    /// `d tau / d qdd` of this step's torque (n x n): `M` with the armature, plus on the diagonal
    /// `D T/2` and the smoothed friction's slope when they are compensated
    /// ([`crate::saturation`] moves the torque along it).
    pub torque_slope: DMatrix<f64>,
}

impl ControlOutput {
    /// Buffers for n joints.
    pub fn new(n: usize) -> Self {
        Self {
            tau: DVector::zeros(n),
            qdd: DVector::zeros(n),
            tau_external: DVector::zeros(n),
            torque_cost: 0.0,
            position_error: 0.0,
            orientation_error: 0.0,
            null_space_velocity: 0.0,
            min_singular_value: 0.0,
            singularity_damping: 0.0,
            jacobian: Matrix6xX::zeros(n),
            torque_slope: DMatrix::zeros(n, n),
        }
    }
}

/// Why a step failed. The controller's state is unchanged by a failed step.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// Wrong sizes, NaN inputs, a matrix that should be positive definite is not.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A parameter out of range.
    #[error("parameter {field}: {problem}")]
    BadParameter {
        /// Which parameter.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A controller stepped with a model of another size than it was built for.
    #[error("controller built for {expected} joints was stepped with a {actual}-joint model")]
    WrongModel {
        /// Joints at construction.
        expected: usize,
        /// Joints now.
        actual: usize,
    },
    /// The computed torque is not finite (never returned as a torque).
    #[error("computed {what} is not finite at joint {joint}")]
    NonFiniteOutput {
        /// `tau` or `qdd`.
        what: &'static str,
        /// Joint index.
        joint: usize,
    },
    /// Memory from another method or model.
    #[error("controller memory does not fit: {0}")]
    BadMemory(String),
}

/// Version of [`ControllerMemory`]'s layout.
pub const MEMORY_VERSION: u32 = 3;

/// A controller's own state between steps, for save and restore (FMU state, service snapshots).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerMemory {
    /// Layout version, [`MEMORY_VERSION`].
    pub version: u32,
    /// The method that wrote it.
    pub method: Method,
    /// Whether a previous step exists (else backward differences are zero).
    pub has_previous: bool,
    /// Time of the previous step (s).
    pub previous_time: f64,
    /// Previous desired joint velocity `qd_d` (eq. 24), n entries; empty for MKE.
    pub previous_desired_velocity: Vec<f64>,
    /// Previous eq. (34) pattern: which joints were approaching a limit; empty for MKE.
    pub previous_limit_pattern: Vec<bool>,
    /// Previous blend `s_i` of each joint's limit term in `W` ([`LimitSwitch::Smooth`]; with the
    /// literal rule, the pattern as 0/1); empty for MKE.
    pub previous_limit_blend: Vec<f64>,
    /// Previous rate `ds_i/dt` of the blend (1/s); empty for MKE.
    pub previous_limit_blend_rate: Vec<f64>,
    /// Previous integral `z_N` of the null-space velocity error (rad), the state of
    /// [`ControllerParams::null_space_integral_gain`] (zero while it is off); empty for MKE.
    pub previous_null_integral: Vec<f64>,
}

impl ControllerMemory {
    /// The memory of `method` with no previous step and empty vectors (a stateless method's whole
    /// memory; the buffer [`Controller::memory_into`] fills for the others).
    pub fn empty(method: Method) -> Self {
        ControllerMemory {
            version: MEMORY_VERSION,
            method,
            has_previous: false,
            previous_time: 0.0,
            previous_desired_velocity: Vec::new(),
            previous_limit_pattern: Vec::new(),
            previous_limit_blend: Vec::new(),
            previous_limit_blend_rate: Vec::new(),
            previous_null_integral: Vec::new(),
        }
    }

    /// Makes this the [`ControllerMemory::empty`] memory of `method` in place, keeping the vectors'
    /// capacity (allocation-free). Destructured, so a new field cannot be forgotten here.
    pub fn clear_to(&mut self, method: Method) {
        let ControllerMemory {
            version,
            method: m,
            has_previous,
            previous_time,
            previous_desired_velocity,
            previous_limit_pattern,
            previous_limit_blend,
            previous_limit_blend_rate,
            previous_null_integral,
        } = self;
        *version = MEMORY_VERSION;
        *m = method;
        *has_previous = false;
        *previous_time = 0.0;
        previous_desired_velocity.clear();
        previous_limit_pattern.clear();
        previous_limit_blend.clear();
        previous_limit_blend_rate.clear();
        previous_null_integral.clear();
    }
}

/// One control law: state and target in, joint torques and diagnostics out.
///
/// A controller is built for one model and must be stepped with that model: its workspace caches
/// kinematics per q, and a model of another size is refused ([`ControlError::WrongModel`]).
pub trait Controller: Send {
    /// Which method this is.
    fn method(&self) -> Method;
    /// Computes the answer to `input` into `out` without changing the memory: computing twice for
    /// the same input gives the same output. Allocation-free; on error `out` is unspecified and the
    /// memory unchanged (and nothing is left to [`Controller::commit`]).
    fn compute(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<(), ControlError>;
    /// Makes the last successful [`Controller::compute`] the previous step of the next one (the
    /// memory advances). Does nothing after a failed compute or when nothing was computed since the
    /// last commit.
    fn commit(&mut self);
    /// [`Controller::compute`] then [`Controller::commit`]: one step of a closed loop.
    fn step(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<(), ControlError> {
        self.compute(model, input, out)?;
        self.commit();
        Ok(())
    }
    /// Forgets the memory (as at the first step).
    fn reset(&mut self);
    /// Writes the memory into `out`, reusing its vectors (cleared, then filled). Allocation-free
    /// when `out`'s vectors have the capacity, as one made by [`Controller::memory`] of this
    /// controller has: a transaction saves the memory this way into a buffer allocated once.
    /// An uncommitted compute is not part of the memory.
    fn memory_into(&self, out: &mut ControllerMemory);
    /// A copy of the memory ([`Controller::memory_into`] a new buffer; allocates).
    fn memory(&self) -> ControllerMemory {
        let mut memory = ControllerMemory::empty(self.method());
        self.memory_into(&mut memory);
        memory
    }
    /// Restores memory saved by [`Controller::memory`] (or [`Controller::memory_into`]) of the
    /// same method and model size, checked in full before anything changes. Drops an uncommitted
    /// compute. Allocation-free when it succeeds (only an error allocates, for its message).
    fn restore(&mut self, memory: &ControllerMemory) -> Result<(), ControlError>;
    /// The parameters in use.
    fn params(&self) -> &ControllerParams;
    /// Replaces the parameters after checking them against `model` (on error nothing changes).
    /// Drops an uncommitted compute: the next step computes again. Allocates (a copy of `A`).
    fn set_params(&mut self, model: &Model, params: ControllerParams) -> Result<(), ControlError>;
    /// Replaces the force and moment of the wrench (a measured wrench), keeping its frame, axes and
    /// every other parameter (so `alpha_1` stays as configured). Refuses non-finite values.
    /// Allocation-free.
    fn set_wrench(&mut self, force: Vector3<f64>, moment: Vector3<f64>) -> Result<(), ControlError>;
}

/// Builds the controller for `method` (allocates its workspace once).
///
/// ```
/// use brace_control::controllers::{make_controller, ControlInput, ControlOutput, ControllerParams, Method};
/// use brace_control::trajectory::TaskReference;
/// use brace_control::{forward_kinematics, frame_pose, Data, ExternalWrench, Model, WrenchAxes};
/// use nalgebra::Vector3;
/// let model = Model::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap();
/// // Case study 1: hold 60 N up at the hand (eq. 35).
/// let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
/// let mut controller = make_controller(Method::ProposedDescent, &model, ControllerParams::new(&model, nu)).unwrap();
/// let q = [0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0];
/// let mut data = Data::new(&model);
/// forward_kinematics(&model, &mut data, &q).unwrap();
/// let hand = frame_pose(&model, &data, model.tip);
/// let hold = TaskReference::hold(hand.translation, hand.rotation);
/// let mut out = ControlOutput::new(model.nv());
/// controller.step(&model, &ControlInput { time: 0.0, q: &q, qd: &[0.0; 7], reference: &hold }, &mut out).unwrap();
/// // At rest on target the torque holds gravity and the payload: tau = g + J^T nu (+ what the
/// // null-space motion asks for, which starts at zero acceleration here).
/// assert!(out.tau.iter().all(|t| t.is_finite()));
/// approx::assert_relative_eq!(out.tau_external[0], 0.0, epsilon = 1e-12);
/// ```
pub fn make_controller(method: Method, model: &Model, params: ControllerParams) -> Result<Box<dyn Controller>, ControlError> {
    Ok(match method {
        Method::Mke => Box::new(Mke::new(model, params)?),
        Method::MkeDamped => Box::new(MkeDamped::new(model, params)?),
        Method::Proposed => Box::new(Proposed::new(model, params)?),
        Method::ProposedDescent => Box::new(ProposedDescent::new(model, params)?),
    })
}
