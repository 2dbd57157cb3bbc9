//! ROS 2 names (node names, namespaces, topics) as rcl checks and resolves them, and the Zenoh key
//! expressions rmw_zenoh derives from them.
//!
//! - A node name is one token: `[A-Za-z_][A-Za-z0-9_]*`, at most 255 characters.
//! - A namespace is empty or absolute (`/a/b`): tokens separated by single `/`, no trailing `/`.
//! - A topic is absolute (`/joint_states`), relative to the namespace (`joint_states`), or private
//!   to the node (`~/commands`, under `<namespace>/<node>`). It resolves to an absolute name.
//!
//! The data key of a topic is `<domain>/<resolved name without its leading '/'>/<DDS type
//! name>/<type hash>`; in a liveliness token every `/` inside a name is written `%`.

/// Longest node name and longest resolved topic rcl accepts (its limit for topic names is 255
/// characters once the DDS prefix `rt` is added; we keep the same bound for both).
pub const MAX_NAME_LEN: usize = 255;

/// Highest `ROS_DOMAIN_ID` ROS 2 documents as usable (0 to 232 on Linux; rmw_zenoh itself only
/// prefixes keys with it, but a larger id could not be shared with DDS nodes).
pub const MAX_DOMAIN_ID: u32 = 232;

fn token_ok(t: &str) -> bool {
    let mut chars = t.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_') && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn tokens_ok(path: &str) -> bool {
    path.split('/').all(token_ok)
}

/// Checks a node name.
pub fn check_node_name(name: &str) -> Result<(), String> {
    if name.is_empty() || name.len() > MAX_NAME_LEN || !token_ok(name) {
        return Err(format!("'{name}': a node name is 1 to {MAX_NAME_LEN} characters of A-Z a-z 0-9 _, not starting with a digit"));
    }
    Ok(())
}

/// Checks a namespace and returns it normalised: "" for none (also for "/"), else `/a/b`.
pub fn check_namespace(ns: &str) -> Result<String, String> {
    if ns.is_empty() || ns == "/" {
        return Ok(String::new());
    }
    let Some(rest) = ns.strip_prefix('/') else {
        return Err(format!("'{ns}': a namespace starts with '/' (e.g. /robot1)"));
    };
    if ns.len() > MAX_NAME_LEN || !tokens_ok(rest) {
        return Err(format!(
            "'{ns}': a namespace is '/'-separated tokens of A-Z a-z 0-9 _, none empty or starting with a digit, no trailing '/'"
        ));
    }
    Ok(ns.to_string())
}

/// Resolves `topic` for the node `node` in namespace `ns` (already checked): an absolute name.
pub fn resolve_topic(topic: &str, ns: &str, node: &str) -> Result<String, String> {
    let resolved = if let Some(rest) = topic.strip_prefix("~/") {
        format!("{ns}/{node}/{rest}")
    } else if topic == "~" {
        format!("{ns}/{node}")
    } else if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("{ns}/{topic}")
    };
    if resolved.len() > MAX_NAME_LEN || !tokens_ok(&resolved[1..]) {
        return Err(format!(
            "'{topic}': a topic is '/'-separated tokens of A-Z a-z 0-9 _ (absolute '/a/b', relative 'a/b' or private '~/a'), \
             none empty or starting with a digit, no trailing '/'"
        ));
    }
    Ok(resolved)
}

/// A name as a liveliness token writes it: `/` becomes `%`; an empty name is `%`.
pub fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".to_string()
    } else {
        name.replace('/', "%")
    }
}

/// A ROS 2 message type as rmw_zenoh names it on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MessageType {
    /// The ROS name, `sensor_msgs/msg/JointState`.
    pub ros_name: &'static str,
    /// The DDS-mangled name in keys and tokens, `sensor_msgs::msg::dds_::JointState_`.
    pub dds_name: &'static str,
    /// The REP 2011 type hash (`RIHS01_` and the SHA-256 of the type description, hex).
    pub hash: &'static str,
}

/// `sensor_msgs/msg/JointState` (Humble to Rolling: the type has not changed).
pub const JOINT_STATE: MessageType = MessageType {
    ros_name: "sensor_msgs/msg/JointState",
    dds_name: "sensor_msgs::msg::dds_::JointState_",
    hash: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
};

/// `std_msgs/msg/Float64MultiArray`.
pub const FLOAT64_MULTI_ARRAY: MessageType = MessageType {
    ros_name: "std_msgs/msg/Float64MultiArray",
    dds_name: "std_msgs::msg::dds_::Float64MultiArray_",
    hash: "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
};

/// The data key of `resolved` (an absolute topic) in `domain` for `ty`.
pub fn topic_key(domain: u32, resolved: &str, ty: &MessageType) -> String {
    format!("{domain}/{}/{}/{}", resolved.trim_start_matches('/'), ty.dds_name, ty.hash)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_as_rcl_does() {
        assert_eq!(resolve_topic("/joint_states", "/r1", "n").unwrap(), "/joint_states");
        assert_eq!(resolve_topic("joint_states", "/r1", "n").unwrap(), "/r1/joint_states");
        assert_eq!(resolve_topic("joint_states", "", "n").unwrap(), "/joint_states");
        assert_eq!(resolve_topic("~/commands", "/r1", "brace").unwrap(), "/r1/brace/commands");
        for bad in ["", "/", "/a/", "a//b", "/1a", "a b", "/a-b", "~x"] {
            assert!(resolve_topic(bad, "", "n").is_err(), "{bad}");
        }
        assert_eq!(check_namespace("/").unwrap(), "");
        assert_eq!(check_namespace("/a/b_1").unwrap(), "/a/b_1");
        for bad in ["a", "/a/", "//a", "/9"] {
            assert!(check_namespace(bad).is_err(), "{bad}");
        }
        assert!(check_node_name("brace_controller").is_ok());
        for bad in ["", "1x", "a/b", "a-b", &"x".repeat(256)] {
            assert!(check_node_name(bad).is_err(), "{bad}");
        }
        assert_eq!(mangle("/effort_controller/commands"), "%effort_controller%commands");
        assert_eq!(mangle(""), "%");
        assert_eq!(
            topic_key(0, "/joint_states", &JOINT_STATE),
            "0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        );
    }
}
