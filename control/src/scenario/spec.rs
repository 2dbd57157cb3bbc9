//! The scenario file as written: one type per section, unknown keys rejected. A key that takes one
//! of a few names is read into an enum here (an unknown name is refused with the key and every
//! accepted name); the other values are checked when the file is resolved ([`super::Scenario`]).

use crate::controllers::LimitSwitch;
use crate::payload::PayloadModel;
use crate::plant::Integrator;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::marker::PhantomData;

/// `[wrench]`: what the robot must exert, eqs. (35) and (38).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchSpec {
    /// Frame (link) the wrench acts at.
    pub frame: String,
    /// `"base"` or the name of the frame whose axes `force` and `moment` are given in.
    pub axes: WrenchAxesSpec,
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
    #[serde(default)]
    pub torque_weight: TorqueWeightSpec,
    /// Sec. 7.1 adaptive alphas.
    #[serde(default)]
    pub adaptive_alphas: bool,
    /// Compensate the model's joint damping.
    #[serde(default = "default_true")]
    pub compensate_damping: bool,
    /// Compensate the model's Coulomb friction, smoothed (off by default).
    #[serde(default)]
    pub compensate_friction: bool,
    /// `v_s` of the smooth Coulomb friction (rad/s or m/s).
    #[serde(default = "default_friction_velocity")]
    pub friction_velocity: f64,
    /// Bound on the null-space desired velocity, as a fraction of the joint velocity limits (off when absent).
    #[serde(default)]
    pub null_velocity_limit: Option<f64>,
    /// Regularising inertia of virtual joints (kg m^2).
    #[serde(default = "default_virtual_inertia")]
    pub virtual_inertia: f64,
    /// How the eq. (34) test switches the limit terms of `W`: `"smooth"` (default, blended in time)
    /// or `"literal"` (the paper's on/off rule).
    #[serde(default, deserialize_with = "choice")]
    pub limit_switch: LimitSwitch,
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
    #[serde(default, deserialize_with = "choice")]
    pub payload_model: PayloadModel,
}

fn default_true() -> bool {
    true
}
fn default_friction_velocity() -> f64 {
    crate::controllers::DEFAULT_FRICTION_VELOCITY
}
fn default_one() -> f64 {
    1.0
}
fn default_virtual_inertia() -> f64 {
    1e-4
}
fn default_limit_blend_time() -> f64 {
    crate::weighting::DEFAULT_LIMIT_BLEND_TIME
}

/// `[actuators.<joint>]`: the actuator facts of one physical joint, each overriding the URDF's
/// (damping, friction, effort) or adding to it (armature). Absent keys keep the URDF's value.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Reflected rotor inertia (kg m^2 or kg), >= 0.
    pub armature: Option<f64>,
    /// Viscous damping (N m s/rad or N s/m), >= 0.
    pub damping: Option<f64>,
    /// Coulomb friction (N m or N), >= 0.
    pub friction: Option<f64>,
    /// Effort limit (N m or N), > 0.
    pub effort: Option<f64>,
}

/// `[plant]`: how the built-in plant's actuators differ from the controller's model (the plant
/// only; a controller built from the scenario never reads it). Every key is optional: by default
/// the plant has the model's armature and damping, no Coulomb friction and no torque clamp.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Apply each joint's Coulomb friction (stiction included).
    #[serde(default)]
    pub friction: bool,
    /// Clamp the applied torque at each joint's effort limit, as a motor does.
    #[serde(default)]
    pub clamp_effort: bool,
    /// The plant's armature is the model's times this (>= 0).
    #[serde(default = "default_one")]
    pub armature_scale: f64,
    /// The plant's damping is the model's times this (>= 0).
    #[serde(default = "default_one")]
    pub damping_scale: f64,
    /// The plant's Coulomb friction is the model's times this (>= 0).
    #[serde(default = "default_one")]
    pub friction_scale: f64,
    /// The `[wrench]` the plant applies (the payload's weight) is the scenario's times this (>= 0;
    /// not with a `[payload]` body, which the plant carries instead).
    #[serde(default = "default_one")]
    pub wrench_scale: f64,
}

impl Default for PlantSpec {
    fn default() -> Self {
        PlantSpec { friction: false, clamp_effort: false, armature_scale: 1.0, damping_scale: 1.0, friction_scale: 1.0, wrench_scale: 1.0 }
    }
}

/// `[safety]`: the runtime's safety layer as this scenario's controllers start with it (a shell
/// may tighten it; an override of `safety.*` sets it).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySpec {
    /// Saturate every commanded torque at its joint's effort limit (an exact clamp, last).
    #[serde(default)]
    pub saturate_effort: bool,
    /// Largest torque change per second per joint (N m/s, > 0), e.g. 1000 as libfranka allows.
    #[serde(default)]
    pub torque_rate_limit: Option<f64>,
    /// Meet those bounds through the redundancy first: a joint that would pass one is held on it
    /// and the others take its share through the task's null space (docs/method.md).
    #[serde(default)]
    pub null_space_saturation: bool,
}

/// `[observer]`: the disturbance observer of the unmodelled joint torque ([`crate::observer`]).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverSpec {
    /// Its bandwidth `K_O` (1/s, > 0).
    pub gain: f64,
    /// Its bound, a fraction of each joint's effort limit, in (0, 1].
    pub limit: f64,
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
    #[serde(deserialize_with = "choice")]
    pub integrator: Integrator,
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
    /// Actuator facts by joint name (optional).
    #[serde(default)]
    pub actuators: std::collections::BTreeMap<String, ActuatorSpec>,
    /// The built-in plant's actuators (optional).
    #[serde(default)]
    pub plant: PlantSpec,
    /// The safety layer (optional; off when absent).
    #[serde(default)]
    pub safety: SafetySpec,
    /// The disturbance observer (optional; off when absent).
    #[serde(default)]
    pub observer: Option<ObserverSpec>,
}

/// `wrench.axes`: the base's axes, or those of a frame named in the file (checked on resolving).
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(from = "String")]
pub enum WrenchAxesSpec {
    /// `"base"`.
    Base,
    /// Any other name: a frame.
    Frame(String),
}

impl From<String> for WrenchAxesSpec {
    fn from(name: String) -> Self {
        if name == "base" {
            WrenchAxesSpec::Base
        } else {
            WrenchAxesSpec::Frame(name)
        }
    }
}

/// `controller.torque_weight`: a name or one weight per joint.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum TorqueWeightSpec {
    /// `"identity"` (the default): `A = I`.
    #[default]
    Identity,
    /// `"capacity"`: `A = diag(1 / tau_max^2)`.
    Capacity,
    /// A list: `A = diag(list)`.
    Diagonal(Vec<f64>),
}

/// A key that takes one of a closed set of names, each read into a value.
trait Choice: Sized + Clone + 'static {
    /// The key, dotted, as errors name it.
    const FIELD: &'static str;
    /// Every accepted name and its value.
    const NAMES: &'static [(&'static str, Self)];
}

impl Choice for Integrator {
    const FIELD: &'static str = "timing.integrator";
    const NAMES: &'static [(&'static str, Self)] = &Integrator::NAMES;
}

impl Choice for LimitSwitch {
    const FIELD: &'static str = "controller.limit_switch";
    const NAMES: &'static [(&'static str, Self)] = &LimitSwitch::NAMES;
}

impl Choice for PayloadModel {
    const FIELD: &'static str = "controller.payload_model";
    const NAMES: &'static [(&'static str, Self)] = &PayloadModel::NAMES;
}

impl Choice for TorqueWeightSpec {
    const FIELD: &'static str = "controller.torque_weight";
    const NAMES: &'static [(&'static str, Self)] = &[("identity", TorqueWeightSpec::Identity), ("capacity", TorqueWeightSpec::Capacity)];
}

/// The accepted names of `T`, quoted, then `more`: `"a" or "b"`, `"a", "b" or more`.
fn expected<T: Choice>(more: Option<&str>) -> String {
    let mut items: Vec<String> = T::NAMES.iter().map(|(name, _)| format!("\"{name}\"")).collect();
    items.extend(more.map(str::to_string));
    match items.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// The value `T` names `name`, or an error naming the key, the value and every accepted name.
fn pick<T: Choice, E: de::Error>(name: &str, more: Option<&str>) -> Result<T, E> {
    T::NAMES.iter().find(|(n, _)| *n == name).map(|(_, value)| value.clone()).ok_or_else(|| {
        E::custom(format_args!("field `{}`: unknown value \"{}\", expected {}", T::FIELD, super::short(name), expected::<T>(more)))
    })
}

/// Reads a [`Choice`] from its name (`deserialize_with`); a value that is no string is refused
/// with the accepted names.
fn choice<'de, D: Deserializer<'de>, T: Choice>(d: D) -> Result<T, D::Error> {
    struct Name<T>(PhantomData<T>);
    impl<T: Choice> Visitor<'_> for Name<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str(&expected::<T>(None))
        }
        fn visit_str<E: de::Error>(self, name: &str) -> Result<T, E> {
            pick(name, None)
        }
    }
    d.deserialize_str(Name(PhantomData))
}

/// What `torque_weight` takes besides the names.
const PER_JOINT: &str = "a list of one weight per joint";

impl<'de> Deserialize<'de> for TorqueWeightSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct NameOrList;
        impl<'de> Visitor<'de> for NameOrList {
            type Value = TorqueWeightSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(&expected::<TorqueWeightSpec>(Some(PER_JOINT)))
            }
            fn visit_str<E: de::Error>(self, name: &str) -> Result<TorqueWeightSpec, E> {
                pick(name, Some(PER_JOINT))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<TorqueWeightSpec, A::Error> {
                let mut weights = Vec::new();
                while let Some(w) = seq.next_element::<f64>()? {
                    weights.push(w);
                }
                Ok(TorqueWeightSpec::Diagonal(weights))
            }
        }
        d.deserialize_any(NameOrList)
    }
}
