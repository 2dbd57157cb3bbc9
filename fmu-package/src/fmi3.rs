//! The FMI 3.0 face of the same variable table: one FMI 3.0 variable per declaration, and its
//! `modelDescription.xml`.
//!
//! A declaration with one component (`h`, `method`) is a scalar; one with several (`q`, `tau`,
//! `kp`, `reference.position`, `saturated`) is an array with one `<Dimension start="n"/>`, its
//! elements in the table's component order (joints in chain order, axes as declared). A
//! declaration with no component here (the virtual-joint outputs of a robot without virtual
//! joints) is left out. Value reference 0 is `time` (the independent variable); the declarations
//! follow from 1 in table order. The FMU (`fmu-export/`) maps each FMI 3.0 value reference to the
//! runtime value references of its elements with [`variables`], the same function the description
//! is written from.

use crate::description::{
    default_experiment_xml, depends_on_input, enumeration_type, enumerations, log_categories_xml, min_max_attrs, number, units_xml,
    xml_escape,
};
use brace_control::runtime::declare::Declaration;
use brace_control::runtime::variables::{causality_name, variability_name};
use brace_control::runtime::{Causality, Runtime, Variability, VariableTable, VariableType};
use brace_control::scenario::Scenario;
use std::fmt::Write as _;

/// The value reference of `time`.
pub const TIME_VR: u32 = 0;

/// The `Float64Type` that carries a unit (and its quantity): each real variable with a unit
/// declares its type, as FMI 3.0 allows, rather than a `unit` attribute of its own (which some
/// importers, rust-fmi among them, do not read).
fn unit_type(unit: &str) -> &'static str {
    match unit {
        "N.m" => "Torque",
        "N" => "Force",
        "m" => "Length",
        "rad" => "Angle",
        "rad/s" => "AngularVelocity",
        "m/s" => "Velocity",
        "m/s2" => "Acceleration",
        "rad/s2" => "AngularAcceleration",
        "s" => "Time",
        "1/s" => "Rate",
        "1/s2" => "RateSquared",
        "N.m/s" => "TorqueRate",
        "kg.m2" => "Inertia",
        "kg" => "Mass",
        "N.m.s/rad" => "RotationalDamping",
        "N.s/m" => "TranslationalDamping",
        _ => "Unknown",
    }
}

/// One FMI 3.0 variable: a declaration over its components.
#[derive(Clone, Debug)]
pub struct Variable3 {
    /// FMI 3.0 value reference.
    pub vr: u32,
    /// Name: the declaration's (`q`, `reference.position`).
    pub name: &'static str,
    /// The declaration.
    pub declaration: &'static Declaration,
    /// Runtime value reference of the first element; the others follow.
    pub first: u32,
    /// Number of elements (1 for a scalar).
    pub count: usize,
    /// Whether it is an array (more than one element).
    pub array: bool,
    /// Element names (joints or axes), empty for a scalar.
    pub elements: Vec<String>,
    /// Value type.
    pub ty: VariableType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// The unit, when every element has the same one.
    pub unit: Option<&'static str>,
    /// Start values of the elements (none for outputs).
    pub start: Option<Vec<f64>>,
    /// Bounds (reals).
    pub min: Option<f64>,
    /// Bounds (reals).
    pub max: Option<f64>,
    /// One line, with the element names.
    pub description: String,
}

/// The FMI 3.0 variables of a table, in value-reference order from 1.
pub fn variables(table: &VariableTable) -> Vec<Variable3> {
    let mut out: Vec<Variable3> = Vec::new();
    for v in table.iter() {
        if let Some(last) = out.last_mut() {
            if std::ptr::eq(last.declaration, v.declaration) {
                last.count += 1;
                last.array = true;
                last.elements.push(component_name(&v.name, v.declaration));
                if last.unit != v.unit {
                    last.unit = None;
                }
                if let (Some(starts), Some(x)) = (last.start.as_mut(), v.start) {
                    starts.push(x);
                }
                continue;
            }
        }
        let array = !v.name.eq(v.declaration.name);
        out.push(Variable3 {
            vr: out.len() as u32 + 1,
            name: v.declaration.name,
            declaration: v.declaration,
            first: v.value_reference,
            count: 1,
            array,
            elements: if array { vec![component_name(&v.name, v.declaration)] } else { Vec::new() },
            ty: v.ty,
            causality: v.causality,
            variability: v.variability,
            unit: v.unit,
            start: v.start.map(|x| vec![x]),
            min: v.min,
            max: v.max,
            description: String::new(),
        });
    }
    for x in &mut out {
        // "of joint {joint}" reads "of each joint"; "as q_virtual.{joint}" names the array.
        let one = x
            .declaration
            .description
            .replace("joint {joint}", "each joint")
            .replace(".{joint}", "")
            .replace("{joint}", "each joint")
            .replace("axis {axis}", "each axis")
            .replace("{axis}", "each axis");
        x.description = if x.array { format!("{one} [{}]", x.elements.join(", ")) } else { one };
    }
    out
}

/// `right_j0` of `q.right_j0`.
fn component_name(name: &str, declaration: &Declaration) -> String {
    name.strip_prefix(declaration.name).and_then(|s| s.strip_prefix('.')).unwrap_or(name).to_string()
}

fn element(ty: VariableType) -> &'static str {
    match ty {
        VariableType::Real => "Float64",
        VariableType::Boolean => "Boolean",
        VariableType::Enumeration(_) => "Enumeration",
    }
}

fn start_text(ty: VariableType, values: &[f64]) -> String {
    let one = |x: &f64| match ty {
        VariableType::Real => number(*x),
        VariableType::Boolean => (*x != 0.0).to_string(),
        VariableType::Enumeration(_) => (*x as i64).to_string(),
    };
    values.iter().map(one).collect::<Vec<_>>().join(" ")
}

/// Each output's dependencies on the inputs, as FMI 3.0 value references.
fn unknowns(vars: &[Variable3], tag: &str) -> String {
    let mut s = String::new();
    for o in vars.iter().filter(|v| v.causality == Causality::Output) {
        let deps: Vec<String> = vars
            .iter()
            .filter(|i| i.causality == Causality::Input && depends_on_input(o.declaration, i.declaration))
            .map(|i| i.vr.to_string())
            .collect();
        let kinds = vec!["dependent"; deps.len()].join(" ");
        let _ = writeln!(s, "    <{tag} valueReference=\"{}\" dependencies=\"{}\" dependenciesKind=\"{kinds}\"/>", o.vr, deps.join(" "));
    }
    s
}

/// The FMI 3.0 `modelDescription.xml`. `token` is left empty for the token's own hash.
pub fn model_description_3(runtime: &Runtime, scenario: &Scenario, model_identifier: &str, token: &str) -> String {
    let table = runtime.variables();
    let vars = variables(table);
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        s,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{}\" instantiationToken=\"{}\" description=\"{}\" generationTool=\"brace {}\" version=\"{}\" variableNamingConvention=\"structured\">",
        xml_escape(&scenario.name),
        xml_escape(token),
        xml_escape(&format!("Brace torque-minimising controller ({}), scenario: {}", runtime.method(), scenario.description)),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        s,
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" providesDirectionalDerivatives=\"false\" providesAdjointDerivatives=\"false\" providesPerElementDependencies=\"false\" canHandleVariableCommunicationStepSize=\"true\" maxOutputDerivativeOrder=\"0\" providesIntermediateUpdate=\"false\" mightReturnEarlyFromDoStep=\"false\" canReturnEarlyAfterIntermediateUpdate=\"false\" hasEventMode=\"false\" providesEvaluateDiscreteStates=\"false\"/>",
        xml_escape(model_identifier)
    );
    s.push_str(&units_xml(table));
    s.push_str("  <TypeDefinitions>\n");
    let mut units: Vec<&str> = vars.iter().filter(|v| v.ty == VariableType::Real).filter_map(|v| v.unit).collect();
    units.sort_unstable();
    units.dedup();
    for unit in units {
        let _ = writeln!(s, "    <Float64Type name=\"{0}\" quantity=\"{0}\" unit=\"{1}\"/>", unit_type(unit), xml_escape(unit));
    }
    for (name, items) in enumerations(table) {
        let _ = writeln!(s, "    <EnumerationType name=\"{name}\">");
        for (i, item) in items.iter().enumerate() {
            let _ = writeln!(s, "      <Item name=\"{}\" value=\"{}\"/>", xml_escape(item), i + 1);
        }
        s.push_str("    </EnumerationType>\n");
    }
    s.push_str("  </TypeDefinitions>\n");
    s.push_str(&log_categories_xml(|what| what.replace("fmi2", "fmi3")));
    s.push_str(&default_experiment_xml(scenario));
    s.push_str("  <ModelVariables>\n");
    let _ = writeln!(
        s,
        "    <Float64 name=\"time\" valueReference=\"{TIME_VR}\" causality=\"independent\" variability=\"continuous\" description=\"time since startTime plus startTime: the communication point\"/>"
    );
    for v in &vars {
        let mut attrs = String::new();
        if let VariableType::Enumeration(_) = v.ty {
            let _ = write!(attrs, " declaredType=\"{}\"", enumeration_type(v.declaration));
        }
        if v.causality == Causality::Parameter {
            attrs.push_str(" initial=\"exact\"");
        }
        if let Some(starts) = &v.start {
            let _ = write!(attrs, " start=\"{}\"", start_text(v.ty, starts));
        }
        if v.ty == VariableType::Real {
            min_max_attrs(v.min, v.max, &mut attrs);
            if let Some(u) = v.unit {
                let _ = write!(attrs, " declaredType=\"{}\"", unit_type(u));
            }
        }
        let head = format!(
            "    <{} name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"{attrs}",
            element(v.ty),
            xml_escape(v.name),
            v.vr,
            xml_escape(&v.description),
            causality_name(v.causality),
            variability_name(v.variability),
        );
        if v.array {
            let _ = writeln!(s, "{head}>\n      <Dimension start=\"{}\"/>\n    </{}>", v.count, element(v.ty));
        } else {
            let _ = writeln!(s, "{head}/>");
        }
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    s.push_str(&unknowns(&vars, "Output"));
    s.push_str(&unknowns(&vars, "InitialUnknown"));
    s.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    s
}
