//! Zenoh session configurations: the service's embedded default, a user's json5 file on top of it,
//! and the loopback client configuration the tests and the benchmark use.
//!
//! The default is peer mode, listening only on `tcp/127.0.0.1:7447`, connecting nowhere, with
//! multicast scouting and gossip off: nothing leaves the machine unless a config says so. A user's
//! file overrides it key by key (every leaf it sets replaces the default's; what it does not set
//! stays loopback-only), so a file that only switches on access control keeps the safe endpoints.
//!
//! A service with a ROS 2 controller starts from [`ROS2_CONFIG`] instead: as an rmw_zenoh node
//! does, it connects to a Zenoh router at `tcp/127.0.0.1:7447` (rmw_zenohd's port) and listens
//! nowhere; the rest as the default.

use serde_json::Value;
use std::path::{Path, PathBuf};
use zenoh::Config;

/// The default endpoint.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// The embedded default (json5).
pub const DEFAULT_CONFIG: &str = r#"{
  mode: "peer",
  listen: { endpoints: ["tcp/127.0.0.1:7447"] },
  connect: { endpoints: [] },
  scouting: { multicast: { enabled: false }, gossip: { enabled: false } },
  // Zenoh reassembles a fragmented message before any callback sees it, up to this size (its
  // default is 1 GiB): our largest valid input is a 64 KiB payload (codec::MAX_PAYLOAD), so a
  // quarter of a megabyte is ample, and a hostile 400 MB message is dropped while it arrives.
  transport: {
    link: { rx: { max_message_size: 262144 } },
    // A connection that opens and then sends nothing holds one of Zenoh's pending-accept slots
    // (100 by default) for its accept timeout (10 s by default): 150 idle connections locked every
    // new session out for 11 s. Room for 1024 pending, each given 2 s to complete its handshake
    // (ours take milliseconds on a LAN).
    unicast: { accept_timeout: 2000, accept_pending: 1024 },
  },
}"#;

/// The router a ROS 2 service connects to by default.
pub const ROS2_ROUTER: &str = "tcp/127.0.0.1:7447";

/// The embedded default of a service with a ROS 2 controller (json5): the default's limits, but
/// connecting to the router instead of listening. The router may come later or go and come back:
/// `open` does not wait for it (no timeout and no exit on failure: Zenoh then connects in the
/// background), retrying every 250 ms, backing off to every second.
pub const ROS2_CONFIG: &str = r#"{
  mode: "peer",
  listen: { endpoints: [] },
  connect: {
    endpoints: ["tcp/127.0.0.1:7447"],
    timeout_ms: -1,
    exit_on_failure: false,
    retry: { period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2 },
  },
  scouting: { multicast: { enabled: false }, gossip: { enabled: false } },
  transport: {
    link: { rx: { max_message_size: 262144 } },
    unicast: { accept_timeout: 2000, accept_pending: 1024 },
  },
}"#;

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The json5 file could not be read.
    #[error("{}: cannot read", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Its contents, `--listen` or a built-in config: the message names the file or option and
    /// the key.
    #[error("{0}")]
    Invalid(String),
}

fn leaves(prefix: &str, value: &Value, out: &mut Vec<(String, String)>) {
    match value {
        Value::Object(map) if !map.is_empty() => {
            for (k, v) in map {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}/{k}") };
                leaves(&key, v, out);
            }
        }
        _ => out.push((prefix.to_string(), value.to_string())),
    }
}

/// Applies json5 `text` on top of `config`, leaf by leaf. `origin` labels errors.
pub fn overlay(config: &mut Config, text: &str, origin: &str) -> Result<(), ConfigError> {
    let value: Value = json5::from_str(text).map_err(|e| ConfigError::Invalid(format!("{origin}: not json5: {e}")))?;
    if !value.is_object() {
        return Err(ConfigError::Invalid(format!("{origin}: expected a json5 object")));
    }
    let mut list = Vec::new();
    leaves("", &value, &mut list);
    for (key, json) in list {
        config.insert_json5(&key, &json).map_err(|e| ConfigError::Invalid(format!("{origin}: key `{key}`: {e}")))?;
    }
    Ok(())
}

/// The service's configuration: the embedded default ([`ROS2_CONFIG`] when `ros2`), then `file`
/// (json5) if given, then `listen` endpoints if given.
pub fn service(file: Option<&Path>, listen: &[String], ros2: bool) -> Result<Config, ConfigError> {
    let base = if ros2 { ROS2_CONFIG } else { DEFAULT_CONFIG };
    let mut config = Config::from_json5(base).map_err(|e| ConfigError::Invalid(format!("embedded default config: {e}")))?;
    if let Some(path) = file {
        let text = brace_control::limits::read_text_bounded(path, brace_control::limits::MAX_CONFIG_BYTES, "Zenoh config")
            .map_err(|e| ConfigError::Read { file: path.to_path_buf(), source: e.into() })?;
        overlay(&mut config, &text, &path.display().to_string())?;
    }
    if !listen.is_empty() {
        let json = serde_json::to_string(listen).expect("strings serialise");
        config.insert_json5("listen/endpoints", &json).map_err(|e| ConfigError::Invalid(format!("--listen: {e}")))?;
    }
    Ok(config)
}

/// The endpoints `config` listens on (for the `serving` line).
pub fn listen_endpoints(config: &Config) -> Vec<String> {
    endpoints(config, "listen/endpoints")
}

/// The endpoints `config` connects to (for the `serving` line).
pub fn connect_endpoints(config: &Config) -> Vec<String> {
    endpoints(config, "connect/endpoints")
}

fn endpoints(config: &Config, key: &str) -> Vec<String> {
    config
        .get_json(key)
        .ok()
        .and_then(|s| serde_json::from_str::<Value>(&s).ok())
        .map(|v| {
            let list = match &v {
                Value::Object(m) => m.values().next().cloned().unwrap_or(Value::Null),
                other => other.clone(),
            };
            list.as_array().map(|a| a.iter().filter_map(|e| e.as_str().map(String::from)).collect()).unwrap_or_default()
        })
        .unwrap_or_default()
}

/// A client session that connects to `tcp/127.0.0.1:port` and listens nowhere, multicast scouting
/// and gossip off; `extra` (json5) is applied on top (credentials, for example).
pub fn client(port: u16, extra: Option<&str>) -> Result<Config, ConfigError> {
    let text = format!(
        r#"{{ mode: "peer", listen: {{ endpoints: [] }}, connect: {{ endpoints: ["tcp/127.0.0.1:{port}"] }},
             scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}"#
    );
    let mut config = Config::from_json5(&text).map_err(|e| ConfigError::Invalid(format!("client config: {e}")))?;
    if let Some(extra) = extra {
        overlay(&mut config, extra, "client config")?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_loopback_only_and_a_file_overrides_leaf_by_leaf() {
        let c = service(None, &[], false).unwrap();
        assert_eq!(listen_endpoints(&c), vec![DEFAULT_LISTEN.to_string()]);
        assert!(connect_endpoints(&c).is_empty());
        let r = service(None, &[], true).unwrap();
        assert!(listen_endpoints(&r).is_empty());
        assert_eq!(connect_endpoints(&r), vec![ROS2_ROUTER.to_string()]);
        assert_eq!(r.get_json("scouting/gossip/enabled").unwrap(), "false");
        let r = service(None, &["tcp/127.0.0.1:9998".into()], true).unwrap();
        assert_eq!((listen_endpoints(&r), connect_endpoints(&r)), (vec!["tcp/127.0.0.1:9998".to_string()], vec![ROS2_ROUTER.to_string()]));
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
        let mut c = service(None, &["tcp/127.0.0.1:9999".into()], false).unwrap();
        assert_eq!(listen_endpoints(&c), vec!["tcp/127.0.0.1:9999".to_string()]);
        overlay(&mut c, "{ scouting: { gossip: { enabled: true } }, mode: 'router' }", "test").unwrap();
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "true");
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false", "untouched leaves keep the default");
        assert_eq!(c.get_json("mode").unwrap(), "\"router\"");
        let e = overlay(&mut c, "{ scouting: { multicast: { enabled: 'yes' } } }", "f.json5").unwrap_err();
        assert!(e.to_string().contains("scouting/multicast/enabled"), "{e}");
        assert!(overlay(&mut c, "[1]", "f.json5").is_err());
    }
}
