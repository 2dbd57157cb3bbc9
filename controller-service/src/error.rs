//! Why a controller could not be started ([`crate::service::ControllerService::start`]): typed, so
//! that the program that prints it can show each cause after it (the file, the I/O or Zenoh error).

use brace_control::scenario::ScenarioError;

/// Why a controller could not be started; each names the robot and keeps its cause.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// Its scenario file cannot be used (the cause names the file).
    #[error("robot {robot}: cannot load the scenario")]
    Scenario {
        /// Robot id.
        robot: String,
        /// Cause.
        source: ScenarioError,
    },
    /// The runtime refused the scenario or the settings.
    #[error("robot {robot}: {message}")]
    Controller {
        /// Robot id.
        robot: String,
        /// What the runtime said.
        message: String,
    },
    /// Zenoh refused one of its publishers, subscribers, queryables or its liveliness token.
    #[error("robot {robot}: cannot declare {what}")]
    Declare {
        /// Robot id.
        robot: String,
        /// Which one.
        what: &'static str,
        /// Cause.
        source: zenoh::Error,
    },
    /// Its timer thread could not be started.
    #[error("robot {robot}: cannot start the worker thread")]
    Thread {
        /// Robot id.
        robot: String,
        /// Cause.
        source: std::io::Error,
    },
}
