//! The one table of every input, output and parameter of a [`super::Runtime`].
//!
//! Each shell is generated from it: the FMU's `modelDescription.xml` variables and its
//! value-reference dispatch, the service's configuration schema, and `docs/interface.md`.
//! Names follow FMI's structured convention, joints by their URDF names (`q.right_j0`).
//! Value references are the positions in the table (0, 1, 2, ...), stable for a given scenario.
//!
//! Nothing here knows FMI: it is a list of typed, bounded, documented variables.

use crate::controllers::Method;
use std::collections::HashMap;
use std::fmt::Write as _;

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

/// The items of the `method` enumeration, spelled as on the command line.
pub const METHOD_ITEMS: &[&str] = &["mke", "mke-damped", "proposed", "proposed-descent"];
/// The items of the `status` enumeration.
pub const STATUS_ITEMS: &[&str] = &["ok", "safety_active", "failed"];

/// The enumeration value (1-based) of a method.
pub fn method_value(method: Method) -> u32 {
    Method::ALL.iter().position(|m| *m == method).map_or(0, |i| i as u32 + 1)
}

/// The method of an enumeration value (1-based).
pub fn method_from_value(value: f64) -> Option<Method> {
    if value.fract() != 0.0 || !(1.0..=Method::ALL.len() as f64).contains(&value) {
        return None;
    }
    Some(Method::ALL[value as usize - 1])
}

/// A controller parameter the table exposes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Param {
    /// The method (fixed).
    Method,
    /// `Kp` per task axis 0..6 (`x y z rx ry rz`).
    Kp(usize),
    /// `Kd` per task axis.
    Kd(usize),
    /// `K_N`, eq. (17).
    NullSpaceGain,
    /// `alpha_1`, eqs. (26), (31).
    Alpha1,
    /// `alpha_2`, eq. (31).
    Alpha2,
    /// `beta`, eq. (15).
    Beta,
    /// `gamma`, eq. (32).
    JointLimitGamma,
    /// DLS threshold, eq. (7).
    DlsThreshold,
    /// DLS maximum damping, eq. (7).
    DlsMax,
    /// Null-space velocity bound as a fraction of the velocity limits (0 = off).
    NullVelocityLimit,
    /// Time constant of the smooth eq. (34) switch (s); 0 = the paper's literal on/off rule (fixed).
    LimitBlendTime,
    /// Regularising inertia of virtual joints (fixed).
    VirtualInertia,
    /// Sec. 7.1 adaptive alphas (fixed).
    AdaptiveAlphas,
    /// Joint-damping compensation (fixed).
    CompensateDamping,
    /// Follow the reference inputs instead of the scenario trajectory (fixed).
    UseExternalReference,
    /// Use the wrench inputs instead of the scenario wrench (fixed).
    UseMeasuredWrench,
    /// Saturate torques to the URDF effort limits (fixed).
    SaturateEffort,
    /// Torque-rate limit (N m/s per joint, 0 = off) (fixed).
    TorqueRateLimit,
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

/// An output quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OutputKey {
    /// `tau` of physical joint i.
    Tau(usize),
    /// `tau_R` of physical joint i.
    TauExternal(usize),
    /// `h`, eq. (28).
    TorqueCost,
    /// `sum |tau|`.
    SumAbsTau,
    /// Task position error (m).
    PositionError,
    /// Task orientation error (rad).
    OrientationError,
    /// `|N qd|`.
    NullSpaceVelocity,
    /// Smallest singular value bound of `J`.
    MinSingularValue,
    /// DLS damping.
    SingularityDamping,
    /// Position of virtual joint i.
    QVirtual(usize),
    /// Velocity of virtual joint i.
    QdVirtual(usize),
    /// Amount past the limit of virtual joint i (0 within).
    VirtualLimitExcursion(usize),
    /// The [`STATUS_ITEMS`] value.
    Status,
}

/// What a variable reads or writes: the dispatch key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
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

/// One variable.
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
}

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
];

/// The start values the table is filled with (the scenario's, resolved).
#[derive(Clone)]
pub struct TableStart<'a> {
    /// Physical joint names, chain order.
    pub physical_joints: &'a [String],
    /// Virtual joint names.
    pub virtual_joints: &'a [String],
    /// Start positions of the physical joints (rad or m).
    pub q: &'a [f64],
    /// Scenario wrench `[f; m]` in its axes.
    pub wrench: [f64; 6],
    /// Reference pose at time 0: position and quaternion `[w, x, y, z]`.
    pub reference_position: [f64; 3],
    /// Reference orientation at time 0.
    pub reference_orientation: [f64; 4],
    /// Current parameter values, by [`Param`].
    pub parameter: &'a dyn Fn(Param) -> f64,
    /// Physical joints that are prismatic (their units are m, N).
    pub prismatic: &'a [bool],
}

/// The table: every variable, with lookups by name and value reference.
#[derive(Clone, Debug, PartialEq)]
pub struct VariableTable {
    variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
}

const PROPOSED: &[Method] = &[Method::Proposed, Method::ProposedDescent];
const MKE_DAMPED: &[Method] = &[Method::MkeDamped];
const ALL: &[Method] = &[];
const AXES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];
const XYZ: [&str; 3] = ["x", "y", "z"];
const WXYZ: [&str; 4] = ["w", "x", "y", "z"];

struct Builder {
    variables: Vec<Variable>,
}

impl Builder {
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        name: String,
        causality: Causality,
        variability: Variability,
        ty: VariableType,
        unit: Option<&'static str>,
        description: String,
        start: Option<f64>,
        bounds: (Option<f64>, Option<f64>),
        methods: &'static [Method],
        kind: VariableKind,
    ) {
        let value_reference = self.variables.len() as u32;
        self.variables.push(Variable {
            name,
            value_reference,
            causality,
            variability,
            ty,
            unit,
            description,
            start,
            min: bounds.0,
            max: bounds.1,
            methods,
            kind,
        });
    }

    #[allow(clippy::too_many_arguments)]
    fn real_param(
        &mut self,
        name: &str,
        unit: Option<&'static str>,
        description: &str,
        start: f64,
        bounds: (f64, f64),
        methods: &'static [Method],
        tunable: bool,
        param: Param,
    ) {
        self.push(
            name.to_string(),
            Causality::Parameter,
            if tunable { Variability::Tunable } else { Variability::Fixed },
            VariableType::Real,
            unit,
            description.to_string(),
            Some(start),
            (Some(bounds.0), Some(bounds.1)),
            methods,
            VariableKind::Parameter(param),
        );
    }

    fn bool_param(&mut self, name: &str, description: &str, start: f64, param: Param) {
        self.push(
            name.to_string(),
            Causality::Parameter,
            Variability::Fixed,
            VariableType::Boolean,
            None,
            description.to_string(),
            Some(start),
            (None, None),
            ALL,
            VariableKind::Parameter(param),
        );
    }

    fn output(&mut self, name: String, unit: Option<&'static str>, description: String, methods: &'static [Method], key: OutputKey) {
        self.push(
            name,
            Causality::Output,
            Variability::Continuous,
            VariableType::Real,
            unit,
            description,
            None,
            (None, None),
            methods,
            VariableKind::Output(key),
        );
    }
}

/// Bounds of every real parameter: `(min, max)`, inclusive.
pub fn parameter_bounds(param: Param) -> (f64, f64) {
    match param {
        Param::Method => (1.0, Method::ALL.len() as f64),
        Param::Kp(_) => (0.0, 1e6),
        Param::Kd(_) => (0.0, 1e4),
        Param::NullSpaceGain => (0.0, 1e4),
        Param::Alpha1 | Param::Alpha2 => (-1e6, 1e6),
        Param::Beta => (0.0, 1e4),
        Param::JointLimitGamma => (1e-6, 1e6),
        Param::DlsThreshold | Param::DlsMax => (0.0, 1.0),
        Param::NullVelocityLimit => (0.0, 10.0),
        Param::VirtualInertia => (1e-12, 1.0),
        Param::LimitBlendTime => (0.0, 10.0),
        Param::TorqueRateLimit => (0.0, 1e7),
        Param::AdaptiveAlphas
        | Param::CompensateDamping
        | Param::UseExternalReference
        | Param::UseMeasuredWrench
        | Param::SaturateEffort => (0.0, 1.0),
    }
}

impl VariableTable {
    /// Builds the table for one robot and scenario.
    pub fn new(start: &TableStart<'_>) -> Self {
        let mut b = Builder { variables: Vec::new() };
        let value = start.parameter;
        let pos_unit = |i: usize| if start.prismatic[i] { "m" } else { "rad" };
        let vel_unit = |i: usize| if start.prismatic[i] { "m/s" } else { "rad/s" };
        let eff_unit = |i: usize| if start.prismatic[i] { "N" } else { "N.m" };
        // Inputs: the measured physical state.
        for (i, j) in start.physical_joints.iter().enumerate() {
            b.push(
                format!("q.{j}"),
                Causality::Input,
                Variability::Continuous,
                VariableType::Real,
                Some(pos_unit(i)),
                format!("measured position of joint {j}"),
                Some(start.q[i]),
                (None, None),
                ALL,
                VariableKind::Q(i),
            );
        }
        for (i, j) in start.physical_joints.iter().enumerate() {
            b.push(
                format!("qd.{j}"),
                Causality::Input,
                Variability::Continuous,
                VariableType::Real,
                Some(vel_unit(i)),
                format!("measured velocity of joint {j}"),
                Some(0.0),
                (None, None),
                ALL,
                VariableKind::Qd(i),
            );
        }
        for k in 0..6 {
            let (part, unit) = if k < 3 { ("force", "N") } else { ("moment", "N.m") };
            b.push(
                format!("wrench.{part}.{}", XYZ[k % 3]),
                Causality::Input,
                Variability::Continuous,
                VariableType::Real,
                Some(unit),
                format!("measured wrench the robot exerts, {part} along the scenario's wrench axes (used when use_measured_wrench)"),
                Some(start.wrench[k]),
                (None, None),
                ALL,
                VariableKind::Wrench(k),
            );
        }
        for k in 0..3 {
            b.push(
                format!("reference.position.{}", XYZ[k]),
                Causality::Input,
                Variability::Continuous,
                VariableType::Real,
                Some("m"),
                "desired task-point position, base axes (used when use_external_reference)".into(),
                Some(start.reference_position[k]),
                (None, None),
                ALL,
                VariableKind::Reference(ReferencePart::Position(k)),
            );
        }
        for k in 0..4 {
            b.push(
                format!("reference.orientation.{}", WXYZ[k]),
                Causality::Input,
                Variability::Continuous,
                VariableType::Real,
                None,
                "desired task-frame orientation, unit quaternion [w, x, y, z] in the base frame (used when use_external_reference)".into(),
                Some(start.reference_orientation[k]),
                (Some(-1.0), Some(1.0)),
                ALL,
                VariableKind::Reference(ReferencePart::Orientation(k)),
            );
        }
        for k in 0..6 {
            let (name, unit) = if k < 3 { ("velocity", "m/s") } else { ("angular_velocity", "rad/s") };
            b.push(
                format!("reference.{name}.{}", XYZ[k % 3]),
                Causality::Input,
                Variability::Continuous,
                VariableType::Real,
                Some(unit),
                format!("desired task {}, base axes (used when use_external_reference; 0 when not given)", name.replace('_', " ")),
                Some(0.0),
                (None, None),
                ALL,
                VariableKind::Reference(ReferencePart::Twist(k)),
            );
        }
        for k in 0..6 {
            let (name, unit) = if k < 3 { ("acceleration", "m/s2") } else { ("angular_acceleration", "rad/s2") };
            b.push(
                format!("reference.{name}.{}", XYZ[k % 3]),
                Causality::Input,
                Variability::Continuous,
                VariableType::Real,
                Some(unit),
                format!("desired task {}, base axes (used when use_external_reference; 0 when not given)", name.replace('_', " ")),
                Some(0.0),
                (None, None),
                ALL,
                VariableKind::Reference(ReferencePart::Acceleration(k)),
            );
        }
        // Outputs.
        for (i, j) in start.physical_joints.iter().enumerate() {
            b.output(format!("tau.{j}"), Some(eff_unit(i)), format!("commanded torque of joint {j} (eq. 8)"), ALL, OutputKey::Tau(i));
        }
        for (i, j) in start.physical_joints.iter().enumerate() {
            b.output(
                format!("tau_R.{j}"),
                Some(eff_unit(i)),
                format!("torque of joint {j} that holds the wrench, J^T R nu (eq. 11)"),
                ALL,
                OutputKey::TauExternal(i),
            );
        }
        b.output("h".into(), None, "torque cost h = tau_R^T A tau_R / 2 (eq. 28)".into(), ALL, OutputKey::TorqueCost);
        b.output("sum_abs_tau".into(), Some("N.m"), "sum over the physical joints of |tau|".into(), ALL, OutputKey::SumAbsTau);
        b.output("position_error".into(), Some("m"), "task position error |p_d - p|".into(), ALL, OutputKey::PositionError);
        b.output("orientation_error".into(), Some("rad"), "task orientation error |log(R_d R^T)|".into(), ALL, OutputKey::OrientationError);
        b.output(
            "null_space_velocity".into(),
            Some("rad/s"),
            "|N qd|, the joint velocity in the null space of J".into(),
            ALL,
            OutputKey::NullSpaceVelocity,
        );
        b.output(
            "min_singular_value".into(),
            None,
            "lower bound on the smallest singular value of the task Jacobian".into(),
            ALL,
            OutputKey::MinSingularValue,
        );
        b.output(
            "singularity_damping".into(),
            None,
            "damped-least-squares damping applied to J^+ (eq. 7)".into(),
            ALL,
            OutputKey::SingularityDamping,
        );
        for (i, j) in start.virtual_joints.iter().enumerate() {
            b.output(
                format!("q_virtual.{j}"),
                Some("rad"),
                format!("position of virtual joint {j}, integrated by the controller (Sec. 6.2)"),
                ALL,
                OutputKey::QVirtual(i),
            );
        }
        for (i, j) in start.virtual_joints.iter().enumerate() {
            b.output(
                format!("qd_virtual.{j}"),
                Some("rad/s"),
                format!("velocity of virtual joint {j}, integrated by the controller (Sec. 6.2), at the same instant as q_virtual.{j}"),
                ALL,
                OutputKey::QdVirtual(i),
            );
        }
        for (i, j) in start.virtual_joints.iter().enumerate() {
            b.output(
                format!("virtual_limit_excursion.{j}"),
                Some("rad"),
                format!("amount virtual joint {j} is past its limit (0 within)"),
                ALL,
                OutputKey::VirtualLimitExcursion(i),
            );
        }
        b.push(
            "status".into(),
            Causality::Output,
            Variability::Discrete,
            VariableType::Enumeration(STATUS_ITEMS),
            None,
            "ok; safety_active: the safety layer changed a torque this step; failed: the last step failed and no torque is given".into(),
            None,
            (None, None),
            ALL,
            VariableKind::Output(OutputKey::Status),
        );
        // Parameters.
        b.push(
            "method".into(),
            Causality::Parameter,
            Variability::Fixed,
            VariableType::Enumeration(METHOD_ITEMS),
            None,
            "controller: mke (eq. 14), mke-damped (eq. 15), proposed (Sec. 5), proposed-descent (Sec. 5, ydot = alpha1 W^-1 grad h)".into(),
            Some(value(Param::Method)),
            (None, None),
            ALL,
            VariableKind::Parameter(Param::Method),
        );
        for k in 0..6 {
            b.real_param(
                &format!("kp.{}", AXES[k]),
                Some("1/s2"),
                &format!("task stiffness Kp, axis {}", AXES[k]),
                value(Param::Kp(k)),
                parameter_bounds(Param::Kp(k)),
                ALL,
                true,
                Param::Kp(k),
            );
        }
        for k in 0..6 {
            b.real_param(
                &format!("kd.{}", AXES[k]),
                Some("1/s"),
                &format!("task damping Kd, axis {}", AXES[k]),
                value(Param::Kd(k)),
                parameter_bounds(Param::Kd(k)),
                ALL,
                true,
                Param::Kd(k),
            );
        }
        b.real_param(
            "null_space_gain",
            Some("1/s"),
            "null-space velocity gain K_N (eq. 17)",
            value(Param::NullSpaceGain),
            parameter_bounds(Param::NullSpaceGain),
            PROPOSED,
            true,
            Param::NullSpaceGain,
        );
        b.real_param(
            "alpha1",
            None,
            "alpha_1 of eqs. (26), (31), from the scenario's nominal F_R (negative descends h)",
            value(Param::Alpha1),
            parameter_bounds(Param::Alpha1),
            PROPOSED,
            true,
            Param::Alpha1,
        );
        b.real_param(
            "alpha2",
            None,
            "alpha_2 of eq. (31)",
            value(Param::Alpha2),
            parameter_bounds(Param::Alpha2),
            PROPOSED,
            true,
            Param::Alpha2,
        );
        b.real_param(
            "beta",
            Some("1/s"),
            "null-space damping beta (eq. 15)",
            value(Param::Beta),
            parameter_bounds(Param::Beta),
            MKE_DAMPED,
            true,
            Param::Beta,
        );
        b.real_param(
            "joint_limit_gamma",
            None,
            "gamma of the joint-limit weighting (eq. 32)",
            value(Param::JointLimitGamma),
            parameter_bounds(Param::JointLimitGamma),
            PROPOSED,
            true,
            Param::JointLimitGamma,
        );
        b.real_param(
            "dls_threshold",
            None,
            "smallest singular value below which J^+ is damped (eq. 7)",
            value(Param::DlsThreshold),
            parameter_bounds(Param::DlsThreshold),
            ALL,
            true,
            Param::DlsThreshold,
        );
        b.real_param(
            "dls_max",
            None,
            "damping of J^+ at a singularity (eq. 7)",
            value(Param::DlsMax),
            parameter_bounds(Param::DlsMax),
            ALL,
            true,
            Param::DlsMax,
        );
        b.real_param(
            "null_velocity_limit",
            None,
            "bound on N_W ydot as a fraction of each joint's velocity limit (0 = off)",
            value(Param::NullVelocityLimit),
            parameter_bounds(Param::NullVelocityLimit),
            PROPOSED,
            true,
            Param::NullVelocityLimit,
        );
        b.real_param(
            "limit_blend_time",
            Some("s"),
            "time constant of the smooth eq. (34) joint-limit switch; 0 = the paper's literal on/off rule",
            value(Param::LimitBlendTime),
            parameter_bounds(Param::LimitBlendTime),
            PROPOSED,
            false,
            Param::LimitBlendTime,
        );
        b.real_param(
            "virtual_inertia",
            Some("kg.m2"),
            "inertia added to virtual joints where M is inverted (Sec. 6.2)",
            value(Param::VirtualInertia),
            parameter_bounds(Param::VirtualInertia),
            ALL,
            false,
            Param::VirtualInertia,
        );
        b.bool_param(
            "adaptive_alphas",
            "scale alpha_1, alpha_2 by the load shares (Sec. 7.1)",
            value(Param::AdaptiveAlphas),
            Param::AdaptiveAlphas,
        );
        b.bool_param(
            "compensate_damping",
            "add the URDF joint damping D (qd + qdd T/2) to the torque",
            value(Param::CompensateDamping),
            Param::CompensateDamping,
        );
        b.bool_param(
            "use_external_reference",
            "follow the reference.* inputs instead of the scenario trajectory",
            value(Param::UseExternalReference),
            Param::UseExternalReference,
        );
        b.bool_param(
            "use_measured_wrench",
            "use the wrench.* inputs (a measured wrench) instead of the scenario's; alpha1 stays the scenario's",
            value(Param::UseMeasuredWrench),
            Param::UseMeasuredWrench,
        );
        b.bool_param(
            "safety.saturate_effort",
            "saturate each torque to its URDF effort limit (reported in status)",
            value(Param::SaturateEffort),
            Param::SaturateEffort,
        );
        b.real_param(
            "safety.torque_rate_limit",
            Some("N.m/s"),
            "largest torque change per second per joint (0 = off; reported in status)",
            value(Param::TorqueRateLimit),
            parameter_bounds(Param::TorqueRateLimit),
            ALL,
            false,
            Param::TorqueRateLimit,
        );
        let by_name = b.variables.iter().enumerate().map(|(i, v)| (v.name.clone(), i)).collect();
        VariableTable { variables: b.variables, by_name }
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

    /// Value references of the outputs, in order.
    pub fn outputs(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(|v| v.causality == Causality::Output)
    }

    /// Value references of the inputs, in order.
    pub fn inputs(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(|v| v.causality == Causality::Input)
    }

    /// The table as a Markdown table (name, causality, variability, type, unit, start, bounds, methods, description).
    pub fn markdown(&self) -> String {
        let mut s = String::from("| name | causality | variability | type | unit | start | min | max | methods | description |\n|---|---|---|---|---|---|---|---|---|---|\n");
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

fn type_name(t: VariableType) -> String {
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
