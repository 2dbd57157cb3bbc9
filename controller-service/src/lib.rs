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
pub mod zext;
