//! TEMPORARY stand-in for `brace_control::runtime` (branch `fmu`), with the shape of
//! /work/briefs/runtime-api.md restricted to what the service calls. It exists only so that the
//! service builds and is tested before the shared runtime lands; the service switches to the shared
//! one by changing one `use` in `engine.rs`. It wraps the library's controllers and scenario, and
//! integrates the virtual joints kinematically as the built-in plant does.

use brace_control::controllers::{make_controller, ControlInput, ControlOutput, Controller, ControllerParams, Method};
use brace_control::plant::Integrator;
use brace_control::scenario::Scenario;
use brace_control::trajectory::TaskReference;
use brace_control::Model;
use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector6};

/// Safety options (not acted on by the stand-in).
#[derive(Clone, Debug, Default)]
pub struct SafetyOptions {
    /// Clip torques at the effort limits.
    pub saturate_effort: bool,
    /// Torque-rate limit (N m/s per joint).
    pub torque_rate_limit: Option<f64>,
}

/// Construction options.
#[derive(Clone, Debug)]
pub struct RuntimeOptions {
    /// Controller.
    pub method: Method,
    /// Parameter overrides by variable name.
    pub overrides: Vec<(String, f64)>,
    /// Follow `set_reference`.
    pub external_reference: bool,
    /// Use `set_wrench`.
    pub external_wrench: bool,
    /// Safety.
    pub safety: SafetyOptions,
}

impl RuntimeOptions {
    /// Defaults for a method.
    pub fn new(method: Method) -> Self {
        Self { method, overrides: Vec::new(), external_reference: false, external_wrench: false, safety: SafetyOptions::default() }
    }
}

/// A refused call.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct RuntimeError(pub String);

/// External target pose.
#[derive(Clone, Debug)]
pub struct ExternalReference {
    /// Position (m, base frame).
    pub position: [f64; 3],
    /// Unit quaternion [w, x, y, z].
    pub quaternion: [f64; 4],
    /// Twist [v; w].
    pub twist: [f64; 6],
    /// Acceleration.
    pub acceleration: [f64; 6],
}

/// Causality.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// Input.
    Input,
    /// Output.
    Output,
    /// Parameter.
    Parameter,
}

/// Variability.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// Fixed.
    Fixed,
    /// Tunable.
    Tunable,
    /// Discrete.
    Discrete,
    /// Continuous.
    Continuous,
}

/// Type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VariableType {
    /// Real.
    Real,
    /// Boolean.
    Boolean,
    /// Enumeration.
    Enumeration(&'static [&'static str]),
}

/// One variable.
#[derive(Clone, Debug)]
pub struct Variable {
    /// Name.
    pub name: String,
    /// Reference.
    pub value_reference: u32,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Type.
    pub ty: VariableType,
    /// Unit.
    pub unit: Option<&'static str>,
    /// Description.
    pub description: String,
    /// Start.
    pub start: Option<f64>,
    /// Min.
    pub min: Option<f64>,
    /// Max.
    pub max: Option<f64>,
    /// Methods.
    pub methods: &'static [Method],
}

/// The table.
#[derive(Clone, Debug, Default)]
pub struct VariableTable {
    vars: Vec<Variable>,
}

impl VariableTable {
    /// By name.
    pub fn get(&self, name: &str) -> Option<&Variable> {
        self.vars.iter().find(|v| v.name == name)
    }
    /// All.
    pub fn iter(&self) -> impl Iterator<Item = &Variable> {
        self.vars.iter()
    }
}

/// Outputs.
#[derive(Clone, Debug, Default)]
pub struct RuntimeOutputs {
    /// Torques (physical joints).
    pub tau: Vec<f64>,
    /// tau_R.
    pub tau_external: Vec<f64>,
    /// h.
    pub torque_cost: f64,
    /// sum |tau|.
    pub sum_abs_tau: f64,
    /// m.
    pub position_error: f64,
    /// rad.
    pub orientation_error: f64,
    /// |N qd|.
    pub null_space_velocity: f64,
    /// sigma_min.
    pub min_singular_value: f64,
    /// DLS damping.
    pub singularity_damping: f64,
    /// Virtual joint positions.
    pub q_virtual: Vec<f64>,
    /// Excursions.
    pub virtual_limit_excursion: Vec<f64>,
}

const AXES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];
const MKE: &[Method] = &[Method::Mke, Method::MkeDamped];
const PROPOSED: &[Method] = &[Method::Proposed, Method::ProposedDescent];

/// The stand-in runtime.
pub struct Runtime {
    model: Model,
    params: ControllerParams,
    scenario_trajectory: brace_control::trajectory::Trajectory,
    controller: Box<dyn Controller>,
    method: Method,
    integrator: Integrator,
    plant_step: f64,
    physical: Vec<String>,
    virtual_names: Vec<String>,
    physical_index: Vec<usize>,
    virtual_index: Vec<usize>,
    start_virtual: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    out: ControlOutput,
    outputs: RuntimeOutputs,
    stale: bool,
    external_reference: Option<TaskReference>,
    use_external_reference: bool,
    use_external_wrench: bool,
    variables: VariableTable,
}

impl Runtime {
    /// A runtime for a scenario.
    pub fn new(scenario: &Scenario, options: RuntimeOptions) -> Result<Runtime, RuntimeError> {
        let model = scenario.model.clone();
        let physical_index: Vec<usize> = (0..model.nv()).filter(|&i| !model.joints[i].is_virtual).collect();
        let virtual_index: Vec<usize> = (0..model.nv()).filter(|&i| model.joints[i].is_virtual).collect();
        let mut vars = Vec::new();
        let mut vr = 0u32;
        let mut add = |name: String, start: f64, unit: Option<&'static str>, min: Option<f64>, methods: &'static [Method], description: &str| {
            vars.push(Variable {
                name,
                value_reference: vr,
                causality: Causality::Parameter,
                variability: Variability::Tunable,
                ty: VariableType::Real,
                unit,
                description: description.to_string(),
                start: Some(start),
                min,
                max: None,
                methods,
            });
            vr += 1;
        };
        let p = &scenario.params;
        for (i, a) in AXES.iter().enumerate() {
            add(format!("kp.{a}"), p.kp[i], Some("1/s2"), Some(0.0), &[], "task stiffness");
        }
        for (i, a) in AXES.iter().enumerate() {
            add(format!("kd.{a}"), p.kd[i], Some("1/s"), Some(0.0), &[], "task damping");
        }
        add("null_space_gain".into(), p.null_space_gain, Some("1/s"), Some(0.0), PROPOSED, "K_N");
        add("alpha1".into(), p.alpha1, None, None, PROPOSED, "alpha_1");
        add("alpha2".into(), p.alpha2, None, None, PROPOSED, "alpha_2");
        add("beta".into(), p.beta, Some("1/s"), Some(0.0), MKE, "beta");
        let mut runtime = Runtime {
            controller: make_controller(options.method, &model, p.clone()).map_err(|e| RuntimeError(e.to_string()))?,
            params: p.clone(),
            scenario_trajectory: scenario.trajectory.clone(),
            method: options.method,
            integrator: scenario.integrator,
            plant_step: 1.0 / scenario.plant_rate,
            physical: physical_index.iter().map(|&i| model.joints[i].name.clone()).collect(),
            virtual_names: virtual_index.iter().map(|&i| model.joints[i].name.clone()).collect(),
            start_virtual: virtual_index.iter().map(|&i| scenario.q0[i]).collect(),
            q: scenario.q0.clone(),
            qd: vec![0.0; model.nv()],
            out: ControlOutput::new(model.nv()),
            outputs: RuntimeOutputs::default(),
            stale: true,
            external_reference: None,
            use_external_reference: options.external_reference,
            use_external_wrench: options.external_wrench,
            variables: VariableTable { vars },
            physical_index,
            virtual_index,
            model,
        };
        for (name, value) in &options.overrides {
            runtime.set_tunable(name, *value)?;
        }
        Ok(runtime)
    }

    /// Method.
    pub fn method(&self) -> Method {
        self.method
    }
    /// Physical joints.
    pub fn physical_joints(&self) -> &[String] {
        &self.physical
    }
    /// Virtual joints.
    pub fn virtual_joints(&self) -> &[String] {
        &self.virtual_names
    }
    /// Variables.
    pub fn variables(&self) -> &VariableTable {
        &self.variables
    }

    /// Physical state.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) -> Result<(), RuntimeError> {
        if q.len() != self.physical.len() || qd.len() != self.physical.len() {
            return Err(RuntimeError(format!("state has {} / {} values, expected {}", q.len(), qd.len(), self.physical.len())));
        }
        if let Some(i) = q.iter().chain(qd).position(|v| !v.is_finite()) {
            return Err(RuntimeError(format!("non-finite state value #{i}")));
        }
        for (k, &i) in self.physical_index.iter().enumerate() {
            self.q[i] = q[k];
            self.qd[i] = qd[k];
        }
        self.stale = true;
        Ok(())
    }

    /// Measured wrench [f; m].
    pub fn set_wrench(&mut self, nu: &[f64; 6]) -> Result<(), RuntimeError> {
        if !self.use_external_wrench {
            return Err(RuntimeError("use_measured_wrench is off".into()));
        }
        if nu.iter().any(|v| !v.is_finite()) {
            return Err(RuntimeError("non-finite wrench".into()));
        }
        self.params.wrench.force = Vector3::new(nu[0], nu[1], nu[2]);
        self.params.wrench.moment = Vector3::new(nu[3], nu[4], nu[5]);
        self.rebuild()?;
        self.stale = true;
        Ok(())
    }

    /// External reference.
    pub fn set_reference(&mut self, r: &ExternalReference) -> Result<(), RuntimeError> {
        if !self.use_external_reference {
            return Err(RuntimeError("use_external_reference is off".into()));
        }
        let [w, x, y, z] = r.quaternion;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        self.external_reference = Some(TaskReference {
            position: Vector3::from(r.position),
            rotation: *q.to_rotation_matrix().matrix(),
            twist: Vector6::from(r.twist),
            acceleration: Vector6::from(r.acceleration),
        });
        self.stale = true;
        Ok(())
    }

    fn compute(&mut self, time: f64) -> Result<(), RuntimeError> {
        let reference = match (&self.external_reference, self.use_external_reference) {
            (Some(r), true) => r.clone(),
            _ => self.scenario_trajectory.sample(time),
        };
        let input = ControlInput { time, q: &self.q, qd: &self.qd, reference: &reference };
        self.controller.compute(&self.model, &input, &mut self.out).map_err(|e| RuntimeError(e.to_string()))?;
        let o = &mut self.outputs;
        o.tau = self.physical_index.iter().map(|&i| self.out.tau[i]).collect();
        o.tau_external = self.physical_index.iter().map(|&i| self.out.tau_external[i]).collect();
        o.torque_cost = self.out.torque_cost;
        o.sum_abs_tau = o.tau.iter().map(|t| t.abs()).sum();
        o.position_error = self.out.position_error;
        o.orientation_error = self.out.orientation_error;
        o.null_space_velocity = self.out.null_space_velocity;
        o.min_singular_value = self.out.min_singular_value;
        o.singularity_damping = self.out.singularity_damping;
        o.q_virtual = self.virtual_index.iter().map(|&i| self.q[i]).collect();
        o.virtual_limit_excursion = self.virtual_index.iter().map(|&i| {
            let l = &self.model.joints[i].limits;
            (l.lower - self.q[i]).max(self.q[i] - l.upper).max(0.0)
        }).collect();
        self.stale = false;
        Ok(())
    }

    /// Outputs at `time`.
    pub fn outputs(&mut self, time: f64) -> Result<&RuntimeOutputs, RuntimeError> {
        if self.stale {
            self.compute(time)?;
        }
        Ok(&self.outputs)
    }

    /// Commits and integrates the virtual joints over `h`.
    pub fn advance(&mut self, time: f64, h: f64) -> Result<(), RuntimeError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(RuntimeError(format!("step {h} must be > 0")));
        }
        if self.stale {
            self.compute(time)?;
        }
        self.controller.commit();
        let steps = ((h / self.plant_step).round() as usize).max(1);
        let dt = h / steps as f64;
        for _ in 0..steps {
            for &i in &self.virtual_index {
                let a = self.out.qdd[i];
                match self.integrator {
                    Integrator::SemiImplicitEuler => {
                        self.qd[i] += dt * a;
                        self.q[i] += dt * self.qd[i];
                    }
                    Integrator::Rk4 => {
                        self.q[i] += dt * self.qd[i] + 0.5 * dt * dt * a;
                        self.qd[i] += dt * a;
                    }
                }
            }
        }
        self.stale = true;
        Ok(())
    }

    /// Back to the start.
    pub fn reset(&mut self) {
        self.controller.reset();
        for (k, &i) in self.virtual_index.iter().enumerate() {
            self.q[i] = self.start_virtual[k];
            self.qd[i] = 0.0;
        }
        self.stale = true;
    }

    fn rebuild(&mut self) -> Result<(), RuntimeError> {
        let memory = self.controller.memory();
        let mut c = make_controller(self.method, &self.model, self.params.clone()).map_err(|e| RuntimeError(e.to_string()))?;
        c.restore(&memory).map_err(|e| RuntimeError(e.to_string()))?;
        self.controller = c;
        Ok(())
    }

    /// Sets a tunable.
    pub fn set_tunable(&mut self, name: &str, value: f64) -> Result<(), RuntimeError> {
        let var = self.variables.get(name).ok_or_else(|| RuntimeError(format!("unknown parameter '{name}'")))?;
        if !value.is_finite() || var.min.is_some_and(|m| value < m) {
            return Err(RuntimeError(format!("{name} = {value} is out of bounds")));
        }
        let old = self.params.clone();
        let axis = |n: &str| AXES.iter().position(|a| *a == n);
        if let Some(a) = name.strip_prefix("kp.").and_then(axis) {
            self.params.kp[a] = value;
        } else if let Some(a) = name.strip_prefix("kd.").and_then(axis) {
            self.params.kd[a] = value;
        } else {
            match name {
                "null_space_gain" => self.params.null_space_gain = value,
                "alpha1" => self.params.alpha1 = value,
                "alpha2" => self.params.alpha2 = value,
                "beta" => self.params.beta = value,
                _ => return Err(RuntimeError(format!("unknown parameter '{name}'"))),
            }
        }
        if let Err(e) = self.params.validate(&self.model).map_err(|e| RuntimeError(e.to_string())).and_then(|_| self.rebuild()) {
            self.params = old;
            return Err(e);
        }
        if let Some(v) = self.variables.vars.iter_mut().find(|v| v.name == name) {
            v.start = Some(value);
        }
        self.stale = true;
        Ok(())
    }

    /// A tunable's value.
    pub fn tunable(&self, name: &str) -> Option<f64> {
        self.variables.get(name).and_then(|v| v.start)
    }
}
