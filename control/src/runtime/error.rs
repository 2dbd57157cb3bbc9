//! Why a runtime call was refused.

use crate::controllers::ControlError;

/// Why a runtime call was refused. The runtime is unchanged by a refused call.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RuntimeError {
    /// The scenario cannot be run as configured.
    #[error("runtime setup: {0}")]
    Setup(String),
    /// An input value is wrong.
    #[error("input {input} {problem}")]
    Input {
        /// Input name (`q.<joint>`, `reference.position.x`, `reference.orientation[2]`, ...).
        input: String,
        /// Component, when `input` names several (0 otherwise).
        index: usize,
        /// What is wrong.
        problem: String,
    },
    /// An input slice of the wrong length.
    #[error("input {input}: {actual} values, expected {expected} ({names})")]
    WrongLength {
        /// Input name.
        input: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        actual: usize,
        /// What the entries are.
        names: String,
    },
    /// No such variable or parameter.
    #[error("unknown variable '{0}'")]
    Unknown(String),
    /// A fixed parameter or an output written at run time.
    #[error("variable '{name}' cannot be set now: {why}")]
    NotSettable {
        /// Variable.
        name: String,
        /// Why.
        why: &'static str,
    },
    /// A parameter outside its bounds (or not finite).
    #[error("parameter '{name}' = {} is outside [{}, {}]", crate::limits::num(*value), crate::limits::num(*min), crate::limits::num(*max))]
    OutOfBounds {
        /// Parameter.
        name: String,
        /// Value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The controller refused the parameters.
    #[error("parameter '{name}': {source}")]
    BadParameter {
        /// Parameter.
        name: String,
        /// Why.
        source: ControlError,
    },
    /// A time or step that cannot be used.
    #[error("{what} = {value}: {problem}")]
    BadTime {
        /// `time` or `step`.
        what: &'static str,
        /// Value.
        value: f64,
        /// Why.
        problem: &'static str,
    },
    /// The controller could not compute a step.
    #[error("control step at t = {time} s: {source}")]
    Control {
        /// When.
        time: f64,
        /// Why.
        source: ControlError,
    },
    /// The virtual joints' integration gave non-finite values.
    #[error("virtual joint {joint} left finite range during [{time}, {time} + h]")]
    NonFiniteState {
        /// Joint name.
        joint: String,
        /// Step start.
        time: f64,
    },
    /// A computation whose output would be non-finite or outside its plausibility bounds: the
    /// step is refused and the runtime is as it was.
    #[error("output {name} = {} is outside its plausible range [{}, {}]; the step is refused", crate::limits::num(*value), crate::limits::num(*min), crate::limits::num(*max))]
    Implausible {
        /// Output component (`tau.right_j0`).
        name: String,
        /// Its value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A snapshot of another layout, scenario or method, or corrupt bytes.
    #[error("snapshot: {0}")]
    Snapshot(String),
}
