//! `documentation/index.html`, generated from the variable table.

use crate::xml_escape;
use brace_control::runtime::variables::{causality_name, variability_name};
use brace_control::runtime::{Runtime, VariableType};
use brace_control::scenario::Scenario;
use std::fmt::Write as _;

/// The FMU's documentation page.
pub fn documentation_html(runtime: &Runtime, scenario: &Scenario, model_identifier: &str, guid: &str) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{id}: Brace controller FMU</title>\n\
         <style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}} table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left}} code{{font-size:95%}}</style></head>\n<body>\n\
         <h1>{id}</h1>\n<p>The Brace torque-minimising redundancy controller (Woolfrey, Lu, Liu) as an FMI Co-Simulation FMU, \
         for the scenario <b>{name}</b>: {desc}</p>\n<p>The table lists FMI 2.0's scalar variables and calls; the FMI 3.0 FMU \
         (<code>brace fmu --fmi-version 3</code>) groups the components of each name into one array (<code>q</code>, <code>tau</code>, \
         <code>kp</code>, ...) with value references of its own, <code>time</code> at 0, and names its calls <code>fmi3...</code>.</p>\n<p>GUID <code>{guid}</code>; start method <code>{method}</code>; \
         default experiment 0 to {stop} s, step {step} s (the control period).</p>\n\
         <h2>Call order</h2>\n<p>Each communication point t: set <code>q.*</code>, <code>qd.*</code> (and the wrench and reference inputs \
         when switched on), read <code>tau.*</code> (the answer to those inputs at t: direct feedthrough), then <code>fmi2DoStep(t, h)</code>. \
         After <code>fmi2DoStep</code> the outputs keep their values until an input is set, so a master that reads outputs right after \
         <code>fmi2DoStep</code> sees each answer one communication step late. Virtual joints (positions <code>q_virtual.*</code>, velocities <code>qd_virtual.*</code>) are integrated \
         inside the FMU. The scenario and robot are under <code>resources/</code>.</p>\n\
         <h2>Variables</h2>\n<table>\n<tr><th>vr</th><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>\n",
        id = xml_escape(model_identifier),
        name = xml_escape(&scenario.name),
        desc = xml_escape(&scenario.description),
        guid = xml_escape(guid),
        method = runtime.method(),
        stop = scenario.duration,
        step = 1.0 / scenario.control_rate,
    );
    for v in runtime.variables().iter() {
        let ty = match v.ty {
            VariableType::Real => "Real".to_string(),
            VariableType::Boolean => "Boolean".to_string(),
            VariableType::Enumeration(items) => {
                format!("Enumeration ({})", items.iter().enumerate().map(|(i, n)| format!("{}={n}", i + 1)).collect::<Vec<_>>().join(", "))
            }
        };
        let opt = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            v.value_reference,
            xml_escape(&v.name),
            causality_name(v.causality),
            variability_name(v.variability),
            xml_escape(&ty),
            v.unit.unwrap_or(""),
            opt(v.start),
            opt(v.min),
            opt(v.max),
            xml_escape(&v.description)
        );
    }
    s.push_str("</table>\n</body>\n</html>\n");
    s
}
