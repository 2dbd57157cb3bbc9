//! Scenario files (TOML): robot, task, wrench, gains, start configuration, timing.
//!
//! A scenario is read into [`ScenarioFile`] (the file's exact shape, unknown keys rejected) and
//! resolved into a [`Scenario`] (a loaded model, a trajectory, controller parameters). Every error
//! names the field and the expected form. Paths are relative to the scenario file.

use crate::controllers::ControllerParams;
use crate::ik::inverse_kinematics;
use crate::kinematics::{forward_kinematics, frame_pose};
use crate::limits;
use crate::linalg::Damping;
use crate::model::Model;
use crate::payload::PayloadBody;
use crate::plant::Integrator;
use crate::trajectory::{Trajectory, Waypoint};
use crate::wrench::{ExternalWrench, TorqueWeight, WrenchAxes};
use crate::Data;
use nalgebra::{DVector, Matrix3, Rotation3, Vector3, Vector6};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A scenario file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read scenario: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax or shape (the message names the key, line and expected type).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// Parser message.
        message: String,
    },
    /// A field with a wrong value.
    #[error("{file}: field `{field}`: {problem}")]
    Field {
        /// The file.
        file: PathBuf,
        /// Dotted field path.
        field: String,
        /// What is wrong and the expected form.
        problem: String,
    },
    /// The robot file named by the scenario.
    #[error("{file}: field `robot`: {source}")]
    Urdf {
        /// The scenario file.
        file: PathBuf,
        /// What is wrong with the robot.
        source: Box<crate::UrdfError>,
    },
}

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

/// A resolved scenario, ready to simulate.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Where it came from.
    pub file: PathBuf,
    /// The robot.
    pub model: Model,
    /// The payload body, if the scenario has one.
    pub payload: Option<PayloadBody>,
    /// The plant's model: `model` carrying the payload body, or `model` itself.
    pub plant_model: Model,
    /// The wrench the plant applies: `params.wrench`, or none (zero) when the payload body is in
    /// `plant_model` (its weight must not count twice).
    pub plant_wrench: ExternalWrench,
    /// The controllers' model: `model`, or `plant_model` with `payload_model = "inertia"` (then
    /// `params.carried_weight` cancels the body's weight, which `F_R` holds).
    pub controller_model: Model,
    /// Controller parameters shared by every method.
    pub params: ControllerParams,
    /// Task trajectory.
    pub trajectory: Trajectory,
    /// Start configuration.
    pub q0: Vec<f64>,
    /// Duration (s).
    pub duration: f64,
    /// Controller rate (Hz).
    pub control_rate: f64,
    /// Plant rate (Hz).
    pub plant_rate: f64,
    /// Plant integrator.
    pub integrator: Integrator,
    /// Recording rate (Hz).
    pub record_rate: f64,
}

impl Scenario {
    /// `Some(time of the last waypoint)` when the run stops before it: the task is cut short
    /// (reports say so).
    pub fn cut_short(&self) -> Option<f64> {
        let end = self.trajectory.end_time();
        (end > self.duration).then_some(end)
    }

    /// Reads (at most [`limits::MAX_SCENARIO_BYTES`]) and resolves a scenario file. `robot` is
    /// relative to the directory of the file itself: a symbolic link to a scenario is followed
    /// first, so the robot is found beside the real file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = limits::read_text_bounded(path, limits::MAX_SCENARIO_BYTES, "scenario").map_err(|e| match e {
            limits::ReadError::Io(source) => ScenarioError::Io { file: path.to_path_buf(), source },
            other => ScenarioError::Parse { file: path.to_path_buf(), message: other.to_string() },
        })?;
        let spec = parse(&text, path)?;
        let real = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        resolve(spec, path, real.parent().unwrap_or(Path::new(".")))
    }

    /// Resolves scenario text; `path` locates the robot file (relative to `path`'s directory,
    /// without following links) and labels errors.
    pub fn from_str(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        if text.len() as u64 > limits::MAX_SCENARIO_BYTES {
            return Err(ScenarioError::Parse {
                file: path.to_path_buf(),
                message: format!("is larger than the limit of {} bytes (scenario)", limits::MAX_SCENARIO_BYTES),
            });
        }
        resolve(parse(text, path)?, path, path.parent().unwrap_or(Path::new(".")))
    }
}

/// TOML into [`ScenarioFile`]; the error gives line, column, the parser's message and a short
/// excerpt of the line (never the whole line: one-line files can be megabytes long).
fn parse(text: &str, path: &Path) -> Result<ScenarioFile, ScenarioError> {
    toml::from_str(text).map_err(|e| {
        let message = limits::excerpt(e.message().trim(), 4 * limits::EXCERPT_CHARS);
        let message = match e.span() {
            Some(span) => {
                let (line, column) = limits::line_column(text, span.start);
                format!("line {line}, column {column}: {message} (at `{}`)", limits::line_excerpt(text, span.start))
            }
            None => message,
        };
        ScenarioError::Parse { file: path.to_path_buf(), message }
    })
}

/// A fixed-length list of finite numbers, or an error naming the field and the expected form.
fn fixed<const N: usize>(path: &Path, field: &str, form: &str, values: &[f64]) -> Result<[f64; N], ScenarioError> {
    let error = |problem: String| ScenarioError::Field { file: path.to_path_buf(), field: field.to_string(), problem };
    let array: [f64; N] = values.try_into().map_err(|_| error(format!("expected {N} numbers {form}, got {}", values.len())))?;
    if let Some(v) = array.iter().find(|v| !v.is_finite()) {
        return Err(error(format!("expected finite numbers {form}, got {v}")));
    }
    Ok(array)
}

/// A number that must be finite and within `[min, inf)` (`strict`: `> min`), or an error naming
/// the field, its value and the expected form.
fn at_least(path: &Path, field: &str, value: f64, min: f64, strict: bool) -> Result<f64, ScenarioError> {
    let ok = value.is_finite() && if strict { value > min } else { value >= min };
    if ok {
        return Ok(value);
    }
    let form = if strict { format!("a finite number > {min}") } else { format!("a finite number >= {min}") };
    Err(ScenarioError::Field { file: path.to_path_buf(), field: field.to_string(), problem: format!("expected {form}, got {value}") })
}

fn resolve(spec: ScenarioFile, path: &Path, dir: &Path) -> Result<Scenario, ScenarioError> {
    let field = |name: &str, problem: String| ScenarioError::Field { file: path.to_path_buf(), field: name.to_string(), problem };
    let short = |text: &str| limits::excerpt(text, limits::EXCERPT_CHARS);

    // Timing first: it needs no robot, and a run that cannot be done is refused before any work.
    let t = &spec.timing;
    limits::run_size(t.duration, t.control_rate, t.plant_rate, t.record_rate).map_err(|e| field(e.field, e.problem))?;
    let integrator: Integrator = t.integrator.parse().map_err(|e: String| field("timing.integrator", short(&e)))?;

    let model = Model::from_urdf_file(dir.join(&spec.robot), &spec.base, &spec.task_frame)
        .map_err(|source| ScenarioError::Urdf { file: path.to_path_buf(), source: Box::new(source) })?;
    let n = model.nv();
    if n == 0 {
        return Err(field(
            "task_frame",
            format!("\"{}\" is fixed to base \"{}\": the chain between them has no moving joint; expected a link below the base that joints move", short(&spec.task_frame), short(&spec.base)),
        ));
    }
    let frame = |name: &str, key: &str| model.frame_id(name).map_err(|e| field(key, e.to_string()));

    let w = &spec.wrench;
    let at = frame(&w.frame, "wrench.frame")?;
    let axes = if w.axes == "base" { WrenchAxes::Base } else { WrenchAxes::Frame(frame(&w.axes, "wrench.axes")?) };
    let wrench = ExternalWrench {
        at,
        offset: Vector3::zeros(),
        axes,
        force: Vector3::from(fixed::<3>(path, "wrench.force", "[fx, fy, fz] (N)", &w.force)?),
        moment: Vector3::from(match &w.moment {
            Some(m) => fixed::<3>(path, "wrench.moment", "[mx, my, mz] (N m)", m)?,
            None => [0.0; 3],
        }),
    };
    wrench.validate().map_err(|e| field("wrench", e.to_string()))?;

    let c = &spec.controller;
    let mut params = ControllerParams::new(&model, wrench);
    let gains = |key: &str, unit: &str, values: &[f64]| -> Result<Vector6<f64>, ScenarioError> {
        let array = fixed::<6>(path, key, &format!("[x, y, z, rx, ry, rz] ({unit})"), values)?;
        for (axis, v) in ["x", "y", "z", "rx", "ry", "rz"].iter().zip(array) {
            if v < 0.0 {
                return Err(field(key, format!("axis {axis} is {v}; expected gains >= 0 [x, y, z, rx, ry, rz] ({unit})")));
            }
        }
        Ok(Vector6::from(array))
    };
    params.kp = gains("controller.kp", "1/s^2", &c.kp)?;
    params.kd = gains("controller.kd", "1/s", &c.kd)?;
    params.null_space_gain = at_least(path, "controller.null_space_gain", c.null_space_gain, 0.0, false)?;
    let f2 = wrench.force.norm_squared();
    let alpha1_fr2 = at_least(path, "controller.alpha1_fr2", c.alpha1_fr2, f64::MIN, false)?;
    if f2 == 0.0 && alpha1_fr2 != 0.0 {
        return Err(field("controller.alpha1_fr2", "alpha_1 = alpha1_fr2 / |F_R|^2 needs a non-zero wrench.force".into()));
    }
    params.alpha1 = if f2 > 0.0 { alpha1_fr2 / f2 } else { 0.0 };
    if !params.alpha1.is_finite() {
        return Err(field(
            "controller.alpha1_fr2",
            format!("{alpha1_fr2} / |F_R|^2 = {} is not finite; expected a smaller alpha1_fr2 or a larger wrench.force", params.alpha1),
        ));
    }
    params.alpha2 = at_least(path, "controller.alpha2", c.alpha2, f64::MIN, false)?;
    params.beta = at_least(path, "controller.beta", c.beta, 0.0, false)?;
    params.null_space_integral_gain = at_least(path, "controller.null_space_integral_gain", c.null_space_integral_gain, 0.0, false)?;
    params.joint_limit_gamma = at_least(path, "controller.joint_limit_gamma", c.joint_limit_gamma, 0.0, true)?;
    params.singularity_damping = Damping {
        threshold: at_least(path, "controller.dls_threshold", c.dls_threshold, 0.0, false)?,
        max: at_least(path, "controller.dls_max", c.dls_max, 0.0, false)?,
    };
    params.torque_weight = match &c.torque_weight {
        TorqueWeightSpec::Diagonal(a) => {
            if a.len() != n {
                return Err(field("controller.torque_weight", format!("expected {n} weights (one per joint), got {}", a.len())));
            }
            if let Some((i, w)) = a.iter().enumerate().find(|(_, w)| !(w.is_finite() && **w > 0.0)) {
                return Err(field(
                    "controller.torque_weight",
                    format!("weight of joint '{}' must be finite and > 0, got {w}", model.joints[i].name),
                ));
            }
            TorqueWeight::diagonal(DVector::from_column_slice(a)).map_err(|e| field("controller.torque_weight", e.to_string()))?
        }
        TorqueWeightSpec::Name(name) => match name.as_str() {
            "identity" => TorqueWeight::Identity,
            "capacity" => {
                // A = diag(1 / tau_max^2); virtual joints carry no torque, weight 1.
                if let Some(j) = model
                    .joints
                    .iter()
                    .find(|j| !j.is_virtual && (j.limits.effort.is_nan() || j.limits.effort <= 0.0 || j.limits.effort.is_infinite()))
                {
                    return Err(field(
                        "controller.torque_weight",
                        format!(
                            "\"capacity\" needs a finite effort limit > 0 on every real joint; joint '{}' has {}",
                            j.name, j.limits.effort
                        ),
                    ));
                }
                TorqueWeight::diagonal(DVector::from_iterator(
                    n,
                    model.joints.iter().map(|j| if j.is_virtual { 1.0 } else { 1.0 / (j.limits.effort * j.limits.effort) }),
                ))
                .map_err(|e| field("controller.torque_weight", e.to_string()))?
            }
            other => {
                return Err(field(
                    "controller.torque_weight",
                    format!("expected \"identity\", \"capacity\" or a list of per-joint weights, got \"{}\"", short(other)),
                ))
            }
        },
    };
    params.adaptive_alphas = c.adaptive_alphas;
    params.compensate_damping = c.compensate_damping;
    params.control_period = 1.0 / t.control_rate;
    params.virtual_inertia = at_least(path, "controller.virtual_inertia", c.virtual_inertia, 0.0, true)?;
    params.null_velocity_limit = match c.null_velocity_limit {
        Some(f) => Some(at_least(path, "controller.null_velocity_limit", f, 0.0, true)?),
        None => None,
    };
    params.limit_guard = match (c.limit_guard_band, c.limit_guard_speed) {
        (None, None) => None,
        (Some(band), Some(speed)) => {
            let band = at_least(path, "controller.limit_guard_band", band, 0.0, true)?;
            let speed = at_least(path, "controller.limit_guard_speed", speed, 0.0, true)?;
            Some(crate::controllers::LimitGuard { band, speed })
        }
        (Some(_), None) => {
            return Err(field(
                "controller.limit_guard_speed",
                "missing: limit_guard_band is given, so the guard needs its speed too".into(),
            ))
        }
        (None, Some(_)) => {
            return Err(field("controller.limit_guard_band", "missing: limit_guard_speed is given, so the guard needs its band too".into()))
        }
    };
    let blend_time = at_least(path, "controller.limit_blend_time", c.limit_blend_time, 0.0, true)?;
    params.limit_blend_time = blend_time;
    params.limit_switch = match c.limit_switch.as_str() {
        "smooth" => crate::controllers::LimitSwitch::Smooth,
        "literal" => crate::controllers::LimitSwitch::Literal,
        other => return Err(field("controller.limit_switch", format!("expected \"smooth\" or \"literal\", got \"{}\"", short(other)))),
    };
    // Every field was checked by name above; this is the library's own check of the whole table.
    params.validate(&model).map_err(|e| field("controller", e.to_string()))?;
    check_control_rate(&params, t.control_rate).map_err(|problem| field("timing.control_rate", problem))?;

    // Payload body: in the plant always, in the controller's model on request.
    let payload = match &spec.payload {
        None => None,
        Some(p) => {
            let inertia = fixed::<6>(path, "payload.inertia", "[ixx, iyy, izz, ixy, ixz, iyz] (kg m^2)", &p.inertia)?;
            let body = PayloadBody {
                frame: frame(&p.frame, "payload.frame")?,
                mass: p.mass,
                com: Vector3::from(match &p.com {
                    Some(c) => fixed::<3>(path, "payload.com", "[x, y, z] (m)", c)?,
                    None => [0.0; 3],
                }),
                inertia: Matrix3::new(
                    inertia[0], inertia[3], inertia[4], inertia[3], inertia[1], inertia[5], inertia[4], inertia[5], inertia[2],
                ),
            };
            body.validate(&model).map_err(|e| field(&format!("payload.{}", e.field), e.problem))?;
            Some(body)
        }
    };
    let plant_model = match &payload {
        Some(body) => body.attach(&model).map_err(|e| field(&format!("payload.{}", e.field), e.problem))?,
        None => model.clone(),
    };
    let plant_wrench =
        if payload.is_some() { ExternalWrench { force: Vector3::zeros(), moment: Vector3::zeros(), ..wrench } } else { wrench };
    let controller_model = match (c.payload_model.as_str(), &payload) {
        ("wrench", _) => model.clone(),
        ("inertia", Some(body)) => {
            params.carried_weight = Some(body.weight(&model));
            plant_model.clone()
        }
        ("inertia", None) => return Err(field("controller.payload_model", "\"inertia\" needs a [payload] section".into())),
        (other, _) => return Err(field("controller.payload_model", format!("expected \"wrench\" or \"inertia\", got \"{other}\""))),
    };

    // Start configuration.
    let s = &spec.start;
    let q0 = match (&s.q, &s.position) {
        (Some(q), None) => {
            for (key, given) in [("start.rpy", s.rpy.is_some()), ("start.seed", s.seed.is_some())] {
                if given {
                    return Err(field(
                        key,
                        "is used only with start.position (inverse kinematics); with start.q it would be ignored: remove one".into(),
                    ));
                }
            }
            if q.len() != n {
                return Err(field(
                    "start.q",
                    format!("has {} values, expected {n} ({})", q.len(), limits::name_list(model.joint_names(), 40)),
                ));
            }
            q.clone()
        }
        (None, Some(position)) => {
            let position = fixed::<3>(path, "start.position", "[x, y, z] (m)", position)?;
            let rpy = s.rpy.as_ref().ok_or_else(|| field("start.rpy", "expected [roll, pitch, yaw] (rad) with start.position".into()))?;
            let rpy = fixed::<3>(path, "start.rpy", "[roll, pitch, yaw] (rad)", rpy)?;
            let seed = s.seed.clone().ok_or_else(|| field("start.seed", format!("expected {n} joint values with start.position")))?;
            if seed.len() != n {
                return Err(field(
                    "start.seed",
                    format!("has {} values, expected {n} ({})", seed.len(), limits::name_list(model.joint_names(), 40)),
                ));
            }
            if let Some((i, v)) = seed.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(field("start.seed", format!("entry {i} ({}) is {v}; expected {n} finite joint values", model.joints[i].name)));
            }
            let rotation = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
            inverse_kinematics(&model, model.tip, &Vector3::from(position), rotation.matrix(), &seed)
                .map_err(|e| field("start.position", e.to_string()))?
        }
        _ => return Err(field("start", "give either q = [...] or position, rpy and seed".into())),
    };
    model.check_vector("start.q", &q0).map_err(|e| field("start.q", e.to_string()))?;
    if let Some(&(i, amount)) = model.limit_excursions(&q0).first() {
        return Err(field("start.q", format!("joint {} = {} is outside its limits by {amount:+.4}", model.joints[i].name, q0[i])));
    }

    // Waypoints, relative to the start pose where asked.
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &q0).map_err(|e| field("start.q", e.to_string()))?;
    let start_pose = frame_pose(&model, &data, model.tip);
    let start_rotation = Rotation3::from_matrix_unchecked(start_pose.rotation);
    if spec.waypoints.is_empty() {
        return Err(field("waypoints", "expected at least one [[waypoints]] entry".into()));
    }
    let mut waypoints = Vec::with_capacity(spec.waypoints.len());
    for (i, wp) in spec.waypoints.iter().enumerate() {
        let key = |name: &str| format!("waypoints[{i}].{name}");
        let position = match (&wp.offset, &wp.position) {
            (Some(o), None) => start_pose.translation + Vector3::from(fixed::<3>(path, &key("offset"), "[dx, dy, dz] (m)", o)?),
            (None, Some(p)) => Vector3::from(fixed::<3>(path, &key("position"), "[x, y, z] (m)", p)?),
            _ => {
                return Err(field(
                    &format!("waypoints[{i}]"),
                    "expected exactly one of offset = [dx, dy, dz] or position = [x, y, z]".into(),
                ))
            }
        };
        let rotation = match &wp.rpy {
            Some(r) => {
                let r = fixed::<3>(path, &key("rpy"), "[roll, pitch, yaw] (rad)", r)?;
                Rotation3::from_euler_angles(r[0], r[1], r[2])
            }
            None => start_rotation,
        };
        // Before the run starts the reference would already be mid-segment at t = 0.
        if !(wp.time.is_finite() && wp.time >= 0.0) {
            return Err(field(&key("time"), format!("is {} s; expected a time >= 0 (the run starts at 0 s)", wp.time)));
        }
        // A run may stop before the last waypoint (a shortened run, see `Scenario::cut_short`),
        // but not before the task starts moving.
        if i == 1 && spec.waypoints[0].time >= t.duration {
            return Err(field(
                "timing.duration",
                format!(
                    "{} s ends before the task starts moving (waypoints[0].time = {} s); expected a duration beyond the first waypoint",
                    t.duration, spec.waypoints[0].time
                ),
            ));
        }
        waypoints.push(Waypoint { time: wp.time, position, rotation });
    }
    let trajectory = Trajectory::new(waypoints).map_err(|e| field("waypoints", e.to_string()))?;
    check_integrator(&model, &q0, integrator, t.plant_rate).map_err(|problem| field("timing.integrator", problem))?;
    // A waypoint farther from the base than the chain reaches cannot be tracked.
    let reach = model.reach_bound();
    for (i, w) in trajectory.waypoints().iter().enumerate() {
        let distance = w.position.norm();
        if distance > reach {
            return Err(field(
                &format!("waypoints[{i}]"),
                format!("is {distance:.4} m from the base, beyond the arm's reach of {reach:.4} m (sum of its link lengths): the task would leave the workspace"),
            ));
        }
    }
    Ok(Scenario {
        name: spec.name,
        description: spec.description,
        file: path.to_path_buf(),
        model,
        payload,
        plant_model,
        plant_wrench,
        controller_model,
        params,
        trajectory,
        q0,
        duration: t.duration,
        control_rate: t.control_rate,
        plant_rate: t.plant_rate,
        integrator,
        record_rate: t.record_rate,
    })
}

/// The sampled task loop: under a zero-order hold of period `T`, the tracking law makes each task
/// axis a double integrator with PD feedback, `e[k+1] = A e[k]` with characteristic polynomial
/// `z^2 - (2 - kd T - kp T^2/2) z + (1 - kd T + kp T^2/2)`. By the Jury test it is stable exactly
/// when `kd T < 2` and `kp T^2 / 2 < kd T`, i.e. `T < min(2 / kd, 2 kd / kp)`. A control rate
/// slower than that diverges whatever the method; refused here rather than run.
pub fn check_control_rate(params: &ControllerParams, control_rate: f64) -> Result<(), String> {
    let period = 1.0 / control_rate;
    for (axis, (&kp, &kd)) in ["x", "y", "z", "rx", "ry", "rz"].iter().zip(params.kp.iter().zip(params.kd.iter())) {
        let mut bound = f64::INFINITY;
        if kd > 0.0 {
            bound = bound.min(2.0 / kd);
        }
        if kp > 0.0 {
            bound = bound.min(2.0 * kd / kp);
        }
        if period >= bound {
            return Err(format!(
                "{control_rate} Hz (period {period:.3e} s) is too slow for controller.kp = {kp}, kd = {kd} on axis {axis}: the sampled task loop is stable only for a period below min(2 / kd, 2 kd / kp) = {bound:.3e} s, i.e. control_rate above {:.4} Hz",
                1.0 / bound
            ));
        }
    }
    Ok(())
}

/// Explicit RK4 on the joint damping: with `M qdd = -D qd + ...` the damping alone decays at the
/// rates `lambda` = eigenvalues of `M^-1 D` (real joints), bounded below by `max_i D_ii / M_ii`, the
/// inverse of the shortest joint time constant `M_ii / D_ii`. RK4's stability interval on the
/// negative real axis ends at `h lambda = 2.785` ([`RK4_STABILITY_LIMIT`]), but `lambda` is
/// evaluated at the start configuration only, `M(q)` changes along the run and the damping couples
/// with the controller's compensation: blasting-b at 2 kHz (`h lambda = 1.9`) ended 21.8 mm off
/// the path, at 4 kHz (`h lambda = 0.95`) 0.06 mm. So brace refuses RK4 above
/// [`RK4_STEP_LIMIT`] `= 1` and says which plant rate would do. Semi-implicit Euler treats the
/// damping implicitly and is stable at any step.
pub fn check_integrator(model: &Model, q0: &[f64], integrator: Integrator, plant_rate: f64) -> Result<(), String> {
    if integrator != Integrator::Rk4 {
        return Ok(());
    }
    let real: Vec<usize> = (0..model.nv()).filter(|&i| !model.joints[i].is_virtual).collect();
    if real.iter().all(|&i| model.joints[i].damping == 0.0) {
        return Ok(());
    }
    let mut data = Data::new(model);
    crate::crba(model, &mut data, q0).map_err(|e| e.to_string())?;
    let m = nalgebra::DMatrix::from_fn(real.len(), real.len(), |r, c| data.mass_matrix[(real[r], real[c])]);
    let Some(chol) = m.clone().cholesky() else {
        return Err("the mass matrix of the real joints is not positive definite at the start configuration".into());
    };
    // Eigenvalues of M^-1 D = those of the symmetric D^1/2 M^-1 D^1/2.
    let sqrt_d = nalgebra::DVector::from_iterator(real.len(), real.iter().map(|&i| model.joints[i].damping.sqrt()));
    let m_inv = chol.inverse();
    let s = nalgebra::DMatrix::from_fn(real.len(), real.len(), |r, c| sqrt_d[r] * m_inv[(r, c)] * sqrt_d[c]);
    let lambda = s.symmetric_eigenvalues().max();
    let (worst, time_constant) = real
        .iter()
        .enumerate()
        .filter(|(_, &i)| model.joints[i].damping > 0.0)
        .map(|(r, &i)| (i, m[(r, r)] / model.joints[i].damping))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::INFINITY));
    let h = 1.0 / plant_rate;
    if h * lambda > RK4_STEP_LIMIT {
        return Err(format!(
            "rk4 at plant_rate = {plant_rate} Hz (step {h:.3e} s) is too coarse for this model's damping: the fastest damping mode decays at lambda = {lambda:.4e} 1/s (eigenvalue of M^-1 D at start.q; joint '{}' has M_ii / D_ii = {time_constant:.3e} s), so h lambda = {:.3} > {RK4_STEP_LIMIT} (RK4's stability limit is {RK4_STABILITY_LIMIT}; see docs/method.md): expected plant_rate >= {:.0} Hz, or integrator = \"semi-implicit-euler\"",
            model.joints[worst].name,
            h * lambda,
            (lambda / RK4_STEP_LIMIT).ceil()
        ));
    }
    Ok(())
}

/// Largest `h lambda` brace accepts for RK4 (see [`check_integrator`]).
pub const RK4_STEP_LIMIT: f64 = 1.0;

/// End of classical RK4's stability interval on the negative real axis (`|R(z)| = 1` at `z = -2.7853`).
pub const RK4_STABILITY_LIMIT: f64 = 2.785;
