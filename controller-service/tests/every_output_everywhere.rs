//! Every declared output reaches every shell under its one name: the FMU's modelDescription.xml,
//! the service's JSON and zenoh-ext commands and its configuration layout, the columns of
//! `brace simulate`'s timeseries.csv, docs/interface.md and docs/protocol.md. A declaration that
//! some shell forgets (or lists under another name) fails here.

mod common;

use brace_control::controllers::Method;
use brace_control::runtime::declare::{self, Access, Extent};
use brace_control::runtime::{Runtime, RuntimeOptions};
use brace_control::scenario::Scenario;
use brace_control::timeseries::Columns;
use brace_service::codec::Format;
use brace_service::command::{fields, layout_json, tuple, Command};
use common::{repo, scenario};
use serde_json::Value;

/// `name="..."` of every `<ScalarVariable>` with `causality="output"`, in file order.
fn fmu_outputs(xml: &str) -> Vec<String> {
    xml.split("<ScalarVariable").skip(1).filter(|v| v.contains("causality=\"output\"")).map(|v| attribute(v, "name")).collect()
}

fn attribute(element: &str, name: &str) -> String {
    let start = element.find(&format!(" {name}=\"")).expect("the attribute") + name.len() + 3;
    element[start..start + element[start..].find('"').unwrap()].to_string()
}

/// Every output component set to a value of its own (Booleans alternating, the status 2), so a
/// field dropped, moved or read from another output changes the decoded command.
fn distinct(runtime: &Runtime) -> Command {
    let (n, nv) = (runtime.physical_joints().len(), runtime.virtual_joints().len());
    let mut c = Command::new(runtime.physical_joints().to_vec(), nv);
    let mut x = 0.5;
    for d in declare::all().filter(|d| d.is_output()) {
        let count = match d.extent {
            Extent::Scalar => 1,
            Extent::Axes(a) => a.len(),
            Extent::Physical => n,
            Extent::Virtual => nv,
            Extent::AllJoints => n + nv,
        };
        let Access::Output { write, .. } = d.access else { unreachable!() };
        for i in 0..count {
            x += 1.25;
            let value = match d.ty {
                declare::VariableType::Real => x,
                declare::VariableType::Boolean => (i % 2) as f64,
                declare::VariableType::Enumeration(_) => 2.0,
            };
            write(&mut c.outputs, i, value);
        }
    }
    c
}

#[test]
fn every_declared_output_is_in_every_shell_under_its_name() {
    let interface = std::fs::read_to_string(repo().join("docs/interface.md")).unwrap();
    let protocol = std::fs::read_to_string(repo().join("docs/protocol.md")).unwrap();
    let layout = layout_json();
    let layout_fields: Vec<&str> = layout["fields"].as_array().unwrap().iter().map(|f| f["name"].as_str().unwrap()).collect();
    let command_tuple = tuple();
    for name in ["heavy-lift", "blasting-b"] {
        let s = Scenario::load(scenario(name)).unwrap();
        let runtime = Runtime::new(&s.controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
        let table: Vec<String> = runtime.variables().outputs().map(|v| v.name.clone()).collect();
        assert!(table.len() > 20, "{name}: {table:?}");

        // FMU: the same names, in the same order.
        let xml = brace_fmu_package::model_description(&runtime, &s, "m", "g");
        assert_eq!(fmu_outputs(&xml), table, "{name}: the FMU's outputs are the table's");

        // CSV: t, the inputs q and qd, then every output.
        let columns = Columns::new(&s, Method::Proposed).unwrap();
        let names = columns.names();
        let physical = runtime.physical_joints();
        let mut expected: Vec<String> = vec!["t".into()];
        expected.extend(physical.iter().map(|j| format!("q.{j}")));
        expected.extend(physical.iter().map(|j| format!("qd.{j}")));
        expected.extend(table.iter().cloned());
        assert_eq!(names, expected.as_slice(), "{name}: timeseries.csv columns");

        // Service: one field per output declaration, in JSON and zenoh-ext, values carried.
        let command = distinct(&runtime);
        for format in [Format::Json, Format::ZenohExt] {
            let mut bytes = Vec::new();
            command.encode_into(format, &mut bytes);
            assert_eq!(Command::decode(format, &bytes).unwrap(), command, "{name} {format:?}: every output survives the round trip");
        }
        let mut bytes = Vec::new();
        command.encode_into(Format::Json, &mut bytes);
        let json: Value = serde_json::from_slice(&bytes).unwrap();
        for d in declare::all().filter(|d| d.is_output()) {
            let field = d.field();
            assert!(json.get(field).is_some(), "{name}: JSON command lacks {field} ({})", d.name);
            assert!(layout_fields.contains(&field), "the config's command layout lacks {field}");
            assert!(command_tuple.contains(&format!(" {field},")) || command_tuple.ends_with(&format!(" {field})")), "tuple lacks {field}");
            assert!(protocol.contains(&format!("| `{field}` | `{}` |", d.name)), "docs/protocol.md lacks the command field {field}");
        }
        assert_eq!(fields().count(), declare::all().filter(|d| d.is_output()).count());

        // docs/interface.md: a row per output component.
        for v in &table {
            assert!(interface.contains(&format!("| `{v}` |")), "docs/interface.md lacks {v}");
        }
    }
}
