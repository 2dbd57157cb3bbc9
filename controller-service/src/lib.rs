//! # brace-service
//!
//! The Brace controller as a Zenoh service: a robot, a simulator or a test rig publishes joint
//! states under `brace/<robot>/state` and gets one torque command per state on
//! `brace/<robot>/command`, or asks `brace/<robot>/step` in lock step. The protocol is in
//! docs/protocol.md. With `--protocol ros2` a controller is instead a ROS 2 node on rmw_zenoh:
//! `sensor_msgs/msg/JointState` in, `std_msgs/msg/Float64MultiArray` out (docs/ros2.md). The crate
//! is a thin shell over the controller runtime of `brace-control`.

#![warn(missing_docs)]

pub mod codec;
pub mod command;
pub mod docs;
pub mod engine;
pub mod error;
pub mod keys;
pub mod ros2;
pub mod service;
pub mod settings;
pub mod status;
pub mod zconf;

/// The log filter when `RUST_LOG` is not set: warnings, the service's own information, and
/// Zenoh's handshake outcomes (`zenoh_transport::unicast::establishment::accept` at debug: a
/// session refused for a wrong user or password, "... Invalid password.", and each session
/// accepted, with its id and link). Zenoh logs those at debug only; at the default level a failed
/// authentication would leave no trace.
pub const DEFAULT_LOG_FILTER: &str =
    "warn,zenoh::net::routing::hat=error,zenoh_transport::unicast::establishment::accept=debug,brace_service=info";

/// Logging to stderr, filtered by `RUST_LOG` (default [`DEFAULT_LOG_FILTER`]); the same for
/// `brace-service` and the benchmark that runs it.
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| DEFAULT_LOG_FILTER.into()))
        .with_writer(std::io::stderr)
        // Colour only on a terminal: a log file or a pipe gets plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
}
pub mod zext;
