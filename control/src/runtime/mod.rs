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
//! controller memory included (the run state and the memory are saved into buffers allocated
//! once), so the next step is answered exactly as if the failed one never came.
//!
//! The modules, by concern: [`declare`] (every input, output and parameter, declared once),
//! [`variables`] (the table of one runtime), [`inputs`], [`outputs`], [`params`], [`state`] (the
//! run state as one value), [`snapshot`], [`step`], [`error`], [`safety`], [`virtual_joints`],
//! [`docs`] (`docs/interface.md`).
//!
//! ```
//! use brace_control::runtime::{Runtime, RuntimeOptions};
//! use brace_control::controllers::Method;
//! use brace_control::scenario::Scenario;
//! let s = Scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/scenarios/heavy-lift.toml")).unwrap();
//! let mut rt = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
//! let q = rt.start_q().to_vec();
//! let qd = vec![0.0; q.len()];
//! rt.set_state(&q, &qd).unwrap();
//! let first = rt.outputs(0.0).unwrap().tau.clone();
//! assert_eq!(rt.outputs(0.0).unwrap().tau, first); // idempotent
//! rt.advance(0.0, 1e-3).unwrap();
//! ```

pub mod declare;
pub mod docs;
pub mod error;
pub mod inputs;
pub mod outputs;
pub mod params;
mod plausible;
pub mod safety;
pub mod snapshot;
pub mod state;
pub mod step;
pub mod variables;
pub mod virtual_joints;

pub use docs::interface_markdown;
pub use error::RuntimeError;
pub use inputs::ExternalReference;
pub use outputs::{RuntimeOutputs, Status};
pub use safety::{SafetyOptions, SafetyReport};
pub use snapshot::{RuntimeSnapshot, SNAPSHOT_MAX_BYTES, SNAPSHOT_VERSION};
pub use state::RunState;
pub use variables::{Causality, OutputKey, Param, Variability, Variable, VariableKind, VariableTable, VariableType};
pub use virtual_joints::VirtualJointState;

use crate::controllers::{make_controller, ControlError, ControlOutput, Controller, ControllerParams, Method};
use crate::model::{JointKind, Model};
use crate::observer::{ObserverOptions, ObserverState};
use crate::plant::Integrator;
use crate::saturation::NullSpaceSaturation;
use crate::scenario::ControllerSetup;
use crate::trajectory::{TaskReference, Trajectory};
use declare::StartValues;
use nalgebra::{Rotation3, UnitQuaternion};
use plausible::Plausible;
use state::StepUndo;
use variables::TableStart;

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
    /// Safety layer, off by default; merged with the setup's (the stricter of the two) and then
    /// with the `safety.*` overrides.
    pub safety: SafetyOptions,
    /// The disturbance observer: the setup's, then the `observer_*` overrides (what is given
    /// here is replaced by the setup's).
    pub observer: ObserverOptions,
}

impl RuntimeOptions {
    /// `method` with the scenario's parameters, trajectory and wrench, safety off.
    pub fn new(method: Method) -> Self {
        Self {
            method,
            overrides: Vec::new(),
            external_reference: false,
            external_wrench: false,
            safety: SafetyOptions::default(),
            observer: ObserverOptions::default(),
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
    /// The inputs' and outputs' plausibility bounds, from the declarations.
    plausible: Plausible,
    physical: Vec<usize>,
    virtual_index: Vec<usize>,
    physical_names: Vec<String>,
    virtual_names: Vec<String>,
    effort: Vec<f64>,
    start_q: Vec<f64>,
    start_q_virtual: Vec<f64>,
    integrator: Integrator,
    plant_step: f64,
    /// Everything a step changes apart from the controller memory.
    state: RunState,
    /// The state at construction, what [`Runtime::reset`] goes back to.
    start: RunState,
    /// `state.reference` checked and converted; `None` until needed after a change.
    reference_checked: Option<TaskReference>,
    /// Scratch of the virtual joints for atomic advances.
    virtual_scratch: VirtualJointState,
    control_out: ControlOutput,
    /// Workspace of the null-space saturation and its bounds: every joint (virtual ones
    /// unbounded) and the physical joints.
    saturation: NullSpaceSaturation,
    lower: Vec<f64>,
    upper: Vec<f64>,
    physical_lower: Vec<f64>,
    physical_upper: Vec<f64>,
    /// `r_max` per physical joint ([`crate::observer`]).
    observer_bound: Vec<f64>,
    /// `tau_c - u` of the current answer, per physical joint: what the observer commits.
    observer_gap: Vec<f64>,
    /// What the last clamp changed, per joint (every joint; zero on virtual ones).
    clamp_change: Vec<f64>,
    /// The controller holds an uncommitted answer at `state.outputs_time`.
    pending: bool,
    /// What [`Runtime::step`] puts back when its step fails.
    undo: StepUndo,
}

impl std::fmt::Debug for Runtime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runtime")
            .field("scenario", &self.scenario_name)
            .field("method", &self.options.method)
            .field("time", &self.state.time)
            .finish_non_exhaustive()
    }
}

/// The largest time (s since the start) a runtime computes at or restores: a bound on what a
/// caller or a saved state can hand it (317 years).
pub const MAX_TIME: f64 = 1e10;

/// The longest advance in plant sub-steps (bounds the loop a caller controls).
pub const MAX_SUB_STEPS: f64 = 1e7;

impl Runtime {
    /// Builds the runtime from a scenario's controller `setup`, applying `options.overrides`
    /// through the variable table.
    pub fn new(setup: &ControllerSetup, options: RuntimeOptions) -> Result<Runtime, RuntimeError> {
        // The scenario's safety layer, tightened by the caller's; `safety.*` overrides set it.
        let options = RuntimeOptions { safety: options.safety.stricter(setup.safety), observer: setup.observer, ..options };
        let robot = &setup.model;
        let n = robot.nv();
        let physical = robot.physical_joints();
        let virtual_index: Vec<usize> = (0..n).filter(|&i| robot.joints[i].is_virtual).collect();
        let physical_names: Vec<String> = physical.iter().map(|&i| robot.joints[i].name.clone()).collect();
        let virtual_names: Vec<String> = virtual_index.iter().map(|&i| robot.joints[i].name.clone()).collect();
        let all_names: Vec<String> = robot.joints.iter().map(|j| j.name.clone()).collect();
        let prismatic: Vec<bool> = physical.iter().map(|&i| robot.joints[i].kind == JointKind::Prismatic).collect();
        let start_q: Vec<f64> = physical.iter().map(|&i| setup.q0[i]).collect();
        let start_q_virtual: Vec<f64> = virtual_index.iter().map(|&i| setup.q0[i]).collect();
        if let Some(r) = options.safety.torque_rate_limit {
            if !(r.is_finite() && r > 0.0) {
                return Err(RuntimeError::Setup(format!("safety torque_rate_limit must be > 0 N m/s, got {r}")));
            }
        }
        let start_reference = setup.trajectory.sample(0.0);
        let w = &setup.params.wrench;
        let wrench = [w.force.x, w.force.y, w.force.z, w.moment.x, w.moment.y, w.moment.z];
        let values = StartValues {
            q: &start_q,
            wrench,
            reference_position: start_reference.position.into(),
            reference_orientation: rotation_to_quaternion(&start_reference.rotation),
        };
        let table = |params: &ControllerParams, options: &RuntimeOptions| {
            VariableTable::new(&TableStart {
                physical_joints: &physical_names,
                virtual_joints: &virtual_names,
                all_joints: &all_names,
                prismatic: &prismatic,
                values,
                params,
                options,
            })
        };
        // The setup's parameters must fit its model (the actuator facts among them: an override
        // below would otherwise hide a setup whose model and parameters disagree).
        setup.params.validate(robot).map_err(|e| RuntimeError::Setup(format!("the setup's parameters do not fit its model: {e}")))?;
        // Overrides first (so a bad one fails before anything is built), then the controller.
        let overrides = options.overrides.clone();
        let (mut params, mut options, robot) =
            params::apply_overrides(&table(&setup.params, &options), robot, &setup.params, &options, &overrides)?;
        options.overrides = overrides;
        // The controller's model: the robot, carrying the payload body when `payload_model` asks
        // (its weight then cancelled, `F_R` holds it); the same joints either way.
        let (model, carried_weight) =
            params.payload_model.controller_model(&robot, setup.payload.as_ref()).map_err(|e| RuntimeError::BadParameter {
                name: "payload_model".into(),
                source: ControlError::BadParameter { field: "payload_model", problem: e.to_string() },
            })?;
        params.carried_weight = carried_weight;
        let effort: Vec<f64> = physical.iter().map(|&i| robot.joints[i].limits.effort).collect();
        if let Some((field, problem)) = options.observer.problem(&physical_names, &effort) {
            return Err(RuntimeError::BadParameter { name: field.into(), source: ControlError::BadParameter { field, problem } });
        }
        let observer_bound: Vec<f64> = effort.iter().map(|e| options.observer.limit * e).collect();
        let controller = make_controller(options.method, &model, params).map_err(|e| RuntimeError::Setup(e.to_string()))?;
        let variables = table(controller.params(), &options);
        let kinds = variables.iter().map(|v| (v.kind, v.ty)).collect();
        let plausible = Plausible::new(&variables, physical.len());
        // The start values are the scenario's: a scenario outside the inputs' bounds is refused
        // here, not met as an error at the first step (and never written into a model description).
        for v in variables.inputs() {
            if let Some(start) = v.start {
                plausible
                    .input(&variables, v.value_reference, start)
                    .map_err(|e| RuntimeError::Setup(format!("the scenario's start value: {e}")))?;
            }
        }
        let mut q = setup.q0.clone();
        for (v, &i) in virtual_index.iter().enumerate() {
            q[i] = start_q_virtual[v];
        }
        let np = physical.len();
        let start = RunState {
            q,
            qd: vec![0.0; n],
            wrench,
            reference: ExternalReference::hold(values.reference_position, values.reference_orientation),
            virtual_joints: VirtualJointState::at_rest(&start_q_virtual),
            previous_tau: vec![0.0; np],
            previous_tau_time: None,
            time: 0.0,
            steps: 0,
            outputs: RuntimeOutputs::new(np, virtual_index.len()),
            observer: ObserverState::new(n, np),
            outputs_valid: false,
            outputs_time: 0.0,
        };

        // Built here, outside the hot path: buffers with the sizes of this controller's memory.
        let undo = StepUndo { state: start.clone(), controller: controller.memory(), qdd: vec![0.0; n], pending: false };
        let mut runtime = Runtime {
            scenario_name: setup.name.clone(),
            trajectory: setup.trajectory.clone(),
            controller,
            options,
            variables,
            kinds,
            plausible,
            effort,
            integrator: setup.virtual_integrator,
            plant_step: 1.0 / setup.virtual_rate,
            virtual_scratch: start.virtual_joints.clone(),
            state: start.clone(),
            start,
            reference_checked: None,
            control_out: ControlOutput::new(n),
            saturation: NullSpaceSaturation::new(n),
            lower: vec![f64::NEG_INFINITY; n],
            upper: vec![f64::INFINITY; n],
            physical_lower: vec![f64::INFINITY; np],
            physical_upper: vec![f64::INFINITY; np],
            observer_bound,
            observer_gap: vec![0.0; np],
            clamp_change: vec![-0.0; n],
            pending: false,
            undo,
            start_q,
            start_q_virtual,
            physical,
            virtual_index,
            physical_names,
            virtual_names,
            model,
        };
        runtime.reference_checked = Some(runtime.state.reference.to_task_reference()?);
        runtime.fill_virtual_outputs();
        runtime.start.outputs.copy_from(&runtime.state.outputs);
        Ok(runtime)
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
        &self.state.virtual_joints
    }

    /// The run state now.
    pub fn state(&self) -> &RunState {
        &self.state
    }

    /// End time of the last advance (s; 0 before the first).
    pub fn time(&self) -> f64 {
        self.state.time
    }

    /// Advances since the start.
    pub fn steps(&self) -> u64 {
        self.state.steps
    }

    /// Largest excursion past a limit of each virtual joint since the start (rad), by name;
    /// only joints that went past.
    pub fn virtual_limit_violations(&self) -> Vec<(String, f64)> {
        let excursions = &self.state.virtual_joints.max_excursion;
        self.virtual_names.iter().zip(excursions).filter(|(_, a)| **a > 0.0).map(|(n, a)| (n.clone(), *a)).collect()
    }
}

/// `[w, x, y, z]` of a rotation matrix.
pub fn rotation_to_quaternion(r: &nalgebra::Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    [q.w, q.i, q.j, q.k]
}
