//! modelDescription.xml against the variable table, the GUID, names.

use brace_control::controllers::Method;
use brace_control::runtime::{Causality, Runtime, RuntimeOptions, VariableKind};
use brace_fmu_package::{guid, load_resources, model_identifier, stage, structured_name, write_unpacked, xml_escape};
use std::collections::HashMap;

fn scenario_path(name: &str) -> std::path::PathBuf {
    format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR")).into()
}

#[test]
fn description_matches_the_variable_table() {
    for name in ["heavy-lift", "blasting-b"] {
        let c = stage(&scenario_path(name), Method::ProposedDescent).unwrap();
        let rt = Runtime::new(&c.scenario.controller_setup(), RuntimeOptions::new(Method::ProposedDescent)).unwrap();
        let doc = roxmltree::Document::parse(&c.model_description).unwrap();
        let root = doc.root_element();
        assert_eq!(root.attribute("fmiVersion"), Some("2.0"));
        assert_eq!(root.attribute("guid"), Some(c.guid.as_str()));
        assert_eq!(root.attribute("variableNamingConvention"), Some("structured"));
        let cs = root.children().find(|n| n.has_tag_name("CoSimulation")).unwrap();
        assert_eq!(cs.attribute("modelIdentifier"), Some(c.model_identifier.as_str()));
        for flag in ["canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate", "canSerializeFMUstate"] {
            assert_eq!(cs.attribute(flag), Some("true"), "{flag}");
        }
        let de = root.children().find(|n| n.has_tag_name("DefaultExperiment")).unwrap();
        assert_eq!(de.attribute("stopTime").unwrap().parse::<f64>().unwrap(), c.scenario.duration);
        assert_eq!(de.attribute("stepSize").unwrap().parse::<f64>().unwrap(), 1.0 / c.scenario.control_rate);
        let units: Vec<&str> = root.descendants().filter(|n| n.has_tag_name("Unit")).filter_map(|n| n.attribute("name")).collect();
        let vars: Vec<roxmltree::Node> = root.descendants().filter(|n| n.has_tag_name("ScalarVariable")).collect();
        assert_eq!(vars.len(), rt.variables().len());
        let mut index = HashMap::new();
        for (i, (node, v)) in vars.iter().zip(rt.variables().iter()).enumerate() {
            assert_eq!(node.attribute("name"), Some(v.name.as_str()));
            assert_eq!(node.attribute("valueReference").unwrap().parse::<u32>().unwrap(), v.value_reference);
            assert_eq!(node.attribute("causality"), Some(brace_control::runtime::variables::causality_name(v.causality)));
            let typed = node.children().find(|n| n.is_element()).unwrap();
            if let Some(u) = typed.attribute("unit") {
                assert!(units.contains(&u), "{} uses undefined unit {u}", v.name);
            }
            if let Some(start) = v.start {
                let text = typed.attribute("start").unwrap();
                let parsed = match text {
                    "true" => 1.0,
                    "false" => 0.0,
                    t => t.parse::<f64>().unwrap(),
                };
                assert_eq!(parsed, start, "{} start", v.name);
            } else {
                assert!(typed.attribute("start").is_none(), "{} has a start", v.name);
            }
            index.insert(v.name.clone(), i + 1);
        }
        assert_eq!(
            vars.iter()
                .find(|n| n.attribute("name") == Some("method"))
                .unwrap()
                .children()
                .find(|n| n.is_element())
                .unwrap()
                .attribute("start"),
            Some("4")
        );
        // ModelStructure: every output once, in order; tau depends on every q and qd.
        let outputs = root.descendants().find(|n| n.has_tag_name("Outputs")).unwrap();
        let listed: Vec<usize> =
            outputs.children().filter(|n| n.has_tag_name("Unknown")).map(|n| n.attribute("index").unwrap().parse().unwrap()).collect();
        let expected: Vec<usize> = rt.variables().iter().filter(|v| v.causality == Causality::Output).map(|v| index[&v.name]).collect();
        assert_eq!(listed, expected);
        let deps = |output: &str| -> Vec<usize> {
            let i = index[output].to_string();
            let node = outputs.children().find(|n| n.attribute("index") == Some(i.as_str())).unwrap();
            node.attribute("dependencies").unwrap().split_whitespace().map(|d| d.parse().unwrap()).collect()
        };
        let tau = deps(&format!("tau.{}", rt.physical_joints()[0]));
        for v in rt.variables().iter().filter(|v| matches!(v.kind, VariableKind::Q(_) | VariableKind::Qd(_))) {
            assert!(tau.contains(&index[&v.name]), "tau does not declare {}", v.name);
        }
        let tau_r = deps(&format!("tau_R.{}", rt.physical_joints()[0]));
        assert!(
            tau_r.iter().all(|d| !rt.variables().by_reference(*d as u32 - 1).unwrap().name.starts_with("qd.")),
            "tau_R does not depend on qd"
        );
        for j in rt.virtual_joints() {
            assert!(deps(&format!("q_virtual.{j}")).is_empty(), "virtual joints are state, not feedthrough");
            assert!(deps(&format!("qd_virtual.{j}")).is_empty(), "virtual joint velocities are state, not feedthrough");
        }
        let initial = root.descendants().find(|n| n.has_tag_name("InitialUnknowns")).unwrap();
        assert_eq!(initial.children().filter(|n| n.has_tag_name("Unknown")).count(), listed.len());
    }
}

#[test]
fn guid_is_a_content_hash_checked_on_reload() {
    let a = stage(&scenario_path("heavy-lift"), Method::Proposed).unwrap();
    let b = stage(&scenario_path("heavy-lift"), Method::Proposed).unwrap();
    assert_eq!(a.guid, b.guid, "not deterministic");
    assert_eq!(a.model_description, b.model_description);
    let m = stage(&scenario_path("heavy-lift"), Method::Mke).unwrap();
    assert_ne!(a.guid, m.guid, "the method start value is part of the content");
    assert!(a.guid.len() == 38 && a.guid.starts_with('{') && a.guid.ends_with('}'));
    let dir = brace_testkit::TempDir::new("fmu-package");
    write_unpacked(&a, dir.path()).unwrap();
    let reloaded = load_resources(&dir.path().join("resources")).unwrap();
    assert_eq!(reloaded.guid, a.guid);
    assert_eq!(reloaded.model_description, a.model_description);
    // One byte of a resource changes it.
    let mut resources = a.resources.clone();
    let template = a.model_description.replace(&a.guid, "");
    assert_eq!(guid(&template, &resources), a.guid);
    resources[2].1.push(b' ');
    assert_ne!(guid(&template, &resources), a.guid);
    // The packed scenario points at the packed robot.
    let text = String::from_utf8(a.resources[1].1.clone()).unwrap();
    assert!(text.contains("robot = \"robot.urdf\""), "{text}");
}

#[test]
fn names_and_escaping() {
    assert_eq!(model_identifier("heavy-lift"), "heavy_lift");
    assert_eq!(model_identifier("2 arms"), "_2_arms");
    assert_eq!(model_identifier(""), "_");
    assert_eq!(structured_name("q.right_j0"), "q.right_j0");
    assert_eq!(structured_name("q.wrist-1"), "q.'wrist-1'");
    assert_eq!(xml_escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    let missing = stage(std::path::Path::new("/nonexistent/x.toml"), Method::Proposed).unwrap_err();
    assert!(missing.to_string().contains("/nonexistent/x.toml"), "{missing}");
}
