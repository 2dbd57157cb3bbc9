//! Composite rigid body algorithm for the joint-space inertia matrix (Featherstone, RBDA, Sec. 6.2),
//! in base coordinates.

use crate::data::Data;
use crate::error::ModelError;
use crate::kinematics::forward_kinematics;
use crate::model::{JointKind, Model};
use crate::spatial::Motion;
use nalgebra::DMatrix;

/// Joint-space inertia `M(q)` (eq. 8), full symmetric n x n, stored in `data.mass_matrix`.
///
/// Everything is expressed about the base origin in base axes: body inertias `oY_i`, composite
/// inertias `oYc_i = oY_i + sum of the children's oYc` (plain sums, no transforms, since all share
/// one frame), joint motion axes `oS_j`, and then `M_ij = oS_j . (oYc_i oS_i)` for every `j` that
/// moves body `i` (Featherstone's CRBA with all quantities in one frame, as Pinocchio does).
/// Each joint's armature (reflected rotor inertia) is added to its diagonal entry. Rows and
/// columns of virtual joints are zero. Runs [`forward_kinematics`] (cached per q).
///
/// ```
/// use brace_control::{Data, Model, crba};
/// let model = Model::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap();
/// let mut data = Data::new(&model);
/// let m = crba(&model, &mut data, &[0.0; 7]).unwrap();
/// assert!(m.clone().cholesky().is_some());
/// approx::assert_relative_eq!(m[(1, 3)], m[(3, 1)], epsilon = 1e-15);
/// ```
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>, ModelError> {
    forward_kinematics(model, data, q)?;
    let n = model.nv();
    // Body inertias in base coordinates, then composites leaf to root.
    for i in 0..n {
        data.composite_inertia[i] = data.base_from_body[i].act_body_inertia(&model.body_inertias[i]);
    }
    for i in (0..n).rev() {
        if let Some(p) = model.joints[i].parent {
            // p < i (parents come first), so the split gives both without a copy.
            let (head, tail) = data.composite_inertia.split_at_mut(i);
            head[p].add_assign(&tail[0]);
        }
    }
    // Joint motion axes at the base origin: revolute (z, o x z), prismatic (0, z).
    for i in 0..n {
        let z = data.world_axes[i];
        data.body_velocity[i] = match model.joints[i].kind {
            JointKind::Revolute => Motion { angular: z, linear: data.base_from_body[i].translation.cross(&z) },
            JointKind::Prismatic => Motion { angular: nalgebra::Vector3::zeros(), linear: z },
        };
    }
    let mass = data.mass_matrix.as_mut_slice(); // column-major, n x n
    for i in 0..n {
        let axis_i = data.body_velocity[i];
        let force = data.composite_inertia[i].mul_motion(&axis_i);
        let armature = model.joints[i].armature;
        mass[i + i * n] = if armature != 0.0 { force.dot(&axis_i) + armature } else { force.dot(&axis_i) };
        let mut j = i;
        while let Some(p) = model.joints[j].parent {
            j = p;
            let m = force.dot(&data.body_velocity[j]);
            mass[i + j * n] = m;
            mass[j + i * n] = m;
        }
    }
    Ok(&data.mass_matrix)
}
