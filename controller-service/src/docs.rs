//! The generated part of docs/protocol.md: the zenoh-ext tuple layouts of every payload (from
//! the constants the codec is written against), then per scenario, the joints of `.../state` and
//! `.../command`, the virtual joints of `q_virtual` and `qd_virtual`, and the parameters that `.../config` can change,
//! all read from the runtime's variable table. `tests/protocol_doc.rs` fails when the page is stale
//! (`BRACE_WRITE_DOCS=1 cargo test -p brace-service --test protocol_doc` rewrites it).

use crate::engine::runtime::{Causality, Runtime, RuntimeOptions, Variability};
use brace_control::controllers::Method;
use brace_control::scenario::ControllerSetup;
use std::fmt::Write as _;

/// Start of the generated block in docs/protocol.md.
pub const BEGIN: &str = "<!-- BEGIN GENERATED: variable table (controller-service/src/docs.rs) -->";
/// End of the generated block.
pub const END: &str = "<!-- END GENERATED -->";

fn number(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x}"))
}

/// The command's fields after `stamp_ns`, `seq` and `name`: the runtime's declared outputs.
fn command_fields(s: &mut String) {
    use crate::command::{fields, FieldType};
    let _ = writeln!(s, "\n### Command fields\n");
    let _ = writeln!(
        s,
        "After `stamp_ns`, `seq` and `name`, one field per output of the controller (docs/interface.md), in this order, \
the same in JSON and zenoh-ext. A per-joint list follows the configuration reply's `joints` (physical) or \
`virtual_joints`; a Boolean output per joint is the list of the names of the joints where it is set; an \
enumeration is its item's name.\n"
    );
    let _ = writeln!(s, "| field | output | zenoh-ext | joints | description |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for f in fields() {
        let what = match f.ty {
            FieldType::Names => "names of the joints where set: ".to_string(),
            _ => String::new(),
        };
        let description = f.declaration.description.replace("{joint}", "<joint>");
        let _ = writeln!(
            s,
            "| `{}` | `{}` | `{}` | {} | {what}{description} |",
            f.name(),
            f.declaration.name,
            f.python_type(),
            f.joints().unwrap_or("-")
        );
    }
}

/// The generated block (between [`BEGIN`] and [`END`], markers included), one section per
/// scenario file and the controller setup it resolves to.
pub fn generated(setups: &[(&str, &ControllerSetup)]) -> Result<String, String> {
    let mut s = String::new();
    let _ = writeln!(s, "{BEGIN}");
    let _ = writeln!(s, "\n### zenoh-ext layouts (`zenoh/serialized`)\n");
    let _ = writeln!(
        s,
        "Each payload is the tuple below, fields one after another (Python: `zenoh.ext.z_serialize` of a tuple of these types):\n"
    );
    let command_tuple = crate::command::tuple();
    let _ = writeln!(s, "| key | tuple |");
    let _ = writeln!(s, "|---|---|");
    for (key, tuple) in [
        ("`.../state`, `.../step` query", crate::codec::STATE_TUPLE),
        ("`.../command`, `.../step` reply", command_tuple.as_str()),
        ("`.../reference`", crate::codec::REFERENCE_TUPLE),
        ("`.../wrench`", crate::codec::WRENCH_TUPLE),
        ("attachment of every command, reply and status", "(UInt64 seq, Int64 stamp_ns, String source)"),
    ] {
        let _ = writeln!(s, "| {key} | `{tuple}` |");
    }
    command_fields(&mut s);
    for (file, setup) in setups {
        let rt = Runtime::new(setup, RuntimeOptions::new(Method::Proposed)).map_err(|e| e.to_string())?;
        let _ = writeln!(s, "\n### `{}` ({file})\n", setup.name);
        let _ = writeln!(
            s,
            "- `name` of `.../state` and `.../command`, chain order: {}",
            rt.physical_joints().iter().map(|j| format!("`{j}`")).collect::<Vec<_>>().join(", ")
        );
        let _ = writeln!(
            s,
            "- `q_virtual` and `qd_virtual` of `.../command`: {}",
            if rt.virtual_joints().is_empty() {
                "empty (no virtual joints)".to_string()
            } else {
                rt.virtual_joints().iter().map(|j| format!("`{j}`")).collect::<Vec<_>>().join(", ")
            }
        );
        let _ = writeln!(s, "- control rate {} Hz (the watchdog's resume rule uses this period)\n", setup.control_rate);
        let _ = writeln!(s, "Parameters a `.../config` set may change (tunable; start values are the scenario's):\n");
        let _ = writeln!(s, "| name | unit | start | min | max | methods | description |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for v in rt.variables().iter().filter(|v| v.causality == Causality::Parameter && v.variability == Variability::Tunable) {
            let methods = if v.methods.is_empty() || v.methods.len() == Method::ALL.len() {
                "all".to_string()
            } else {
                v.methods.iter().map(|m| m.name()).collect::<Vec<_>>().join(", ")
            };
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} | {} |",
                v.name,
                v.unit.unwrap_or("-"),
                number(rt.tunable(&v.name).or(v.start)),
                number(v.min),
                number(v.max),
                methods,
                v.description.replace('|', "\\|")
            );
        }
        let fixed: Vec<String> = rt
            .variables()
            .iter()
            .filter(|v| v.causality == Causality::Parameter && v.variability != Variability::Tunable)
            .map(|v| format!("`{}`", v.name))
            .collect();
        let _ = writeln!(s, "\nFixed at start (a `config` set of these is refused): {}.", fixed.join(", "));
    }
    let _ = write!(s, "{END}");
    Ok(s)
}
