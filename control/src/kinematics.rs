//! Forward kinematics, geometric Jacobians, `Jdot qd` and `dJ/dq` (Woolfrey et al., eqs. 1-3, 9, 30).
//!
//! The model is a serial chain, so joint `j` moves body `b` exactly when `j <= b`.
//! All Jacobians are geometric, rows `[linear; angular]`, in base-frame axes, taken at a point fixed
//! on a frame (the frame origin plus an offset in frame coordinates). For a revolute joint `j` with
//! base-frame axis `z_j` through the point `o_j`, and a prismatic joint:
//!
//! ```text
//! J_j = [ z_j x (p - o_j) ; z_j ]        J_j = [ z_j ; 0 ]
//! ```

use crate::data::Data;
use crate::error::ModelError;
use crate::model::{FrameId, JointKind, Model};
use crate::spatial::Transform;
use nalgebra::{Matrix3, Vector3, Vector6};

/// Joint placement `parent_from_body` for one joint at position `q` (rad or m).
#[inline]
pub(crate) fn joint_transform(model: &Model, i: usize, q: f64) -> Transform {
    let joint = &model.joints[i];
    if joint.kind == JointKind::Revolute && joint.axis.x == 0.0 && joint.axis.y == 0.0 && joint.axis.z == 1.0 {
        // The common case (every joint of our arms): R_placement Rz(q) mixes two columns.
        let (s, c) = q.sin_cos();
        let r = &joint.placement.rotation;
        let (c0, c1) = (r.column(0), r.column(1));
        let mut rotation = *r;
        rotation.set_column(0, &(c0 * c + c1 * s));
        rotation.set_column(1, &(c1 * c - c0 * s));
        return Transform { rotation, translation: joint.placement.translation };
    }
    let motion = match joint.kind {
        JointKind::Revolute => Transform { rotation: Transform::rotation_about(&joint.axis, q), translation: Vector3::zeros() },
        JointKind::Prismatic => Transform { rotation: Matrix3::identity(), translation: joint.axis.into_inner() * q },
    };
    joint.placement.compose(&motion)
}

/// Fills `data.parent_from_body` only (what RNEA and CRBA need); skipped when `q` is bitwise the
/// q of the cached placements.
pub(crate) fn update_joint_placements(model: &Model, data: &mut Data, q: &[f64]) {
    let same = data.placements_valid && data.placement_q.iter().zip(q).all(|(a, b)| a.to_bits() == b.to_bits());
    if same {
        return;
    }
    for (i, &qi) in q.iter().enumerate() {
        data.parent_from_body[i] = joint_transform(model, i, qi);
        data.placement_q[i] = qi;
    }
    data.placements_valid = true;
    data.poses_valid = false;
}

/// Forward kinematics (eq. 1): poses of every body and the base-frame joint axes.
///
/// Fills `data.parent_from_body`, `data.base_from_body` and `data.world_axes`. Frame poses then come
/// from [`frame_pose`].
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), ModelError> {
    model.check_vector("q", q)?;
    update_joint_placements(model, data, q);
    if data.poses_valid {
        return Ok(());
    }
    for i in 0..model.nv() {
        let pose = match model.joints[i].parent {
            Some(p) => data.base_from_body[p].compose(&data.parent_from_body[i]),
            None => data.parent_from_body[i],
        };
        data.base_from_body[i] = pose;
        let axis = model.joints[i].axis;
        data.world_axes[i] = if axis.x == 0.0 && axis.y == 0.0 && axis.z == 1.0 {
            pose.rotation.column(2).into_owned()
        } else {
            pose.rotation * axis.into_inner()
        };
    }
    data.poses_valid = true;
    Ok(())
}

/// Forward kinematics plus body velocities in base coordinates (eq. 2).
///
/// Fills what [`forward_kinematics`] fills and `data.world_angular_velocity`,
/// `data.world_origin_velocity`, needed by [`frame_jdot_qd`] and [`frame_velocity`].
pub fn forward_velocities(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<(), ModelError> {
    forward_kinematics(model, data, q)?;
    model.check_vector("qd", qd)?;
    for i in 0..model.nv() {
        let z = data.world_axes[i];
        let (mut omega, mut origin_velocity) = match model.joints[i].parent {
            Some(p) => {
                let lever = data.base_from_body[i].translation - data.base_from_body[p].translation;
                let wp = data.world_angular_velocity[p];
                (wp, data.world_origin_velocity[p] + wp.cross(&lever))
            }
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        match model.joints[i].kind {
            JointKind::Revolute => omega += z * qd[i],
            JointKind::Prismatic => origin_velocity += z * qd[i],
        }
        data.world_angular_velocity[i] = omega;
        data.world_origin_velocity[i] = origin_velocity;
        data.joint_velocity[i] = qd[i];
    }
    Ok(())
}

/// `base_from_frame` after [`forward_kinematics`].
#[inline]
pub fn frame_pose(model: &Model, data: &Data, frame: FrameId) -> Transform {
    let f = model.frame(frame);
    match f.body {
        Some(b) => data.base_from_body[b].compose(&f.placement),
        None => f.placement,
    }
}

/// Rotation `R_0^i` of a frame in the base frame (eq. 12), after [`forward_kinematics`].
#[inline]
pub fn frame_rotation(model: &Model, data: &Data, frame: FrameId) -> Matrix3<f64> {
    frame_pose(model, data, frame).rotation
}

/// Number of joints that move the frame (joints `0..count`).
#[inline]
pub(crate) fn supporting_joints(model: &Model, frame: FrameId) -> usize {
    model.frame(frame).body.map_or(0, |b| b + 1)
}

/// The point `frame origin + offset` (offset in frame coordinates), in base coordinates.
#[inline]
pub fn frame_point(model: &Model, data: &Data, frame: FrameId, offset: &Vector3<f64>) -> Vector3<f64> {
    frame_pose(model, data, frame).transform_point(offset)
}

/// Geometric Jacobian of a point fixed on `frame` (eq. 2): `[p_dot; omega] = J qd`.
///
/// `offset` is the point in frame coordinates (zero for the origin). Needs
/// [`forward_kinematics`]; the result is stored in `data.jacobian` (6 x n) and returned.
///
/// ```
/// use brace_control::{Data, Model, forward_kinematics, frame_jacobian};
/// let model = Model::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/arm6.urdf"), "base_link", "frame6").unwrap();
/// let mut data = Data::new(&model);
/// forward_kinematics(&model, &mut data, &[0.0; 6]).unwrap();
/// let j = frame_jacobian(&model, &mut data, model.tip, &nalgebra::Vector3::zeros());
/// // Joint 1 turns about the base z axis: its angular column is (0, 0, 1).
/// approx::assert_relative_eq!(j[(5, 0)], 1.0, epsilon = 1e-12);
/// ```
pub fn frame_jacobian<'d>(model: &Model, data: &'d mut Data, frame: FrameId, offset: &Vector3<f64>) -> &'d nalgebra::Matrix6xX<f64> {
    let p = frame_point(model, data, frame, offset);
    let count = supporting_joints(model, frame);
    data.jacobian.fill(0.0);
    for j in 0..count {
        let z = data.world_axes[j];
        let (linear, angular) = match model.joints[j].kind {
            JointKind::Revolute => (z.cross(&(p - data.base_from_body[j].translation)), z),
            JointKind::Prismatic => (z, Vector3::zeros()),
        };
        let mut column = data.jacobian.column_mut(j);
        column.fixed_rows_mut::<3>(0).copy_from(&linear);
        column.fixed_rows_mut::<3>(3).copy_from(&angular);
    }
    &data.jacobian
}

/// Velocity `[p_dot; omega]` of a point fixed on `frame`, after [`forward_velocities`].
pub fn frame_velocity(model: &Model, data: &Data, frame: FrameId, offset: &Vector3<f64>) -> Vector6<f64> {
    let f = model.frame(frame);
    let Some(b) = f.body else { return Vector6::zeros() };
    let p = frame_point(model, data, frame, offset);
    let omega = data.world_angular_velocity[b];
    let velocity = data.world_origin_velocity[b] + omega.cross(&(p - data.base_from_body[b].translation));
    Vector6::new(velocity.x, velocity.y, velocity.z, omega.x, omega.y, omega.z)
}

/// `Jdot(q, qd) qd` of a point fixed on `frame` (eq. 3): the classical acceleration
/// `[p_ddot; omega_dot]` of the point when `qdd = 0`.
///
/// The sum of the columns of [`frame_jacobian_time_derivative`] weighted by `qd`, without forming
/// the matrix. Needs [`forward_velocities`]; stored in `data.jdot_qd` and returned.
pub fn frame_jdot_qd(model: &Model, data: &mut Data, frame: FrameId, offset: &Vector3<f64>) -> Vector6<f64> {
    let count = supporting_joints(model, frame);
    let p = frame_point(model, data, frame, offset);
    let p_dot = frame_velocity(model, data, frame, offset).fixed_rows::<3>(0).into_owned();
    let mut linear = Vector3::zeros();
    let mut angular = Vector3::zeros();
    for j in 0..count {
        let (column_linear, column_angular) = jacobian_column_rate(model, data, j, &p, &p_dot);
        let qd = data.joint_velocity[j];
        linear += column_linear * qd;
        angular += column_angular * qd;
    }
    data.jdot_qd = Vector6::new(linear.x, linear.y, linear.z, angular.x, angular.y, angular.z);
    data.jdot_qd
}

/// Column `j` of `Jdot` at the point `p` moving with `p_dot` (base coordinates):
/// `[z_j' x (p - o_j) + z_j x (p' - o_j'); z_j']` for a revolute joint, `[z_j'; 0]` for a prismatic
/// one, with `z_j' = omega_j x z_j`. Needs [`forward_velocities`].
#[inline]
fn jacobian_column_rate(model: &Model, data: &Data, j: usize, p: &Vector3<f64>, p_dot: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let z = data.world_axes[j];
    let z_dot = data.world_angular_velocity[j].cross(&z);
    match model.joints[j].kind {
        JointKind::Revolute => {
            let o = data.base_from_body[j].translation;
            (z_dot.cross(&(p - o)) + z.cross(&(p_dot - data.world_origin_velocity[j])), z_dot)
        }
        JointKind::Prismatic => (z_dot, Vector3::zeros()),
    }
}

/// Time derivative `Jdot(q, qd)` of the Jacobian of a point fixed on `frame`, column by column:
/// `d/dt [z_j x (p - o_j); z_j] = [z_j' x (p - o_j) + z_j x (p' - o_j'); z_j']` with
/// `z_j' = omega_j x z_j`. Needs [`forward_velocities`]; written into `out` (6 x n).
pub fn frame_jacobian_time_derivative(
    model: &Model,
    data: &Data,
    frame: FrameId,
    offset: &Vector3<f64>,
    out: &mut nalgebra::Matrix6xX<f64>,
) {
    let count = supporting_joints(model, frame);
    let p = frame_point(model, data, frame, offset);
    let p_dot = frame_velocity(model, data, frame, offset).fixed_rows::<3>(0).into_owned();
    out.fill(0.0);
    for j in 0..count {
        let (linear, angular) = jacobian_column_rate(model, data, j, &p, &p_dot);
        let mut column = out.column_mut(j);
        column.fixed_rows_mut::<3>(0).copy_from(&linear);
        column.fixed_rows_mut::<3>(3).copy_from(&angular);
    }
}

/// Analytic partial derivatives `dJ/dq_k`, k = 0..n, of the Jacobian of a point on `frame`
/// (needed by eq. 30).
///
/// For columns `j` and `k` both moving the point (`j, k <= b`): if `k <= j` and joint `k` is
/// revolute, the whole column turns with it, `dJ_j/dq_k = z_k x J_j` (both rows); if `k > j`, only
/// the point moves, `d(z_j x (p - o_j))/dq_k = z_j x J_k,lin` for revolute `j`. Other entries are 0.
/// Needs [`forward_kinematics`]; fills `data.jacobian` and `data.jacobian_derivatives`.
pub fn frame_jacobian_derivatives(model: &Model, data: &mut Data, frame: FrameId, offset: &Vector3<f64>) {
    frame_jacobian(model, data, frame, offset);
    let count = supporting_joints(model, frame);
    for k in 0..model.nv() {
        let dj = &mut data.jacobian_derivatives[k];
        dj.fill(0.0);
        if k >= count {
            continue;
        }
        let zk = data.world_axes[k];
        let jk_linear: Vector3<f64> = data.jacobian.fixed_view::<3, 1>(0, k).into_owned();
        for j in 0..count {
            let jj_linear: Vector3<f64> = data.jacobian.fixed_view::<3, 1>(0, j).into_owned();
            let jj_angular: Vector3<f64> = data.jacobian.fixed_view::<3, 1>(3, j).into_owned();
            let (linear, angular) = if k <= j {
                match model.joints[k].kind {
                    JointKind::Revolute => (zk.cross(&jj_linear), zk.cross(&jj_angular)),
                    JointKind::Prismatic => continue,
                }
            } else {
                match model.joints[j].kind {
                    JointKind::Revolute => (data.world_axes[j].cross(&jk_linear), Vector3::zeros()),
                    JointKind::Prismatic => continue,
                }
            };
            let mut column = dj.column_mut(j);
            column.fixed_rows_mut::<3>(0).copy_from(&linear);
            column.fixed_rows_mut::<3>(3).copy_from(&angular);
        }
    }
}
