//! Null-space saturation: bounds met exactly, the task kept where the bounds allow (checked
//! against the one-parameter family of torques that keep it), the orientation giving way first.

use brace_control::saturation::NullSpaceSaturation;
use brace_control::{crba, forward_kinematics, frame_jacobian, Data, Model};
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};

fn sawyer() -> Model {
    Model::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap()
}

/// J and M (with 1 kg m^2 of armature on the diagonal) at `q`.
fn terms(model: &Model, q: &[f64]) -> (Matrix6xX<f64>, DMatrix<f64>) {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    let jacobian = frame_jacobian(model, &mut data, model.tip, &Vector3::zeros()).clone();
    crba(model, &mut data, q).unwrap();
    let mut mass = data.mass_matrix.clone();
    for i in 0..model.nv() {
        mass[(i, i)] += 1.0;
    }
    (jacobian, mass)
}

/// A unit vector spanning the null space of the 6 x 7 Jacobian (its smallest right singular vector).
fn null_direction(jacobian: &Matrix6xX<f64>) -> DVector<f64> {
    let j = DMatrix::from_iterator(6, jacobian.ncols(), jacobian.iter().copied());
    let eigen = (j.transpose() * &j).symmetric_eigen();
    let k = eigen.eigenvalues.imin();
    eigen.eigenvectors.column(k).into_owned()
}

const Q: [f64; 7] = [0.3, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0];
const TAU: [f64; 7] = [12.0, -35.0, 8.0, 20.0, 11.5, 3.0, -2.0];
const QDD: [f64; 7] = [0.5, -0.2, 0.1, 0.3, -1.0, 0.4, 0.2];

#[test]
fn within_the_bounds_nothing_changes() {
    let model = sawyer();
    let (jacobian, mass) = terms(&model, &Q);
    let (mut tau, mut qdd) = (TAU, QDD);
    let report = NullSpaceSaturation::new(7).apply(&jacobian, &mass, &[-80.0; 7], &[80.0; 7], &mut tau, &mut qdd);
    assert_eq!(report.saturated, 0);
    assert_eq!((tau, qdd), (TAU, QDD));
}

#[test]
fn one_joint_over_its_bound_is_held_on_it_and_the_task_is_kept() {
    let model = sawyer();
    let (jacobian, mass) = terms(&model, &Q);
    // right_j4 asks 11.5 N m of its 9.
    let upper = [80.0, 80.0, 40.0, 40.0, 9.0, 9.0, 9.0];
    let lower = upper.map(|u| -u);
    let (mut tau, mut qdd) = (TAU, QDD);
    let report = NullSpaceSaturation::new(7).apply(&jacobian, &mass, &lower, &upper, &mut tau, &mut qdd);
    assert_eq!(tau[4], 9.0, "held exactly on its bound");
    for i in 0..7 {
        assert!(tau[i] <= upper[i] && tau[i] >= lower[i], "joint {i}: {}", tau[i]);
    }
    // The change of acceleration is in the null space of J, and the torque moved by M dq.
    let dq = DVector::from_iterator(7, (0..7).map(|i| qdd[i] - QDD[i]));
    let dtau = DVector::from_iterator(7, (0..7).map(|i| tau[i] - TAU[i]));
    assert!((&jacobian * &dq).norm() < 1e-12 * dq.norm().max(1.0), "J dq = {}", (&jacobian * &dq).norm());
    assert!((&mass * &dq - &dtau).norm() < 1e-11, "tau - tau* = M dq");
    assert!(report.shortfall.norm() < 1e-12);
    // It is the one torque of the family tau* + s M z (J z = 0) with tau_4 = 9.
    let z = null_direction(&jacobian);
    let mz = &mass * &z;
    let s = (9.0 - TAU[4]) / mz[4];
    for i in 0..7 {
        approx::assert_relative_eq!(tau[i], TAU[i] + s * mz[i], epsilon = 1e-10);
    }
}

#[test]
fn when_too_few_joints_are_free_the_orientation_gives_way_before_the_position() {
    let model = sawyer();
    let (jacobian, mass) = terms(&model, &Q);
    // Three joints over tight bounds: four are left for six task directions.
    let upper = [80.0, 80.0, 40.0, 40.0, 2.0, 1.0, 1.0];
    let lower = upper.map(|u| -u);
    let (mut tau, mut qdd) = (TAU, QDD);
    let report = NullSpaceSaturation::new(7).apply(&jacobian, &mass, &lower, &upper, &mut tau, &mut qdd);
    assert!(report.saturated >= 3);
    for i in 0..7 {
        assert!(tau[i] <= upper[i] && tau[i] >= lower[i], "joint {i}: {}", tau[i]);
    }
    let linear = report.shortfall.fixed_rows::<3>(0).norm();
    let angular = report.shortfall.fixed_rows::<3>(3).norm();
    assert!(angular > 1e-3, "the orientation gives way: {angular}");
    assert!(linear < 1e-9 * angular, "the position is kept: {linear} vs {angular}");
    // The shortfall is what the change does to the task acceleration.
    let dq = DVector::from_iterator(7, (0..7).map(|i| qdd[i] - QDD[i]));
    approx::assert_relative_eq!((&jacobian * &dq).norm(), report.shortfall.norm(), epsilon = 1e-12);
}

#[test]
fn every_joint_bounded_to_a_point_gives_exactly_those_torques() {
    let model = sawyer();
    let (jacobian, mass) = terms(&model, &Q);
    let bound = [1.0, -2.0, 0.5, 0.25, -0.125, 0.0, 0.75];
    let (mut tau, mut qdd) = (TAU, QDD);
    let report = NullSpaceSaturation::new(7).apply(&jacobian, &mass, &bound, &bound, &mut tau, &mut qdd);
    assert_eq!(report.saturated, 7);
    assert_eq!(tau, bound);
    assert!(qdd.iter().all(|v| v.is_finite()));
}

#[test]
fn unbounded_joints_are_never_held() {
    let model = sawyer();
    let (jacobian, mass) = terms(&model, &Q);
    let mut upper = [f64::INFINITY; 7];
    upper[4] = 9.0;
    let lower = upper.map(|u| -u);
    let (mut tau, mut qdd) = (TAU, QDD);
    let mut sns = NullSpaceSaturation::new(7);
    let report = sns.apply(&jacobian, &mass, &lower, &upper, &mut tau, &mut qdd);
    assert_eq!(report.saturated, 1);
    assert!(sns.held(4) && (0..7).filter(|&i| i != 4).all(|i| !sns.held(i)));
    assert_eq!(tau[4], 9.0);
}

#[test]
fn a_plain_clamp_costs_the_task_j_m_inverse_of_the_change() {
    // What the MKE methods' clamp gives up: J M^-1 (u - tau*), against nalgebra's own solve; zero
    // for no change; and a change the null saturation would make (torque M z, z in the null space
    // of J) costs nothing.
    let model = sawyer();
    let (jacobian, mass) = terms(&model, &Q);
    let mut sns = NullSpaceSaturation::new(7);
    let change = [0.0, 0.0, 0.0, 0.0, -2.5, 0.0, 0.75];
    let ours = sns.clamp_shortfall(&jacobian, &mass, &change);
    let theirs = &jacobian * mass.clone().cholesky().unwrap().solve(&DVector::from_column_slice(&change));
    assert!((ours - theirs).norm() < 1e-12 * theirs.norm() && theirs.norm() > 0.1, "{ours} vs {theirs}");
    assert_eq!(sns.clamp_shortfall(&jacobian, &mass, &[0.0; 7]).norm(), 0.0);
    let along_null = &mass * null_direction(&jacobian);
    assert!(sns.clamp_shortfall(&jacobian, &mass, along_null.as_slice()).norm() < 1e-12);
    // A matrix that is not positive definite gives NaN, not a silent zero.
    assert!(sns.clamp_shortfall(&jacobian, &(-mass), &change).iter().all(|x| x.is_nan()));
}
