//! The runtime's parameters: overrides at construction, tunables at run time. Every value is
//! checked against its declaration's bounds and then by the controller ([`ControllerParams::validate`])
//! before it is applied; on error nothing changes.

use super::error::RuntimeError;
use super::variables::{Param, Variability, VariableKind, VariableTable};
use super::{Runtime, RuntimeOptions};
use crate::actuators::with_actuators;
use crate::controllers::{ControlError, ControllerParams};
use crate::model::Model;

/// Applies `overrides` (name and value, as in the table) to copies of the settings: each value is
/// checked against its bounds, then the whole set by the controller. Returns the new settings and
/// `model` with the actuator facts among them written in (the controller's model).
pub(crate) fn apply_overrides(
    table: &VariableTable,
    model: &Model,
    params: &ControllerParams,
    options: &RuntimeOptions,
    overrides: &[(String, f64)],
) -> Result<(ControllerParams, RuntimeOptions, Model), RuntimeError> {
    let (mut params, mut options) = (params.clone(), options.clone());
    for (name, value) in overrides {
        let param = parameter(table, name, "only parameters can be overridden")?;
        param.check(name, *value)?;
        param.set(&mut params, &mut options, *value);
    }
    let names = || overrides.iter().map(|(n, _)| n.as_str());
    // The actuator parameters are facts of the controller's model: it is rebuilt with them.
    let model = with_actuators(model, &params.actuators)
        .map_err(|(field, problem)| bad_parameter(names(), ControlError::BadParameter { field, problem }))?;
    params.validate(&model).map_err(|source| bad_parameter(names(), source))?;
    Ok((params, options, model))
}

fn parameter(table: &VariableTable, name: &str, why: &'static str) -> Result<Param, RuntimeError> {
    match table.get(name).ok_or_else(|| RuntimeError::Unknown(name.to_string()))?.kind {
        VariableKind::Parameter(p) => Ok(p),
        _ => Err(RuntimeError::NotSettable { name: name.to_string(), why }),
    }
}

/// The controller's refusal, named after the parameter it concerns: the one among `names` whose
/// declaration the error's field names, else the last one given.
fn bad_parameter<'a>(names: impl Iterator<Item = &'a str> + Clone, source: ControlError) -> RuntimeError {
    let field = match &source {
        ControlError::BadParameter { field, .. } => field.replace('.', "_"),
        _ => String::new(),
    };
    let name = names.clone().find(|n| !field.is_empty() && n.replace('.', "_").starts_with(&field)).or_else(|| names.last()).unwrap_or("");
    RuntimeError::BadParameter { name: name.to_string(), source }
}

impl Runtime {
    /// Sets a tunable parameter (as named in the variable table): checked against its bounds and by
    /// the controller before it is applied; on error nothing changes. Marks the outputs stale.
    pub fn set_tunable(&mut self, name: &str, value: f64) -> Result<(), RuntimeError> {
        self.set_tunables(&[(name, value)])
    }

    /// Sets several tunables at once: all checked (bounds, then the whole set by the controller)
    /// before any is applied; on error nothing changes.
    pub fn set_tunables(&mut self, changes: &[(&str, f64)]) -> Result<(), RuntimeError> {
        let mut params = self.controller.params().clone();
        let mut options = self.options.clone();
        for &(name, value) in changes {
            let p = parameter(&self.variables, name, "it is not a parameter")?;
            if p.declaration.variability != Variability::Tunable {
                return Err(RuntimeError::NotSettable { name: name.to_string(), why: "it is fixed after initialisation" });
            }
            p.check(name, value)?;
            p.set(&mut params, &mut options, value);
        }
        self.controller.set_params(&self.model, params).map_err(|source| bad_parameter(changes.iter().map(|(n, _)| *n), source))?;
        self.state.outputs_valid = false;
        self.pending = false;
        Ok(())
    }

    /// The current value of a parameter (Booleans 0 or 1, an enumeration its 1-based item).
    pub fn tunable(&self, name: &str) -> Option<f64> {
        match self.variables.get(name)?.kind {
            VariableKind::Parameter(p) => Some(p.get(self.controller.params(), &self.options)),
            _ => None,
        }
    }

    /// Every tunable parameter with its current value.
    pub fn tunables(&self) -> impl Iterator<Item = (String, f64)> + '_ {
        self.variables.iter().filter(|v| v.variability == Variability::Tunable).filter_map(|v| match v.kind {
            VariableKind::Parameter(p) => Some((v.name.clone(), p.get(self.controller.params(), &self.options))),
            _ => None,
        })
    }

    /// The controller parameters in force.
    pub fn params(&self) -> &ControllerParams {
        self.controller.params()
    }
}
