//! The scenario file as written: one type per section, unknown keys rejected. Values are checked
//! when the file is resolved ([`super::Scenario`]), except the shape TOML gives.

use serde::Deserialize;

/// `[wrench]`: what the robot must exert, eqs. (35) and (38).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchSpec {
    /// Frame (link) the wrench acts at.
    pub frame: String,
    /// `"base"` or the name of the frame whose axes `force` and `moment` are given in.
    pub axes: String,
    /// Force (N).
    pub force: Vec<f64>,
    /// Moment (N m).
    #[serde(default)]
    pub moment: Option<Vec<f64>>,
}

/// `[payload]`: a rigid body carried at a frame (optional). With one, the plant's dynamics include
/// the body, weight and all, and the plant does not apply `[wrench]`; the controller keeps the
/// wrench as `F_R` (eq. 35) and, with `controller.payload_model = "inertia"`, also the body's
/// inertia in its `M` and `c`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    /// Frame (link) it is attached to.
    pub frame: String,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the frame's coordinates (m); the frame origin when absent.
    #[serde(default)]
    pub com: Option<Vec<f64>>,
    /// Inertia about the centre of mass, frame axes: `[ixx, iyy, izz, ixy, ixz, iyz]` (kg m^2).
    pub inertia: Vec<f64>,
}

/// `[start]`: the initial configuration, given directly or as a pose solved by IK.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Joint positions (rad).
    pub q: Option<Vec<f64>>,
    /// Task-frame position (m, base frame) for IK.
    pub position: Option<Vec<f64>>,
    /// Task-frame orientation, URDF roll-pitch-yaw (rad), for IK.
    pub rpy: Option<Vec<f64>>,
    /// IK seed (rad).
    pub seed: Option<Vec<f64>>,
}

/// One `[[waypoints]]` entry.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// Time (s).
    pub time: f64,
    /// Displacement from the start position (m, base axes). Exclusive with `position`.
    pub offset: Option<Vec<f64>>,
    /// Absolute position (m, base frame).
    pub position: Option<Vec<f64>>,
    /// Orientation as roll-pitch-yaw (rad); the start orientation when absent.
    pub rpy: Option<Vec<f64>>,
}

/// `[controller]`: gains and method parameters (Tables 2 and 4).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Task stiffness per axis [x y z rx ry rz] (1/s^2).
    pub kp: Vec<f64>,
    /// Task damping per axis (1/s).
    pub kd: Vec<f64>,
    /// K_N of eq. (17) (1/s).
    pub null_space_gain: f64,
    /// Null-space integral gain K_I (1/s^2), beyond the paper; 0 (the default) is off.
    #[serde(default)]
    pub null_space_integral_gain: f64,
    /// alpha_1 times F_R^2: alpha_1 = alpha1_fr2 / |F_R|^2 (Tables 2 and 4 give it so).
    pub alpha1_fr2: f64,
    /// alpha_2 of eq. (31).
    pub alpha2: f64,
    /// beta of eq. (15) (1/s).
    pub beta: f64,
    /// gamma of eq. (32).
    pub joint_limit_gamma: f64,
    /// DLS threshold on the smallest singular value (eq. 7).
    pub dls_threshold: f64,
    /// DLS damping at a singularity (eq. 7).
    pub dls_max: f64,
    /// `A` of eq. (28): `"identity"` (Tables 2, 4), `"capacity"` (A = diag(1 / tau_max^2)) or a
    /// list of one positive weight per joint (A = diag(list)).
    #[serde(default = "default_weight")]
    pub torque_weight: TorqueWeightSpec,
    /// Sec. 7.1 adaptive alphas.
    #[serde(default)]
    pub adaptive_alphas: bool,
    /// Compensate the model's joint damping.
    #[serde(default = "default_true")]
    pub compensate_damping: bool,
    /// Bound on the null-space desired velocity, as a fraction of the joint velocity limits (off when absent).
    #[serde(default)]
    pub null_velocity_limit: Option<f64>,
    /// Regularising inertia of virtual joints (kg m^2).
    #[serde(default = "default_virtual_inertia")]
    pub virtual_inertia: f64,
    /// How the eq. (34) test switches the limit terms of `W`: `"smooth"` (default, blended in time)
    /// or `"literal"` (the paper's on/off rule).
    #[serde(default = "default_limit_switch")]
    pub limit_switch: String,
    /// Time constant of the smooth blend (s).
    #[serde(default = "default_limit_blend_time")]
    pub limit_blend_time: f64,
    /// Joint-limit guard (proposed methods, beyond the paper): width of the band next to each
    /// limit (rad or m). Given together with `limit_guard_speed`; off when both are absent.
    #[serde(default)]
    pub limit_guard_band: Option<f64>,
    /// Joint-limit guard: push-back speed at a limit as a fraction of the joint's velocity limit.
    #[serde(default)]
    pub limit_guard_speed: Option<f64>,
    /// The controller's model of a `[payload]`: `"wrench"` (default, the paper: only `F_R`) or
    /// `"inertia"` (also the body's inertia in `M` and `c`; its weight stays in `F_R`).
    #[serde(default = "default_payload_model")]
    pub payload_model: String,
}

/// `controller.torque_weight`: a name or one weight per joint.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum TorqueWeightSpec {
    /// `"identity"` or `"capacity"`.
    Name(String),
    /// `A = diag(list)`.
    Diagonal(Vec<f64>),
}

fn default_weight() -> TorqueWeightSpec {
    TorqueWeightSpec::Name("identity".into())
}
fn default_true() -> bool {
    true
}
fn default_virtual_inertia() -> f64 {
    1e-4
}
fn default_payload_model() -> String {
    "wrench".into()
}
fn default_limit_switch() -> String {
    "smooth".into()
}
fn default_limit_blend_time() -> f64 {
    crate::weighting::DEFAULT_LIMIT_BLEND_TIME
}

/// `[timing]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingSpec {
    /// Simulated duration (s).
    pub duration: f64,
    /// Controller rate (Hz).
    pub control_rate: f64,
    /// Plant integration rate (Hz), a multiple of the control rate.
    pub plant_rate: f64,
    /// `"semi-implicit-euler"` or `"rk4"`.
    pub integrator: String,
    /// Rate of the rows written to timeseries.csv (Hz).
    pub record_rate: f64,
}

/// The file as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name.
    pub name: String,
    /// One line on what it is.
    pub description: String,
    /// URDF path, relative to the scenario file.
    pub robot: String,
    /// Base frame.
    pub base: String,
    /// Task frame (the tracked end effector; also the tip of the chain).
    pub task_frame: String,
    /// Timing.
    pub timing: TimingSpec,
    /// Load.
    pub wrench: WrenchSpec,
    /// A payload body (optional).
    #[serde(default)]
    pub payload: Option<PayloadSpec>,
    /// Start.
    pub start: StartSpec,
    /// Waypoints of the task frame.
    pub waypoints: Vec<WaypointSpec>,
    /// Gains.
    pub controller: ControllerSpec,
}
