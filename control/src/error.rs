//! Typed errors. Every message names what is wrong: the file, the element (and its line), the field.

use std::path::PathBuf;
use thiserror::Error;

/// Where in a URDF document an element sits.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// File the URDF came from (`<string>` when parsed from memory).
    pub file: PathBuf,
    /// 1-based line of the element's opening tag, when known.
    pub line: Option<u32>,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}", self.file.display(), line),
            None => write!(f, "{}", self.file.display()),
        }
    }
}

/// A URDF that cannot be turned into a [`crate::Model`].
#[derive(Debug, Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read URDF: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The text is not well-formed XML or not a URDF `<robot>`.
    #[error("{file}: not a valid URDF document: {message}")]
    Syntax {
        /// The file.
        file: PathBuf,
        /// Parser message.
        message: String,
    },
    /// Two links or two joints share a name.
    #[error("{at}: duplicate {element} name '{name}'")]
    DuplicateName {
        /// Where.
        at: Location,
        /// `link` or `joint`.
        element: &'static str,
        /// The name.
        name: String,
    },
    /// A joint names a parent or child link that does not exist.
    #[error("{at}: joint '{joint}' names {role} link '{link}', which does not exist")]
    UnknownLink {
        /// Where.
        at: Location,
        /// The joint.
        joint: String,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints, or the joints form a cycle.
    #[error("{at}: kinematic loop: link '{link}' {detail}")]
    Loop {
        /// Where.
        at: Location,
        /// The link.
        link: String,
        /// What closes the loop.
        detail: String,
    },
    /// A link moved by a joint has no `<inertial>`.
    #[error(
        "{at}: link '{link}' is moved by joint '{joint}' but has no <inertial> (only joints named 'virtual_*' may move massless links)"
    )]
    MissingInertial {
        /// Where.
        at: Location,
        /// The link.
        link: String,
        /// The joint moving it.
        joint: String,
    },
    /// A virtual joint moves mass.
    #[error("{at}: joint '{joint}' is virtual (name starts with 'virtual_') but link '{link}' carries {mass} kg; virtual joints must move massless links")]
    VirtualWithMass {
        /// Where.
        at: Location,
        /// The joint.
        joint: String,
        /// The link with mass.
        link: String,
        /// Its mass.
        mass: f64,
    },
    /// Negative or non-finite mass.
    #[error("{at}: link '{link}': <mass value=\"{mass}\"> must be a finite number >= 0")]
    BadMass {
        /// Where.
        at: Location,
        /// The link.
        link: String,
        /// The value.
        mass: f64,
    },
    /// Inertia tensor not positive definite.
    #[error("{at}: link '{link}': <inertia> is not positive definite (principal moments {moments:?} kg m^2)")]
    InertiaNotPositiveDefinite {
        /// Where.
        at: Location,
        /// The link.
        link: String,
        /// Eigenvalues of the tensor.
        moments: [f64; 3],
    },
    /// A number that is NaN or infinite, or otherwise out of range.
    #[error("{at}: {element} '{name}': {field} {problem}")]
    BadValue {
        /// Where.
        at: Location,
        /// `link` or `joint`.
        element: &'static str,
        /// Element name.
        name: String,
        /// Field, e.g. `<axis xyz>`.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A joint type we cannot model on the chain.
    #[error("{at}: joint '{joint}' has type {kind}, which brace does not support on the base-to-tip chain (revolute, continuous, prismatic and fixed are supported)")]
    UnsupportedJoint {
        /// Where.
        at: Location,
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// Base or tip frame name unknown.
    #[error("{file}: no link named '{name}' (requested as {role} frame); links are: {available}")]
    UnknownFrame {
        /// The file.
        file: PathBuf,
        /// Requested name.
        name: String,
        /// `base` or `tip`.
        role: &'static str,
        /// Comma-separated link names.
        available: String,
    },
    /// The tip is not below the base.
    #[error("{file}: tip frame '{tip}' is not below base frame '{base}' in the kinematic tree")]
    TipNotBelowBase {
        /// The file.
        file: PathBuf,
        /// Base.
        base: String,
        /// Tip.
        tip: String,
    },
}

/// A wrong argument to an algorithm: sizes, unknown names, non-finite numbers.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ModelError {
    /// A vector or matrix has the wrong length.
    #[error("{what} has length {actual}, expected {expected}")]
    WrongLength {
        /// Argument name, e.g. `q`.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// No frame of this name.
    #[error("no frame named '{name}'; frames are: {available}")]
    UnknownFrame {
        /// The name.
        name: String,
        /// Comma-separated frame names.
        available: String,
    },
    /// A NaN or infinite entry.
    #[error("{what}[{index}] is {value}, not a finite number")]
    NonFinite {
        /// Argument name.
        what: &'static str,
        /// Entry index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A number past a limit of [`crate::limits`] (e.g. a plant advance of too many steps).
    #[error("{what} is {value:e}; at most {limit:e}")]
    TooLarge {
        /// What.
        what: &'static str,
        /// The value.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// A matrix that must be positive definite is not.
    #[error("{what} is not positive definite")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
}
