//! The shape of a URDF tree, for picking default base and tip frames.

use crate::error::UrdfError;
use std::path::Path;

/// Root link and leaf links (links that are no joint's parent) of a URDF file, in file order.
pub fn urdf_root_and_leaves(path: impl AsRef<Path>) -> Result<(String, Vec<String>), UrdfError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Io { file: path.to_path_buf(), source })?;
    let robot = urdf_rs::read_from_string(&text)
        .map_err(|e| UrdfError::Syntax { file: path.to_path_buf(), message: e.to_string() })?;
    let is_child = |name: &str| robot.joints.iter().any(|j| j.child.link == name);
    let is_parent = |name: &str| robot.joints.iter().any(|j| j.parent.link == name);
    let roots: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).filter(|n| !is_child(n)).collect();
    let root = match roots.as_slice() {
        [one] => one.to_string(),
        _ => {
            return Err(UrdfError::Syntax {
                file: path.to_path_buf(),
                message: format!("expected exactly one root link, found {}: {}", roots.len(), roots.join(", ")),
            })
        }
    };
    let leaves = robot.links.iter().map(|l| l.name.clone()).filter(|n| !is_parent(n)).collect();
    Ok((root, leaves))
}
