//! What the service runs: one controller from the command line, or several from a service config
//! file (TOML). Paths in a file are relative to the file. Unknown keys are refused; every error
//! names the file and the field.
//!
//! ```toml
//! zenoh_config = "zenoh.json5"          # optional: json5 applied on top of the embedded default
//! listen = ["tcp/127.0.0.1:7447"]       # optional: replaces the listen endpoints
//!
//! [[controller]]
//! robot_id = "sawyer"
//! scenario = "../robots/scenarios/heavy-lift.toml"
//! method = "proposed-descent"
//! key_prefix = "brace/sawyer"           # default brace/<robot_id>
//! use_external_reference = false        # follow .../reference instead of the scenario trajectory
//! use_measured_wrench = false           # use .../wrench (or a state's wrench) instead of the scenario's
//! overrides = { "kp.x" = 300.0 }        # parameters by variable-table name
//! watchdog = { timeout_ms = 100, status_period_ms = 1000 }
//! safety = { saturate_effort = true, torque_rate_limit = 1000.0 }   # off when absent
//! protocol = "native"                   # or "ros2": a ROS 2 node on rmw_zenoh (docs/ros2.md)
//! # With protocol = "ros2" (each key optional; domain_id defaults to ROS_DOMAIN_ID, else 0):
//! ros2 = { domain_id = 0, node_name = "brace_controller", namespace = "",
//!          joint_states_topic = "/joint_states", commands_topic = "/effort_controller/commands" }
//! ```

use crate::keys::check_prefix;
use crate::ros2::Ros2Settings;
use brace_control::controllers::Method;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Watchdog and status timing.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Watchdog {
    /// No state for this long: status goes to `stale` (ms, 1 to 60000).
    #[serde(default = "default_timeout")]
    pub timeout_ms: u64,
    /// A status is published at least this often (ms, 10 to 60000).
    #[serde(default = "default_status_period")]
    pub status_period_ms: u64,
}

fn default_timeout() -> u64 {
    100
}
fn default_status_period() -> u64 {
    1000
}

impl Default for Watchdog {
    fn default() -> Self {
        Watchdog { timeout_ms: default_timeout(), status_period_ms: default_status_period() }
    }
}

impl Watchdog {
    /// The timeout.
    pub fn timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms)
    }
    /// The status period.
    pub fn status_period(&self) -> Duration {
        Duration::from_millis(self.status_period_ms)
    }
    fn check(&self) -> Result<(), String> {
        if !(1..=60_000).contains(&self.timeout_ms) {
            return Err(format!("watchdog.timeout_ms: {} is outside 1..=60000", self.timeout_ms));
        }
        if !(10..=60_000).contains(&self.status_period_ms) {
            return Err(format!("watchdog.status_period_ms: {} is outside 10..=60000", self.status_period_ms));
        }
        Ok(())
    }
}

/// One controller as the file writes it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerFile {
    robot_id: String,
    scenario: PathBuf,
    method: String,
    key_prefix: Option<String>,
    #[serde(default)]
    use_external_reference: bool,
    #[serde(default)]
    use_measured_wrench: bool,
    #[serde(default)]
    overrides: BTreeMap<String, f64>,
    #[serde(default)]
    watchdog: Watchdog,
    #[serde(default)]
    safety: SafetyFile,
    #[serde(default)]
    protocol: Protocol,
    ros2: Option<Ros2File>,
}

/// How a controller takes states and gives commands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// `brace/<robot>/state` in, `.../command` out (JSON or zenoh-ext; docs/protocol.md).
    #[default]
    Native,
    /// A ROS 2 node on rmw_zenoh: JointState in, Float64MultiArray out (docs/ros2.md).
    Ros2,
}

/// The `ros2` table of a controller: as [`Ros2Settings`], every key optional.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Ros2File {
    domain_id: Option<u32>,
    node_name: Option<String>,
    namespace: Option<String>,
    joint_states_topic: Option<String>,
    commands_topic: Option<String>,
}

impl Ros2File {
    fn settings(self) -> Result<Ros2Settings, String> {
        let d = Ros2Settings::default();
        let domain_id = match self.domain_id {
            Some(id) => id,
            None => crate::ros2::domain_from_env()?,
        };
        Ok(Ros2Settings {
            domain_id,
            node_name: self.node_name.unwrap_or(d.node_name),
            namespace: self.namespace.unwrap_or(d.namespace),
            joint_states_topic: self.joint_states_topic.unwrap_or(d.joint_states_topic),
            commands_topic: self.commands_topic.unwrap_or(d.commands_topic),
        })
    }
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SafetyFile {
    #[serde(default)]
    saturate_effort: bool,
    torque_rate_limit: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ServiceFile {
    zenoh_config: Option<PathBuf>,
    #[serde(default)]
    listen: Vec<String>,
    controller: Vec<ControllerFile>,
}

/// One controller to serve.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSettings {
    /// Robot id.
    pub robot_id: String,
    /// Scenario file.
    pub scenario: PathBuf,
    /// Method.
    pub method: Method,
    /// Key prefix.
    pub key_prefix: String,
    /// Follow `.../reference`.
    pub external_reference: bool,
    /// Use a measured wrench.
    pub external_wrench: bool,
    /// Parameter overrides.
    pub overrides: Vec<(String, f64)>,
    /// Watchdog.
    pub watchdog: Watchdog,
    /// Safety layer of the runtime: clamp to the URDF effort limits.
    pub saturate_effort: bool,
    /// Safety layer of the runtime: torque-rate limit (N m/s per joint).
    pub torque_rate_limit: Option<f64>,
    /// `Some`: the controller is a ROS 2 node (JointState in, Float64MultiArray out) instead of
    /// the native `state`/`command` keys.
    pub ros2: Option<Ros2Settings>,
}

/// Everything the service runs.
#[derive(Clone, Debug, PartialEq)]
pub struct ServiceSettings {
    /// Controllers.
    pub controllers: Vec<ControllerSettings>,
    /// User Zenoh config (json5).
    pub zenoh_config: Option<PathBuf>,
    /// Listen endpoints replacing the config's.
    pub listen: Vec<String>,
}

/// A service config file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// The file could not be read.
    #[error("{}: cannot read", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Its contents: the message names the file and the field.
    #[error("{0}")]
    Invalid(String),
}

/// Checks a robot id: 1 to 64 characters of `[A-Za-z0-9_-]`.
pub fn check_robot_id(id: &str) -> Result<(), String> {
    if id.is_empty() || id.len() > 64 || !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err(format!("'{id}': expected 1 to 64 characters of A-Z a-z 0-9 _ -"));
    }
    Ok(())
}

impl ControllerSettings {
    /// One controller with the defaults (prefix `brace/<robot_id>`, watchdog 100 ms).
    pub fn new(robot_id: &str, scenario: PathBuf, method: Method) -> Self {
        ControllerSettings {
            robot_id: robot_id.to_string(),
            scenario,
            method,
            key_prefix: format!("brace/{robot_id}"),
            external_reference: false,
            external_wrench: false,
            overrides: Vec::new(),
            watchdog: Watchdog::default(),
            saturate_effort: false,
            torque_rate_limit: None,
            ros2: None,
        }
    }

    /// Its protocol.
    pub fn protocol(&self) -> Protocol {
        if self.ros2.is_some() {
            Protocol::Ros2
        } else {
            Protocol::Native
        }
    }
}

impl ServiceSettings {
    /// Whether any controller is a ROS 2 node (the session then connects to a router by default).
    pub fn any_ros2(&self) -> bool {
        self.controllers.iter().any(|c| c.ros2.is_some())
    }

    /// Checks ids, prefixes (distinct, no wildcards), timings and ROS 2 names.
    pub fn check(&self) -> Result<(), String> {
        if self.controllers.is_empty() {
            return Err("no controller configured".into());
        }
        if self.controllers.len() > 64 {
            return Err(format!("{} controllers; at most 64", self.controllers.len()));
        }
        for (i, c) in self.controllers.iter().enumerate() {
            let at = |e: String| format!("controller[{i}] ({}): {e}", c.robot_id);
            check_robot_id(&c.robot_id).map_err(|e| at(format!("robot_id {e}")))?;
            check_prefix(&c.key_prefix).map_err(|e| at(format!("key_prefix {e}")))?;
            c.watchdog.check().map_err(at)?;
            if let Some(r) = c.torque_rate_limit {
                if !(r.is_finite() && r > 0.0) {
                    return Err(at(format!("safety.torque_rate_limit: {r}; expected a positive number (N m/s)")));
                }
            }
            let wire = c.ros2.as_ref().map(|r| r.resolve()).transpose().map_err(at)?;
            for other in &self.controllers[..i] {
                if other.robot_id == c.robot_id {
                    return Err(at("robot_id is used twice".into()));
                }
                if let (Some(w), Some(o)) = (&wire, other.ros2.as_ref().and_then(|r| r.resolve().ok())) {
                    // Two controllers may read one /joint_states (each picks its joints), but a
                    // node name and a command topic belong to one.
                    if w.settings.domain_id == o.settings.domain_id {
                        if (&w.namespace, &w.settings.node_name) == (&o.namespace, &o.settings.node_name) {
                            return Err(at(format!(
                                "ros2 node {}/{} is also robot {}'s",
                                w.namespace, w.settings.node_name, other.robot_id
                            )));
                        }
                        if w.commands == o.commands {
                            return Err(at(format!("ros2 command topic {} is also robot {}'s", w.commands, other.robot_id)));
                        }
                    }
                }
                let (a, b) = (format!("{}/", other.key_prefix), format!("{}/", c.key_prefix));
                if a.starts_with(&b) || b.starts_with(&a) {
                    return Err(at(format!("key_prefix overlaps '{}' of robot {}", other.key_prefix, other.robot_id)));
                }
            }
        }
        Ok(())
    }

    /// Reads a service config file.
    pub fn load(path: &Path) -> Result<ServiceSettings, SettingsError> {
        let text = brace_control::limits::read_text_bounded(path, brace_control::limits::MAX_CONFIG_BYTES, "service config")
            .map_err(|e| SettingsError::Read { file: path.to_path_buf(), source: e.into() })?;
        Self::parse(&text, path).map_err(SettingsError::Invalid)
    }

    /// Parses service config text; `path` locates relative files and labels errors.
    pub fn parse(text: &str, path: &Path) -> Result<ServiceSettings, String> {
        let at = |e: String| format!("{}: {e}", path.display());
        let file: ServiceFile = toml::from_str(text).map_err(|e| at(e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut controllers = Vec::new();
        for (i, c) in file.controller.into_iter().enumerate() {
            let method: Method = c.method.parse().map_err(|e: String| at(format!("controller[{i}].method: {e}")))?;
            let mut s = ControllerSettings::new(&c.robot_id, dir.join(&c.scenario), method);
            if let Some(p) = c.key_prefix {
                s.key_prefix = p;
            }
            s.external_reference = c.use_external_reference;
            s.external_wrench = c.use_measured_wrench;
            s.overrides = c.overrides.into_iter().collect();
            s.watchdog = c.watchdog;
            s.saturate_effort = c.safety.saturate_effort;
            s.torque_rate_limit = c.safety.torque_rate_limit;
            s.ros2 = match (c.protocol, c.ros2) {
                (Protocol::Ros2, ros2) => Some(ros2.unwrap_or_default().settings().map_err(|e| at(format!("controller[{i}].ros2: {e}")))?),
                (Protocol::Native, None) => None,
                (Protocol::Native, Some(_)) => {
                    return Err(at(format!("controller[{i}]: a ros2 table is given but protocol is native (add protocol = \"ros2\")")))
                }
            };
            controllers.push(s);
        }
        let settings = ServiceSettings { controllers, zenoh_config: file.zenoh_config.map(|p| dir.join(p)), listen: file.listen };
        settings.check().map_err(at)?;
        Ok(settings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_parses_and_errors_name_the_field() {
        let text = r#"
            listen = ["tcp/127.0.0.1:7500"]
            [[controller]]
            robot_id = "sawyer"
            scenario = "s.toml"
            method = "proposed-descent"
            overrides = { "kp.x" = 300.0 }
            watchdog = { timeout_ms = 50 }
            [[controller]]
            robot_id = "arm"
            scenario = "/abs/b.toml"
            method = "mke"
            key_prefix = "lab/arm"
        "#;
        let s = ServiceSettings::parse(text, Path::new("/etc/brace/service.toml")).unwrap();
        assert_eq!(s.controllers.len(), 2);
        assert_eq!(s.controllers[0].scenario, PathBuf::from("/etc/brace/s.toml"));
        assert_eq!(s.controllers[0].key_prefix, "brace/sawyer");
        assert_eq!(s.controllers[0].overrides, vec![("kp.x".to_string(), 300.0)]);
        assert_eq!(s.controllers[0].watchdog.timeout_ms, 50);
        assert_eq!(s.controllers[0].watchdog.status_period_ms, 1000);
        assert_eq!(s.controllers[1].key_prefix, "lab/arm");
        assert_eq!(s.controllers[1].scenario, PathBuf::from("/abs/b.toml"));

        let err = |t: &str| ServiceSettings::parse(t, Path::new("c.toml")).unwrap_err();
        let one = |extra: &str| format!("[[controller]]\nrobot_id = \"a\"\nscenario = \"s.toml\"\nmethod = \"mke\"\n{extra}");
        assert!(err(&one("colour = 1")).contains("colour"));
        assert!(err(&one("key_prefix = \"brace/*\"")).contains("key_prefix"));
        assert!(err(&one("watchdog = { timeout_ms = 0 }")).contains("timeout_ms"));
        assert!(err(&one("").replace("mke", "fast")).contains("method"));
        let twice = format!("{}\n{}", one(""), one("").replace("robot_id = \"a\"", "robot_id = \"b\"\nkey_prefix = \"brace/a\""));
        assert!(err(&twice).contains("overlaps"), "{}", err(&twice));
        assert!(err("listen = []").contains("controller"));

        // ROS 2 controllers: defaults, names checked, node names and command topics unique.
        let ros = |robot: &str, extra: &str| {
            format!("[[controller]]\nrobot_id = \"{robot}\"\nscenario = \"s.toml\"\nmethod = \"mke\"\nprotocol = \"ros2\"\n{extra}\n")
        };
        let s = ServiceSettings::parse(&ros("a", "ros2 = { domain_id = 4 }"), Path::new("c.toml")).unwrap();
        let r = s.controllers[0].ros2.clone().unwrap();
        assert_eq!((r.domain_id, r.node_name.as_str(), r.commands_topic.as_str()), (4, "brace_controller", "/effort_controller/commands"));
        assert!(s.any_ros2());
        assert!(err(&ros("a", "ros2 = { node_name = \"a-b\" }")).contains("ros2.node_name"));
        assert!(err(&ros("a", "ros2 = { colour = 1 }")).contains("colour"));
        assert!(err(&one("ros2 = { domain_id = 1 }")).contains("protocol is native"));
        let two = format!(
            "{}{}",
            ros("a", "ros2 = { domain_id = 1, commands_topic = \"/a/commands\" }"),
            ros("b", "key_prefix = \"brace/b\"\nros2 = { domain_id = 1, commands_topic = \"/b/commands\" }")
        );
        assert!(err(&two).contains("node"), "{}", err(&two));
        let two = two.replace("commands_topic = \"/b/commands\"", "node_name = \"b\", commands_topic = \"/a/commands\"");
        assert!(err(&two).contains("command topic"), "{}", err(&two));
        let two = two.replacen("/a/commands", "/x/commands", 1);
        ServiceSettings::parse(&two, Path::new("c.toml")).unwrap();
    }
}
