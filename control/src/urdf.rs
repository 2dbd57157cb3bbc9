//! Loading a [`Model`] from URDF.
//!
//! `urdf-rs` reads the document; `roxmltree` re-reads it only to learn where each element sits
//! (line numbers for error messages) and which optional elements are present (`urdf-rs` fills a
//! missing `<inertial>` or `<limit>` with zeros, which we must tell apart from real zeros).

use crate::error::{Location, UrdfError};
use crate::limits;
use crate::model::{Frame, FrameId, Joint, JointKind, JointLimits, Model, STANDARD_GRAVITY, VIRTUAL_PREFIX};
use crate::spatial::{BodyInertia, SpatialInertia, Transform};
use nalgebra::{Matrix3, SymmetricEigen, Unit, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What roxmltree tells us about one element.
#[derive(Default, Clone, Copy)]
struct ElementInfo {
    line: Option<u32>,
    has_inertial: bool,
    has_limit: bool,
}

struct Source {
    file: PathBuf,
    links: HashMap<String, ElementInfo>,
    joints: HashMap<String, ElementInfo>,
}

impl Source {
    fn link_at(&self, name: &str) -> Location {
        Location { file: self.file.clone(), line: self.links.get(name).and_then(|i| i.line) }
    }
    fn joint_at(&self, name: &str) -> Location {
        Location { file: self.file.clone(), line: self.joints.get(name).and_then(|i| i.line) }
    }
}

impl Model {
    /// Loads the chain from `base` to `tip` (link names) out of a URDF file.
    ///
    /// ```
    /// let model = brace_control::Model::from_urdf_file(
    ///     concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"),
    ///     "right_arm_base_link",
    ///     "right_hand",
    /// )
    /// .unwrap();
    /// assert_eq!(model.nv(), 7);
    /// approx::assert_relative_eq!(model.total_mass(), 17.0863, epsilon = 1e-9);
    /// ```
    pub fn from_urdf_file(path: impl AsRef<Path>, base: &str, tip: &str) -> Result<Model, UrdfError> {
        let path = path.as_ref();
        let text = read_urdf_text(path)?;
        Self::from_urdf_str(&text, path, base, tip)
    }

    /// Like [`Model::from_urdf_file`], from text; `file` only labels error messages.
    pub fn from_urdf_str(text: &str, file: impl AsRef<Path>, base: &str, tip: &str) -> Result<Model, UrdfError> {
        let file = file.as_ref().to_path_buf();
        let source = scan(text, &file)?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Syntax { file: file.clone(), message: e.to_string() })?;
        build(&robot, &source, base, tip)
    }
}

/// Reads a URDF file of at most [`limits::MAX_URDF_BYTES`].
pub(crate) fn read_urdf_text(path: &Path) -> Result<String, UrdfError> {
    limits::read_text_bounded(path, limits::MAX_URDF_BYTES, "URDF").map_err(|e| match e {
        limits::ReadError::Io(source) => UrdfError::Io { file: path.to_path_buf(), source },
        other => UrdfError::Syntax { file: path.to_path_buf(), message: other.to_string() },
    })
}

/// Parses the XML with bounded node count and nesting depth (checked without recursion, before
/// urdf-rs, whose recursive descent would overflow the stack on deep nesting), root `<robot>`.
pub(crate) fn parse_document<'a>(text: &'a str, file: &Path) -> Result<roxmltree::Document<'a>, UrdfError> {
    let syntax = |message: String| UrdfError::Syntax { file: file.to_path_buf(), message };
    let options = roxmltree::ParsingOptions { nodes_limit: limits::MAX_URDF_NODES, ..roxmltree::ParsingOptions::default() };
    let doc = roxmltree::Document::parse_with_options(text, options).map_err(|e| match e {
        roxmltree::Error::NodesLimitReached => syntax(format!("more than {} XML nodes (limits::MAX_URDF_NODES)", limits::MAX_URDF_NODES)),
        e => {
            let message = e.to_string();
            if message.contains(" at ") {
                syntax(message)
            } else {
                syntax(format!("line {}, column {}: {message}", e.pos().row, e.pos().col))
            }
        }
    })?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(syntax(format!(
            "root element is <{}>, expected <robot>",
            limits::excerpt(root.tag_name().name(), limits::EXCERPT_CHARS)
        )));
    }
    // Depth-first with an explicit stack: (element, depth), root at depth 1.
    let mut stack = vec![(root, 1usize)];
    while let Some((node, depth)) = stack.pop() {
        limits::work::charge(1);
        if depth > limits::MAX_URDF_DEPTH {
            let (line, _) = limits::line_column(text, node.range().start);
            return Err(syntax(format!(
                "line {line}: elements nested {depth} deep; at most {} (limits::MAX_URDF_DEPTH)",
                limits::MAX_URDF_DEPTH
            )));
        }
        if let Some(problem) = attribute_problem(node) {
            let (line, _) = limits::line_column(text, node.range().start);
            return Err(syntax(format!("line {line}: {problem}")));
        }
        stack.extend(node.children().filter(|c| c.is_element()).map(|c| (c, depth + 1)));
    }
    Ok(doc)
}

/// The attributes urdf-rs reads as numbers or names, checked here so that a bad one is reported
/// with its element and line (urdf-rs's own messages say neither).
fn attribute_problem(node: roxmltree::Node<'_, '_>) -> Option<String> {
    let tag = node.tag_name().name();
    let numbers: &[(&str, usize)] = match tag {
        "origin" => &[("xyz", 3), ("rpy", 3)],
        "axis" => &[("xyz", 3)],
        "mass" => &[("value", 1)],
        "inertia" => &[("ixx", 1), ("ixy", 1), ("ixz", 1), ("iyy", 1), ("iyz", 1), ("izz", 1)],
        "limit" => &[("lower", 1), ("upper", 1), ("effort", 1), ("velocity", 1)],
        "dynamics" => &[("damping", 1), ("friction", 1)],
        "safety_controller" => &[("soft_lower_limit", 1), ("soft_upper_limit", 1), ("k_position", 1), ("k_velocity", 1)],
        "calibration" => &[("rising", 1), ("falling", 1)],
        "mimic" => &[("multiplier", 1), ("offset", 1)],
        "box" => &[("size", 3)],
        "cylinder" => &[("radius", 1), ("length", 1)],
        "sphere" => &[("radius", 1)],
        "mesh" => &[("scale", 3)],
        "color" => &[("rgba", 4)],
        _ => &[],
    };
    for &(name, count) in numbers {
        let Some(value) = node.attribute(name) else { continue };
        let parsed = value.split_whitespace().filter(|s| s.parse::<f64>().is_ok()).count();
        let words = value.split_whitespace().count();
        if parsed != count || words != count {
            let what = if count == 1 { "a number".to_string() } else { format!("{count} numbers") };
            return Some(format!("<{tag} {name}=\"{}\">: expected {what}", limits::excerpt(value, limits::EXCERPT_CHARS)));
        }
    }
    for attribute in ["name", "link", "joint"] {
        if let Some(value) = node.attribute(attribute) {
            if value.len() > limits::MAX_NAME_BYTES {
                return Some(format!(
                    "<{tag} {attribute}=\"{}\">: {} bytes long; at most {} (limits::MAX_NAME_BYTES)",
                    limits::excerpt(value, limits::EXCERPT_CHARS),
                    value.len(),
                    limits::MAX_NAME_BYTES
                ));
            }
        }
    }
    let parent_is = |name: &str| node.parent_element().is_some_and(|p| p.tag_name().name() == name);
    // A direct child of <robot> (the document element).
    let is_top = node.parent_element().is_some_and(|p| p.parent_element().is_none());
    match tag {
        "link" | "joint" if is_top && node.attribute("name").is_none() => Some(format!("<{tag}> has no name attribute")),
        "joint" if is_top => {
            const TYPES: [&str; 7] = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar", "spherical"];
            match node.attribute("type") {
                Some(t) if TYPES.contains(&t) => {
                    for role in ["parent", "child"] {
                        let link =
                            node.children().find(|c| c.is_element() && c.tag_name().name() == role).and_then(|c| c.attribute("link"));
                        if link.is_none() {
                            return Some(format!(
                                "<joint name=\"{}\"> needs <{role} link=\"...\"/>",
                                limits::excerpt(node.attribute("name").unwrap_or(""), limits::EXCERPT_CHARS)
                            ));
                        }
                    }
                    None
                }
                Some(t) => {
                    Some(format!("<joint type=\"{}\">: expected one of {}", limits::excerpt(t, limits::EXCERPT_CHARS), TYPES.join(", ")))
                }
                None => Some("<joint> has no type attribute".into()),
            }
        }
        "inertial" if parent_is("link") && !node.children().any(|c| c.is_element() && c.tag_name().name() == "mass") => {
            Some("<inertial> has no <mass value=\"...\"/>".into())
        }
        _ => None,
    }
}

/// Counts lines forward through a text visited in increasing byte order: linear in total.
pub(crate) struct LineCursor<'a> {
    text: &'a str,
    offset: usize,
    line: u32,
}

impl<'a> LineCursor<'a> {
    pub(crate) fn new(text: &'a str) -> Self {
        Self { text, offset: 0, line: 1 }
    }

    /// 1-based line of byte `offset` (not before the previous offset asked for).
    pub(crate) fn line_at(&mut self, offset: usize) -> u32 {
        let offset = offset.clamp(self.offset, self.text.len());
        let newlines = self.text.as_bytes()[self.offset..offset].iter().filter(|&&b| b == b'\n').count();
        self.line = self.line.saturating_add(newlines as u32);
        self.offset = offset;
        self.line
    }
}

/// Element positions and presence flags.
fn scan(text: &str, file: &Path) -> Result<Source, UrdfError> {
    let doc = parse_document(text, file)?;
    let root = doc.root_element();
    let mut lines = LineCursor::new(text);
    let mut source = Source { file: file.to_path_buf(), links: HashMap::new(), joints: HashMap::new() };
    for node in root.children().filter(|n| n.is_element()) {
        limits::work::charge(1);
        let kind = node.tag_name().name();
        let Some(name) = node.attribute("name") else { continue };
        let line = Some(lines.line_at(node.range().start));
        let has = |tag: &str| node.children().any(|c| c.is_element() && c.tag_name().name() == tag);
        let info = ElementInfo { line, has_inertial: has("inertial"), has_limit: has("limit") };
        let (map, element) = match kind {
            "link" => (&mut source.links, "link"),
            "joint" => (&mut source.joints, "joint"),
            _ => continue,
        };
        if map.insert(name.to_string(), info).is_some() {
            return Err(UrdfError::DuplicateName {
                at: Location { file: file.to_path_buf(), line },
                element,
                name: limits::excerpt(name, limits::EXCERPT_CHARS),
            });
        }
    }
    Ok(source)
}

fn pose_transform(pose: &urdf_rs::Pose) -> Transform {
    Transform::from_xyz_rpy(pose.xyz.0, pose.rpy.0)
}

fn is_moving(kind: &urdf_rs::JointType) -> bool {
    !matches!(kind, urdf_rs::JointType::Fixed)
}

fn build(robot: &urdf_rs::Robot, src: &Source, base: &str, tip: &str) -> Result<Model, UrdfError> {
    let link_index: HashMap<&str, usize> = robot.links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
    let available = || {
        let names = limits::name_list(robot.links.iter().map(|l| l.name.as_str()), 40);
        if names.is_empty() {
            "(none)".to_string()
        } else {
            names
        }
    };
    for (name, role) in [(base, "base"), (tip, "tip")] {
        if !link_index.contains_key(name) {
            return Err(UrdfError::UnknownFrame {
                file: src.file.clone(),
                name: limits::excerpt(name, limits::EXCERPT_CHARS),
                role,
                available: available(),
            });
        }
    }

    // Parent joint of every link; unknown links; a link with two parents closes a loop.
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
    for (j, joint) in robot.joints.iter().enumerate() {
        for (link, role) in [(&joint.parent.link, "parent"), (&joint.child.link, "child")] {
            if !link_index.contains_key(link.as_str()) {
                return Err(UrdfError::UnknownLink { at: src.joint_at(&joint.name), joint: joint.name.clone(), role, link: link.clone() });
            }
        }
        if let Some(&other) = parent_joint.get(joint.child.link.as_str()) {
            return Err(UrdfError::Loop {
                at: src.joint_at(&joint.name),
                link: joint.child.link.clone(),
                detail: format!("is the child of both joint '{}' and joint '{}'", robot.joints[other].name, joint.name),
            });
        }
        parent_joint.insert(joint.child.link.as_str(), j);
        children.entry(joint.parent.link.as_str()).or_default().push(j);
    }
    // With one parent per link, a loop is a cycle of parent pointers. Walk up from every link,
    // marking links on the current walk and links already known to reach a root, so that every
    // link is walked over once (linear; walking to the root from each link is quadratic on a
    // long chain).
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        Unseen,
        OnWalk,
        ReachesRoot,
    }
    let mut mark = vec![Mark::Unseen; robot.links.len()];
    let mut walk = Vec::new();
    for start in 0..robot.links.len() {
        walk.clear();
        let mut cursor = start;
        while mark[cursor] == Mark::Unseen {
            limits::work::charge(1);
            mark[cursor] = Mark::OnWalk;
            walk.push(cursor);
            match parent_joint.get(robot.links[cursor].name.as_str()) {
                Some(&j) => cursor = link_index[robot.joints[j].parent.link.as_str()],
                None => break,
            }
        }
        if mark[cursor] == Mark::OnWalk && parent_joint.contains_key(robot.links[cursor].name.as_str()) {
            // The walk came back to a link of its own: report the first link of the cycle.
            let cycle_link = &robot.links[cursor];
            let j = parent_joint[cycle_link.name.as_str()];
            return Err(UrdfError::Loop {
                at: src.link_at(&cycle_link.name),
                link: cycle_link.name.clone(),
                detail: format!("is its own ancestor through joint '{}'", robot.joints[j].name),
            });
        }
        for &l in &walk {
            mark[l] = Mark::ReachesRoot;
        }
    }

    // The base-to-tip path, tip first.
    let mut path = Vec::new();
    let mut cursor = tip;
    while cursor != base {
        match parent_joint.get(cursor) {
            Some(&j) => {
                path.push(j);
                cursor = robot.joints[j].parent.link.as_str();
            }
            None => return Err(UrdfError::TipNotBelowBase { file: src.file.clone(), base: base.to_string(), tip: tip.to_string() }),
        }
    }
    path.reverse();
    let mut dof_of_joint: HashMap<usize, usize> = HashMap::new();
    for &j in &path {
        let joint = &robot.joints[j];
        match joint.joint_type {
            urdf_rs::JointType::Fixed => {}
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous | urdf_rs::JointType::Prismatic => {
                if joint.mimic.is_some() {
                    return Err(UrdfError::UnsupportedJoint {
                        at: src.joint_at(&joint.name),
                        joint: joint.name.clone(),
                        kind: "mimic".to_string(),
                    });
                }
                let dof = dof_of_joint.len();
                dof_of_joint.insert(j, dof);
            }
            ref other => {
                return Err(UrdfError::UnsupportedJoint {
                    at: src.joint_at(&joint.name),
                    joint: joint.name.clone(),
                    kind: format!("{other:?}").to_lowercase(),
                })
            }
        }
    }

    let nv = dof_of_joint.len();
    let mut joints: Vec<Option<Joint>> = vec![None; nv];
    let mut inertias = vec![SpatialInertia::ZERO; nv];
    // Which link put mass on each body, for the virtual-joint check.
    let mut mass_source: Vec<Option<(String, f64)>> = vec![None; nv];
    let mut frames = vec![Frame { name: base.to_string(), body: None, placement: Transform::identity() }];
    let mut locked_joints = Vec::new();
    let mut warnings = Vec::new();

    // Depth-first walk of the subtree under the base: (link, body, body_from_link).
    let mut stack: Vec<(&str, Option<usize>, Transform)> = vec![(base, None, Transform::identity())];
    while let Some((link_name, body, body_from_link)) = stack.pop() {
        let link = &robot.links[link_index[link_name]];
        if link_name != base {
            frames.push(Frame { name: link_name.to_string(), body, placement: body_from_link });
            if let Some(b) = body {
                let inertia = link_inertia(link, src)?;
                if inertia.mass > 0.0 && mass_source[b].is_none() {
                    mass_source[b] = Some((link_name.to_string(), inertia.mass));
                }
                inertias[b] = inertias[b].add(&body_from_link.act_inertia(&inertia));
            } else {
                // Links fixed to the base do not move: validate them, but they add no dynamics.
                link_inertia(link, src)?;
            }
        }
        for &j in children.get(link_name).map(Vec::as_slice).unwrap_or(&[]) {
            let joint = &robot.joints[j];
            // Every joint's origin, fixed and locked ones too, places frames and inertias.
            let values = [joint.origin.xyz.0, joint.origin.rpy.0].concat();
            if values.iter().any(|v| !v.is_finite()) {
                return Err(UrdfError::BadValue {
                    at: src.joint_at(&joint.name),
                    element: "joint",
                    name: joint.name.clone(),
                    field: "<origin>",
                    problem: format!("has a non-finite entry: {values:?}"),
                });
            }
            let origin = pose_transform(&joint.origin);
            let child = joint.child.link.as_str();
            if let Some(&dof) = dof_of_joint.get(&j) {
                joints[dof] = Some(make_joint(joint, src, body, body_from_link.compose(&origin))?);
                let info = src.links.get(child).copied().unwrap_or_default();
                let is_virtual = joints[dof].as_ref().is_some_and(|jt| jt.is_virtual);
                if !is_virtual && !info.has_inertial {
                    return Err(UrdfError::MissingInertial { at: src.link_at(child), link: child.to_string(), joint: joint.name.clone() });
                }
                stack.push((child, Some(dof), Transform::identity()));
            } else {
                if is_moving(&joint.joint_type) {
                    locked_joints.push(joint.name.clone());
                    warnings.push(format!("joint '{}' is not on the chain {base} -> {tip}: locked at zero", joint.name));
                }
                stack.push((child, body, body_from_link.compose(&origin)));
            }
        }
    }
    // The walk from the base reaches every joint on the base-to-tip path; a miss would mean a
    // tree the checks above let through, reported rather than unwrapped.
    let not_below = || UrdfError::TipNotBelowBase { file: src.file.clone(), base: base.to_string(), tip: tip.to_string() };
    let joints: Vec<Joint> = joints.into_iter().collect::<Option<Vec<_>>>().ok_or_else(not_below)?;
    for (i, joint) in joints.iter().enumerate() {
        if joint.is_virtual {
            if let Some((link, mass)) = &mass_source[i] {
                return Err(UrdfError::VirtualWithMass {
                    at: src.link_at(link),
                    joint: joint.name.clone(),
                    link: link.clone(),
                    mass: *mass,
                });
            }
        }
    }
    for link in &robot.links {
        if let Some(w) = triangle_warning(link) {
            warnings.push(w);
        }
    }
    let tip_id = FrameId(frames.iter().position(|f| f.name == tip).ok_or_else(not_below)?);
    Ok(Model {
        name: robot.name.clone(),
        joints,
        body_inertias: inertias.iter().map(BodyInertia::from_spatial).collect(),
        inertias,
        frames,
        base: FrameId(0),
        tip: tip_id,
        gravity: STANDARD_GRAVITY,
        locked_joints,
        warnings,
    })
}

fn make_joint(joint: &urdf_rs::Joint, src: &Source, parent: Option<usize>, placement: Transform) -> Result<Joint, UrdfError> {
    let at = || src.joint_at(&joint.name);
    let bad =
        |field: &'static str, problem: String| UrdfError::BadValue { at: at(), element: "joint", name: joint.name.clone(), field, problem };
    let origin = [joint.origin.xyz.0, joint.origin.rpy.0].concat();
    if origin.iter().any(|v| !v.is_finite()) {
        return Err(bad("<origin>", format!("has a non-finite entry: {origin:?}")));
    }
    let axis = Vector3::from(joint.axis.xyz.0);
    let norm = axis.norm();
    if !norm.is_finite() || norm < 1e-12 {
        return Err(bad("<axis xyz>", format!("must be a non-zero finite vector, got {:?}", joint.axis.xyz.0)));
    }
    let is_virtual = joint.name.starts_with(VIRTUAL_PREFIX);
    let has_limit = src.joints.get(&joint.name).is_some_and(|i| i.has_limit);
    let (kind, limits) = match joint.joint_type {
        urdf_rs::JointType::Continuous => {
            let (velocity, effort) = if has_limit { (joint.limit.velocity, joint.limit.effort) } else { (f64::INFINITY, f64::INFINITY) };
            (JointKind::Revolute, JointLimits { lower: f64::NEG_INFINITY, upper: f64::INFINITY, velocity, effort })
        }
        ref t => {
            if !has_limit {
                return Err(bad("<limit>", "is missing (URDF requires it for revolute and prismatic joints)".into()));
            }
            let l = &joint.limit;
            let kind = if matches!(t, urdf_rs::JointType::Prismatic) { JointKind::Prismatic } else { JointKind::Revolute };
            (kind, JointLimits { lower: l.lower, upper: l.upper, velocity: l.velocity, effort: l.effort })
        }
    };
    if limits.lower.is_nan() || limits.upper.is_nan() || limits.lower > limits.upper {
        return Err(bad("<limit lower upper>", format!("lower = {} must not exceed upper = {}", limits.lower, limits.upper)));
    }
    if limits.lower == f64::INFINITY || limits.upper == f64::NEG_INFINITY {
        return Err(bad(
            "<limit lower upper>",
            format!("lower = {}, upper = {} leave no position the joint may take", limits.lower, limits.upper),
        ));
    }
    // A joint that cannot move (docs/model.md, "Joint limits"): refused, not guessed at.
    if limits.upper - limits.lower < limits::MIN_JOINT_RANGE {
        return Err(bad(
            "<limit lower upper>",
            format!(
                "lower = {}, upper = {} leave a range of {:e}, below {:e} (limits::MIN_JOINT_RANGE): a joint on the chain that cannot move must be written as type=\"fixed\"",
                limits.lower,
                limits.upper,
                limits.upper - limits.lower,
                limits::MIN_JOINT_RANGE
            ),
        ));
    }
    if limits.velocity.is_nan() || limits.velocity <= 0.0 {
        return Err(bad("<limit velocity>", format!("must be > 0, got {}", crate::limits::num(limits.velocity))));
    }
    if limits.effort.is_nan() || limits.effort < 0.0 {
        return Err(bad("<limit effort>", format!("must be >= 0, got {}", crate::limits::num(limits.effort))));
    }
    let (damping, friction) = joint.dynamics.as_ref().map_or((0.0, 0.0), |d| (d.damping, d.friction));
    if !(damping >= 0.0 && damping.is_finite()) {
        return Err(bad("<dynamics damping>", format!("must be a finite number >= 0, got {damping}")));
    }
    if !(friction >= 0.0 && friction.is_finite()) {
        return Err(bad("<dynamics friction>", format!("must be a finite number >= 0, got {friction}")));
    }
    Ok(Joint {
        name: joint.name.clone(),
        kind,
        parent,
        placement,
        axis: Unit::new_unchecked(axis / norm),
        limits: JointLimits { effort: if is_virtual { 0.0 } else { limits.effort }, ..limits },
        damping,
        friction,
        armature: 0.0,
        is_virtual,
        child_link: joint.child.link.clone(),
    })
}

fn inertia_tensor(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz)
}

/// The link's inertia about its own frame origin, validated.
fn link_inertia(link: &urdf_rs::Link, src: &Source) -> Result<SpatialInertia, UrdfError> {
    let present = src.links.get(&link.name).is_some_and(|i| i.has_inertial);
    if !present {
        return Ok(SpatialInertia::ZERO);
    }
    let inertial = &link.inertial;
    let mass = inertial.mass.value;
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(UrdfError::BadMass { at: src.link_at(&link.name), link: link.name.clone(), mass });
    }
    let tensor = inertia_tensor(&inertial.inertia);
    let origin = [inertial.origin.xyz.0, inertial.origin.rpy.0].concat();
    if tensor.iter().chain(origin.iter()).any(|v| !v.is_finite()) {
        return Err(UrdfError::BadValue {
            at: src.link_at(&link.name),
            element: "link",
            name: link.name.clone(),
            field: "<inertial>",
            problem: "has a non-finite number".into(),
        });
    }
    let moments = SymmetricEigen::new(tensor).eigenvalues;
    let min = moments.min();
    // A massless link may have a zero tensor; a massive one needs a positive-definite tensor.
    if (mass > 0.0 && min <= 0.0) || min < 0.0 {
        return Err(UrdfError::InertiaNotPositiveDefinite {
            at: src.link_at(&link.name),
            link: link.name.clone(),
            moments: [moments[0], moments[1], moments[2]],
        });
    }
    let origin = pose_transform(&inertial.origin);
    let rotated = origin.rotation * tensor * origin.rotation.transpose();
    Ok(SpatialInertia::from_com(mass, origin.translation, rotated))
}

/// Principal moments of a real body satisfy `I1 + I2 >= I3`; report (not reject) those that do not.
fn triangle_warning(link: &urdf_rs::Link) -> Option<String> {
    let m = SymmetricEigen::new(inertia_tensor(&link.inertial.inertia)).eigenvalues;
    let (a, b, c) = (m[0], m[1], m[2]);
    let tol = 1e-9 * (a.abs() + b.abs() + c.abs());
    (a + b < c - tol || a + c < b - tol || b + c < a - tol)
        .then(|| format!("link '{}': principal moments {a:.3e}, {b:.3e}, {c:.3e} violate the triangle inequality", link.name))
}
