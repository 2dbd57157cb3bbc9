//! Inverse kinematics by damped least squares, for start configurations given as poses.
//! Not a real-time path (it allocates).

use crate::data::Data;
use crate::kinematics::{forward_kinematics, frame_jacobian, frame_pose};
use crate::model::{FrameId, Model};
use crate::trajectory::orientation_error;
use nalgebra::{DVector, Matrix3, Matrix6, Vector3, Vector6};

/// Why IK failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No solution within the iteration budget (e.g. unreachable pose).
    #[error(
        "inverse kinematics did not converge: pose error {position_error:.3e} m, {orientation_error:.3e} rad after {iterations} iterations"
    )]
    NoConvergence {
        /// Remaining position error (m).
        position_error: f64,
        /// Remaining orientation error (rad).
        orientation_error: f64,
        /// Iterations used.
        iterations: usize,
    },
    /// Bad argument.
    #[error(transparent)]
    Model(#[from] crate::ModelError),
}

/// Joint positions that put `frame` at `position` with `rotation`, starting from `seed` and staying
/// inside the joint limits (clamped 1e-6 rad inside). Converges to 1e-10.
pub fn inverse_kinematics(
    model: &Model,
    frame: FrameId,
    position: &Vector3<f64>,
    rotation: &Matrix3<f64>,
    seed: &[f64],
) -> Result<Vec<f64>, IkError> {
    model.check_vector("seed", seed)?;
    let mut data = Data::new(model);
    let mut q = DVector::from_column_slice(seed);
    // 1e-6 inside each limit; a joint narrower than that (refused by the URDF loader, but a
    // hand-built model may have one) is held at the middle of its range.
    let clamp = |q: &mut DVector<f64>| {
        for (i, j) in model.joints.iter().enumerate() {
            q[i] = j.limits.clamp_inside(q[i], 1e-6);
        }
    };
    clamp(&mut q);
    let mut last = (f64::INFINITY, f64::INFINITY);
    for iteration in 0..2000 {
        crate::limits::work::charge(1);
        forward_kinematics(model, &mut data, q.as_slice())?;
        let pose = frame_pose(model, &data, frame);
        let dp = position - pose.translation;
        let dr = orientation_error(rotation, &pose.rotation);
        last = (dp.norm(), dr.norm());
        if last.0 < 1e-10 && last.1 < 1e-10 {
            return Ok(q.as_slice().to_vec());
        }
        let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
        let j = frame_jacobian(model, &mut data, frame, &Vector3::zeros()).clone();
        let gram = &j * j.transpose() + Matrix6::identity() * 1e-6;
        let Some(chol) = gram.cholesky() else { break };
        let mut step = j.transpose() * chol.solve(&e);
        let norm = step.amax();
        if norm > 0.2 {
            step *= 0.2 / norm;
        }
        q += step;
        clamp(&mut q);
        let _ = iteration;
    }
    Err(IkError::NoConvergence { position_error: last.0, orientation_error: last.1, iterations: 2000 })
}
