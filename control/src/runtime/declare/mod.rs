//! Every input, output and parameter of a [`super::Runtime`], declared once.
//!
//! Each [`Declaration`] says what a variable is (name, unit, causality, variability, type,
//! bounds, start, the methods that use it, one line of description) and how it is read or
//! written. Everything that lists variables iterates over [`DECLARATIONS`]: the variable table
//! ([`super::VariableTable`]) that the FMU's `modelDescription.xml` and value-reference dispatch
//! come from, the service's configuration reply, its JSON fields and zenoh-ext layouts, the columns
//! of `brace simulate`'s `timeseries.csv` and `docs/interface.md`.
//!
//! A declaration with an [`Extent`] other than [`Extent::Scalar`] stands for one variable per
//! component, named `<name>.<component>` (`tau.right_j0`, `kp.x`): the structured names of FMI.
//!
//! Adding an output is one declaration here plus its computation (a field of
//! [`super::RuntimeOutputs`] that the step fills); `docs/contributing.md` has the steps.

mod inputs;
mod outputs;
mod parameters;

pub use parameters::{method_from_value, method_value};

use super::outputs::RuntimeOutputs;
use super::RuntimeOptions;
use crate::controllers::{ControllerParams, LimitSwitch, Method};
use crate::payload::PayloadModel;

/// What a variable is to the caller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Causality {
    /// Set by the caller at every step.
    Input,
    /// Computed by the controller.
    Output,
    /// Configuration, set before the run (fixed) or at any time (tunable).
    Parameter,
}

/// When a variable may change.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Variability {
    /// Set before initialisation only.
    Fixed,
    /// May change between steps; every change is checked against the bounds first.
    Tunable,
    /// Changes at steps only (piecewise constant).
    Discrete,
    /// Changes continuously.
    Continuous,
}

/// The value type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VariableType {
    /// A real number.
    Real,
    /// 0 or 1.
    Boolean,
    /// One of the items, numbered from 1 in this order.
    Enumeration(&'static [&'static str]),
}

/// How many components a declaration has and how they are named.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Extent {
    /// One variable, named as declared.
    Scalar,
    /// One per named axis: `<name>.<axis>`.
    Axes(&'static [&'static str]),
    /// One per physical joint, chain order: `<name>.<joint>`.
    Physical,
    /// One per joint of the model (virtual joints included), chain order: `<name>.<joint>`.
    AllJoints,
    /// One per virtual joint, chain order: `<name>.<joint>`.
    Virtual,
}

/// The unit of a declaration: fixed, or that of its joint (revolute or prismatic).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Unit {
    /// Dimensionless, or a count.
    None,
    /// This unit (FMI unit names: `N.m`, `rad`, `rad/s`, `N`, `m`, `s`, ...).
    Fixed(&'static str),
    /// `rad` or `m`.
    JointPosition,
    /// `rad/s` or `m/s`.
    JointVelocity,
    /// `N.m` or `N`.
    JointEffort,
    /// `kg.m2` or `kg` (an armature).
    JointInertia,
    /// `N.m.s/rad` or `N.s/m` (a viscous damping).
    JointDamping,
}

impl Unit {
    /// The unit name for a component (`prismatic`: the component's joint is prismatic).
    pub fn name(self, prismatic: bool) -> Option<&'static str> {
        match self {
            Unit::None => None,
            Unit::Fixed(u) => Some(u),
            Unit::JointPosition => Some(if prismatic { "m" } else { "rad" }),
            Unit::JointVelocity => Some(if prismatic { "m/s" } else { "rad/s" }),
            Unit::JointEffort => Some(if prismatic { "N" } else { "N.m" }),
            Unit::JointInertia => Some(if prismatic { "kg" } else { "kg.m2" }),
            Unit::JointDamping => Some(if prismatic { "N.s/m" } else { "N.m.s/rad" }),
        }
    }
}

/// Which inputs an output depends on (the FMU's ModelStructure).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum InputGroup {
    /// `q.*`.
    Position,
    /// `qd.*`.
    Velocity,
    /// `wrench.*`.
    Wrench,
    /// `reference.*`.
    Reference,
}

/// A reference input component.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ReferencePart {
    /// Position, base axes (m), component 0..3.
    Position(usize),
    /// Unit quaternion `[w, x, y, z]`, component 0..4.
    Orientation(usize),
    /// Twist `[v; omega]` (m/s, rad/s), component 0..6.
    Twist(usize),
    /// Acceleration `[a; alpha]` (m/s^2, rad/s^2), component 0..6.
    Acceleration(usize),
}

/// Where an input goes.
#[derive(Clone, Copy, Debug)]
pub enum InputSlot {
    /// Physical joint positions.
    Position,
    /// Physical joint velocities.
    Velocity,
    /// The measured wrench `[f; m]`, from this component on.
    Wrench(usize),
    /// The reference, this part.
    Reference(fn(usize) -> ReferencePart),
}

/// The start values the table is filled with (the scenario's, resolved).
#[derive(Clone, Copy)]
pub struct StartValues<'a> {
    /// Start positions of the physical joints (rad or m).
    pub q: &'a [f64],
    /// Scenario wrench `[f; m]` in its axes.
    pub wrench: [f64; 6],
    /// Reference pose at time 0: position.
    pub reference_position: [f64; 3],
    /// Reference orientation at time 0, `[w, x, y, z]`.
    pub reference_orientation: [f64; 4],
}

/// The value a parameter component has in these settings.
pub type ParamGet = fn(&ControllerParams, &RuntimeOptions, usize) -> f64;
/// Writes a (checked) parameter component into the settings: component index, the number of
/// components, the value.
pub type ParamSet = fn(&mut ControllerParams, &mut RuntimeOptions, usize, usize, f64);

/// How a declaration is read or written.
#[derive(Clone, Copy)]
pub enum Access {
    /// An input: where it goes, and its start value.
    Input {
        /// Where it goes.
        slot: InputSlot,
        /// Start value of a component.
        start: fn(&StartValues<'_>, usize) -> f64,
    },
    /// An output: its value in the outputs, and the inputs it depends on.
    Output {
        /// Component value (Boolean 0/1, an enumeration its 1-based item).
        read: fn(&RuntimeOutputs, usize) -> f64,
        /// Writes a component (what a client does when it decodes a command into outputs).
        write: fn(&mut RuntimeOutputs, usize, f64),
        /// The inputs it depends on.
        depends: &'static [InputGroup],
    },
    /// A parameter: read from and written into the runtime's settings.
    Parameter {
        /// Reads a component.
        get: ParamGet,
        /// Writes a component (after the bounds check).
        set: ParamSet,
    },
}

impl std::fmt::Debug for Access {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Access::Input { .. } => "Input",
            Access::Output { .. } => "Output",
            Access::Parameter { .. } => "Parameter",
        })
    }
}

/// One declared variable (or one per component, see [`Extent`]).
#[derive(Clone, Copy, Debug)]
pub struct Declaration {
    /// Name (of each component: `<name>.<component>`).
    pub name: &'static str,
    /// Its field name in the service's command when it differs from `name` (`tau` is `effort`,
    /// as in ROS's JointState); `None`: the same.
    pub message_field: Option<&'static str>,
    /// Components.
    pub extent: Extent,
    /// Input, output or parameter.
    pub causality: Causality,
    /// When it may change.
    pub variability: Variability,
    /// Value type.
    pub ty: VariableType,
    /// Unit.
    pub unit: Unit,
    /// Inclusive bounds. A parameter's are its range; an input's and an output's are plausibility
    /// bounds: a value outside them is garbage (an input is refused, a step whose output would
    /// leave them fails). Every real input, output and parameter has them; Booleans and
    /// enumerations are bounded by their type.
    pub bounds: Option<(f64, f64)>,
    /// Which methods use it; all when empty.
    pub methods: &'static [Method],
    /// One line; `{joint}` and `{axis}` stand for the component's name.
    pub description: &'static str,
    /// How it is read or written.
    pub access: Access,
}

/// Declarations are equal when their names are (names are unique).
impl PartialEq for Declaration {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl Declaration {
    /// The name of this declaration's field in the service's command message.
    pub fn field(&self) -> &'static str {
        self.message_field.unwrap_or(self.name)
    }

    /// Whether it is an output.
    pub fn is_output(&self) -> bool {
        matches!(self.access, Access::Output { .. })
    }
}

/// The items of the `method` enumeration, spelled as on the command line.
pub const METHOD_ITEMS: &[&str] = &["mke", "mke-damped", "proposed", "proposed-descent"];
/// The items of the `status` enumeration.
pub const STATUS_ITEMS: &[&str] = &["ok", "safety_active", "failed", "task_degraded", "observer_limited"];
/// The items of the `limit_switch` enumeration, in the order of [`LimitSwitch::NAMES`].
pub const LIMIT_SWITCH_ITEMS: &[&str] = &[LimitSwitch::NAMES[0].0, LimitSwitch::NAMES[1].0];
/// The items of the `payload_model` enumeration, in the order of [`PayloadModel::NAMES`].
pub const PAYLOAD_MODEL_ITEMS: &[&str] = &[PayloadModel::NAMES[0].0, PayloadModel::NAMES[1].0];

/// Every unit the table uses, with its SI base-unit exponents `(kg, m, s, rad)` for unit definitions.
pub const UNITS: &[(&str, [i32; 4])] = &[
    ("N.m", [1, 2, -2, 0]),
    ("N", [1, 1, -2, 0]),
    ("m", [0, 1, 0, 0]),
    ("rad", [0, 0, 0, 1]),
    ("rad/s", [0, 0, -1, 1]),
    ("m/s", [0, 1, -1, 0]),
    ("m/s2", [0, 1, -2, 0]),
    ("rad/s2", [0, 0, -2, 1]),
    ("s", [0, 0, 1, 0]),
    ("1/s", [0, 0, -1, 0]),
    ("1/s2", [0, 0, -2, 0]),
    ("N.m/s", [1, 2, -3, 0]),
    ("kg.m2", [1, 2, 0, 0]),
    ("kg", [1, 0, 0, 0]),
    ("N.m.s/rad", [1, 2, -1, -1]),
    ("N.s/m", [1, 0, -1, 0]),
];

pub(crate) const PROPOSED: &[Method] = &[Method::Proposed, Method::ProposedDescent];
pub(crate) const MKE_DAMPED: &[Method] = &[Method::MkeDamped];
pub(crate) const ALL: &[Method] = &[];
pub(crate) const TASK_AXES: &[&str] = &["x", "y", "z", "rx", "ry", "rz"];
pub(crate) const XYZ: &[&str] = &["x", "y", "z"];
pub(crate) const WXYZ: &[&str] = &["w", "x", "y", "z"];
pub(crate) const ALL_INPUTS: &[InputGroup] = &[InputGroup::Position, InputGroup::Velocity, InputGroup::Wrench, InputGroup::Reference];

pub(crate) fn flag(x: bool) -> f64 {
    if x {
        1.0
    } else {
        0.0
    }
}

pub(crate) const fn input(
    name: &'static str,
    extent: Extent,
    unit: Unit,
    bounds: (f64, f64),
    description: &'static str,
    access: Access,
) -> Declaration {
    Declaration {
        name,
        message_field: None,
        extent,
        causality: Causality::Input,
        variability: Variability::Continuous,
        ty: VariableType::Real,
        unit,
        bounds: Some(bounds),
        methods: ALL,
        description,
        access,
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) const fn output(
    name: &'static str,
    extent: Extent,
    unit: Unit,
    bounds: (f64, f64),
    description: &'static str,
    read: fn(&RuntimeOutputs, usize) -> f64,
    write: fn(&mut RuntimeOutputs, usize, f64),
    depends: &'static [InputGroup],
) -> Declaration {
    Declaration {
        name,
        message_field: None,
        extent,
        causality: Causality::Output,
        variability: Variability::Continuous,
        ty: VariableType::Real,
        unit,
        bounds: Some(bounds),
        methods: ALL,
        description,
        access: Access::Output { read, write, depends },
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) const fn parameter(
    name: &'static str,
    extent: Extent,
    ty: VariableType,
    unit: Unit,
    variability: Variability,
    bounds: (f64, f64),
    methods: &'static [Method],
    description: &'static str,
    get: ParamGet,
    set: ParamSet,
) -> Declaration {
    Declaration {
        name,
        message_field: None,
        extent,
        causality: Causality::Parameter,
        variability,
        ty,
        unit,
        bounds: Some(bounds),
        methods,
        description,
        access: Access::Parameter { get, set },
    }
}

pub(crate) const fn switch(name: &'static str, description: &'static str, get: ParamGet, set: ParamSet) -> Declaration {
    parameter(name, Extent::Scalar, VariableType::Boolean, Unit::None, Variability::Fixed, (0.0, 1.0), ALL, description, get, set)
}

/// Every declaration, in value-reference order: inputs, outputs, parameters.
pub fn all() -> impl Iterator<Item = &'static Declaration> {
    inputs::INPUTS.iter().chain(outputs::OUTPUTS.iter()).chain(parameters::PARAMETERS.iter())
}

/// The declaration of this name (`tau`, `kp`, `h`), if any.
pub fn find(name: &str) -> Option<&'static Declaration> {
    all().find(|d| d.name == name)
}
