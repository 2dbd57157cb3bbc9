//! Recursive Newton-Euler inverse dynamics (Featherstone, RBDA, Table 5.1), in body coordinates.

use crate::data::Data;
use crate::error::ModelError;
use crate::kinematics::{forward_kinematics, frame_point, update_joint_placements};
use crate::model::{JointKind, Model};
use crate::spatial::{Force, Motion};
use crate::wrench::ExternalWrench;
use nalgebra::DVector;

/// Motion subspace `S_i` of joint `i` in its body coordinates.
#[inline]
pub(crate) fn motion_subspace(model: &Model, i: usize) -> Motion {
    let axis = model.joints[i].axis.into_inner();
    match model.joints[i].kind {
        JointKind::Revolute => Motion { angular: axis, linear: nalgebra::Vector3::zeros() },
        JointKind::Prismatic => Motion { angular: nalgebra::Vector3::zeros(), linear: axis },
    }
}

/// Which terms a pass includes.
#[derive(Clone, Copy)]
struct Terms<'a> {
    qd: Option<&'a [f64]>,
    qdd: Option<&'a [f64]>,
    gravity: bool,
}

/// Forward pass (velocities, accelerations, body forces) and backward pass (joint torques into
/// `out`). `data.parent_from_body` must be current; the wrench force (if any) is already in
/// `data.body_force` coordinates of its body via `extra`.
/// Which `Data` vector receives the torques.
#[derive(Clone, Copy)]
enum Target {
    Tau,
    Gravity,
    Coriolis,
}

fn passes(model: &Model, data: &mut Data, terms: Terms<'_>, extra: Option<(usize, Force)>, target: Target) {
    let n = model.nv();
    // Gravity enters as a fictitious upward acceleration of the base (RBDA Sec. 5.3).
    let base_acceleration =
        if terms.gravity { Motion { angular: nalgebra::Vector3::zeros(), linear: -model.gravity } } else { Motion::ZERO };
    for i in 0..n {
        let x = data.parent_from_body[i];
        let s = motion_subspace(model, i);
        let (v_parent, a_parent) = match model.joints[i].parent {
            Some(p) => (data.body_velocity[p], data.body_acceleration[p]),
            None => (Motion::ZERO, base_acceleration),
        };
        let qd_i = terms.qd.map_or(0.0, |qd| qd[i]);
        let qdd_i = terms.qdd.map_or(0.0, |qdd| qdd[i]);
        let v_joint = s.scale(qd_i);
        let v = x.inv_act_motion(&v_parent).add(&v_joint);
        let a = x.inv_act_motion(&a_parent).add(&s.scale(qdd_i)).add(&v.cross_motion(&v_joint));
        let inertia = &model.inertias[i];
        data.body_velocity[i] = v;
        data.body_acceleration[i] = a;
        data.body_force[i] = inertia.mul_motion(&a).add(&v.cross_force(&inertia.mul_motion(&v)));
    }
    if let Some((body, force)) = extra {
        data.body_force[body] = data.body_force[body].add(&force);
    }
    let out = match target {
        Target::Tau => &mut data.tau,
        Target::Gravity => &mut data.gravity,
        Target::Coriolis => &mut data.coriolis,
    };
    for i in (0..n).rev() {
        let f = data.body_force[i];
        // The actuator's rotor turns with the joint: its reflected inertia needs armature * qdd.
        let armature = model.joints[i].armature;
        let rotor = match terms.qdd {
            Some(qdd) if armature != 0.0 => Some(armature * qdd[i]),
            _ => None,
        };
        out[i] = match rotor {
            Some(r) => f.dot(&motion_subspace(model, i)) + r,
            None => f.dot(&motion_subspace(model, i)),
        };
        if let Some(p) = model.joints[i].parent {
            let fp = data.parent_from_body[i].act_force(&f);
            data.body_force[p] = data.body_force[p].add(&fp);
        }
    }
}

/// Inverse dynamics `tau = M(q) qdd + c(q, qd) + g(q)` (eq. 8 without `tau_R`), `M` with each
/// joint's armature on its diagonal ([`crate::crba`]).
///
/// Stored in `data.tau` and returned. Virtual joints get zero torque because their bodies are
/// massless. No damping, friction or external load.
///
/// ```
/// use brace_control::{Data, Model, rnea};
/// let model = Model::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/arm6.urdf"), "base_link", "frame6").unwrap();
/// let mut data = Data::new(&model);
/// let tau = rnea(&model, &mut data, &[0.0; 6], &[0.0; 6], &[0.0; 6]).unwrap();
/// // Joint 1 turns about the vertical: gravity needs no torque there.
/// approx::assert_relative_eq!(tau[0], 0.0, epsilon = 1e-12);
/// ```
pub fn rnea<'d>(model: &Model, data: &'d mut Data, q: &[f64], qd: &[f64], qdd: &[f64]) -> Result<&'d DVector<f64>, ModelError> {
    model.check_vector("q", q)?;
    model.check_vector("qd", qd)?;
    model.check_vector("qdd", qdd)?;
    update_joint_placements(model, data, q);
    passes(model, data, Terms { qd: Some(qd), qdd: Some(qdd), gravity: true }, None, Target::Tau);
    Ok(&data.tau)
}

/// Inverse dynamics with the robot exerting the wrench `nu` on its environment at a frame point:
/// `tau = M qdd + c + g + J^T R_i nu_i` (eqs. 8 and 11). Stored in `data.tau`.
///
/// Also runs [`forward_kinematics`] (the wrench is placed in base coordinates).
pub fn rnea_with_wrench<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    wrench: &ExternalWrench,
) -> Result<&'d DVector<f64>, ModelError> {
    forward_kinematics(model, data, q)?;
    model.check_vector("qd", qd)?;
    model.check_vector("qdd", qdd)?;
    let extra = model.frame(wrench.at).body.map(|b| {
        // The environment pushes back with -nu; RNEA subtracts external forces, so +nu enters
        // the body force, at the body origin, in body coordinates.
        let (force, moment) = wrench.in_base(model, data);
        let point = frame_point(model, data, wrench.at, &wrench.offset);
        let pose = data.base_from_body[b];
        let lever = point - pose.translation;
        let rt = pose.rotation.transpose();
        (b, Force { moment: rt * (moment + lever.cross(&force)), force: rt * force })
    });
    passes(model, data, Terms { qd: Some(qd), qdd: Some(qdd), gravity: true }, extra, Target::Tau);
    Ok(&data.tau)
}

/// Gravity torques `g(q) = rnea(q, 0, 0)`: the torques that hold the robot still.
/// Stored in `data.gravity` and returned.
pub fn gravity_torque<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DVector<f64>, ModelError> {
    model.check_vector("q", q)?;
    update_joint_placements(model, data, q);
    passes(model, data, Terms { qd: None, qdd: None, gravity: true }, None, Target::Gravity);
    Ok(&data.gravity)
}

/// Coriolis and centrifugal torques `c(q, qd) = rnea(q, qd, 0) - g(q)` (eq. 8), computed directly
/// with gravity off. Stored in `data.coriolis` and returned.
pub fn coriolis<'d>(model: &Model, data: &'d mut Data, q: &[f64], qd: &[f64]) -> Result<&'d DVector<f64>, ModelError> {
    model.check_vector("q", q)?;
    model.check_vector("qd", qd)?;
    update_joint_placements(model, data, q);
    passes(model, data, Terms { qd: Some(qd), qdd: None, gravity: false }, None, Target::Coriolis);
    Ok(&data.coriolis)
}
