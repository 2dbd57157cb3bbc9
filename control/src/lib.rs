//! # brace-control
//!
//! Robot model from URDF, kinematics, dynamics and the linear algebra of the torque-minimising
//! redundancy controller of J. Woolfrey, W. Lu, D. Liu, "A Control Method for Joint Torque
//! Minimization of Redundant Manipulators Handling Large External Forces". Equation numbers in
//! the docs refer to that paper.
//!
//! The layout follows Pinocchio: an immutable [`Model`] built once from URDF, a reusable
//! [`Data`] workspace sized once, and algorithms as plain functions `algorithm(&model, &mut data,
//! ...)` whose results land in `data`. After `Data::new` nothing allocates.
//!
//! ```
//! use brace_control::{Data, Model, crba, forward_kinematics, frame_jacobian, frame_pose};
//! let model = Model::from_urdf_file(
//!     concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap();
//! let mut data = Data::new(&model);
//! let q = [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161];
//! forward_kinematics(&model, &mut data, &q).unwrap();
//! let hand = frame_pose(&model, &data, model.tip);
//! approx::assert_relative_eq!(hand.translation.z, 0.21575405354517307, epsilon = 1e-12);
//! ```

#![warn(missing_docs)]

pub mod actuators;
pub mod controllers;
mod data;
mod dynamics;
mod error;
pub mod ik;
mod kinematics;
pub mod limits;
pub mod linalg;
mod model;
pub mod observer;
pub mod payload;
pub mod plant;
pub mod runtime;
pub mod saturation;
pub mod scenario;
pub mod simulation;
pub mod spatial;
pub mod timeseries;
pub mod torque_rate;
pub mod trajectory;
mod urdf;
mod urdf_tree;
pub mod weighting;
mod wrench;

pub use data::Data;
pub use dynamics::{coriolis, crba, gravity_torque, rnea, rnea_with_wrench};
pub use error::{Location, ModelError, UrdfError};
pub use kinematics::{
    forward_kinematics, forward_velocities, frame_jacobian, frame_jacobian_derivatives, frame_jacobian_time_derivative, frame_jdot_qd,
    frame_point, frame_pose, frame_rotation, frame_velocity,
};
pub use model::{Frame, FrameId, Joint, JointKind, JointLimits, Model, STANDARD_GRAVITY, VIRTUAL_PREFIX};
pub use urdf_tree::urdf_root_and_leaves;
pub use wrench::{external_torque, torque_cost, torque_cost_gradient, ExternalWrench, TorqueWeight, WrenchAxes};
