//! Composite rigid body algorithm for the joint-space inertia matrix (Featherstone, RBDA, Table 6.2).

use super::rnea::motion_subspace;
use crate::data::Data;
use crate::error::ModelError;
use crate::kinematics::update_joint_placements;
use crate::model::Model;
use nalgebra::DMatrix;

/// Joint-space inertia `M(q)` (eq. 8), full symmetric n x n, stored in `data.mass_matrix`.
///
/// Backward pass: composite inertias `Ic_parent += X Ic_i`; then `F = Ic_i S_i`, carried to each
/// ancestor `j` to give `M_ij = S_j^T F`. Rows and columns of virtual joints are zero.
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
    model.check_vector("q", q)?;
    update_joint_placements(model, data, q);
    let n = model.nv();
    data.composite_inertia.copy_from_slice(&model.inertias);
    for i in (0..n).rev() {
        let s_i = motion_subspace(model, i);
        let mut force = data.composite_inertia[i].mul_motion(&s_i);
        data.mass_matrix[(i, i)] = force.dot(&s_i);
        let mut j = i;
        while let Some(p) = model.joints[j].parent {
            force = data.parent_from_body[j].act_force(&force);
            j = p;
            let m = force.dot(&motion_subspace(model, j));
            data.mass_matrix[(i, j)] = m;
            data.mass_matrix[(j, i)] = m;
        }
        if let Some(p) = model.joints[i].parent {
            let carried = data.parent_from_body[i].act_inertia(&data.composite_inertia[i]);
            data.composite_inertia[p] = data.composite_inertia[p].add(&carried);
        }
    }
    Ok(&data.mass_matrix)
}
