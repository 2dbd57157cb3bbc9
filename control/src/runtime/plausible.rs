//! The plausibility bounds of the inputs and outputs, read once from the declarations
//! ([`super::declare`]), and the checks that every set and every step make with them.
//!
//! An input outside its bounds is refused before anything is set; a computation whose output
//! would leave its bounds (or not be finite) fails, naming the output, and the runtime stays as it
//! was. Parameters are checked against theirs by [`super::Param::check`]. Allocation-free except
//! for an error's message.

use super::error::RuntimeError;
use super::inputs::ExternalReference;
use super::outputs::RuntimeOutputs;
use super::state::RunState;
use super::variables::{OutputKey, ReferencePart, VariableKind, VariableTable, VariableType};
use super::MAX_TIME;
use crate::controllers::ControllerMemory;

/// The bounds of every input and real output, by value reference, and where each input is.
#[derive(Clone, Debug)]
pub(crate) struct Plausible {
    /// `(min, max)` per value reference; unbounded for parameters (their own check) and for
    /// Booleans and enumerations (bounded by their type).
    bounds: Vec<(f64, f64)>,
    /// The value reference of each input component.
    q: Vec<u32>,
    qd: Vec<u32>,
    wrench: [u32; 6],
    position: [u32; 3],
    orientation: [u32; 4],
    twist: [u32; 6],
    acceleration: [u32; 6],
    /// Every real output and its value reference.
    outputs: Vec<(OutputKey, u32)>,
}

/// Why `value` is not a plausible value within `(min, max)`; `None` when it is.
fn problem(value: f64, (min, max): (f64, f64)) -> Option<String> {
    use crate::limits::num;
    if !value.is_finite() {
        Some(format!("is {value}, expected a finite number"))
    } else if value < min || value > max {
        Some(format!("is {}, outside its plausible range [{}, {}]", num(value), num(min), num(max)))
    } else {
        None
    }
}

impl Plausible {
    /// Reads the bounds of `table`.
    pub(crate) fn new(table: &VariableTable, physical: usize) -> Self {
        let mut p = Plausible {
            bounds: Vec::with_capacity(table.len()),
            q: vec![0; physical],
            qd: vec![0; physical],
            wrench: [0; 6],
            position: [0; 3],
            orientation: [0; 4],
            twist: [0; 6],
            acceleration: [0; 6],
            outputs: Vec::new(),
        };
        for v in table.iter() {
            let vr = v.value_reference;
            p.bounds.push(match (v.kind, v.min, v.max) {
                (VariableKind::Parameter(_), _, _) => (f64::NEG_INFINITY, f64::INFINITY),
                (_, min, max) => (min.unwrap_or(f64::NEG_INFINITY), max.unwrap_or(f64::INFINITY)),
            });
            match v.kind {
                VariableKind::Q(k) => p.q[k] = vr,
                VariableKind::Qd(k) => p.qd[k] = vr,
                VariableKind::Wrench(k) => p.wrench[k] = vr,
                VariableKind::Reference(ReferencePart::Position(k)) => p.position[k] = vr,
                VariableKind::Reference(ReferencePart::Orientation(k)) => p.orientation[k] = vr,
                VariableKind::Reference(ReferencePart::Twist(k)) => p.twist[k] = vr,
                VariableKind::Reference(ReferencePart::Acceleration(k)) => p.acceleration[k] = vr,
                VariableKind::Output(key) if v.ty == VariableType::Real => p.outputs.push((key, vr)),
                VariableKind::Output(_) | VariableKind::Parameter(_) => {}
            }
        }
        p
    }

    /// Checks one input value by value reference.
    pub(crate) fn input(&self, table: &VariableTable, vr: u32, value: f64) -> Result<(), RuntimeError> {
        let bounds = self.bounds.get(vr as usize).copied().unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        match problem(value, bounds) {
            None => Ok(()),
            Some(problem) => {
                let input = table.by_reference(vr).map_or_else(|| format!("value reference {vr}"), |v| v.name.clone());
                Err(RuntimeError::Input { input, index: 0, problem })
            }
        }
    }

    fn each(&self, table: &VariableTable, vrs: &[u32], values: &[f64]) -> Result<(), RuntimeError> {
        vrs.iter().zip(values).try_for_each(|(&vr, &x)| self.input(table, vr, x))
    }

    /// Checks a measured state of the physical joints (lengths already checked).
    pub(crate) fn state(&self, table: &VariableTable, q: &[f64], qd: &[f64]) -> Result<(), RuntimeError> {
        self.each(table, &self.q, q)?;
        self.each(table, &self.qd, qd)
    }

    /// Checks a measured wrench `[f; m]`.
    pub(crate) fn wrench(&self, table: &VariableTable, nu: &[f64; 6]) -> Result<(), RuntimeError> {
        self.each(table, &self.wrench, nu)
    }

    /// Checks every component of a reference.
    pub(crate) fn reference(&self, table: &VariableTable, r: &ExternalReference) -> Result<(), RuntimeError> {
        self.each(table, &self.position, &r.position)?;
        self.each(table, &self.orientation, &r.orientation)?;
        self.each(table, &self.twist, &r.twist)?;
        self.each(table, &self.acceleration, &r.acceleration)
    }

    /// The bounds of the first component of an input (`q`, `qd`), unbounded without one.
    fn first(&self, vrs: &[u32]) -> (f64, f64) {
        vrs.first().map_or((f64::NEG_INFINITY, f64::INFINITY), |&vr| self.bounds[vr as usize])
    }

    /// Checks a saved state as strictly as the inputs and outputs it stands for (`physical`: the
    /// physical joints' indices): its inputs, its outputs, the virtual joints and the observer
    /// against the bounds of the quantities they are, its times against [`MAX_TIME`], and the
    /// controller memory. The message names the field.
    pub(crate) fn saved(&self, table: &VariableTable, s: &RunState, memory: &ControllerMemory, physical: &[usize]) -> Result<(), String> {
        for (k, &i) in physical.iter().enumerate() {
            self.input(table, self.q[k], s.q[i]).map_err(|e| e.to_string())?;
            self.input(table, self.qd[k], s.qd[i]).map_err(|e| e.to_string())?;
        }
        self.wrench(table, &s.wrench).map_err(|e| e.to_string())?;
        self.reference(table, &s.reference).map_err(|e| e.to_string())?;
        self.outputs(table, &s.outputs).map_err(|e| format!("outputs: {e}"))?;
        let q = self.first(&self.q);
        let qd = self.first(&self.qd);
        let effort = self.outputs.iter().find(|(key, _)| key.declaration.name == "tau").map_or(q, |&(_, vr)| self.bounds[vr as usize]);
        let time = (-MAX_TIME, MAX_TIME);
        let vj = &s.virtual_joints;
        let obs = &s.observer;
        // Joint accelerations have no declared variable: 1e7 rad/s^2, far above any commanded.
        let qdd = (-1e7, 1e7);
        let fields: [(&str, &[f64], (f64, f64)); 16] = [
            ("virtual_joints.q", &vj.q, q),
            ("virtual_joints.qd", &vj.qd, qd),
            ("virtual_joints.max_excursion", &vj.max_excursion, (0.0, q.1)),
            ("previous_tau", &s.previous_tau, effort),
            ("previous_tau_time", s.previous_tau_time.as_slice(), time),
            ("time", std::slice::from_ref(&s.time), time),
            ("outputs_time", std::slice::from_ref(&s.outputs_time), time),
            ("observer.estimate", &obs.estimate, effort),
            ("observer.previous_qd", &obs.previous_qd, qd),
            ("observer.previous_qdd", &obs.previous_qdd, qdd),
            ("observer.previous_gap", &obs.previous_gap, effort),
            ("memory.previous_limit_blend_rate", &memory.previous_limit_blend_rate, (-1e6, 1e6)),
            ("memory.previous_time", std::slice::from_ref(&memory.previous_time), time),
            ("memory.previous_desired_velocity", &memory.previous_desired_velocity, qd),
            ("memory.previous_limit_blend", &memory.previous_limit_blend, (0.0, 1.0)),
            ("memory.previous_null_integral", &memory.previous_null_integral, q),
        ];
        for (field, values, bounds) in fields {
            if let Some((k, why)) = values.iter().enumerate().find_map(|(k, &x)| problem(x, bounds).map(|p| (k, p))) {
                return Err(format!("{field}[{k}] {why}"));
            }
        }
        if s.previous_tau_time.is_some_and(|t| t > s.time) {
            return Err(format!("previous_tau_time = {:?} is after time = {}", s.previous_tau_time, s.time));
        }
        if memory.has_previous && memory.previous_time > s.time {
            return Err(format!("memory.previous_time = {} is after time = {}", memory.previous_time, s.time));
        }
        Ok(())
    }

    /// Checks every real output: finite and within its bounds.
    pub(crate) fn outputs(&self, table: &VariableTable, o: &RuntimeOutputs) -> Result<(), RuntimeError> {
        for &(key, vr) in &self.outputs {
            let value = key.read(o);
            let (min, max) = self.bounds[vr as usize];
            if !(value.is_finite() && value >= min && value <= max) {
                let name = table.by_reference(vr).map_or_else(|| key.declaration.name.to_string(), |v| v.name.clone());
                return Err(RuntimeError::Implausible { name, value, min, max });
            }
        }
        Ok(())
    }
}
