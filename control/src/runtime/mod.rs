//! The controller runtime: a scenario-configured controller stepped from outside, shared by every
//! shell (the FMU, the service, `brace simulate`).
//!
//! It presents the **physical robot**: inputs and outputs for the physical joints only. Virtual
//! joints (Sec. 6.2) are the runtime's own state, integrated from the commanded accelerations
//! ([`virtual_joints`]). Time is the caller's, in seconds since the start of the run; the
//! trajectory is sampled at that time.
//!
//! The call pattern of one control period `[t, t + h]`:
//!
//! ```text
//! set_state(q, qd)          inputs (and set_wrench / set_reference when switched on)
//! outputs(t)                the answer to those inputs at t: computed once, idempotent
//! advance(t, h)             commits the controller memory of that answer, integrates the
//!                           virtual joints over [t, t + h]
//! ```
//!
//! `outputs` can be called any number of times at one `t`: it computes only when an input, a
//! tunable or `t` changed, and never advances the memory. The backward differences inside the
//! proposed methods use the actual time since the previous committed step; a step shorter than
//! half the control period is not differentiated (the desired acceleration of eq. 25 is taken as
//! zero for it, and `e_N` absorbs the change through `K_N`).
//!
//! When a step fails (non-finite input that slipped through, a singular matrix, a non-finite
//! torque), `outputs` and `advance` return the error, the runtime is unchanged, the cached outputs
//! are marked failed (`status = failed`) and no torque is given: shells report the error and never
//! repeat a stale torque as if it were an answer.
//!
//! [`Runtime::step`] runs `advance(from, t - from)`, the setters and `outputs(t)` as one
//! transaction (what the service calls): on any error it puts back everything it changed, the
//! controller memory included (the advance's commit is undone from a copy saved into a buffer
//! allocated once), so the next step is answered exactly as if the failed one never came.
//!
//! ```
//! use brace_control::runtime::{Runtime, RuntimeOptions};
//! use brace_control::controllers::Method;
//! use brace_control::scenario::Scenario;
//! let s = Scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/scenarios/heavy-lift.toml")).unwrap();
//! let mut rt = Runtime::new(&s, RuntimeOptions::new(Method::Proposed)).unwrap();
//! let q = rt.start_q().to_vec();
//! let qd = vec![0.0; q.len()];
//! rt.set_state(&q, &qd).unwrap();
//! let first = rt.outputs(0.0).unwrap().tau.clone();
//! assert_eq!(rt.outputs(0.0).unwrap().tau, first); // idempotent
//! rt.advance(0.0, 1e-3).unwrap();
//! ```

pub mod safety;
pub mod variables;
pub mod virtual_joints;

pub use safety::{SafetyOptions, SafetyReport};
pub use variables::{Causality, Param, Variability, Variable, VariableKind, VariableTable, VariableType};
pub use virtual_joints::VirtualJointState;

use crate::controllers::{
    make_controller, ControlError, ControlInput, ControlOutput, Controller, ControllerMemory, ControllerParams, LimitSwitch, Method,
};
use crate::model::{JointKind, Model};
use crate::plant::Integrator;
use crate::scenario::Scenario;
use crate::trajectory::{TaskReference, Trajectory};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use variables::{method_from_value, method_value, parameter_bounds, OutputKey, ReferencePart, TableStart};

/// How a runtime is configured; fixed after construction except the tunables.
#[derive(Clone, Debug, PartialEq)]
pub struct RuntimeOptions {
    /// The controller.
    pub method: Method,
    /// Parameter name (as in the variable table) and value, applied over the scenario's (fixed or tunable).
    pub overrides: Vec<(String, f64)>,
    /// Follow [`Runtime::set_reference`] instead of the scenario trajectory.
    pub external_reference: bool,
    /// Use [`Runtime::set_wrench`] (a measured wrench); `alpha1` stays the scenario's.
    pub external_wrench: bool,
    /// Safety layer, off by default.
    pub safety: SafetyOptions,
}

impl RuntimeOptions {
    /// `method` with the scenario's parameters, trajectory and wrench, safety off.
    pub fn new(method: Method) -> Self {
        Self { method, overrides: Vec::new(), external_reference: false, external_wrench: false, safety: SafetyOptions::default() }
    }
}

/// A reference pose given from outside.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExternalReference {
    /// Task-point position, base axes (m).
    pub position: [f64; 3],
    /// Unit quaternion `[w, x, y, z]` of the task frame in the base frame.
    pub orientation: [f64; 4],
    /// Twist `[v; omega]` (m/s, rad/s), zero when absent.
    pub twist: [f64; 6],
    /// Acceleration `[a; alpha]` (m/s^2, rad/s^2), zero when absent.
    pub acceleration: [f64; 6],
}

impl ExternalReference {
    /// Holding still at a pose.
    pub fn hold(position: [f64; 3], orientation: [f64; 4]) -> Self {
        Self { position, orientation, twist: [0.0; 6], acceleration: [0.0; 6] }
    }

    /// Checks and converts; the quaternion must have unit norm within 1e-3 and is normalised.
    pub fn to_task_reference(&self) -> Result<TaskReference, RuntimeError> {
        let fields: [(&'static str, &[f64]); 4] = [
            ("reference.position", &self.position),
            ("reference.orientation", &self.orientation),
            ("reference.twist", &self.twist),
            ("reference.acceleration", &self.acceleration),
        ];
        for (input, values) in fields {
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(RuntimeError::Input { input: input.into(), index, problem: format!("is {value}, expected a finite number") });
            }
        }
        let [w, x, y, z] = self.orientation;
        let norm = (w * w + x * x + y * y + z * z).sqrt();
        if (norm - 1.0).abs() > 1e-3 {
            return Err(RuntimeError::Input {
                input: "reference.orientation".into(),
                index: 0,
                problem: format!("quaternion [w, x, y, z] = [{w}, {x}, {y}, {z}] has norm {norm}, expected 1 (within 1e-3)"),
            });
        }
        let rotation = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)).to_rotation_matrix().into_inner();
        Ok(TaskReference {
            position: Vector3::from(self.position),
            rotation,
            twist: Vector6::from_column_slice(&self.twist),
            acceleration: Vector6::from_column_slice(&self.acceleration),
        })
    }
}

/// What the status output says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Status {
    /// The torque is the controller's.
    Ok,
    /// The safety layer changed at least one torque.
    SafetyActive,
    /// The last computation failed; there is no torque.
    Failed,
}

/// The controller's answer to the current inputs. Sized once.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
    /// What the safety layer changed this step.
    pub safety: SafetyReport,
    /// Ok, safety active or failed.
    pub status: Status,
}

impl RuntimeOutputs {
    fn new(physical: usize, virtual_joints: usize) -> Self {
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
            safety: SafetyReport::new(physical),
            status: Status::Ok,
        }
    }

    fn copy_from(&mut self, other: &RuntimeOutputs) {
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
        self.safety.saturated.copy_from_slice(&other.safety.saturated);
        self.safety.rate_limited.copy_from_slice(&other.safety.rate_limited);
        self.status = other.status;
    }

    /// The value of one output of the table (Status as its 1-based item).
    pub fn value(&self, key: OutputKey) -> f64 {
        match key {
            OutputKey::Tau(i) => self.tau[i],
            OutputKey::TauExternal(i) => self.tau_external[i],
            OutputKey::TorqueCost => self.torque_cost,
            OutputKey::SumAbsTau => self.sum_abs_tau,
            OutputKey::PositionError => self.position_error,
            OutputKey::OrientationError => self.orientation_error,
            OutputKey::NullSpaceVelocity => self.null_space_velocity,
            OutputKey::MinSingularValue => self.min_singular_value,
            OutputKey::SingularityDamping => self.singularity_damping,
            OutputKey::QVirtual(i) => self.q_virtual[i],
            OutputKey::QdVirtual(i) => self.qd_virtual[i],
            OutputKey::VirtualLimitExcursion(i) => self.virtual_limit_excursion[i],
            OutputKey::Status => match self.status {
                Status::Ok => 1.0,
                Status::SafetyActive => 2.0,
                Status::Failed => 3.0,
            },
        }
    }
}

/// Why a runtime call was refused. The runtime is unchanged by a refused call.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RuntimeError {
    /// The scenario cannot be run as configured.
    #[error("runtime setup: {0}")]
    Setup(String),
    /// An input value is wrong.
    #[error("input {input}[{index}] {problem}")]
    Input {
        /// Input name (`q.<joint>`, `reference.orientation`, ...).
        input: String,
        /// Component.
        index: usize,
        /// What is wrong.
        problem: String,
    },
    /// An input slice of the wrong length.
    #[error("input {input}: {actual} values, expected {expected} ({names})")]
    WrongLength {
        /// Input name.
        input: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        actual: usize,
        /// What the entries are.
        names: String,
    },
    /// No such variable or parameter.
    #[error("unknown variable '{0}'")]
    Unknown(String),
    /// A fixed parameter or an output written at run time.
    #[error("variable '{name}' cannot be set now: {why}")]
    NotSettable {
        /// Variable.
        name: String,
        /// Why.
        why: &'static str,
    },
    /// A parameter outside its bounds (or not finite).
    #[error("parameter '{name}' = {value} is outside [{min}, {max}]")]
    OutOfBounds {
        /// Parameter.
        name: String,
        /// Value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The controller refused the parameters.
    #[error("parameter '{name}': {source}")]
    BadParameter {
        /// Parameter.
        name: String,
        /// Why.
        source: ControlError,
    },
    /// A time or step that cannot be used.
    #[error("{what} = {value}: {problem}")]
    BadTime {
        /// `time` or `step`.
        what: &'static str,
        /// Value.
        value: f64,
        /// Why.
        problem: &'static str,
    },
    /// The controller could not compute a step.
    #[error("control step at t = {time} s: {source}")]
    Control {
        /// When.
        time: f64,
        /// Why.
        source: ControlError,
    },
    /// The virtual joints' integration gave non-finite values.
    #[error("virtual joint {joint} left finite range during [{time}, {time} + h]")]
    NonFiniteState {
        /// Joint name.
        joint: String,
        /// Step start.
        time: f64,
    },
    /// A snapshot of another layout, scenario or method, or corrupt bytes.
    #[error("snapshot: {0}")]
    Snapshot(String),
}

/// Version of [`RuntimeSnapshot`]'s layout.
/// 2: the outputs carry `qd_virtual`.
pub const SNAPSHOT_VERSION: u32 = 2;
const SNAPSHOT_MAGIC: &[u8; 8] = b"BRACERT\0";
/// The largest snapshot `from_bytes` reads.
pub const SNAPSHOT_MAX_BYTES: usize = 16 << 20;

/// The whole state of a runtime: controller memory, virtual joints, inputs, time, tunables, the
/// last outputs. Versioned; [`RuntimeSnapshot::to_bytes`] gives a self-describing blob.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RuntimeSnapshot {
    /// [`SNAPSHOT_VERSION`].
    pub version: u32,
    /// Scenario name and model name, checked on restore.
    pub scenario: String,
    /// Robot (URDF model name) and joint names, checked on restore.
    pub joints: Vec<String>,
    /// The method.
    pub method: Method,
    /// Controller memory.
    pub memory: ControllerMemory,
    /// Virtual joints.
    pub virtual_joints: VirtualJointState,
    /// Physical inputs.
    pub q: Vec<f64>,
    /// Physical inputs.
    pub qd: Vec<f64>,
    /// Measured wrench input.
    pub wrench: [f64; 6],
    /// Reference input.
    pub reference: ExternalReference,
    /// Every tunable, by name.
    pub tunables: Vec<(String, f64)>,
    /// Last committed torque and its time, for the rate limit.
    pub previous_tau: Option<(Vec<f64>, f64)>,
    /// End of the last advance (s), and how many advances.
    pub time: f64,
    /// Advances since the start.
    pub steps: u64,
    /// The last outputs (what a shell shows until an input changes).
    pub outputs: RuntimeOutputs,
    /// Whether `outputs` answer the current inputs at `outputs_time`.
    pub outputs_valid: bool,
    /// The time of `outputs`.
    pub outputs_time: f64,
}

impl RuntimeSnapshot {
    /// `BRACERT\0`, the version (u32 little-endian), then JSON (floats round-trip exactly).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = SNAPSHOT_MAGIC.to_vec();
        bytes.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        // Serialising plain data with finite floats cannot fail.
        bytes.extend_from_slice(&serde_json::to_vec(self).unwrap_or_default());
        bytes
    }

    /// Reads [`RuntimeSnapshot::to_bytes`]; refuses other magic, versions, sizes, corrupt JSON.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RuntimeError> {
        if bytes.len() > SNAPSHOT_MAX_BYTES {
            return Err(RuntimeError::Snapshot(format!("{} bytes, at most {SNAPSHOT_MAX_BYTES}", bytes.len())));
        }
        if bytes.len() < 12 || &bytes[..8] != SNAPSHOT_MAGIC {
            return Err(RuntimeError::Snapshot("not a Brace runtime snapshot (bad magic)".into()));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != SNAPSHOT_VERSION {
            return Err(RuntimeError::Snapshot(format!("layout version {version}, expected {SNAPSHOT_VERSION}")));
        }
        let s: RuntimeSnapshot = serde_json::from_slice(&bytes[12..]).map_err(|e| RuntimeError::Snapshot(format!("corrupt: {e}")))?;
        if s.version != SNAPSHOT_VERSION {
            return Err(RuntimeError::Snapshot(format!("layout version {} inside, expected {SNAPSHOT_VERSION}", s.version)));
        }
        Ok(s)
    }
}

/// The part of a runtime that [`Runtime::step`] changes before it knows whether the step succeeds,
/// saved into buffers allocated once: the runtime's own state and the controller's memory (which
/// the advance commits).
#[derive(Clone, Debug)]
struct StepUndo {
    controller: ControllerMemory,
    q: Vec<f64>,
    qd: Vec<f64>,
    wrench: [f64; 6],
    qdd: Vec<f64>,
    virtual_state: VirtualJointState,
    previous_tau: Vec<f64>,
    previous_tau_time: Option<f64>,
    time: f64,
    steps: u64,
    status: Status,
    outputs_valid: bool,
    pending: bool,
    outputs_time: f64,
}

impl StepUndo {
    /// `controller`: the controller's memory, whose vectors have the sizes every later save needs.
    fn new(controller: ControllerMemory, n: usize, np: usize, q_virtual: &[f64]) -> Self {
        StepUndo {
            controller,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            wrench: [0.0; 6],
            qdd: vec![0.0; n],
            virtual_state: VirtualJointState::at_rest(q_virtual),
            previous_tau: vec![0.0; np],
            previous_tau_time: None,
            time: 0.0,
            steps: 0,
            status: Status::Ok,
            outputs_valid: false,
            pending: false,
            outputs_time: 0.0,
        }
    }
}

/// A scenario-configured controller stepped from outside. See the module docs.
pub struct Runtime {
    scenario_name: String,
    model: Model,
    trajectory: Trajectory,
    controller: Box<dyn Controller>,
    options: RuntimeOptions,
    variables: VariableTable,
    // The dispatch key and type of each value reference, compact for the per-step paths.
    kinds: Vec<(VariableKind, VariableType)>,
    physical: Vec<usize>,
    virtual_index: Vec<usize>,
    physical_names: Vec<String>,
    virtual_names: Vec<String>,
    effort: Vec<f64>,
    start_q: Vec<f64>,
    start_q_virtual: Vec<f64>,
    integrator: Integrator,
    plant_step: f64,
    // Inputs, full length (virtual entries from the virtual state).
    q: Vec<f64>,
    qd: Vec<f64>,
    wrench: [f64; 6],
    reference: ExternalReference,
    reference_checked: Option<TaskReference>,
    // Virtual joints and a scratch copy for atomic advances.
    virtual_state: VirtualJointState,
    virtual_scratch: VirtualJointState,
    // Outputs.
    control_out: ControlOutput,
    outputs: RuntimeOutputs,
    outputs_valid: bool,
    pending: bool,
    outputs_time: f64,
    // Safety memory.
    previous_tau: Vec<f64>,
    previous_tau_time: Option<f64>,
    /// What [`Runtime::step`] puts back when its step fails.
    undo: StepUndo,
    // Time bookkeeping.
    time: f64,
    steps: u64,
}

impl std::fmt::Debug for Runtime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runtime")
            .field("scenario", &self.scenario_name)
            .field("method", &self.options.method)
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}

/// The longest advance in plant sub-steps (bounds the loop a caller controls).
pub const MAX_SUB_STEPS: f64 = 1e7;

impl Runtime {
    /// Builds the runtime for `scenario`, applying `options.overrides` through the variable table.
    pub fn new(scenario: &Scenario, options: RuntimeOptions) -> Result<Runtime, RuntimeError> {
        // The controller's model: the robot, carrying a payload body's inertia when the scenario
        // asks (`payload_model = "inertia"`); same joints as `scenario.model`.
        let model = scenario.controller_model.clone();
        let n = model.nv();
        let physical: Vec<usize> = (0..n).filter(|&i| !model.joints[i].is_virtual).collect();
        let virtual_index: Vec<usize> = (0..n).filter(|&i| model.joints[i].is_virtual).collect();
        let physical_names: Vec<String> = physical.iter().map(|&i| model.joints[i].name.clone()).collect();
        let virtual_names: Vec<String> = virtual_index.iter().map(|&i| model.joints[i].name.clone()).collect();
        let start_q: Vec<f64> = physical.iter().map(|&i| scenario.q0[i]).collect();
        let start_q_virtual: Vec<f64> = virtual_index.iter().map(|&i| scenario.q0[i]).collect();
        if let Some(r) = options.safety.torque_rate_limit {
            if !(r.is_finite() && r > 0.0) {
                return Err(RuntimeError::Setup(format!("safety torque_rate_limit must be > 0 N m/s, got {r}")));
            }
        }
        let mut params = scenario.params.clone();
        let mut options = options;
        // Overrides first (so a bad one fails before anything is built), then the controller.
        let overrides = std::mem::take(&mut options.overrides);
        let mut method = options.method;
        for (name, value) in &overrides {
            let probe = Self::probe_table(scenario, &physical_names, &virtual_names, &start_q, &physical, &model, &params, &options);
            let variable = probe.get(name).ok_or_else(|| RuntimeError::Unknown(name.clone()))?;
            let VariableKind::Parameter(param) = variable.kind else {
                return Err(RuntimeError::NotSettable { name: name.clone(), why: "only parameters can be overridden" });
            };
            check_bounds(name, param, *value)?;
            match param {
                Param::Method => {
                    method = method_from_value(*value).ok_or_else(|| RuntimeError::OutOfBounds {
                        name: name.clone(),
                        value: *value,
                        min: 1.0,
                        max: 4.0,
                    })?
                }
                Param::UseExternalReference => options.external_reference = *value != 0.0,
                Param::UseMeasuredWrench => options.external_wrench = *value != 0.0,
                Param::SaturateEffort => options.safety.saturate_effort = *value != 0.0,
                Param::TorqueRateLimit => options.safety.torque_rate_limit = (*value > 0.0).then_some(*value),
                other => set_param(&mut params, other, *value),
            }
            params.validate(&model).map_err(|source| RuntimeError::BadParameter { name: name.clone(), source })?;
        }
        options.method = method;
        options.overrides = overrides;
        let controller = make_controller(method, &model, params).map_err(|e| RuntimeError::Setup(e.to_string()))?;
        let variables =
            Self::probe_table(scenario, &physical_names, &virtual_names, &start_q, &physical, &model, controller.params(), &options);
        let kinds = variables.iter().map(|v| (v.kind, v.ty)).collect();
        let mut q = scenario.q0.clone();
        for (v, &i) in virtual_index.iter().enumerate() {
            q[i] = start_q_virtual[v];
        }
        let wrench = {
            let w = &scenario.params.wrench;
            [w.force.x, w.force.y, w.force.z, w.moment.x, w.moment.y, w.moment.z]
        };
        let start_reference = scenario.trajectory.sample(0.0);
        let reference = ExternalReference::hold(start_reference.position.into(), rotation_to_quaternion(&start_reference.rotation));
        let effort = physical.iter().map(|&i| model.joints[i].limits.effort).collect();
        let np = physical.len();
        let nvj = virtual_index.len();
        // Built here, outside the hot path: a buffer with the sizes of this controller's memory.
        let undo = StepUndo::new(controller.memory(), n, np, &start_q_virtual);
        let mut runtime = Runtime {
            scenario_name: scenario.name.clone(),
            trajectory: scenario.trajectory.clone(),
            controller,
            options,
            variables,
            kinds,
            effort,
            integrator: scenario.integrator,
            plant_step: 1.0 / scenario.plant_rate,
            qd: vec![0.0; n],
            q,
            wrench,
            reference,
            reference_checked: None,
            virtual_state: VirtualJointState::at_rest(&start_q_virtual),
            virtual_scratch: VirtualJointState::at_rest(&start_q_virtual),
            control_out: ControlOutput::new(n),
            outputs: RuntimeOutputs::new(np, nvj),
            outputs_valid: false,
            pending: false,
            outputs_time: 0.0,
            previous_tau: vec![0.0; np],
            previous_tau_time: None,
            undo,
            time: 0.0,
            steps: 0,
            start_q,
            start_q_virtual,
            physical,
            virtual_index,
            physical_names,
            virtual_names,
            model,
        };
        runtime.reference_checked = Some(runtime.reference.to_task_reference()?);
        runtime.fill_virtual_outputs();
        Ok(runtime)
    }

    #[allow(clippy::too_many_arguments)]
    fn probe_table(
        scenario: &Scenario,
        physical_names: &[String],
        virtual_names: &[String],
        start_q: &[f64],
        physical: &[usize],
        model: &Model,
        params: &ControllerParams,
        options: &RuntimeOptions,
    ) -> VariableTable {
        let reference = scenario.trajectory.sample(0.0);
        let w = &scenario.params.wrench;
        let prismatic: Vec<bool> = physical.iter().map(|&i| model.joints[i].kind == JointKind::Prismatic).collect();
        let value = |p: Param| param_value(params, options, p);
        VariableTable::new(&TableStart {
            physical_joints: physical_names,
            virtual_joints: virtual_names,
            q: start_q,
            wrench: [w.force.x, w.force.y, w.force.z, w.moment.x, w.moment.y, w.moment.z],
            reference_position: reference.position.into(),
            reference_orientation: rotation_to_quaternion(&reference.rotation),
            parameter: &value,
            prismatic: &prismatic,
        })
    }

    /// The controller.
    pub fn method(&self) -> Method {
        self.options.method
    }

    /// The options in force (switches, safety; overrides as given).
    pub fn options(&self) -> &RuntimeOptions {
        &self.options
    }

    /// The scenario's name.
    pub fn scenario_name(&self) -> &str {
        &self.scenario_name
    }

    /// The robot model (virtual joints included).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// URDF names of the physical joints, chain order.
    pub fn physical_joints(&self) -> &[String] {
        &self.physical_names
    }

    /// URDF names of the virtual joints, chain order.
    pub fn virtual_joints(&self) -> &[String] {
        &self.virtual_names
    }

    /// Indices of the physical joints in the model.
    pub fn physical_indices(&self) -> &[usize] {
        &self.physical
    }

    /// Indices of the virtual joints in the model.
    pub fn virtual_indices(&self) -> &[usize] {
        &self.virtual_index
    }

    /// The scenario's solved start configuration of the physical joints.
    pub fn start_q(&self) -> &[f64] {
        &self.start_q
    }

    /// The scenario's start of the virtual joints.
    pub fn start_q_virtual(&self) -> &[f64] {
        &self.start_q_virtual
    }

    /// The variable table (start values are the values at construction).
    pub fn variables(&self) -> &VariableTable {
        &self.variables
    }

    /// The virtual joints now.
    pub fn virtual_state(&self) -> &VirtualJointState {
        &self.virtual_state
    }

    /// End time of the last advance (s; 0 before the first).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Advances since the start.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Sets the measured physical state. Any setter marks the outputs stale. On error nothing changes.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) -> Result<(), RuntimeError> {
        for (input, values) in [("q", q), ("qd", qd)] {
            if values.len() != self.physical.len() {
                return Err(RuntimeError::WrongLength {
                    input,
                    expected: self.physical.len(),
                    actual: values.len(),
                    names: self.physical_names.join(", "),
                });
            }
            if let Some((k, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(RuntimeError::Input {
                    input: format!("{input}.{}", self.physical_names[k]),
                    index: 0,
                    problem: format!("is {v}, expected a finite number"),
                });
            }
        }
        for (k, &i) in self.physical.iter().enumerate() {
            self.q[i] = q[k];
            self.qd[i] = qd[k];
        }
        self.outputs_valid = false;
        Ok(())
    }

    /// Sets the measured wrench `[f; m]` (N, N m) along the scenario's wrench axes; used when
    /// `external_wrench` is on. On error nothing changes.
    pub fn set_wrench(&mut self, nu: &[f64; 6]) -> Result<(), RuntimeError> {
        if let Some((index, v)) = nu.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(RuntimeError::Input {
                input: wrench_name(index).into(),
                index: 0,
                problem: format!("is {v}, expected a finite number"),
            });
        }
        self.wrench = *nu;
        self.outputs_valid = false;
        Ok(())
    }

    /// Sets the reference; used when `external_reference` is on. On error nothing changes.
    pub fn set_reference(&mut self, r: &ExternalReference) -> Result<(), RuntimeError> {
        let checked = r.to_task_reference()?;
        self.reference = *r;
        self.reference_checked = Some(checked);
        self.outputs_valid = false;
        Ok(())
    }

    /// Sets several inputs by value reference, `value(i)` for `vrs[i]`: all checked (inputs only,
    /// finite) before any is set; on error nothing changes. The per-step path of the shells:
    /// allocation-free.
    pub fn set_inputs(&mut self, vrs: &[u32], value: impl Fn(usize) -> f64) -> Result<(), RuntimeError> {
        for (i, &vr) in vrs.iter().enumerate() {
            let Some(&(kind, _)) = self.kinds.get(vr as usize) else {
                return Err(RuntimeError::Unknown(format!("value reference {vr}")));
            };
            let x = value(i);
            match kind {
                VariableKind::Output(_) | VariableKind::Parameter(_) => {
                    let name = self.variables.by_reference(vr).map_or(String::new(), |v| v.name.clone());
                    return Err(RuntimeError::NotSettable { name, why: "it is not an input" });
                }
                _ if !x.is_finite() => {
                    let name = self.variables.by_reference(vr).map_or(String::new(), |v| v.name.clone());
                    return Err(RuntimeError::Input { input: name, index: 0, problem: format!("is {x}, expected a finite number") });
                }
                _ => {}
            }
        }
        for (i, &vr) in vrs.iter().enumerate() {
            let x = value(i);
            match self.kinds[vr as usize].0 {
                VariableKind::Q(k) => self.q[self.physical[k]] = x,
                VariableKind::Qd(k) => self.qd[self.physical[k]] = x,
                VariableKind::Wrench(k) => self.wrench[k] = x,
                VariableKind::Reference(part) => {
                    match part {
                        ReferencePart::Position(k) => self.reference.position[k] = x,
                        ReferencePart::Orientation(k) => self.reference.orientation[k] = x,
                        ReferencePart::Twist(k) => self.reference.twist[k] = x,
                        ReferencePart::Acceleration(k) => self.reference.acceleration[k] = x,
                    }
                    self.reference_checked = None;
                }
                VariableKind::Output(_) | VariableKind::Parameter(_) => {}
            }
        }
        if !vrs.is_empty() {
            self.outputs_valid = false;
        }
        Ok(())
    }

    /// The dispatch key and type of a value reference (no table lookup by name).
    pub fn kind(&self, vr: u32) -> Option<(VariableKind, VariableType)> {
        self.kinds.get(vr as usize).copied()
    }

    /// Sets one input, by value reference, without checking combinations (a quaternion is checked
    /// when the outputs are computed). Finite values only. Parameters go through
    /// [`Runtime::set_tunable`]. On error nothing changes.
    pub fn set_input(&mut self, vr: u32, value: f64) -> Result<(), RuntimeError> {
        let v = self.variables.by_reference(vr).ok_or_else(|| RuntimeError::Unknown(format!("value reference {vr}")))?;
        if !value.is_finite() {
            return Err(RuntimeError::Input { input: v.name.clone(), index: 0, problem: format!("is {value}, expected a finite number") });
        }
        match v.kind {
            VariableKind::Q(k) => self.q[self.physical[k]] = value,
            VariableKind::Qd(k) => self.qd[self.physical[k]] = value,
            VariableKind::Wrench(k) => self.wrench[k] = value,
            VariableKind::Reference(part) => {
                match part {
                    ReferencePart::Position(k) => self.reference.position[k] = value,
                    ReferencePart::Orientation(k) => self.reference.orientation[k] = value,
                    ReferencePart::Twist(k) => self.reference.twist[k] = value,
                    ReferencePart::Acceleration(k) => self.reference.acceleration[k] = value,
                }
                self.reference_checked = None;
            }
            VariableKind::Output(_) => return Err(RuntimeError::NotSettable { name: v.name.clone(), why: "it is an output" }),
            VariableKind::Parameter(_) => {
                return Err(RuntimeError::NotSettable { name: v.name.clone(), why: "it is a parameter: use set_tunable" })
            }
        }
        self.outputs_valid = false;
        Ok(())
    }

    /// The current value of an input or parameter, or the last value of an output (whatever
    /// [`Runtime::last_outputs`] holds), by value reference.
    pub fn value(&self, vr: u32) -> Option<f64> {
        let &(kind, _) = self.kinds.get(vr as usize)?;
        Some(match kind {
            VariableKind::Q(k) => self.q[self.physical[k]],
            VariableKind::Qd(k) => self.qd[self.physical[k]],
            VariableKind::Wrench(k) => self.wrench[k],
            VariableKind::Reference(part) => match part {
                ReferencePart::Position(k) => self.reference.position[k],
                ReferencePart::Orientation(k) => self.reference.orientation[k],
                ReferencePart::Twist(k) => self.reference.twist[k],
                ReferencePart::Acceleration(k) => self.reference.acceleration[k],
            },
            VariableKind::Output(key) => self.outputs.value(key),
            VariableKind::Parameter(p) => param_value(self.controller.params(), &self.options, p),
        })
    }

    /// The last outputs computed (or restored), whether or not they still answer the inputs.
    pub fn last_outputs(&self) -> &RuntimeOutputs {
        &self.outputs
    }

    /// Whether [`Runtime::last_outputs`] answer the current inputs at `time`.
    pub fn outputs_current(&self, time: f64) -> bool {
        self.outputs_valid && self.outputs_time.to_bits() == time.to_bits()
    }

    /// The controller's answer to the current inputs at `time` (s since the start): computed once
    /// per set of inputs, idempotent, never advances the memory. Allocation-free.
    pub fn outputs(&mut self, time: f64) -> Result<&RuntimeOutputs, RuntimeError> {
        if !self.outputs_current(time) {
            self.compute(time)?;
        }
        Ok(&self.outputs)
    }

    fn compute(&mut self, time: f64) -> Result<(), RuntimeError> {
        if !time.is_finite() {
            return Err(RuntimeError::BadTime { what: "time", value: time, problem: "must be finite" });
        }
        let result = self.compute_inner(time);
        match result {
            Ok(()) => {
                self.outputs_valid = true;
                self.pending = true;
                self.outputs_time = time;
                Ok(())
            }
            Err(e) => {
                self.outputs_valid = false;
                self.pending = false;
                self.outputs.status = Status::Failed;
                Err(e)
            }
        }
    }

    fn compute_inner(&mut self, time: f64) -> Result<(), RuntimeError> {
        let reference = if self.options.external_reference {
            match self.reference_checked {
                Some(r) => r,
                None => {
                    let r = self.reference.to_task_reference()?;
                    self.reference_checked = Some(r);
                    r
                }
            }
        } else {
            self.trajectory.sample(time)
        };
        if self.options.external_wrench {
            let [fx, fy, fz, mx, my, mz] = self.wrench;
            self.controller
                .set_wrench(Vector3::new(fx, fy, fz), Vector3::new(mx, my, mz))
                .map_err(|source| RuntimeError::Control { time, source })?;
        }
        for (v, &i) in self.virtual_index.iter().enumerate() {
            self.q[i] = self.virtual_state.q[v];
            self.qd[i] = self.virtual_state.qd[v];
        }
        let input = ControlInput { time, q: &self.q, qd: &self.qd, reference: &reference };
        self.controller.compute(&self.model, &input, &mut self.control_out).map_err(|source| RuntimeError::Control { time, source })?;
        let out = &self.control_out;
        let o = &mut self.outputs;
        for (k, &i) in self.physical.iter().enumerate() {
            o.tau[k] = out.tau[i];
            o.tau_external[k] = out.tau_external[i];
        }
        let previous = self.previous_tau_time.map(|t| (self.previous_tau.as_slice(), time - t));
        safety::apply(&self.options.safety, &self.effort, previous, &mut o.tau, &mut o.safety);
        o.sum_abs_tau = o.tau.iter().map(|t| t.abs()).sum();
        o.torque_cost = out.torque_cost;
        o.position_error = out.position_error;
        o.orientation_error = out.orientation_error;
        o.null_space_velocity = out.null_space_velocity;
        o.min_singular_value = out.min_singular_value;
        o.singularity_damping = out.singularity_damping;
        o.status = if o.safety.acted() { Status::SafetyActive } else { Status::Ok };
        self.fill_virtual_outputs();
        Ok(())
    }

    fn fill_virtual_outputs(&mut self) {
        for (v, &i) in self.virtual_index.iter().enumerate() {
            let q = self.virtual_state.q[v];
            let limits = &self.model.joints[i].limits;
            self.outputs.q_virtual[v] = q;
            self.outputs.qd_virtual[v] = self.virtual_state.qd[v];
            self.outputs.virtual_limit_excursion[v] = virtual_joints::limit_excursion(limits.lower, limits.upper, q);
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
        self.virtual_scratch.copy_from(&self.virtual_state);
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
        self.virtual_state.copy_from(&self.virtual_scratch);
        self.previous_tau.copy_from_slice(&self.outputs.tau);
        self.previous_tau_time = Some(time);
        self.outputs_valid = false;
        self.time = time + h;
        self.steps += 1;
        Ok(())
    }

    /// One closed-loop step as a transaction: when `from` is given, [`Runtime::advance`] over
    /// `[from, time]`; then the measured wrench (if given) and state; then the answer at `time`.
    /// Allocation-free (an error allocates only its message).
    ///
    /// On any error the runtime and its controller are put back as before the call: inputs,
    /// virtual joints, torque memory, time, the last outputs, and the controller memory, so the
    /// commit of the answer at `from` done by the advance is undone too. The next
    /// `step(Some(from), ..)` then advances from `from` exactly as if the failed call never came:
    /// same torques, bit for bit, as a runtime that never saw it. One thing is not kept: the
    /// controller's uncommitted answer at `from` (its scratch may have been overwritten by the
    /// failed compute), so that advance computes the answer at `from` again (the same one, from
    /// the same inputs and memory) before committing it.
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
            Ok(()) => Ok(&self.outputs),
            Err(e) => {
                self.undo_step(advanced);
                Err(e)
            }
        }
    }

    /// Saves what a step may change into the preallocated [`StepUndo`]; the controller memory
    /// only when the step advances (only an advance commits).
    fn save_undo(&mut self, advances: bool) {
        let u = &mut self.undo;
        if advances {
            self.controller.memory_into(&mut u.controller);
        }
        u.q.copy_from_slice(&self.q);
        u.qd.copy_from_slice(&self.qd);
        u.wrench = self.wrench;
        u.qdd.copy_from_slice(self.control_out.qdd.as_slice());
        u.virtual_state.copy_from(&self.virtual_state);
        u.previous_tau.copy_from_slice(&self.previous_tau);
        u.previous_tau_time = self.previous_tau_time;
        u.time = self.time;
        u.steps = self.steps;
        u.status = self.outputs.status;
        u.outputs_valid = self.outputs_valid;
        u.pending = self.pending;
        u.outputs_time = self.outputs_time;
    }

    /// Puts back what [`Runtime::save_undo`] saved. `advanced`: the advance from this time
    /// succeeded (and committed its answer). The outputs themselves were not written by the failed
    /// compute (every error comes before they are).
    fn undo_step(&mut self, advanced: Option<f64>) {
        let u = &self.undo;
        self.q.copy_from_slice(&u.q);
        self.qd.copy_from_slice(&u.qd);
        self.wrench = u.wrench;
        self.control_out.qdd.as_mut_slice().copy_from_slice(&u.qdd);
        self.virtual_state.copy_from(&u.virtual_state);
        self.previous_tau.copy_from_slice(&u.previous_tau);
        self.previous_tau_time = u.previous_tau_time;
        self.time = u.time;
        self.steps = u.steps;
        self.outputs.status = u.status;
        if self.options.external_wrench {
            // A failed compute may have handed the new wrench to the controller; the saved one is
            // finite (it was accepted), so this cannot fail.
            let [fx, fy, fz, mx, my, mz] = u.wrench;
            let _ = self.controller.set_wrench(Vector3::new(fx, fy, fz), Vector3::new(mx, my, mz));
        }
        match advanced {
            Some(t0) => {
                // Undo the advance's commit. The memory was written by this controller into a
                // buffer of its sizes, so the restore passes its checks and allocates nothing.
                let restored = self.controller.restore(&u.controller);
                debug_assert!(restored.is_ok(), "restoring the saved controller memory: {restored:?}");
                // The outputs hold the answer at t0 to the restored inputs (computed before the
                // call or by the advance): current again. The controller no longer holds it
                // uncommitted (restore drops that), so the next advance from t0 computes it again.
                self.outputs_time = t0;
                self.outputs_valid = true;
                self.pending = false;
            }
            None => {
                self.outputs_time = u.outputs_time;
                // The failed compute dropped whatever the controller had pending.
                self.outputs_valid = u.outputs_valid && !u.pending;
                self.pending = false;
            }
        }
    }

    /// Back to the start: controller memory, virtual joints, safety memory, time; inputs back to
    /// the start state. Tunables and options are kept.
    pub fn reset(&mut self) {
        self.controller.reset();
        self.virtual_state = VirtualJointState::at_rest(&self.start_q_virtual);
        self.virtual_scratch = VirtualJointState::at_rest(&self.start_q_virtual);
        for (k, &i) in self.physical.iter().enumerate() {
            self.q[i] = self.start_q[k];
            self.qd[i] = 0.0;
        }
        self.previous_tau.fill(0.0);
        self.previous_tau_time = None;
        self.outputs = RuntimeOutputs::new(self.physical.len(), self.virtual_index.len());
        self.fill_virtual_outputs();
        self.outputs_valid = false;
        self.pending = false;
        self.outputs_time = 0.0;
        self.time = 0.0;
        self.steps = 0;
    }

    /// Largest excursion past a limit of each virtual joint since the start (rad), by name;
    /// only joints that went past.
    pub fn virtual_limit_violations(&self) -> Vec<(String, f64)> {
        self.virtual_names.iter().zip(&self.virtual_state.max_excursion).filter(|(_, a)| **a > 0.0).map(|(n, a)| (n.clone(), *a)).collect()
    }

    /// The whole state.
    pub fn snapshot(&self) -> RuntimeSnapshot {
        RuntimeSnapshot {
            version: SNAPSHOT_VERSION,
            scenario: self.scenario_name.clone(),
            joints: self.model.joints.iter().map(|j| j.name.clone()).collect(),
            method: self.options.method,
            memory: self.controller.memory(),
            virtual_joints: self.virtual_state.clone(),
            q: self.physical.iter().map(|&i| self.q[i]).collect(),
            qd: self.physical.iter().map(|&i| self.qd[i]).collect(),
            wrench: self.wrench,
            reference: self.reference,
            tunables: self.tunables().collect(),
            previous_tau: self.previous_tau_time.map(|t| (self.previous_tau.clone(), t)),
            time: self.time,
            steps: self.steps,
            outputs: self.outputs.clone(),
            outputs_valid: self.outputs_valid,
            outputs_time: self.outputs_time,
        }
    }

    /// Every tunable parameter with its current value.
    pub fn tunables(&self) -> impl Iterator<Item = (String, f64)> + '_ {
        self.variables.iter().filter(|v| v.variability == Variability::Tunable && v.causality == Causality::Parameter).filter_map(|v| {
            match v.kind {
                VariableKind::Parameter(p) => Some((v.name.clone(), param_value(self.controller.params(), &self.options, p))),
                _ => None,
            }
        })
    }

    /// Restores a snapshot of this scenario and method; checked in full before anything changes.
    pub fn restore(&mut self, s: &RuntimeSnapshot) -> Result<(), RuntimeError> {
        let bad = |m: String| Err(RuntimeError::Snapshot(m));
        if s.version != SNAPSHOT_VERSION {
            return bad(format!("layout version {}, expected {SNAPSHOT_VERSION}", s.version));
        }
        if s.scenario != self.scenario_name || s.method != self.options.method {
            return bad(format!(
                "taken from scenario '{}' with {}, this runtime runs '{}' with {}",
                s.scenario, s.method, self.scenario_name, self.options.method
            ));
        }
        let joints: Vec<&str> = self.model.joints.iter().map(|j| j.name.as_str()).collect();
        if s.joints.iter().map(String::as_str).ne(joints.iter().copied()) {
            return bad(format!("joints {:?} do not match this robot's {:?}", s.joints, joints));
        }
        let (np, nvj) = (self.physical.len(), self.virtual_index.len());
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let vj = &s.virtual_joints;
        if s.q.len() != np || s.qd.len() != np || vj.q.len() != nvj || vj.qd.len() != nvj || vj.max_excursion.len() != nvj {
            return bad("sizes do not match this robot".into());
        }
        let o = &s.outputs;
        if o.tau.len() != np
            || o.tau_external.len() != np
            || o.q_virtual.len() != nvj
            || o.qd_virtual.len() != nvj
            || o.virtual_limit_excursion.len() != nvj
            || o.safety.saturated.len() != np
            || o.safety.rate_limited.len() != np
        {
            return bad("output sizes do not match this robot".into());
        }
        if let Some((tau, t)) = &s.previous_tau {
            if tau.len() != np || !finite(tau) || !t.is_finite() {
                return bad("previous torque does not fit".into());
            }
        }
        if !(finite(&s.q)
            && finite(&s.qd)
            && finite(&vj.q)
            && finite(&vj.qd)
            && finite(&s.wrench)
            && s.time.is_finite()
            && s.outputs_time.is_finite())
        {
            return bad("non-finite entries".into());
        }
        let reference_checked = s.reference.to_task_reference().ok();
        // Parameters: every tunable, checked against bounds and by the controller, on a copy.
        let mut params = self.controller.params().clone();
        for (name, value) in &s.tunables {
            let Some(Variable { kind: VariableKind::Parameter(p), variability: Variability::Tunable, .. }) = self.variables.get(name)
            else {
                return bad(format!("'{name}' is not a tunable of this runtime"));
            };
            check_bounds(name, *p, *value).map_err(|e| RuntimeError::Snapshot(e.to_string()))?;
            set_param(&mut params, *p, *value);
        }
        params.validate(&self.model).map_err(|e| RuntimeError::Snapshot(format!("parameters: {e}")))?;
        // Memory: try on a copy of the controller state first via restore (it checks before changing).
        let old_memory = self.controller.memory();
        self.controller.restore(&s.memory).map_err(|e| RuntimeError::Snapshot(e.to_string()))?;
        if let Err(e) = self.controller.set_params(&self.model, params) {
            let _ = self.controller.restore(&old_memory);
            return bad(format!("parameters: {e}"));
        }
        for (k, &i) in self.physical.iter().enumerate() {
            self.q[i] = s.q[k];
            self.qd[i] = s.qd[k];
        }
        self.wrench = s.wrench;
        self.reference = s.reference;
        self.reference_checked = reference_checked;
        self.virtual_state.copy_from(vj);
        match &s.previous_tau {
            Some((tau, t)) => {
                self.previous_tau.copy_from_slice(tau);
                self.previous_tau_time = Some(*t);
            }
            None => {
                self.previous_tau.fill(0.0);
                self.previous_tau_time = None;
            }
        }
        self.time = s.time;
        self.steps = s.steps;
        self.outputs.copy_from(o);
        self.outputs_valid = s.outputs_valid;
        self.outputs_time = s.outputs_time;
        // The controller's uncommitted compute is not part of the memory: the next advance recomputes.
        self.pending = false;
        Ok(())
    }

    /// Sets a tunable parameter (as named in the variable table): checked against its bounds and by
    /// the controller before it is applied; on error nothing changes. Marks the outputs stale.
    pub fn set_tunable(&mut self, name: &str, value: f64) -> Result<(), RuntimeError> {
        let v = self.variables.get(name).ok_or_else(|| RuntimeError::Unknown(name.to_string()))?;
        let VariableKind::Parameter(p) = v.kind else {
            return Err(RuntimeError::NotSettable { name: name.to_string(), why: "it is not a parameter" });
        };
        if v.variability != Variability::Tunable {
            return Err(RuntimeError::NotSettable { name: name.to_string(), why: "it is fixed after initialisation" });
        }
        check_bounds(name, p, value)?;
        let mut params = self.controller.params().clone();
        set_param(&mut params, p, value);
        self.controller.set_params(&self.model, params).map_err(|source| RuntimeError::BadParameter { name: name.to_string(), source })?;
        self.outputs_valid = false;
        self.pending = false;
        Ok(())
    }

    /// The current value of a parameter (Booleans 0 or 1, the method as its 1-based item).
    pub fn tunable(&self, name: &str) -> Option<f64> {
        match self.variables.get(name)?.kind {
            VariableKind::Parameter(p) => Some(param_value(self.controller.params(), &self.options, p)),
            _ => None,
        }
    }

    /// The controller parameters in force.
    pub fn params(&self) -> &ControllerParams {
        self.controller.params()
    }
}

fn wrench_name(index: usize) -> &'static str {
    ["wrench.force.x", "wrench.force.y", "wrench.force.z", "wrench.moment.x", "wrench.moment.y", "wrench.moment.z"][index.min(5)]
}

fn check_bounds(name: &str, param: Param, value: f64) -> Result<(), RuntimeError> {
    let (min, max) = parameter_bounds(param);
    if !(value.is_finite() && value >= min && value <= max) {
        return Err(RuntimeError::OutOfBounds { name: name.to_string(), value, min, max });
    }
    let boolean = matches!(
        param,
        Param::AdaptiveAlphas | Param::CompensateDamping | Param::UseExternalReference | Param::UseMeasuredWrench | Param::SaturateEffort
    );
    if (boolean || param == Param::Method) && value.fract() != 0.0 {
        return Err(RuntimeError::OutOfBounds { name: name.to_string(), value, min, max });
    }
    Ok(())
}

fn param_value(p: &ControllerParams, options: &RuntimeOptions, param: Param) -> f64 {
    let b = |x: bool| if x { 1.0 } else { 0.0 };
    match param {
        Param::Method => method_value(options.method) as f64,
        Param::Kp(k) => p.kp[k],
        Param::Kd(k) => p.kd[k],
        Param::NullSpaceGain => p.null_space_gain,
        Param::Alpha1 => p.alpha1,
        Param::Alpha2 => p.alpha2,
        Param::Beta => p.beta,
        Param::JointLimitGamma => p.joint_limit_gamma,
        Param::DlsThreshold => p.singularity_damping.threshold,
        Param::DlsMax => p.singularity_damping.max,
        Param::NullVelocityLimit => p.null_velocity_limit.unwrap_or(0.0),
        Param::VirtualInertia => p.virtual_inertia,
        Param::LimitBlendTime => match p.limit_switch {
            LimitSwitch::Smooth { time } => time,
            LimitSwitch::Literal => 0.0,
        },
        Param::AdaptiveAlphas => b(p.adaptive_alphas),
        Param::CompensateDamping => b(p.compensate_damping),
        Param::UseExternalReference => b(options.external_reference),
        Param::UseMeasuredWrench => b(options.external_wrench),
        Param::SaturateEffort => b(options.safety.saturate_effort),
        Param::TorqueRateLimit => options.safety.torque_rate_limit.unwrap_or(0.0),
    }
}

/// Writes a controller parameter (options-level parameters are handled by the caller).
fn set_param(p: &mut ControllerParams, param: Param, value: f64) {
    match param {
        Param::Kp(k) => p.kp[k] = value,
        Param::Kd(k) => p.kd[k] = value,
        Param::NullSpaceGain => p.null_space_gain = value,
        Param::Alpha1 => p.alpha1 = value,
        Param::Alpha2 => p.alpha2 = value,
        Param::Beta => p.beta = value,
        Param::JointLimitGamma => p.joint_limit_gamma = value,
        Param::DlsThreshold => p.singularity_damping.threshold = value,
        Param::DlsMax => p.singularity_damping.max = value,
        Param::NullVelocityLimit => p.null_velocity_limit = (value > 0.0).then_some(value),
        Param::VirtualInertia => p.virtual_inertia = value,
        Param::LimitBlendTime => p.limit_switch = if value > 0.0 { LimitSwitch::Smooth { time: value } } else { LimitSwitch::Literal },
        Param::AdaptiveAlphas => p.adaptive_alphas = value != 0.0,
        Param::CompensateDamping => p.compensate_damping = value != 0.0,
        Param::Method | Param::UseExternalReference | Param::UseMeasuredWrench | Param::SaturateEffort | Param::TorqueRateLimit => {}
    }
}

/// `[w, x, y, z]` of a rotation matrix.
pub fn rotation_to_quaternion(r: &nalgebra::Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    [q.w, q.i, q.j, q.k]
}

/// The Markdown reference page of the runtime's variables (`docs/interface.md`), one table per scenario.
pub fn interface_markdown(scenarios: &[(&str, &Scenario)]) -> Result<String, RuntimeError> {
    use std::fmt::Write as _;
    let mut s = String::from(
        "# Controller interface\n\n\
         Generated from the runtime's variable table (`control/src/runtime/variables.rs`) by\n\
         `BRACE_WRITE_DOCS=1 cargo test -p brace-control --test runtime interface_page`; a test fails when this\n\
         page is stale. The FMU's `modelDescription.xml` and the service's configuration come from the same table.\n\n\
         - Inputs are the physical joints only; virtual joints (Sec. 6.2) are the controller's own state\n\
           (`q_virtual.*` and `qd_virtual.*` outputs: position and velocity of that state at the step's time,\n\
           the values `brace simulate` records for them).\n\
         - `reference.*` inputs count only when `use_external_reference` is on, `wrench.*` only when\n\
           `use_measured_wrench` is on; `alpha1` stays the scenario's.\n\
         - Tunable parameters may change between steps; each change is checked against its bounds and by the\n\
           controller before it is applied. Fixed ones are set before initialisation.\n\
         - Enumerations are numbered from 1 in the order listed. `status`: 1 ok, 2 safety_active, 3 failed.\n\
         - Value references are the row numbers from 0, in the order below.\n",
    );
    for (file, scenario) in scenarios {
        let rt = Runtime::new(scenario, RuntimeOptions::new(Method::Proposed))?;
        let _ = write!(
            s,
            "\n## `{}` ({file})\n\n{}\n\nPhysical joints: {}. Virtual joints: {}. Start values are the scenario's (method `proposed`).\n\n",
            scenario.name,
            scenario.description,
            rt.physical_joints().join(", "),
            if rt.virtual_joints().is_empty() { "none".to_string() } else { rt.virtual_joints().join(", ") },
        );
        s.push_str(&rt.variables().markdown());
    }
    Ok(s)
}
