//! The variable table of one runtime: the [declarations](super::declare) expanded over this
//! robot's joints, each with its value reference.
//!
//! Each shell is generated from it: the FMU's `modelDescription.xml` variables and its
//! value-reference dispatch, the service's configuration reply and message layouts, the columns
//! of `timeseries.csv`, and `docs/interface.md`. Names follow FMI's structured convention, joints
//! by their URDF names (`q.right_j0`). Value references are the positions in the table (0, 1,
//! 2, ...), stable for a given scenario.
//!
//! Nothing here knows FMI: it is a list of typed, bounded, documented variables.

use super::declare::{self, Access, InputSlot, StartValues};
pub use super::declare::{
    method_from_value, method_value, Causality, Declaration, Extent, InputGroup, ReferencePart, Variability, VariableType,
    LIMIT_SWITCH_ITEMS, METHOD_ITEMS, STATUS_ITEMS, UNITS,
};
use super::outputs::RuntimeOutputs;
use super::RuntimeOptions;
use crate::controllers::{ControllerParams, Method};
use std::collections::HashMap;
use std::fmt::Write as _;

/// An output component: its declaration and which component.
#[derive(Clone, Copy, Debug)]
pub struct OutputKey {
    /// The declaration.
    pub declaration: &'static Declaration,
    /// The component (joint or axis index; 0 for a scalar).
    pub index: usize,
}

impl OutputKey {
    /// Its value in `outputs`.
    pub fn read(&self, outputs: &RuntimeOutputs) -> f64 {
        match self.declaration.access {
            Access::Output { read, .. } => read(outputs, self.index),
            _ => f64::NAN,
        }
    }
}

/// A parameter component: its declaration, which component, and how many it has.
#[derive(Clone, Copy, Debug)]
pub struct Param {
    /// The declaration.
    pub declaration: &'static Declaration,
    /// The component.
    pub index: usize,
    /// How many components the declaration has here.
    pub count: usize,
}

impl Param {
    /// Its value in these settings.
    pub fn get(&self, params: &ControllerParams, options: &RuntimeOptions) -> f64 {
        match self.declaration.access {
            Access::Parameter { get, .. } => get(params, options, self.index),
            _ => f64::NAN,
        }
    }

    /// Writes it (checked first with [`Param::check`]).
    pub fn set(&self, params: &mut ControllerParams, options: &mut RuntimeOptions, value: f64) {
        if let Access::Parameter { set, .. } = self.declaration.access {
            set(params, options, self.index, self.count, value)
        }
    }

    /// Inclusive bounds.
    pub fn bounds(&self) -> (f64, f64) {
        self.declaration.bounds.unwrap_or((f64::NEG_INFINITY, f64::INFINITY))
    }

    /// Finite, within the bounds, and a whole number for a Boolean or an enumeration.
    pub fn check(&self, name: &str, value: f64) -> Result<(), super::RuntimeError> {
        let (min, max) = self.bounds();
        let whole = !matches!(self.declaration.ty, VariableType::Real);
        if !(value.is_finite() && value >= min && value <= max) || (whole && value.fract() != 0.0) {
            return Err(super::RuntimeError::OutOfBounds { name: name.to_string(), value, min, max });
        }
        Ok(())
    }
}

impl PartialEq for Param {
    fn eq(&self, other: &Self) -> bool {
        self.declaration.name == other.declaration.name && self.index == other.index
    }
}

impl PartialEq for OutputKey {
    fn eq(&self, other: &Self) -> bool {
        self.declaration.name == other.declaration.name && self.index == other.index
    }
}

/// What a variable reads or writes: the dispatch key.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VariableKind {
    /// `q.<joint>`, physical joint i.
    Q(usize),
    /// `qd.<joint>`, physical joint i.
    Qd(usize),
    /// `wrench.force.*` (0..3) and `wrench.moment.*` (3..6).
    Wrench(usize),
    /// `reference.*`.
    Reference(ReferencePart),
    /// An output.
    Output(OutputKey),
    /// A parameter.
    Parameter(Param),
}

/// One variable: a component of a declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Structured name.
    pub name: String,
    /// Its position in the table.
    pub value_reference: u32,
    /// Input, output or parameter.
    pub causality: Causality,
    /// When it may change.
    pub variability: Variability,
    /// Value type.
    pub ty: VariableType,
    /// Unit (FMI unit names: `N.m`, `rad`, `rad/s`, `N`, `m`, `s`, ...).
    pub unit: Option<&'static str>,
    /// One line.
    pub description: String,
    /// Start value (for an enumeration its 1-based item, for a Boolean 0 or 1); `None` for outputs.
    pub start: Option<f64>,
    /// Lower bound (inclusive).
    pub min: Option<f64>,
    /// Upper bound (inclusive).
    pub max: Option<f64>,
    /// Which methods use it; all when empty.
    pub methods: &'static [Method],
    /// What it reads or writes.
    pub kind: VariableKind,
    /// The declaration it comes from.
    pub declaration: &'static Declaration,
    /// Which component of the declaration.
    pub component: usize,
}

/// What the table is built from.
#[derive(Clone, Copy)]
pub struct TableStart<'a> {
    /// Physical joint names, chain order.
    pub physical_joints: &'a [String],
    /// Virtual joint names.
    pub virtual_joints: &'a [String],
    /// Every joint of the model, chain order.
    pub all_joints: &'a [String],
    /// Physical joints that are prismatic (their units are m, N).
    pub prismatic: &'a [bool],
    /// Start values of the inputs.
    pub values: StartValues<'a>,
    /// The parameters in force.
    pub params: &'a ControllerParams,
    /// The options in force.
    pub options: &'a RuntimeOptions,
}

/// The table: every variable, with lookups by name and value reference.
#[derive(Clone, Debug, PartialEq)]
pub struct VariableTable {
    variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
}

/// The component names of an extent for these joints.
pub fn components<'a>(extent: Extent, start: &TableStart<'a>) -> Vec<&'a str> {
    match extent {
        Extent::Scalar => vec![""],
        Extent::Axes(axes) => axes.to_vec(),
        Extent::Physical => start.physical_joints.iter().map(String::as_str).collect(),
        Extent::AllJoints => start.all_joints.iter().map(String::as_str).collect(),
        Extent::Virtual => start.virtual_joints.iter().map(String::as_str).collect(),
    }
}

impl VariableTable {
    /// Expands every declaration over this robot's joints.
    pub fn new(start: &TableStart<'_>) -> Self {
        let mut variables = Vec::new();
        for declaration in declare::all() {
            let names = components(declaration.extent, start);
            let count = names.len();
            for (index, component) in names.into_iter().enumerate() {
                let name = if component.is_empty() { declaration.name.to_string() } else { format!("{}.{component}", declaration.name) };
                let prismatic = matches!(declaration.extent, Extent::Physical) && start.prismatic.get(index).copied().unwrap_or(false);
                let description = declaration.description.replace("{joint}", component).replace("{axis}", component);
                let (kind, start_value) = match declaration.access {
                    Access::Input { slot, start: value } => {
                        let kind = match slot {
                            InputSlot::Position => VariableKind::Q(index),
                            InputSlot::Velocity => VariableKind::Qd(index),
                            InputSlot::Wrench(offset) => VariableKind::Wrench(offset + index),
                            InputSlot::Reference(part) => VariableKind::Reference(part(index)),
                        };
                        (kind, Some(value(&start.values, index)))
                    }
                    Access::Output { .. } => (VariableKind::Output(OutputKey { declaration, index }), None),
                    Access::Parameter { get, .. } => {
                        (VariableKind::Parameter(Param { declaration, index, count }), Some(get(start.params, start.options, index)))
                    }
                };
                // Bounds are stated for reals; Booleans and enumerations are bounded by their type.
                let (min, max) = match (declaration.ty, declaration.bounds) {
                    (VariableType::Real, Some((lo, hi))) => (Some(lo), Some(hi)),
                    _ => (None, None),
                };
                variables.push(Variable {
                    name,
                    value_reference: variables.len() as u32,
                    causality: declaration.causality,
                    variability: declaration.variability,
                    ty: declaration.ty,
                    unit: declaration.unit.name(prismatic),
                    description,
                    start: start_value,
                    min,
                    max,
                    methods: declaration.methods,
                    kind,
                    declaration,
                    component: index,
                });
            }
        }
        let by_name = variables.iter().enumerate().map(|(i, v)| (v.name.clone(), i)).collect();
        VariableTable { variables, by_name }
    }

    /// The variable of this name.
    pub fn get(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    /// The variable of this value reference.
    pub fn by_reference(&self, vr: u32) -> Option<&Variable> {
        self.variables.get(vr as usize)
    }

    /// Every variable, in value-reference order.
    pub fn iter(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter()
    }

    /// How many variables.
    pub fn len(&self) -> usize {
        self.variables.len()
    }

    /// Never: a table always has the parameters.
    pub fn is_empty(&self) -> bool {
        self.variables.is_empty()
    }

    /// The outputs, in order.
    pub fn outputs(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(|v| v.causality == Causality::Output)
    }

    /// The inputs, in order.
    pub fn inputs(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(|v| v.causality == Causality::Input)
    }

    /// The variables of one declaration, in component order.
    pub fn of<'s>(&'s self, declaration: &'static Declaration) -> impl Iterator<Item = &'s Variable> + 's {
        self.variables.iter().filter(move |v| std::ptr::eq(v.declaration, declaration))
    }

    /// The table as a Markdown table (name, causality, variability, type, unit, start, bounds, methods, description).
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| name | causality | variability | type | unit | start | min | max | methods | description |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for v in &self.variables {
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                v.name,
                causality_name(v.causality),
                variability_name(v.variability),
                type_name(v.ty),
                v.unit.unwrap_or(""),
                v.start.map_or(String::new(), |x| start_text(v.ty, x)),
                v.min.map_or(String::new(), |x| format!("{x}")),
                v.max.map_or(String::new(), |x| format!("{x}")),
                if v.methods.is_empty() { "all".to_string() } else { v.methods.iter().map(|m| m.name()).collect::<Vec<_>>().join(", ") },
                v.description.replace('|', "\\|"),
            );
        }
        s
    }
}

/// The lower-case name of a causality (as FMI spells it).
pub fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Parameter => "parameter",
    }
}

/// The lower-case name of a variability (as FMI spells it).
pub fn variability_name(v: Variability) -> &'static str {
    match v {
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// The type as the docs name it.
pub fn type_name(t: VariableType) -> String {
    match t {
        VariableType::Real => "Real".into(),
        VariableType::Boolean => "Boolean".into(),
        VariableType::Enumeration(items) => format!("Enumeration ({})", items.join(", ")),
    }
}

fn start_text(t: VariableType, x: f64) -> String {
    match t {
        VariableType::Boolean => (if x != 0.0 { "true" } else { "false" }).into(),
        VariableType::Enumeration(items) => items.get((x as usize).wrapping_sub(1)).map_or(format!("{x}"), |s| s.to_string()),
        VariableType::Real => format!("{x}"),
    }
}
