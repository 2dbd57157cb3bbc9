//! The shape of a URDF tree, for picking default base and tip frames.

use crate::error::UrdfError;
use crate::limits;
use crate::urdf::{parse_document, read_urdf_text};
use std::collections::HashSet;
use std::path::Path;

/// Root link and leaf links (links that are no joint's parent) of a URDF file, in file order.
/// Reads at most [`limits::MAX_URDF_BYTES`]; linear in the file size.
pub fn urdf_root_and_leaves(path: impl AsRef<Path>) -> Result<(String, Vec<String>), UrdfError> {
    let path = path.as_ref();
    let text = read_urdf_text(path)?;
    let doc = parse_document(&text, path)?;
    let elements = |tag: &'static str| doc.root_element().children().filter(move |n| n.is_element() && n.tag_name().name() == tag);
    let link_of = |joint: roxmltree::Node<'_, '_>, role: &str| {
        joint.children().find(|c| c.is_element() && c.tag_name().name() == role).and_then(|c| c.attribute("link")).map(str::to_string)
    };
    let mut children = HashSet::new();
    let mut parents = HashSet::new();
    for joint in elements("joint") {
        limits::work::charge(1);
        children.extend(link_of(joint, "child"));
        parents.extend(link_of(joint, "parent"));
    }
    let links: Vec<&str> = elements("link").filter_map(|l| l.attribute("name")).collect();
    let roots: Vec<&str> = links.iter().copied().filter(|n| !children.contains(*n)).collect();
    let root = match roots.as_slice() {
        [one] => one.to_string(),
        _ => {
            return Err(UrdfError::Syntax {
                file: path.to_path_buf(),
                message: format!("expected exactly one root link, found {}: {}", roots.len(), limits::name_list(roots.iter().copied(), 20)),
            })
        }
    };
    let leaves = links.iter().filter(|n| !parents.contains(**n)).map(|n| n.to_string()).collect();
    Ok((root, leaves))
}
