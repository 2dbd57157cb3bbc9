//! Pseudoinverse (eq. 5), null-space projector (eq. 6) and damped least squares (eq. 7).

mod common;

use brace_control::linalg::*;
use brace_control::*;
use common::Rng;
use nalgebra::{DMatrix, Matrix6, Matrix6xX, Vector3};

fn sawyer_jacobian_and_mass(q: &[f64]) -> (Matrix6xX<f64>, DMatrix<f64>) {
    let model = common::sawyer();
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, q).unwrap();
    let j = frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros()).clone();
    let m = crba(&model, &mut data, q).unwrap().clone();
    (j, m)
}

#[test]
fn weighted_pseudoinverse_matches_its_definition_and_projects_to_null_space() {
    let model = common::sawyer();
    let mut rng = Rng(11);
    let mut factor = CholeskyFactor::new(7);
    let mut pinv = PseudoInverse::new(7);
    let mut projector = DMatrix::zeros(7, 7);
    for _ in 0..10 {
        let (q, _, _) = rng.state(&model);
        let (j, m) = sawyer_jacobian_and_mass(&q);
        factor.factor(&m, "M").unwrap();
        weighted_pseudoinverse(&j, Weighting::Factored(&factor), Damping::NONE, &mut pinv).unwrap();
        // Definition (5), with explicit inverses.
        let m_inv = m.clone().try_inverse().unwrap();
        let gram = &j * &m_inv * j.transpose();
        let expected = &m_inv * j.transpose() * gram.try_inverse().unwrap();
        assert!((&pinv.matrix - &expected).amax() < 1e-9 * expected.amax());
        // J J_W^+ = I, J N_W = 0, N_W^2 = N_W.
        assert!((&j * &pinv.matrix - Matrix6::identity()).amax() < 1e-10);
        null_space_projector(&pinv.matrix, &j, &mut projector);
        assert!((&j * &projector).amax() < 1e-10, "J N_W != 0");
        assert!((&projector * &projector - &projector).amax() < 1e-10, "N_W not idempotent");
        // Weighted null-space projector is W-orthogonal to the range of J_W^+: N_W^T W J_W^+ = 0.
        assert!((projector.transpose() * &m * &pinv.matrix).amax() < 1e-10);
        // M^-1 products through the factor.
        let mut b = DMatrix::from_fn(7, 2, |r, c| (r + 3 * c) as f64);
        let expected_b = &m_inv * &b;
        assert!(factor.solve_mut(&mut b));
        assert!((&b - expected_b).amax() < 1e-8);
    }
}

#[test]
fn unweighted_projector_is_symmetric() {
    let (j, _) = sawyer_jacobian_and_mass(&[0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0]);
    let mut pinv = PseudoInverse::new(7);
    weighted_pseudoinverse(&j, Weighting::Identity, Damping::NONE, &mut pinv).unwrap();
    let mut n = DMatrix::zeros(7, 7);
    null_space_projector(&pinv.matrix, &j, &mut n);
    assert!((&n - n.transpose()).amax() < 1e-12);
    let svd = j.clone().svd(false, false);
    assert!((svd.singular_values.min() - pinv.min_singular_value).abs() < 1e-9);
}

#[test]
fn damping_grows_as_the_jacobian_loses_rank() {
    let damping = Damping { threshold: 0.05, max: 0.01 };
    assert_eq!(damping.lambda(0.2), 0.0);
    assert!(damping.lambda(0.04) > 0.0);
    assert!(damping.lambda(0.01) > damping.lambda(0.04));
    assert_eq!(damping.lambda(0.0), 0.01);
    // A Jacobian whose last row is almost a copy of the first: one tiny singular value.
    let mut j = Matrix6xX::from_fn(7, |r, c| ((r * 7 + c) as f64 * 0.91).cos());
    let first = j.row(0).into_owned();
    j.row_mut(5).copy_from(&(first * (1.0 + 1e-9)));
    let mut pinv = PseudoInverse::new(7);
    assert!(weighted_pseudoinverse(&j, Weighting::Identity, damping, &mut pinv).is_ok());
    assert!(pinv.min_singular_value < 1e-6);
    assert!(pinv.damping > 0.0099);
    // Damping bounds the pseudoinverse: no huge joint motion for a near-singular task.
    assert!(pinv.matrix.amax() < 100.0, "damped pseudoinverse blew up: {}", pinv.matrix.amax());
    // Exactly singular without damping is an error, not a NaN.
    let first = j.row(0).into_owned();
    j.row_mut(5).copy_from(&first);
    let err = weighted_pseudoinverse(&j, Weighting::Identity, Damping::NONE, &mut pinv).unwrap_err();
    assert!(matches!(err, ModelError::NotPositiveDefinite { .. }));
}

#[test]
fn cholesky_factor_rejects_indefinite_matrices_and_recovers() {
    let mut factor = CholeskyFactor::new(3);
    let bad = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    assert!(matches!(factor.factor(&bad, "W"), Err(ModelError::NotPositiveDefinite { what: "W" })));
    assert!(!factor.is_factored());
    let mut b = nalgebra::DVector::from_element(3, 1.0);
    assert!(!factor.solve_mut(&mut b));
    factor.factor(&DMatrix::identity(3, 3), "W").unwrap();
    assert!(factor.solve_mut(&mut b));
    assert_eq!(b, nalgebra::DVector::from_element(3, 1.0));
}

#[test]
fn factored_pseudoinverse_matches_the_explicit_matrices() {
    let model = common::sawyer();
    let mut rng = Rng(12);
    let mut factor = CholeskyFactor::new(7);
    let mut explicit = PseudoInverse::new(7);
    let mut factored = FactoredPseudoInverse::new(7);
    let mut projector = DMatrix::zeros(7, 7);
    let mut out = nalgebra::DVector::zeros(7);
    let damping = Damping { threshold: 0.05, max: 0.01 };
    for _ in 0..20 {
        let (q, qd, _) = rng.state(&model);
        let (j, m) = sawyer_jacobian_and_mass(&q);
        factor.factor(&m, "M").unwrap();
        for weighting in [Weighting::Identity, Weighting::Factored(&factor)] {
            weighted_pseudoinverse(&j, weighting, damping, &mut explicit).unwrap();
            factored.compute(&j, weighting, damping).unwrap();
            assert_eq!(explicit.damping, factored.damping, "same damping decision");
            // sigma_min: exact when damping may apply, else a lower bound within sqrt(6).
            assert!(factored.min_singular_value <= explicit.min_singular_value * (1.0 + 1e-9));
            assert!(factored.min_singular_value * 6f64.sqrt() >= explicit.min_singular_value * (1.0 - 1e-9));
            let u = nalgebra::Vector6::new(0.1, -0.2, 0.3, 0.05, -0.4, 0.2);
            factored.apply(1.0, &u, 0.0, &mut out);
            assert!((&out - &explicit.matrix * u).amax() < 1e-9 * out.amax().max(1.0));
            let v = nalgebra::DVector::from_column_slice(&qd);
            null_space_projector(&explicit.matrix, &j, &mut projector);
            factored.project_null(&j, &v, &mut out);
            assert!((&out - &projector * &v).amax() < 1e-9 * v.amax().max(1.0));
        }
    }
}
