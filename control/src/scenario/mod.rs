//! Scenario files (TOML): robot, task, wrench, gains, start configuration, timing.
//!
//! A scenario is read into [`ScenarioFile`] (the file's exact shape, unknown keys rejected) and
//! resolved into a [`Scenario`] (a loaded model, a trajectory, controller parameters). Every error
//! names the field and the expected form. Paths are relative to the scenario file. A controller is
//! built from the scenario's [`ControllerSetup`] ([`Scenario::controller_setup`]); the rest is the
//! plant's and the run's.

mod checks;
mod params;
mod robot;
mod setup;
mod spec;
mod task;

pub use checks::{check_control_rate, check_integrator, RK4_STABILITY_LIMIT, RK4_STEP_LIMIT};
pub use setup::ControllerSetup;
pub use spec::{
    ActuatorSpec, ControllerSpec, PayloadSpec, PlantSpec, SafetySpec, ScenarioFile, StartSpec, TimingSpec, TorqueWeightSpec, WaypointSpec,
    WrenchAxesSpec, WrenchSpec,
};

use crate::controllers::ControllerParams;
use crate::limits;
use crate::model::Model;
use crate::observer::ObserverOptions;
use crate::payload::PayloadBody;
use crate::plant::{Integrator, PlantActuation};
use crate::runtime::SafetyOptions;
use crate::trajectory::Trajectory;
use crate::wrench::ExternalWrench;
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
    /// The plant's model: `model` carrying the payload body, or `model` itself, with the
    /// actuator facts `[plant]` scales.
    pub plant_model: Model,
    /// How the plant applies torque (Coulomb friction, the effort clamp), from `[plant]`.
    pub plant_actuation: PlantActuation,
    /// The wrench the plant applies: `params.wrench`, or none (zero) when the payload body is in
    /// `plant_model` (its weight must not count twice).
    pub plant_wrench: ExternalWrench,
    /// The controllers' model: `model`, or `plant_model` with `payload_model = "inertia"` (then
    /// `params.carried_weight` cancels the body's weight, which `F_R` holds).
    pub controller_model: Model,
    /// Controller parameters shared by every method.
    pub params: ControllerParams,
    /// The safety layer the controllers start with (`[safety]`).
    pub safety: SafetyOptions,
    /// The disturbance observer the controllers start with (`[observer]`; off when absent).
    pub observer: ObserverOptions,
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

/// The errors of one scenario file: each names the file and the field.
#[derive(Clone, Copy)]
struct Fields<'a> {
    file: &'a Path,
}

impl Fields<'_> {
    /// `field` (dotted path) has a wrong value: `problem` says what and the expected form.
    fn error(self, field: &str, problem: String) -> ScenarioError {
        ScenarioError::Field { file: self.file.to_path_buf(), field: field.to_string(), problem }
    }

    /// A fixed-length list of finite numbers, or an error naming the field and the expected form.
    fn fixed<const N: usize>(self, field: &str, form: &str, values: &[f64]) -> Result<[f64; N], ScenarioError> {
        let array: [f64; N] =
            values.try_into().map_err(|_| self.error(field, format!("expected {N} numbers {form}, got {}", values.len())))?;
        if let Some(v) = array.iter().find(|v| !v.is_finite()) {
            return Err(self.error(field, format!("expected finite numbers {form}, got {v}")));
        }
        Ok(array)
    }

    /// A number that must be finite and within `[min, inf)` (`strict`: `> min`), or an error naming
    /// the field, its value and the expected form.
    fn at_least(self, field: &str, value: f64, min: f64, strict: bool) -> Result<f64, ScenarioError> {
        let ok = value.is_finite() && if strict { value > min } else { value >= min };
        if ok {
            return Ok(value);
        }
        let form = if strict { format!("a finite number > {min}") } else { format!("a finite number >= {min}") };
        Err(self.error(field, format!("expected {form}, got {value}")))
    }
}

/// A value quoted in an error, cut to [`limits::EXCERPT_CHARS`].
fn short(text: &str) -> String {
    limits::excerpt(text, limits::EXCERPT_CHARS)
}

/// The file into a [`Scenario`], one concern after another; the first problem found is the error.
/// `path` labels errors, `dir` is where `robot` is relative to.
fn resolve(spec: ScenarioFile, path: &Path, dir: &Path) -> Result<Scenario, ScenarioError> {
    let f = Fields { file: path };
    let t = &spec.timing;
    // Timing first: it needs no robot, and a run that cannot be done is refused before any work.
    checks::timing(f, t)?;
    let model = robot::actuators(f, robot::robot(f, &spec, dir)?, &spec.actuators)?;
    let wrench = robot::wrench(f, &model, &spec.wrench)?;
    let mut params = params::controller_params(f, &model, &spec.controller, wrench, t.control_rate)?;
    // A payload body: in the plant always, in the controller's model on request.
    let payload = robot::payload(f, &model, spec.payload.as_ref())?;
    let carriers = robot::carriers(f, &model, payload.as_ref(), spec.controller.payload_model, wrench)?;
    params.carried_weight = carriers.carried_weight;
    params.payload_model = spec.controller.payload_model;
    let (plant_model, plant_actuation) = robot::plant_actuators(f, &carriers.plant_model, &spec.plant, t.integrator)?;
    let wrench_scale = f.at_least("plant.wrench_scale", spec.plant.wrench_scale, 0.0, false)?;
    if wrench_scale != 1.0 && payload.is_some() {
        return Err(f.error(
            "plant.wrench_scale",
            "scales the [wrench] the plant applies, but with a [payload] body the plant carries the body instead; change payload.mass"
                .into(),
        ));
    }
    let mut plant_wrench = carriers.plant_wrench;
    plant_wrench.force *= wrench_scale;
    plant_wrench.moment *= wrench_scale;
    let safety = SafetyOptions {
        saturate_effort: spec.safety.saturate_effort,
        torque_rate_limit: match spec.safety.torque_rate_limit {
            Some(r) => Some(f.at_least("safety.torque_rate_limit", r, 0.0, true)?),
            None => None,
        },
        null_space_saturation: spec.safety.null_space_saturation,
    };
    let observer = match &spec.observer {
        None => ObserverOptions::default(),
        Some(o) => {
            let options = ObserverOptions { gain: f.at_least("observer.gain", o.gain, 0.0, true)?, limit: o.limit };
            let physical = model.physical_joints();
            let names: Vec<String> = physical.iter().map(|&i| model.joints[i].name.clone()).collect();
            let effort: Vec<f64> = physical.iter().map(|&i| model.joints[i].limits.effort).collect();
            if let Some((field, problem)) = options.problem(&names, &effort) {
                let key = if field == "observer_limit" { "observer.limit" } else { "observer.gain" };
                return Err(f.error(key, problem));
            }
            options
        }
    };
    let q0 = task::start_configuration(f, &model, &spec.start)?;
    let trajectory = task::trajectory(f, &model, &q0, &spec.waypoints, t.duration)?;
    check_integrator(&plant_model, &q0, t.integrator, t.plant_rate).map_err(|problem| f.error("timing.integrator", problem))?;
    task::check_reach(f, &model, &trajectory)?;
    Ok(Scenario {
        name: spec.name,
        description: spec.description,
        file: path.to_path_buf(),
        model,
        payload,
        plant_model,
        plant_actuation,
        plant_wrench,
        controller_model: carriers.controller_model,
        params,
        safety,
        observer,
        trajectory,
        q0,
        duration: t.duration,
        control_rate: t.control_rate,
        plant_rate: t.plant_rate,
        integrator: t.integrator,
        record_rate: t.record_rate,
    })
}
