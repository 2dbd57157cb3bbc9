//! The runtime's inputs: the measured state, the measured wrench and an external reference, set
//! by value or by value reference; every value is checked before any is set.

use super::error::RuntimeError;
use super::variables::{ReferencePart, VariableKind, VariableType};
use super::Runtime;
use crate::trajectory::TaskReference;
use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// A reference pose given from outside.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
                return Err(RuntimeError::Input {
                    input: format!("{input}[{index}]"),
                    index,
                    problem: format!("is {value}, expected a finite number"),
                });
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

impl Runtime {
    /// Sets the measured physical state. Every value is checked finite and within its plausibility
    /// bounds ([`super::declare`]) before any is set. Any setter marks the outputs stale. On error
    /// nothing changes.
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
        }
        self.plausible.state(&self.variables, q, qd)?;
        for (k, &i) in self.physical.iter().enumerate() {
            self.state.q[i] = q[k];
            self.state.qd[i] = qd[k];
        }
        self.state.outputs_valid = false;
        Ok(())
    }

    /// Sets the measured wrench `[f; m]` (N, N m) along the scenario's wrench axes; used when
    /// `external_wrench` is on. On error nothing changes.
    pub fn set_wrench(&mut self, nu: &[f64; 6]) -> Result<(), RuntimeError> {
        self.plausible.wrench(&self.variables, nu)?;
        self.state.wrench = *nu;
        self.state.outputs_valid = false;
        Ok(())
    }

    /// Sets the reference; used when `external_reference` is on. On error nothing changes.
    pub fn set_reference(&mut self, r: &ExternalReference) -> Result<(), RuntimeError> {
        self.plausible.reference(&self.variables, r)?;
        let checked = r.to_task_reference()?;
        self.state.reference = *r;
        self.reference_checked = Some(checked);
        self.state.outputs_valid = false;
        Ok(())
    }

    /// Sets several inputs by value reference, `value(i)` for `vrs[i]`: all checked (inputs only,
    /// finite, within their plausibility bounds) before any is set; on error nothing changes. The per-step path of the shells:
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
                _ => self.plausible.input(&self.variables, vr, x)?,
            }
        }
        for (i, &vr) in vrs.iter().enumerate() {
            let x = value(i);
            match self.kinds[vr as usize].0 {
                VariableKind::Q(k) => self.state.q[self.physical[k]] = x,
                VariableKind::Qd(k) => self.state.qd[self.physical[k]] = x,
                VariableKind::Wrench(k) => self.state.wrench[k] = x,
                VariableKind::Reference(part) => {
                    match part {
                        ReferencePart::Position(k) => self.state.reference.position[k] = x,
                        ReferencePart::Orientation(k) => self.state.reference.orientation[k] = x,
                        ReferencePart::Twist(k) => self.state.reference.twist[k] = x,
                        ReferencePart::Acceleration(k) => self.state.reference.acceleration[k] = x,
                    }
                    self.reference_checked = None;
                }
                VariableKind::Output(_) | VariableKind::Parameter(_) => {}
            }
        }
        if !vrs.is_empty() {
            self.state.outputs_valid = false;
        }
        Ok(())
    }

    /// The dispatch key and type of a value reference (no table lookup by name).
    pub fn kind(&self, vr: u32) -> Option<(VariableKind, VariableType)> {
        self.kinds.get(vr as usize).copied()
    }

    /// Sets one input, by value reference, without checking combinations (a quaternion is checked
    /// when the outputs are computed). Finite values within the input's plausibility bounds only. Parameters go through
    /// [`Runtime::set_tunable`]. On error nothing changes.
    pub fn set_input(&mut self, vr: u32, value: f64) -> Result<(), RuntimeError> {
        let v = self.variables.by_reference(vr).ok_or_else(|| RuntimeError::Unknown(format!("value reference {vr}")))?;
        if !matches!(v.kind, VariableKind::Output(_) | VariableKind::Parameter(_)) {
            self.plausible.input(&self.variables, vr, value)?;
        }
        match v.kind {
            VariableKind::Q(k) => self.state.q[self.physical[k]] = value,
            VariableKind::Qd(k) => self.state.qd[self.physical[k]] = value,
            VariableKind::Wrench(k) => self.state.wrench[k] = value,
            VariableKind::Reference(part) => {
                match part {
                    ReferencePart::Position(k) => self.state.reference.position[k] = value,
                    ReferencePart::Orientation(k) => self.state.reference.orientation[k] = value,
                    ReferencePart::Twist(k) => self.state.reference.twist[k] = value,
                    ReferencePart::Acceleration(k) => self.state.reference.acceleration[k] = value,
                }
                self.reference_checked = None;
            }
            VariableKind::Output(_) => return Err(RuntimeError::NotSettable { name: v.name.clone(), why: "it is an output" }),
            VariableKind::Parameter(_) => {
                return Err(RuntimeError::NotSettable { name: v.name.clone(), why: "it is a parameter: use set_tunable" })
            }
        }
        self.state.outputs_valid = false;
        Ok(())
    }

    /// The current value of an input or parameter, or the last value of an output (whatever
    /// [`Runtime::last_outputs`] holds), by value reference.
    pub fn value(&self, vr: u32) -> Option<f64> {
        let &(kind, _) = self.kinds.get(vr as usize)?;
        Some(match kind {
            VariableKind::Q(k) => self.state.q[self.physical[k]],
            VariableKind::Qd(k) => self.state.qd[self.physical[k]],
            VariableKind::Wrench(k) => self.state.wrench[k],
            VariableKind::Reference(part) => match part {
                ReferencePart::Position(k) => self.state.reference.position[k],
                ReferencePart::Orientation(k) => self.state.reference.orientation[k],
                ReferencePart::Twist(k) => self.state.reference.twist[k],
                ReferencePart::Acceleration(k) => self.state.reference.acceleration[k],
            },
            VariableKind::Output(key) => key.read(&self.state.outputs),
            VariableKind::Parameter(p) => p.get(self.controller.params(), &self.options),
        })
    }
}
