//! The reusable workspace of every algorithm.
//!
//! `Data::new(&model)` sizes every buffer once; no algorithm allocates afterwards (a test with a
//! counting allocator checks this). Results live here: read them after the call that fills them.
//!
//! The joint placements and body poses depend on q alone; they are cached against the q they were
//! computed for (bitwise), so a control step that calls several algorithms at the same q computes
//! the joint transforms once.

use crate::model::Model;
use crate::spatial::{Force, Motion, SpatialInertia, Transform};
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3, Vector6};

/// Workspace and results for one [`Model`]. One `Data` per thread; the model is shared.
#[derive(Clone, Debug)]
pub struct Data {
    /// `parent_body_from_body` of each joint at the last q (dim n).
    pub parent_from_body: Vec<Transform>,
    /// `base_from_body` of each body at the last q (dim n).
    pub base_from_body: Vec<Transform>,
    /// Joint axes in base coordinates, `z_j` (dim n).
    pub world_axes: Vec<Vector3<f64>>,
    /// Body angular velocities in base coordinates (rad/s, dim n), from [`crate::forward_velocities`].
    pub world_angular_velocity: Vec<Vector3<f64>>,
    /// Velocities of the body origins in base coordinates (m/s, dim n).
    pub world_origin_velocity: Vec<Vector3<f64>>,
    /// RNEA body velocities in body coordinates (dim n).
    pub body_velocity: Vec<Motion>,
    /// RNEA body accelerations in body coordinates (dim n).
    pub body_acceleration: Vec<Motion>,
    /// RNEA body forces in body coordinates (dim n).
    pub body_force: Vec<Force>,
    /// CRBA composite inertias in body coordinates (dim n).
    pub composite_inertia: Vec<SpatialInertia>,
    /// Joint torques from [`crate::rnea`] (N m or N, dim n).
    pub tau: DVector<f64>,
    /// Joint-space inertia M(q) from [`crate::crba`] (n x n, symmetric).
    pub mass_matrix: DMatrix<f64>,
    /// Gravity torques g(q) from [`crate::gravity_torque`] (dim n).
    pub gravity: DVector<f64>,
    /// Coriolis and centrifugal torques c(q, qd) from [`crate::coriolis`] (dim n).
    pub coriolis: DVector<f64>,
    /// Geometric Jacobian from [`crate::frame_jacobian`]: rows [linear; angular], base axes (6 x n).
    pub jacobian: Matrix6xX<f64>,
    /// `dJ/dq_k` for k = 0..n from [`crate::frame_jacobian_derivatives`] (n matrices 6 x n).
    pub jacobian_derivatives: Vec<Matrix6xX<f64>>,
    /// Jdot(q, qd) qd from [`crate::frame_jdot_qd`]: [linear; angular] (6).
    pub jdot_qd: Vector6<f64>,
    /// tau_R = J^T R_i nu_i from [`crate::external_torque`] (eq. 11, dim n).
    pub external_torque: DVector<f64>,
    /// grad h(q) from [`crate::torque_cost_gradient`] (eqs. 29-30, dim n).
    pub torque_cost_gradient: DVector<f64>,
    /// qd given to the last [`crate::forward_velocities`] (dim n).
    pub joint_velocity: DVector<f64>,
    /// Scratch vector (dim n).
    pub(crate) scratch: DVector<f64>,
    /// The q that `parent_from_body` was computed for (dim n); see `placements_valid`.
    pub(crate) placement_q: DVector<f64>,
    /// Whether `parent_from_body` holds the placements for `placement_q`.
    pub(crate) placements_valid: bool,
    /// Whether `base_from_body` and `world_axes` hold the poses for `placement_q`.
    pub(crate) poses_valid: bool,
}

impl Data {
    /// Allocates every buffer the algorithms need for `model`.
    pub fn new(model: &Model) -> Data {
        let n = model.nv();
        Data {
            parent_from_body: vec![Transform::identity(); n],
            base_from_body: vec![Transform::identity(); n],
            world_axes: vec![Vector3::zeros(); n],
            world_angular_velocity: vec![Vector3::zeros(); n],
            world_origin_velocity: vec![Vector3::zeros(); n],
            body_velocity: vec![Motion::ZERO; n],
            body_acceleration: vec![Motion::ZERO; n],
            body_force: vec![Force::ZERO; n],
            composite_inertia: vec![SpatialInertia::ZERO; n],
            tau: DVector::zeros(n),
            mass_matrix: DMatrix::zeros(n, n),
            gravity: DVector::zeros(n),
            coriolis: DVector::zeros(n),
            jacobian: Matrix6xX::zeros(n),
            jacobian_derivatives: vec![Matrix6xX::zeros(n); n],
            jdot_qd: Vector6::zeros(),
            external_torque: DVector::zeros(n),
            torque_cost_gradient: DVector::zeros(n),
            joint_velocity: DVector::zeros(n),
            scratch: DVector::zeros(n),
            placement_q: DVector::zeros(n),
            placements_valid: false,
            poses_valid: false,
        }
    }
}
