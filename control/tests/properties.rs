//! Property-based tests (proptest) over random states within the joint limits.

mod common;

use brace_control::*;
use nalgebra::{DVector, Vector3};
use proptest::prelude::*;

/// Maps fractions in [0, 1] onto each joint's range (continuous joints onto +-pi).
fn within_limits(model: &Model, fractions: &[f64]) -> Vec<f64> {
    model
        .joints
        .iter()
        .zip(fractions)
        .map(|(j, f)| {
            let lo = j.limits.lower.max(-std::f64::consts::PI);
            let hi = j.limits.upper.min(std::f64::consts::PI);
            lo + f * (hi - lo)
        })
        .collect()
}

fn state_strategy(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    (prop::collection::vec(0.0..=1.0f64, n), prop::collection::vec(-2.0..2.0f64, n), prop::collection::vec(-2.0..2.0f64, n))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn sawyer_dynamics_identities_hold((f, qd, qdd) in state_strategy(7)) {
        let model = common::sawyer();
        let q = within_limits(&model, &f);
        let mut data = Data::new(&model);
        let m = crba(&model, &mut data, &q).unwrap().clone();
        prop_assert!(m.clone().cholesky().is_some(), "M not positive definite at {q:?}");
        prop_assert!((&m - m.transpose()).amax() == 0.0);
        let c = coriolis(&model, &mut data, &q, &qd).unwrap().clone();
        let g = gravity_torque(&model, &mut data, &q).unwrap().clone();
        let tau = rnea(&model, &mut data, &q, &qd, &qdd).unwrap().clone();
        let expected = &m * DVector::from_column_slice(&qdd) + c + g;
        prop_assert!((tau - &expected).amax() < 1e-12 * expected.amax().max(1.0));
        // Kinetic energy is positive: qd^T M qd > 0 for qd != 0.
        let v = DVector::from_column_slice(&qd);
        prop_assert!(v.norm() < 1e-9 || v.dot(&(&m * &v)) > 0.0);
    }

    #[test]
    fn blasting_arm_gradient_matches_finite_differences((f, _qd, _qdd) in state_strategy(9)) {
        let model = common::arm6_ball();
        let q = within_limits(&model, &f);
        let frame6 = model.frame_id("frame6").unwrap();
        let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Frame(frame6), Vector3::new(0.0, 0.0, 30.0));
        let mut data = Data::new(&model);
        torque_cost_gradient(&model, &mut data, &q, &nu, &TorqueWeight::Identity).unwrap();
        let grad = data.torque_cost_gradient.clone();
        let h = 1e-6;
        for k in 0..model.nv() {
            let mut qp = q.clone();
            qp[k] += h;
            let mut qm = q.clone();
            qm[k] -= h;
            let fd = (torque_cost(&model, &mut data, &qp, &nu, &TorqueWeight::Identity).unwrap()
                - torque_cost(&model, &mut data, &qm, &nu, &TorqueWeight::Identity).unwrap())
                / (2.0 * h);
            prop_assert!((fd - grad[k]).abs() < 1e-5, "dh/dq_{} = {} vs FD {}", k, grad[k], fd);
        }
    }

    #[test]
    fn jacobian_maps_joint_velocity_to_frame_velocity((f, qd, _qdd) in state_strategy(7)) {
        let model = common::sawyer();
        let q = within_limits(&model, &f);
        let mut data = Data::new(&model);
        forward_velocities(&model, &mut data, &q, &qd).unwrap();
        let twist = frame_velocity(&model, &data, model.tip, &Vector3::zeros());
        let jac = frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()).clone();
        prop_assert!((jac * DVector::from_column_slice(&qd) - twist).amax() < 1e-12);
    }
}
