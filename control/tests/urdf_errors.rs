//! Every bad URDF gets its own typed [`UrdfError`] with a message that names the file, the element
//! (with the line of its opening tag) and the field, never a panic. Plus the positive cases of the
//! loader's conventions: continuous joints, locked off-chain joints, merged fixed links and
//! virtual joints.
//!
//! The URDFs are built inline from a small valid baseline arm
//! (`base` -j1 revolute-> `link1` -j2 revolute-> `link2`) and variations of it.

use brace_control::{JointKind, Model, UrdfError};

/// Label passed to `from_urdf_str`; every message must name it.
const FILE: &str = "inline_arm.urdf";

// ---------------------------------------------------------------------------------------------
// URDF builder
// ---------------------------------------------------------------------------------------------

/// `<inertial>` with a diagonal inertia tensor.
fn inertial(mass: &str, ixx: &str, iyy: &str, izz: &str) -> String {
    format!(
        r#"    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>
    </inertial>
"#
    )
}

/// A link with a plausible inertia for `mass`.
fn massive_link(name: &str, mass: &str) -> String {
    link_with(name, &inertial(mass, "0.011", "0.012", "0.013"))
}

/// A link with the given `<inertial>` (or other) body.
fn link_with(name: &str, body: &str) -> String {
    format!("  <link name=\"{name}\">\n{body}  </link>\n")
}

/// A link without `<inertial>`.
fn empty_link(name: &str) -> String {
    format!("  <link name=\"{name}\"/>\n")
}

const LIMIT: &str = r#"<limit lower="-1.5" upper="1.5" effort="10" velocity="2"/>"#;

/// A joint; `extra` holds the lines after `<child>` (axis, limit, dynamics), already indented.
fn joint(name: &str, kind: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"  <joint name="{name}" type="{kind}">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="{parent}"/>
    <child link="{child}"/>
{extra}  </joint>
"#
    )
}

/// A revolute joint about z with a valid `<limit>`.
fn revolute(name: &str, parent: &str, child: &str) -> String {
    joint(name, "revolute", parent, child, &format!("    <axis xyz=\"0 0 1\"/>\n    {LIMIT}\n"))
}

fn fixed(name: &str, parent: &str, child: &str) -> String {
    joint(name, "fixed", parent, child, "")
}

/// A URDF as named parts (`"link:NAME"`, `"joint:NAME"`), so variations can replace one part.
#[derive(Clone)]
struct Arm {
    parts: Vec<(String, String)>,
}

impl Arm {
    /// `base` (massless, the world) -j1-> `link1` (1.5 kg) -j2-> `link2` (0.8 kg); j2 has damping.
    fn baseline() -> Arm {
        Arm { parts: Vec::new() }
            .add("link:base", empty_link("base"))
            .add("link:link1", massive_link("link1", "1.5"))
            .add("link:link2", massive_link("link2", "0.8"))
            .add("joint:j1", revolute("j1", "base", "link1"))
            .add(
                "joint:j2",
                joint(
                    "j2",
                    "revolute",
                    "link1",
                    "link2",
                    &format!("    <axis xyz=\"0 1 0\"/>\n    {LIMIT}\n    <dynamics damping=\"0.1\" friction=\"0.05\"/>\n"),
                ),
            )
    }

    fn add(mut self, key: &str, xml: String) -> Arm {
        self.parts.push((key.to_string(), xml));
        self
    }

    /// Replaces the part called `key` (which must exist).
    fn set(mut self, key: &str, xml: String) -> Arm {
        let part = self.parts.iter_mut().find(|(k, _)| k == key).unwrap_or_else(|| panic!("no part {key}"));
        part.1 = xml;
        self
    }

    fn urdf(&self) -> String {
        let mut text = String::from("<?xml version=\"1.0\"?>\n<robot name=\"arm\">\n");
        for (_, xml) in &self.parts {
            text.push_str(xml);
        }
        text.push_str("</robot>\n");
        text
    }
}

/// j2 with the given lines after `<child>`.
fn j2_with(extra: &str) -> String {
    joint("j2", "revolute", "link1", "link2", extra)
}

/// 1-based line of the only occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    assert_eq!(text.matches(needle).count(), 1, "{needle:?} must occur exactly once in\n{text}");
    line_at(text, text.find(needle).unwrap())
}

/// 1-based line of the last occurrence of `needle`.
fn line_of_last(text: &str, needle: &str) -> usize {
    line_at(text, text.rfind(needle).unwrap_or_else(|| panic!("{needle:?} not in\n{text}")))
}

fn line_at(text: &str, byte: usize) -> usize {
    1 + text[..byte].matches('\n').count()
}

fn load(text: &str, base: &str, tip: &str) -> Result<Model, UrdfError> {
    Model::from_urdf_str(text, FILE, base, tip)
}

/// Loads a URDF that must fail; returns the error and its message.
fn load_err(text: &str, base: &str, tip: &str) -> (UrdfError, String) {
    match load(text, base, tip) {
        Ok(model) => panic!("expected an error, loaded a model with joints {:?} from\n{text}", model.joint_names()),
        Err(e) => {
            let message = e.to_string();
            assert!(message.contains(FILE), "message does not name the file {FILE}: {message}");
            (e, message)
        }
    }
}

/// Loads a URDF that must load.
fn load_ok(text: &str, base: &str, tip: &str) -> Model {
    load(text, base, tip).unwrap_or_else(|e| panic!("expected a model, got: {e}\nfrom\n{text}"))
}

/// The message names `FILE:line`.
fn assert_at(message: &str, line: usize) {
    let at = format!("{FILE}:{line}");
    assert!(message.contains(&at), "message should contain {at:?}: {message}");
}

fn assert_contains(message: &str, parts: &[&str]) {
    for part in parts {
        assert!(message.contains(part), "message should contain {part:?}: {message}");
    }
}

// ---------------------------------------------------------------------------------------------
// The baseline itself
// ---------------------------------------------------------------------------------------------

#[test]
fn baseline_loads() {
    let model = load_ok(&Arm::baseline().urdf(), "base", "link2");
    assert_eq!(model.nv(), 2);
    assert_eq!(model.joint_names(), ["j1", "j2"]);
    assert!((model.total_mass() - 2.3).abs() < 1e-12);
    assert!(model.locked_joints.is_empty());
    assert!((model.joints[1].damping - 0.1).abs() < 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Syntax
// ---------------------------------------------------------------------------------------------

#[test]
fn malformed_xml_is_syntax_error() {
    let text = Arm::baseline().urdf().replace(r#"<link name="base"/>"#, r#"<link name="base">"#);
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(e, UrdfError::Syntax { ref file, .. } if file.to_str() == Some(FILE)), "{e:?}");
    assert_contains(&message, &["not a valid URDF document"]);
}

#[test]
fn truncated_document_is_syntax_error() {
    let text = Arm::baseline().urdf().replace("</robot>", "");
    let (e, _) = load_err(&text, "base", "link2");
    assert!(matches!(e, UrdfError::Syntax { .. }), "{e:?}");
}

#[test]
fn root_not_robot_is_syntax_error() {
    let text = Arm::baseline().urdf().replace("<robot name=\"arm\">", "<model name=\"arm\">").replace("</robot>", "</model>");
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(e, UrdfError::Syntax { .. }), "{e:?}");
    assert_contains(&message, &["<model>", "<robot>"]);
}

// ---------------------------------------------------------------------------------------------
// Tree structure
// ---------------------------------------------------------------------------------------------

#[test]
fn joint_with_unknown_parent_link() {
    let text = Arm::baseline().set("joint:j2", revolute("j2", "ghost", "link2")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    match &e {
        UrdfError::UnknownLink { role, link, joint, at } => {
            assert_eq!(*role, "parent");
            assert_eq!(link, "ghost");
            assert_eq!(joint, "j2");
            assert_eq!(at.line, Some(line_of(&text, r#"<joint name="j2""#) as u32));
        }
        other => panic!("expected UnknownLink, got {other:?}"),
    }
    assert_at(&message, line_of(&text, r#"<joint name="j2""#));
    assert_contains(&message, &["'j2'", "parent link 'ghost'"]);
}

#[test]
fn joint_with_unknown_child_link() {
    let text = Arm::baseline().set("joint:j2", revolute("j2", "link1", "ghost")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::UnknownLink { role: "child", link, joint, .. } if link == "ghost" && joint == "j2"), "{e:?}");
    assert_at(&message, line_of(&text, r#"<joint name="j2""#));
    assert_contains(&message, &["'j2'", "child link 'ghost'"]);
}

#[test]
fn link_with_two_parents_is_loop() {
    let text = Arm::baseline().add("joint:j3", fixed("j3", "base", "link2")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::Loop { link, .. } if link == "link2"), "{e:?}");
    assert_contains(&message, &["kinematic loop", "'link2'", "'j2'", "'j3'"]);
    assert_at(&message, line_of(&text, r#"<joint name="j3""#));
}

#[test]
fn cycle_of_joints_is_loop() {
    // base stands alone; a -> b -> a.
    let text = Arm { parts: Vec::new() }
        .add("link:base", empty_link("base"))
        .add("link:a", massive_link("a", "1"))
        .add("link:b", massive_link("b", "1"))
        .add("joint:ab", revolute("ab", "a", "b"))
        .add("joint:ba", revolute("ba", "b", "a"))
        .urdf();
    let (e, message) = load_err(&text, "base", "a");
    assert!(matches!(&e, UrdfError::Loop { link, .. } if link == "a" || link == "b"), "{e:?}");
    assert_contains(&message, &["kinematic loop", "own ancestor"]);
    // The line is that of the link named in the error.
    let UrdfError::Loop { link, .. } = &e else { unreachable!() };
    assert_at(&message, line_of(&text, &format!("<link name=\"{link}\"")));
}

#[test]
fn cycle_below_a_dangling_link_is_loop_and_terminates() {
    // c hangs off the cycle a <-> b, so walking up from c never comes back to c.
    let text = Arm { parts: Vec::new() }
        .add("link:c", massive_link("c", "1"))
        .add("link:a", massive_link("a", "1"))
        .add("link:b", massive_link("b", "1"))
        .add("link:base", empty_link("base"))
        .add("joint:bc", revolute("bc", "b", "c"))
        .add("joint:ab", revolute("ab", "a", "b"))
        .add("joint:ba", revolute("ba", "b", "a"))
        .urdf();
    let (e, _) = load_err(&text, "base", "c");
    assert!(matches!(e, UrdfError::Loop { .. }), "{e:?}");
}

// ---------------------------------------------------------------------------------------------
// Inertia
// ---------------------------------------------------------------------------------------------

#[test]
fn moving_link_without_inertial() {
    let text = Arm::baseline().set("link:link2", empty_link("link2")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::MissingInertial { link, joint, .. } if link == "link2" && joint == "j2"), "{e:?}");
    assert_at(&message, line_of(&text, r#"<link name="link2""#));
    assert_contains(&message, &["'link2'", "'j2'", "<inertial>"]);
}

#[test]
fn negative_mass() {
    let text = Arm::baseline().set("link:link2", massive_link("link2", "-1")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::BadMass { link, mass, .. } if link == "link2" && *mass == -1.0), "{e:?}");
    assert_at(&message, line_of(&text, r#"<link name="link2""#));
    assert_contains(&message, &["'link2'", "<mass value=\"-1\">"]);
}

#[test]
fn nan_mass() {
    let text = Arm::baseline().set("link:link1", massive_link("link1", "NaN")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::BadMass { link, mass, .. } if link == "link1" && mass.is_nan()), "{e:?}");
    assert_at(&message, line_of(&text, r#"<link name="link1""#));
    assert_contains(&message, &["'link1'", "NaN"]);
}

#[test]
fn infinite_mass() {
    let text = Arm::baseline().set("link:link1", massive_link("link1", "inf")).urdf();
    let (e, _) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::BadMass { mass, .. } if mass.is_infinite()), "{e:?}");
}

#[test]
fn bad_mass_on_link_fixed_to_base_is_still_rejected() {
    let text = Arm::baseline()
        .add("link:stand", massive_link("stand", "-2"))
        .add("joint:stand_joint", fixed("stand_joint", "base", "stand"))
        .urdf();
    let (e, _) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::BadMass { link, .. } if link == "stand"), "{e:?}");
}

#[test]
fn negative_principal_moment_is_not_positive_definite() {
    let text = Arm::baseline().set("link:link2", link_with("link2", &inertial("0.8", "-1", "0.02", "0.02"))).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    match &e {
        UrdfError::InertiaNotPositiveDefinite { link, moments, .. } => {
            assert_eq!(link, "link2");
            assert!(moments.iter().any(|&m| (m + 1.0).abs() < 1e-12), "{moments:?}");
        }
        other => panic!("expected InertiaNotPositiveDefinite, got {other:?}"),
    }
    assert_at(&message, line_of(&text, r#"<link name="link2""#));
    assert_contains(&message, &["'link2'", "not positive definite"]);
}

#[test]
fn zero_inertia_with_mass_is_not_positive_definite() {
    let text = Arm::baseline().set("link:link1", link_with("link1", &inertial("1.5", "0", "0", "0"))).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::InertiaNotPositiveDefinite { link, .. } if link == "link1"), "{e:?}");
    assert_at(&message, line_of(&text, r#"<link name="link1""#));
}

#[test]
fn indefinite_off_diagonal_inertia_is_not_positive_definite() {
    // Positive diagonal, but ixy so large the tensor is indefinite.
    let body = r#"    <inertial>
      <mass value="1"/>
      <inertia ixx="0.01" ixy="0.5" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
"#;
    let text = Arm::baseline().set("link:link1", link_with("link1", body)).urdf();
    let (e, _) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::InertiaNotPositiveDefinite { link, .. } if link == "link1"), "{e:?}");
}

// ---------------------------------------------------------------------------------------------
// Base and tip
// ---------------------------------------------------------------------------------------------

#[test]
fn unknown_base_frame() {
    let (e, message) = load_err(&Arm::baseline().urdf(), "world", "link2");
    assert!(
        matches!(&e, UrdfError::UnknownFrame { name, role: "base", available, .. }
            if name == "world" && available == "base, link1, link2"),
        "{e:?}"
    );
    assert_contains(&message, &["'world'", "base frame", "base, link1, link2"]);
}

#[test]
fn unknown_tip_frame() {
    let (e, message) = load_err(&Arm::baseline().urdf(), "base", "hand");
    assert!(matches!(&e, UrdfError::UnknownFrame { name, role: "tip", .. } if name == "hand"), "{e:?}");
    assert_contains(&message, &["'hand'", "tip frame", "base, link1, link2"]);
}

#[test]
fn tip_above_base() {
    // The base is the tip's child.
    let (e, message) = load_err(&Arm::baseline().urdf(), "link2", "link1");
    assert!(matches!(&e, UrdfError::TipNotBelowBase { base, tip, .. } if base == "link2" && tip == "link1"), "{e:?}");
    assert_contains(&message, &["'link1'", "'link2'", "not below"]);
}

#[test]
fn tip_on_sibling_branch() {
    let text = Arm::baseline().add("link:link3", massive_link("link3", "0.5")).add("joint:j3", revolute("j3", "base", "link3")).urdf();
    let (e, _) = load_err(&text, "link1", "link3");
    assert!(matches!(&e, UrdfError::TipNotBelowBase { base, tip, .. } if base == "link1" && tip == "link3"), "{e:?}");
}

#[test]
fn tip_equal_to_base_loads_an_empty_chain() {
    let model = load_ok(&Arm::baseline().urdf(), "link1", "link1");
    assert_eq!(model.nv(), 0);
    assert_eq!(model.tip, model.base);
}

// ---------------------------------------------------------------------------------------------
// Names
// ---------------------------------------------------------------------------------------------

#[test]
fn duplicate_link_name() {
    let text = Arm::baseline().add("link:link1-again", empty_link("link1")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::DuplicateName { element: "link", name, .. } if name == "link1"), "{e:?}");
    assert_at(&message, line_of_last(&text, r#"<link name="link1""#));
    assert_contains(&message, &["duplicate link name 'link1'"]);
}

#[test]
fn duplicate_joint_name() {
    let text =
        Arm::baseline().add("link:link3", massive_link("link3", "0.5")).add("joint:j2-again", revolute("j2", "link2", "link3")).urdf();
    let (e, message) = load_err(&text, "base", "link3");
    assert!(matches!(&e, UrdfError::DuplicateName { element: "joint", name, .. } if name == "j2"), "{e:?}");
    assert_at(&message, line_of_last(&text, r#"<joint name="j2""#));
    assert_contains(&message, &["duplicate joint name 'j2'"]);
}

// ---------------------------------------------------------------------------------------------
// Joint values
// ---------------------------------------------------------------------------------------------

/// The error is `BadValue` on joint j2 with this field, located at j2's opening tag.
fn assert_j2_bad_value(text: &str, expected_field: &str) -> String {
    let (e, message) = load_err(text, "base", "link2");
    assert!(
        matches!(&e, UrdfError::BadValue { element: "joint", name, field, .. } if name == "j2" && *field == expected_field),
        "expected BadValue on j2 {expected_field}, got {e:?}"
    );
    assert_at(&message, line_of(text, r#"<joint name="j2""#));
    assert_contains(&message, &["joint 'j2'", expected_field]);
    message
}

#[test]
fn revolute_without_limit() {
    let text = Arm::baseline().set("joint:j2", j2_with("    <axis xyz=\"0 1 0\"/>\n")).urdf();
    let message = assert_j2_bad_value(&text, "<limit>");
    assert_contains(&message, &["missing"]);
}

#[test]
fn prismatic_without_limit() {
    let text = Arm::baseline().set("joint:j2", joint("j2", "prismatic", "link1", "link2", "    <axis xyz=\"0 1 0\"/>\n")).urdf();
    assert_j2_bad_value(&text, "<limit>");
}

#[test]
fn lower_limit_above_upper() {
    let text = Arm::baseline()
        .set("joint:j2", j2_with("    <axis xyz=\"0 1 0\"/>\n    <limit lower=\"1\" upper=\"-1\" effort=\"10\" velocity=\"2\"/>\n"))
        .urdf();
    let message = assert_j2_bad_value(&text, "<limit lower upper>");
    assert_contains(&message, &["lower = 1", "upper = -1"]);
}

#[test]
fn zero_axis() {
    let text = Arm::baseline().set("joint:j2", j2_with(&format!("    <axis xyz=\"0 0 0\"/>\n    {LIMIT}\n"))).urdf();
    let message = assert_j2_bad_value(&text, "<axis xyz>");
    assert_contains(&message, &["non-zero"]);
}

#[test]
fn negative_damping() {
    let text = Arm::baseline()
        .set("joint:j2", j2_with(&format!("    <axis xyz=\"0 1 0\"/>\n    {LIMIT}\n    <dynamics damping=\"-0.5\" friction=\"0\"/>\n")))
        .urdf();
    let message = assert_j2_bad_value(&text, "<dynamics damping>");
    assert_contains(&message, &["-0.5"]);
}

#[test]
fn negative_friction() {
    let text = Arm::baseline()
        .set("joint:j2", j2_with(&format!("    <axis xyz=\"0 1 0\"/>\n    {LIMIT}\n    <dynamics damping=\"0\" friction=\"-2\"/>\n")))
        .urdf();
    assert_j2_bad_value(&text, "<dynamics friction>");
}

#[test]
fn zero_velocity_limit() {
    let text = Arm::baseline()
        .set("joint:j2", j2_with("    <axis xyz=\"0 1 0\"/>\n    <limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"0\"/>\n"))
        .urdf();
    assert_j2_bad_value(&text, "<limit velocity>");
}

#[test]
fn negative_effort_limit() {
    let text = Arm::baseline()
        .set("joint:j2", j2_with("    <axis xyz=\"0 1 0\"/>\n    <limit lower=\"-1\" upper=\"1\" effort=\"-3\" velocity=\"2\"/>\n"))
        .urdf();
    assert_j2_bad_value(&text, "<limit effort>");
}

// ---------------------------------------------------------------------------------------------
// Virtual and unsupported joints
// ---------------------------------------------------------------------------------------------

#[test]
fn virtual_joint_moving_mass() {
    let text =
        Arm::baseline().set("link:link2", massive_link("link2", "0.5")).set("joint:j2", revolute("virtual_j", "link1", "link2")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(
        matches!(&e, UrdfError::VirtualWithMass { joint, link, mass, .. }
            if joint == "virtual_j" && link == "link2" && *mass == 0.5),
        "{e:?}"
    );
    assert_at(&message, line_of(&text, r#"<link name="link2""#));
    assert_contains(&message, &["'virtual_j'", "'link2'", "0.5 kg"]);
}

#[test]
fn virtual_joint_moving_mass_through_a_fixed_link() {
    // The virtual joint's own child is massless, but a link fixed to it carries mass.
    let text = Arm::baseline()
        .add("link:vlink", empty_link("vlink"))
        .add("link:payload", massive_link("payload", "0.5"))
        .add("joint:virtual_j", revolute("virtual_j", "link2", "vlink"))
        .add("joint:payload_joint", fixed("payload_joint", "vlink", "payload"))
        .urdf();
    let (e, _) = load_err(&text, "base", "vlink");
    assert!(matches!(&e, UrdfError::VirtualWithMass { joint, link, .. } if joint == "virtual_j" && link == "payload"), "{e:?}");
}

fn assert_unsupported(kind: &str) {
    let text = Arm::baseline().set("joint:j2", joint("j2", kind, "link1", "link2", "")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(
        matches!(&e, UrdfError::UnsupportedJoint { joint, kind: k, .. } if joint == "j2" && k == kind),
        "expected UnsupportedJoint {kind}, got {e:?}"
    );
    assert_at(&message, line_of(&text, r#"<joint name="j2""#));
    assert_contains(&message, &["'j2'", kind]);
}

#[test]
fn floating_joint_on_chain_is_unsupported() {
    assert_unsupported("floating");
}

#[test]
fn planar_joint_on_chain_is_unsupported() {
    assert_unsupported("planar");
}

#[test]
fn spherical_joint_on_chain_is_unsupported() {
    assert_unsupported("spherical");
}

#[test]
fn mimic_joint_on_chain_is_unsupported() {
    let text = Arm::baseline()
        .set(
            "joint:j2",
            j2_with(&format!("    <axis xyz=\"0 1 0\"/>\n    {LIMIT}\n    <mimic joint=\"j1\" multiplier=\"1\" offset=\"0\"/>\n")),
        )
        .urdf();
    let (e, _) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::UnsupportedJoint { joint, kind, .. } if joint == "j2" && kind == "mimic"), "{e:?}");
}

#[test]
fn unknown_joint_type_is_syntax_error() {
    let text = Arm::baseline().set("joint:j2", joint("j2", "telescopic", "link1", "link2", "")).urdf();
    let (e, _) = load_err(&text, "base", "link2");
    assert!(matches!(e, UrdfError::Syntax { .. }), "{e:?}");
}

// ---------------------------------------------------------------------------------------------
// Files
// ---------------------------------------------------------------------------------------------

#[test]
fn missing_file_is_io_error() {
    let dir = brace_testkit::TempDir::new("urdf-errors-missing");
    let path = dir.join("does-not-exist").join("arm.urdf");
    let e = Model::from_urdf_file(&path, "base", "link2").unwrap_err();
    assert!(matches!(&e, UrdfError::Io { file, .. } if *file == path), "{e:?}");
    let message = e.to_string();
    assert_contains(&message, &[&path.display().to_string(), "cannot read URDF"]);
}

#[test]
fn file_errors_name_the_path() {
    let dir = brace_testkit::TempDir::new("urdf-errors");
    let path = dir.join("no_inertial.urdf");
    let text = Arm::baseline().set("link:link2", empty_link("link2")).urdf();
    std::fs::write(&path, &text).unwrap();
    let result = Model::from_urdf_file(&path, "base", "link2");
    let e = result.unwrap_err();
    assert!(matches!(e, UrdfError::MissingInertial { .. }), "{e:?}");
    let at = format!("{}:{}", path.display(), line_of(&text, r#"<link name="link2""#));
    assert!(e.to_string().contains(&at), "message should contain {at:?}: {e}");
}

// ---------------------------------------------------------------------------------------------
// Positive cases
// ---------------------------------------------------------------------------------------------

#[test]
fn continuous_joint_has_infinite_position_limits() {
    let text = Arm::baseline().set("joint:j2", joint("j2", "continuous", "link1", "link2", "    <axis xyz=\"0 1 0\"/>\n")).urdf();
    let model = load_ok(&text, "base", "link2");
    let j2 = &model.joints[1];
    assert_eq!(j2.kind, JointKind::Revolute);
    assert_eq!(j2.limits.lower, f64::NEG_INFINITY);
    assert_eq!(j2.limits.upper, f64::INFINITY);
    assert!(j2.limits.velocity > 0.0);
    assert!(model.limit_excursions(&[0.0, 1e6]).is_empty());
    // No effort limit (+inf) is a valid actuator: a controller can be built on the model.
    assert_eq!(j2.limits.effort, f64::INFINITY);
    let wrench = brace_control::ExternalWrench::force_at(model.tip, brace_control::WrenchAxes::Base, nalgebra::Vector3::zeros());
    let params = brace_control::controllers::ControllerParams::new(&model, wrench);
    params.validate(&model).unwrap();
}

#[test]
fn continuous_joint_keeps_its_velocity_and_effort_limits() {
    let text = Arm::baseline()
        .set(
            "joint:j2",
            joint("j2", "continuous", "link1", "link2", "    <axis xyz=\"0 1 0\"/>\n    <limit effort=\"7\" velocity=\"4\"/>\n"),
        )
        .urdf();
    let model = load_ok(&text, "base", "link2");
    let limits = model.joints[1].limits;
    assert_eq!((limits.lower, limits.upper), (f64::NEG_INFINITY, f64::INFINITY));
    assert_eq!((limits.velocity, limits.effort), (4.0, 7.0));
}

#[test]
fn moving_joint_off_chain_is_locked_and_its_mass_counts() {
    let text = Arm::baseline().add("link:link3", massive_link("link3", "0.7")).add("joint:j3", revolute("j3", "link1", "link3")).urdf();
    let model = load_ok(&text, "base", "link2");
    assert_eq!(model.nv(), 2);
    assert_eq!(model.joint_names(), ["j1", "j2"]);
    assert_eq!(model.locked_joints, ["j3"]);
    assert!(model.warnings.iter().any(|w| w.contains("'j3'") && w.contains("locked")), "{:?}", model.warnings);
    assert!((model.total_mass() - (1.5 + 0.8 + 0.7)).abs() < 1e-12, "{}", model.total_mass());
    // link3 rides on body 0 (link1).
    let id = model.frame_id("link3").unwrap();
    assert_eq!(model.frame(id).body, Some(0));
}

#[test]
fn link_fixed_to_moving_link_is_merged() {
    let text =
        Arm::baseline().add("link:tool", massive_link("tool", "0.25")).add("joint:tool_joint", fixed("tool_joint", "link2", "tool")).urdf();
    let model = load_ok(&text, "base", "link2");
    assert_eq!(model.nv(), 2);
    assert!(model.locked_joints.is_empty());
    assert!((model.total_mass() - (1.5 + 0.8 + 0.25)).abs() < 1e-12, "{}", model.total_mass());
    assert!((model.inertias[1].mass - 1.05).abs() < 1e-12);
    let id = model.frame_id("tool").unwrap();
    assert_eq!(model.frame(id).body, Some(1));
    // The tool can also be the tip.
    let model = load_ok(&text, "base", "tool");
    assert_eq!(model.nv(), 2);
    assert_eq!(model.tip, model.frame_id("tool").unwrap());
}

#[test]
fn fixed_link_between_moving_links_is_allowed_without_inertial() {
    // A massless fixed link (a flange) on the chain is fine: only moved links need <inertial>.
    let text = Arm::baseline()
        .add("link:flange", empty_link("flange"))
        .add("link:link3", massive_link("link3", "0.4"))
        .add("joint:flange_joint", fixed("flange_joint", "link2", "flange"))
        .add("joint:j3", revolute("j3", "flange", "link3"))
        .urdf();
    let model = load_ok(&text, "base", "link3");
    assert_eq!(model.joint_names(), ["j1", "j2", "j3"]);
    assert_eq!(model.joints[2].parent, Some(1));
    assert!(model.frame_id("flange").is_ok());
}

#[test]
fn virtual_joint_with_massless_child() {
    let text =
        Arm::baseline().add("link:vlink", empty_link("vlink")).add("joint:virtual_j", revolute("virtual_j", "link2", "vlink")).urdf();
    let model = load_ok(&text, "base", "vlink");
    assert_eq!(model.joint_names(), ["j1", "j2", "virtual_j"]);
    let v = &model.joints[2];
    assert!(v.is_virtual);
    assert_eq!(v.limits.effort, 0.0);
    assert_eq!(v.child_link, "vlink");
    assert!(!model.joints[0].is_virtual && !model.joints[1].is_virtual);
    assert_eq!(model.joints[1].limits.effort, 10.0);
    assert!(model.has_virtual_joints());
    assert_eq!(model.inertias[2].mass, 0.0);
    assert!((model.total_mass() - 2.3).abs() < 1e-12);
}

#[test]
fn unsupported_joint_off_chain_is_locked_not_rejected() {
    let text = Arm::baseline()
        .add("link:float", massive_link("float", "0.3"))
        .add("joint:jf", joint("jf", "floating", "link1", "float", ""))
        .urdf();
    let model = load_ok(&text, "base", "link2");
    assert_eq!(model.locked_joints, ["jf"]);
    assert!((model.total_mass() - 2.6).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Non-finite numbers elsewhere
// ---------------------------------------------------------------------------------------------

#[test]
fn nan_joint_origin() {
    let text = Arm::baseline().urdf().replacen(r#"<origin xyz="0 0 0.2" rpy="0 0 0"/>"#, r#"<origin xyz="0 NaN 0.2" rpy="0 0 0"/>"#, 2);
    // Both joints get the NaN; j1 is checked first.
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::BadValue { element: "joint", name, field: "<origin>", .. } if name == "j1"), "{e:?}");
    assert_at(&message, line_of(&text, r#"<joint name="j1""#));
}

#[test]
fn nan_inertia_entry() {
    let text = Arm::baseline().set("link:link2", link_with("link2", &inertial("0.8", "0.01", "NaN", "0.01"))).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::BadValue { element: "link", name, field: "<inertial>", .. } if name == "link2"), "{e:?}");
    assert_at(&message, line_of(&text, r#"<link name="link2""#));
}

#[test]
fn nan_position_limit() {
    let text = Arm::baseline()
        .set("joint:j2", j2_with("    <axis xyz=\"0 1 0\"/>\n    <limit lower=\"NaN\" upper=\"1\" effort=\"10\" velocity=\"2\"/>\n"))
        .urdf();
    assert_j2_bad_value(&text, "<limit lower upper>");
}

#[test]
fn joint_that_is_its_own_parent_is_loop() {
    let text = Arm::baseline().add("joint:j3", fixed("j3", "link2", "link2")).urdf();
    let (e, _) = load_err(&text, "base", "link2");
    // link2 already has parent j2, so this is reported as two parents.
    assert!(matches!(&e, UrdfError::Loop { link, .. } if link == "link2"), "{e:?}");
    let text = Arm::baseline().add("link:lone", massive_link("lone", "1")).add("joint:j3", fixed("j3", "lone", "lone")).urdf();
    let (e, message) = load_err(&text, "base", "link2");
    assert!(matches!(&e, UrdfError::Loop { link, .. } if link == "lone"), "{e:?}");
    assert_contains(&message, &["own ancestor", "'j3'"]);
}
