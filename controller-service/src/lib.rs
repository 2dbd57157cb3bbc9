//! # brace-service
//!
//! The Brace controller as a Zenoh service: a robot, a simulator or a test rig publishes joint
//! states under `brace/<robot>/state` and gets one torque command per state on
//! `brace/<robot>/command`, or asks `brace/<robot>/step` in lock step. The protocol is in
//! docs/protocol.md. The crate is a thin shell over the controller runtime of `brace-control`.

#![warn(missing_docs)]

pub mod codec;
pub mod command;
pub mod docs;
pub mod engine;
pub mod error;
pub mod keys;
pub mod service;
pub mod settings;
pub mod status;
pub mod zconf;

/// Logging to stderr, filtered by `RUST_LOG` (default: warnings, and the service's own info
/// lines); the same for `brace-service` and the benchmark that runs it.
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "warn,zenoh::net::routing::hat=error,brace_service=info".into()),
        )
        .with_writer(std::io::stderr)
        // Colour only on a terminal: a log file or a pipe gets plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
}
pub mod zext;
