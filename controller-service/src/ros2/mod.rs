//! The ROS 2 face of the service (docs/ros2.md): a controller that is a ROS 2 node on rmw_zenoh.
//! It subscribes to `sensor_msgs/msg/JointState` and answers each accepted state with one
//! `std_msgs/msg/Float64MultiArray` of the physical joints' torques in chain order, as
//! ros2_control's joint_state_broadcaster and forward_command_controller speak them, with no
//! bridge: rmw_zenoh's keys, CDR payloads, attachments and graph tokens.
//!
//! - [`names`]: ROS names, their resolution and the data keys.
//! - [`cdr`]: the two messages in CDR.
//! - [`graph`]: liveliness tokens, GID, the attachment.

pub mod cdr;
pub mod graph;
pub mod names;

use names::{check_namespace, check_node_name, mangle, resolve_topic, topic_key, FLOAT64_MULTI_ARRAY, JOINT_STATE, MAX_DOMAIN_ID};
use serde::Deserialize;

/// Default node name.
pub const DEFAULT_NODE_NAME: &str = "brace_controller";
/// Default joint-state topic (joint_state_broadcaster's).
pub const DEFAULT_JOINT_STATES_TOPIC: &str = "/joint_states";
/// Default command topic (a forward_command_controller named `effort_controller`).
pub const DEFAULT_COMMANDS_TOPIC: &str = "/effort_controller/commands";

/// One controller's ROS 2 settings, as given (checked by [`Ros2Settings::resolve`]).
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Settings {
    /// `ROS_DOMAIN_ID`: the first chunk of every key (0 to 232).
    #[serde(default)]
    pub domain_id: u32,
    /// Node name.
    #[serde(default = "default_node")]
    pub node_name: String,
    /// Namespace ("" for none, else `/a/b`).
    #[serde(default)]
    pub namespace: String,
    /// Topic of `sensor_msgs/msg/JointState` in.
    #[serde(default = "default_states")]
    pub joint_states_topic: String,
    /// Topic of `std_msgs/msg/Float64MultiArray` out.
    #[serde(default = "default_commands")]
    pub commands_topic: String,
}

fn default_node() -> String {
    DEFAULT_NODE_NAME.into()
}
fn default_states() -> String {
    DEFAULT_JOINT_STATES_TOPIC.into()
}
fn default_commands() -> String {
    DEFAULT_COMMANDS_TOPIC.into()
}

impl Default for Ros2Settings {
    fn default() -> Self {
        Ros2Settings {
            domain_id: 0,
            node_name: default_node(),
            namespace: String::new(),
            joint_states_topic: default_states(),
            commands_topic: default_commands(),
        }
    }
}

/// The domain id from `ROS_DOMAIN_ID` (unset or empty: 0), as ROS 2 reads it.
pub fn domain_from_env() -> Result<u32, String> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(std::env::VarError::NotPresent) => Ok(0),
        Err(std::env::VarError::NotUnicode(_)) => Err("ROS_DOMAIN_ID is not UTF-8".into()),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => s
            .trim()
            .parse::<u32>()
            .ok()
            .filter(|d| *d <= MAX_DOMAIN_ID)
            .ok_or_else(|| format!("ROS_DOMAIN_ID={s:?}: expected an integer from 0 to {MAX_DOMAIN_ID}")),
    }
}

/// The resolved names and keys of one ROS 2 controller.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ros2Wire {
    /// The settings.
    pub settings: Ros2Settings,
    /// Namespace, normalised ("" or `/a/b`).
    pub namespace: String,
    /// Absolute joint-state topic.
    pub joint_states: String,
    /// Absolute command topic.
    pub commands: String,
    /// Data key of the joint states.
    pub joint_states_key: String,
    /// The graph tokens of the ROS 2 publishers on the joint-state topic (any node, type, hash):
    /// one with another type or type hash is named in the status (its samples, on another key,
    /// never reach the controller). Only these: the rest of the graph (every node and entity of
    /// the domain) never reaches the service.
    pub publishers_graph: String,
    /// Data key of the commands.
    pub commands_key: String,
}

impl Ros2Settings {
    /// Checks every name and derives the topics and keys; errors name the setting.
    pub fn resolve(&self) -> Result<Ros2Wire, String> {
        if self.domain_id > MAX_DOMAIN_ID {
            return Err(format!("ros2.domain_id: {} is above {MAX_DOMAIN_ID}", self.domain_id));
        }
        check_node_name(&self.node_name).map_err(|e| format!("ros2.node_name {e}"))?;
        let namespace = check_namespace(&self.namespace).map_err(|e| format!("ros2.namespace {e}"))?;
        let joint_states =
            resolve_topic(&self.joint_states_topic, &namespace, &self.node_name).map_err(|e| format!("ros2.joint_states_topic {e}"))?;
        let commands = resolve_topic(&self.commands_topic, &namespace, &self.node_name).map_err(|e| format!("ros2.commands_topic {e}"))?;
        if joint_states == commands {
            return Err(format!("ros2: the joint-state and command topics are the same ({commands})"));
        }
        Ok(Ros2Wire {
            joint_states_key: topic_key(self.domain_id, &joint_states, &JOINT_STATE),
            publishers_graph: format!("@ros2_lv/{}/*/*/*/MP/*/*/*/{}/**", self.domain_id, mangle(&joint_states)),
            commands_key: topic_key(self.domain_id, &commands, &FLOAT64_MULTI_ARRAY),
            settings: self.clone(),
            namespace,
            joint_states,
            commands,
        })
    }
}

impl Ros2Wire {
    /// A publisher's graph token (`@ros2_lv/<domain>/<zid>/<nid>/<eid>/MP/<enclave>/<ns>/<node>/
    /// <topic>/<type>/<hash>/<qos>`): an error naming it when it publishes on the joint-state
    /// topic with another type or type hash; `None` for every other token.
    pub fn check_publisher_token(&self, token: &str) -> Option<crate::codec::FieldError> {
        let chunks: Vec<&str> = token.splitn(14, '/').collect();
        if chunks.len() < 13 || chunks[5] != "MP" || chunks[9] != mangle(&self.joint_states) {
            return None;
        }
        let node = format!("{}/{}", chunks[7].replace('%', "/"), chunks[8]).replace("//", "/");
        let key = format!("{}/{}/{}/{}", self.settings.domain_id, self.joint_states.trim_start_matches('/'), chunks[10], chunks[11]);
        let excerpt = |t: &str| brace_control::limits::excerpt(t, 80);
        self.check_state_key(&key).err().map(|mut e| {
            e.message = format!("publisher {} ({}): {}; its samples are not read", excerpt(&node), excerpt(chunks[2]), e.message);
            e
        })
    }

    /// Checks the type chunks of a data key on the joint-state topic: another type, or another
    /// version of JointState (another hash), is named.
    pub fn check_state_key(&self, key: &str) -> Result<(), crate::codec::FieldError> {
        if key == self.joint_states_key {
            return Ok(());
        }
        if key.contains('*') {
            return Err(crate::codec::FieldError::new(
                "key_expr",
                format!(
                    "a put on the wildcard key expression '{}': a JointState comes on its exact key {}",
                    brace_control::limits::excerpt(key, 80),
                    self.joint_states_key
                ),
            ));
        }
        let mut chunks = key.rsplitn(3, '/');
        let (hash, ty) = (chunks.next().unwrap_or(""), chunks.next().unwrap_or(""));
        let what = if ty != JOINT_STATE.dds_name {
            format!(
                "type {} on {}: expected {} ({})",
                brace_control::limits::excerpt(ty, 80),
                self.joint_states,
                JOINT_STATE.ros_name,
                JOINT_STATE.dds_name
            )
        } else {
            format!(
                "type hash {} is not {}'s {}: the publisher was built against another version of the message",
                brace_control::limits::excerpt(hash, 80),
                JOINT_STATE.ros_name,
                JOINT_STATE.hash
            )
        };
        Err(crate::codec::FieldError::new("key_expr", what))
    }

    /// The JSON of the config reply's `ros2` entry.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "domain_id": self.settings.domain_id,
            "node_name": self.settings.node_name,
            "namespace": self.namespace,
            "joint_states": { "topic": self.joint_states, "type": JOINT_STATE.ros_name, "type_hash": JOINT_STATE.hash, "key_expr": self.joint_states_key },
            "commands": { "topic": self.commands, "type": FLOAT64_MULTI_ARRAY.ros_name, "type_hash": FLOAT64_MULTI_ARRAY.hash, "key_expr": self.commands_key,
                          "layout": { "label": cdr::JOINTS_LABEL } },
            "qos": graph::QOS,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_resolve_and_name_the_bad_one() {
        let w = Ros2Settings::default().resolve().unwrap();
        assert_eq!(w.joint_states_key, format!("0/joint_states/sensor_msgs::msg::dds_::JointState_/{}", JOINT_STATE.hash));
        assert_eq!(w.publishers_graph, "@ros2_lv/0/*/*/*/MP/*/*/*/%joint_states/**");
        assert_eq!(
            w.commands_key,
            format!("0/effort_controller/commands/std_msgs::msg::dds_::Float64MultiArray_/{}", FLOAT64_MULTI_ARRAY.hash)
        );
        let s = Ros2Settings { domain_id: 7, namespace: "/arm1".into(), joint_states_topic: "joint_states".into(), ..Default::default() };
        let w = s.resolve().unwrap();
        assert!(w.joint_states_key.starts_with("7/arm1/joint_states/"));
        assert!(w.commands_key.starts_with("7/effort_controller/commands/"));
        let bad = |s: Ros2Settings| s.resolve().unwrap_err();
        assert!(bad(Ros2Settings { domain_id: 233, ..Default::default() }).contains("domain_id"));
        assert!(bad(Ros2Settings { node_name: "a-b".into(), ..Default::default() }).contains("node_name"));
        assert!(bad(Ros2Settings { namespace: "x".into(), ..Default::default() }).contains("namespace"));
        assert!(bad(Ros2Settings { commands_topic: "/a//b".into(), ..Default::default() }).contains("commands_topic"));
        assert!(bad(Ros2Settings { commands_topic: "/joint_states".into(), ..Default::default() }).contains("same"));
        let wrong_hash = w.joint_states_key.replace("RIHS01_a1", "RIHS01_b1");
        assert!(w.check_state_key(&wrong_hash).unwrap_err().message.contains("another version"));
        let wrong_type = "7/arm1/joint_states/std_msgs::msg::dds_::String_/RIHS01_00";
        assert!(w.check_state_key(wrong_type).unwrap_err().message.contains("std_msgs::msg::dds_::String_"));
        // Graph tokens: a publisher of another hash on our topic is named; ours, other topics,
        // subscriptions and nodes are not.
        let token = |kind: &str, topic: &str, hash: &str| {
            format!("@ros2_lv/7/aa11/0/3/{kind}/%/%robot/talker/{topic}/sensor_msgs::msg::dds_::JointState_/{hash}/::,10:,:,:,,")
        };
        let e = w.check_publisher_token(&token("MP", "%arm1%joint_states", "RIHS01_ff")).unwrap();
        assert_eq!(e.field, "key_expr");
        assert!(e.message.contains("publisher /robot/talker (aa11)") && e.message.contains("another version"), "{e}");
        assert!(w.check_publisher_token(&token("MP", "%arm1%joint_states", JOINT_STATE.hash)).is_none());
        assert!(w.check_publisher_token(&token("MS", "%arm1%joint_states", "RIHS01_ff")).is_none());
        assert!(w.check_publisher_token(&token("MP", "%other", "RIHS01_ff")).is_none());
        assert!(w.check_publisher_token("@ros2_lv/7/aa11/0/0/NN/%/%/talker").is_none());
        let long_zid = token("MP", "%arm1%joint_states", "RIHS01_ff").replace("aa11", &"z".repeat(5000));
        assert!(w.check_publisher_token(&long_zid).unwrap().message.len() < 600, "every part of a token is cut in the message");
        for wild in ["7/**", "7/arm1/joint_states/**", "**"] {
            assert!(w.check_state_key(wild).unwrap_err().message.contains("wildcard"), "{wild}");
        }
    }
}
