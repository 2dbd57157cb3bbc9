//! `modelDescription.xml` (FMI 2.0, Co-Simulation) from the runtime's variable table.
//!
//! Every variable of the table becomes a `ScalarVariable` with value reference = its table
//! position and index = position + 1. Outputs are direct feedthrough: `ModelStructure` declares
//! each output's dependence on the inputs it is computed from; the virtual joints' outputs depend
//! on no input at a communication point (they are integrated state).

use crate::structured_name;
use brace_control::runtime::declare::{Access, Declaration, InputSlot};
use brace_control::runtime::variables::{causality_name, variability_name, InputGroup, UNITS};
use brace_control::runtime::{Causality, Runtime, Variable, VariableKind, VariableTable, VariableType};
use brace_control::scenario::Scenario;
use std::fmt::Write as _;

/// Escapes `& < > " '` for XML text and attributes.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' && c != '\r' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// The declared type name of an enumeration: its declaration's name in CamelCase (`method` is
/// `Method`, `limit_switch` is `LimitSwitch`).
pub(crate) fn enumeration_type(declaration: &Declaration) -> String {
    declaration.name.split(['_', '.']).map(|w| w[..1].to_uppercase() + &w[1..]).collect()
}

/// The input group of an input declaration.
fn group(input: &Declaration) -> Option<InputGroup> {
    match input.access {
        Access::Input { slot, .. } => Some(match slot {
            InputSlot::Position => InputGroup::Position,
            InputSlot::Velocity => InputGroup::Velocity,
            InputSlot::Wrench(_) => InputGroup::Wrench,
            InputSlot::Reference(_) => InputGroup::Reference,
        }),
        _ => None,
    }
}

/// Whether an output is computed from an input (the output's declaration lists the input's group).
pub(crate) fn depends_on_input(output: &Declaration, input: &Declaration) -> bool {
    matches!((output.access, group(input)), (Access::Output { depends, .. }, Some(g)) if depends.contains(&g))
}

fn depends_on(output: &Variable, input: &Variable) -> bool {
    matches!(input.kind, VariableKind::Q(_) | VariableKind::Qd(_) | VariableKind::Wrench(_) | VariableKind::Reference(_))
        && depends_on_input(output.declaration, input.declaration)
}

fn unknowns(table: &VariableTable) -> String {
    let inputs: Vec<&Variable> = table.inputs().collect();
    let mut s = String::new();
    for v in table.outputs() {
        let deps: Vec<String> = inputs.iter().filter(|i| depends_on(v, i)).map(|i| (i.value_reference + 1).to_string()).collect();
        let kinds = vec!["dependent"; deps.len()].join(" ");
        let _ = writeln!(
            s,
            "      <Unknown index=\"{}\" dependencies=\"{}\" dependenciesKind=\"{kinds}\"/>",
            v.value_reference + 1,
            deps.join(" ")
        );
    }
    s
}

pub(crate) fn number(x: f64) -> String {
    format!("{x:?}").replace("inf", "INF")
}

/// `<UnitDefinitions>` of the units the table uses (and `s`, the unit of time in FMI 3.0).
pub(crate) fn units_xml(table: &VariableTable) -> String {
    let mut used: Vec<&str> = table.iter().filter_map(|v| v.unit).collect();
    used.sort_unstable();
    used.dedup();
    let mut s = String::from("  <UnitDefinitions>\n");
    for (name, [kg, m, sec, rad]) in UNITS.iter().filter(|(n, _)| used.contains(n)) {
        let mut base = String::new();
        for (attr, e) in [("kg", kg), ("m", m), ("s", sec), ("rad", rad)] {
            if *e != 0 {
                let _ = write!(base, " {attr}=\"{e}\"");
            }
        }
        let _ = writeln!(s, "    <Unit name=\"{}\">\n      <BaseUnit{base}/>\n    </Unit>", xml_escape(name));
    }
    s.push_str("  </UnitDefinitions>\n");
    s
}

/// The enumeration types the table uses, by type name, each once, in table order (the items of
/// `<SimpleType>` in FMI 2.0 and of `<EnumerationType>` in FMI 3.0).
pub(crate) fn enumerations(table: &VariableTable) -> Vec<(String, &'static [&'static str])> {
    let mut enums: Vec<(String, &'static [&'static str])> = Vec::new();
    for v in table.iter() {
        if let VariableType::Enumeration(items) = v.ty {
            let name = enumeration_type(v.declaration);
            if !enums.iter().any(|(n, _)| *n == name) {
                enums.push((name, items));
            }
        }
    }
    enums
}

/// `<LogCategories>` with each description passed through `say` (FMI 3.0 names its calls fmi3).
pub(crate) fn log_categories_xml(say: impl Fn(&str) -> String) -> String {
    let mut s = String::from("  <LogCategories>\n");
    for (name, what) in crate::LOG_CATEGORIES {
        let _ = writeln!(s, "    <Category name=\"{name}\" description=\"{}\"/>", xml_escape(&say(what)));
    }
    s.push_str("  </LogCategories>\n");
    s
}

/// `<DefaultExperiment>`: the scenario's duration, one control period per step.
pub(crate) fn default_experiment_xml(scenario: &Scenario) -> String {
    format!(
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"{}\" stepSize=\"{}\"/>\n",
        number(scenario.duration),
        number(1.0 / scenario.control_rate)
    )
}

/// ` min="..." max="..."` of a real variable's plausibility bounds (each when declared).
pub(crate) fn min_max_attrs(min: Option<f64>, max: Option<f64>, attrs: &mut String) {
    if let Some(m) = min {
        let _ = write!(attrs, " min=\"{}\"", number(m));
    }
    if let Some(m) = max {
        let _ = write!(attrs, " max=\"{}\"", number(m));
    }
}

/// The whole `modelDescription.xml`. `guid` is left empty for the GUID's own hash.
pub fn model_description(runtime: &Runtime, scenario: &Scenario, model_identifier: &str, guid: &str) -> String {
    let table = runtime.variables();
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        s,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{}\" guid=\"{}\" description=\"{}\" generationTool=\"brace {}\" version=\"{}\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">",
        xml_escape(&scenario.name),
        xml_escape(guid),
        xml_escape(&format!("Brace torque-minimising controller ({}), scenario: {}", runtime.method(), scenario.description)),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        s,
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" providesDirectionalDerivative=\"false\"/>",
        xml_escape(model_identifier)
    );
    s.push_str(&units_xml(table));
    s.push_str("  <TypeDefinitions>\n");
    for (name, items) in enumerations(table) {
        let _ = writeln!(s, "    <SimpleType name=\"{name}\">\n      <Enumeration>");
        for (i, item) in items.iter().enumerate() {
            let _ = writeln!(s, "        <Item name=\"{}\" value=\"{}\"/>", xml_escape(item), i + 1);
        }
        s.push_str("      </Enumeration>\n    </SimpleType>\n");
    }
    s.push_str("  </TypeDefinitions>\n");
    s.push_str(&log_categories_xml(|what| what.to_string()));
    s.push_str(&default_experiment_xml(scenario));
    s.push_str("  <ModelVariables>\n");
    for v in table.iter() {
        let initial = if v.causality == Causality::Parameter { " initial=\"exact\"" } else { "" };
        let _ = writeln!(
            s,
            "    <!-- {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"{initial}>",
            v.value_reference + 1,
            xml_escape(&structured_name(&v.name)),
            v.value_reference,
            xml_escape(&v.description),
            causality_name(v.causality),
            variability_name(v.variability),
        );
        let mut attrs = String::new();
        if let VariableType::Enumeration(_) = v.ty {
            let _ = write!(attrs, " declaredType=\"{}\"", enumeration_type(v.declaration));
        }
        if let Some(x) = v.start {
            match v.ty {
                VariableType::Real => {
                    let _ = write!(attrs, " start=\"{}\"", number(x));
                }
                VariableType::Boolean => {
                    let _ = write!(attrs, " start=\"{}\"", x != 0.0);
                }
                VariableType::Enumeration(_) => {
                    let _ = write!(attrs, " start=\"{}\"", x as i64);
                }
            }
        }
        if v.ty == VariableType::Real {
            min_max_attrs(v.min, v.max, &mut attrs);
            if let Some(u) = v.unit {
                let _ = write!(attrs, " unit=\"{}\"", xml_escape(u));
            }
        }
        let element = match v.ty {
            VariableType::Real => "Real",
            VariableType::Boolean => "Boolean",
            VariableType::Enumeration(_) => "Enumeration",
        };
        let _ = writeln!(s, "      <{element}{attrs}/>\n    </ScalarVariable>");
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    s.push_str(&unknowns(table));
    s.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    s.push_str(&unknowns(table));
    s.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    s
}
