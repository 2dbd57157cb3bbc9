//! Every algorithm against finite differences and exact identities, on all three robots and on
//! seeded random states within the joint limits.

mod common;

use brace_control::*;
use common::Rng;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3};

const STEP: f64 = 1e-6;
const STATES: usize = 8;

fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]) * 0.5
}

fn perturbed(q: &[f64], k: usize, h: f64) -> Vec<f64> {
    let mut out = q.to_vec();
    out[k] += h;
    out
}

fn pose_of(model: &Model, q: &[f64], frame: FrameId, offset: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    let pose = frame_pose(model, &data, frame);
    (pose.transform_point(offset), pose.rotation)
}

fn jacobian_of(model: &Model, q: &[f64], frame: FrameId, offset: &Vector3<f64>) -> Matrix6xX<f64> {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    frame_jacobian(model, &mut data, frame, offset).clone()
}

fn max_abs_diff<'a>(a: impl IntoIterator<Item = &'a f64>, b: impl IntoIterator<Item = &'a f64>) -> f64 {
    a.into_iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The frames we test on each robot: the tip, a mid-chain frame, and an offset point.
fn test_points(model: &Model) -> Vec<(FrameId, Vector3<f64>)> {
    let mid = model.frames.iter().position(|f| f.body == Some(model.nv() / 2)).unwrap();
    vec![
        (model.tip, Vector3::zeros()),
        (model.tip, Vector3::new(0.03, -0.02, 0.05)),
        (model.frame_at(mid).unwrap(), Vector3::new(0.01, 0.02, -0.03)),
    ]
}

#[test]
fn jacobian_matches_finite_differences_of_forward_kinematics() {
    let mut rng = Rng(1);
    for (name, model) in common::all_models() {
        for _ in 0..STATES {
            let (q, _, _) = rng.state(&model);
            for (frame, offset) in test_points(&model) {
                let jac = jacobian_of(&model, &q, frame, &offset);
                for k in 0..model.nv() {
                    let (p_plus, r_plus) = pose_of(&model, &perturbed(&q, k, STEP), frame, &offset);
                    let (p_minus, r_minus) = pose_of(&model, &perturbed(&q, k, -STEP), frame, &offset);
                    let (_, r) = pose_of(&model, &q, frame, &offset);
                    let linear = (p_plus - p_minus) / (2.0 * STEP);
                    let angular = vee(&((r_plus - r_minus) / (2.0 * STEP) * r.transpose()));
                    let column = jac.column(k);
                    let err = max_abs_diff(linear.iter().chain(angular.iter()), column.iter());
                    assert!(err < 1e-8, "{name}: J column {k} differs from FD by {err:e}");
                }
            }
        }
    }
}

#[test]
fn jdot_qd_matches_time_derivative_of_j_qd() {
    let mut rng = Rng(2);
    for (name, model) in common::all_models() {
        let mut data = Data::new(&model);
        for _ in 0..STATES {
            let (q, qd, _) = rng.state(&model);
            for (frame, offset) in test_points(&model) {
                forward_velocities(&model, &mut data, &q, &qd).unwrap();
                let ours = frame_jdot_qd(&model, &mut data, frame, &offset);
                let qd_vec = DVector::from_column_slice(&qd);
                let along = |t: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + t * b).collect() };
                let plus = jacobian_of(&model, &along(STEP), frame, &offset) * &qd_vec;
                let minus = jacobian_of(&model, &along(-STEP), frame, &offset) * &qd_vec;
                let fd = (plus - minus) / (2.0 * STEP);
                let err = max_abs_diff(ours.iter(), fd.iter());
                assert!(err < 1e-7, "{name}: Jdot qd differs from FD by {err:e}");
                // The whole Jdot matrix against d/dt J(q + t qd), and Jdot qd = (Jdot) qd.
                let mut jdot = Matrix6xX::zeros(model.nv());
                frame_jacobian_time_derivative(&model, &data, frame, &offset, &mut jdot);
                let jdot_fd =
                    (jacobian_of(&model, &along(STEP), frame, &offset) - jacobian_of(&model, &along(-STEP), frame, &offset)) / (2.0 * STEP);
                let err = max_abs_diff(jdot.iter(), jdot_fd.iter());
                assert!(err < 1e-7, "{name}: Jdot differs from FD by {err:e}");
                assert!(max_abs_diff((&jdot * &qd_vec).iter(), ours.iter()) < 1e-12);
                // And J qd is the frame velocity.
                let v = frame_velocity(&model, &data, frame, &offset);
                let jv = jacobian_of(&model, &q, frame, &offset) * &qd_vec;
                assert!(max_abs_diff(v.iter(), jv.iter()) < 1e-12);
            }
        }
    }
}

#[test]
fn jacobian_derivatives_match_finite_differences() {
    let mut rng = Rng(3);
    for (name, model) in common::all_models() {
        let mut data = Data::new(&model);
        for _ in 0..STATES {
            let (q, _, _) = rng.state(&model);
            for (frame, offset) in test_points(&model) {
                forward_kinematics(&model, &mut data, &q).unwrap();
                frame_jacobian_derivatives(&model, &mut data, frame, &offset);
                for k in 0..model.nv() {
                    let fd = (jacobian_of(&model, &perturbed(&q, k, STEP), frame, &offset)
                        - jacobian_of(&model, &perturbed(&q, k, -STEP), frame, &offset))
                        / (2.0 * STEP);
                    let err = max_abs_diff(data.jacobian_derivatives[k].iter(), fd.iter());
                    assert!(err < 1e-8, "{name}: dJ/dq_{k} differs from FD by {err:e}");
                }
            }
        }
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = Rng(4);
    for (name, model) in common::all_models() {
        let mut data = Data::new(&model);
        for _ in 0..STATES {
            let (q, _, _) = rng.state(&model);
            let m = crba(&model, &mut data, &q).unwrap().clone();
            assert_eq!((&m - m.transpose()).amax(), 0.0, "{name}: M not symmetric");
            // The real joints' block is positive definite; virtual rows and columns are zero.
            let real: Vec<usize> = (0..model.nv()).filter(|&i| !model.joints[i].is_virtual).collect();
            let block = DMatrix::from_fn(real.len(), real.len(), |r, c| m[(real[r], real[c])]);
            let eig = block.clone().symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "{name}: M not positive definite, eigenvalues {eig}");
            for (i, joint) in model.joints.iter().enumerate() {
                if joint.is_virtual {
                    assert_eq!(m.row(i).amax(), 0.0, "{name}: virtual row {i} not zero");
                }
            }
        }
    }
}

#[test]
fn rnea_equals_mass_matrix_times_qdd_plus_coriolis_plus_gravity() {
    let mut rng = Rng(5);
    for (name, model) in common::all_models() {
        let mut data = Data::new(&model);
        for _ in 0..STATES {
            let (q, qd, qdd) = rng.state(&model);
            let m = crba(&model, &mut data, &q).unwrap().clone();
            let c = coriolis(&model, &mut data, &q, &qd).unwrap().clone();
            let g = gravity_torque(&model, &mut data, &q).unwrap().clone();
            let tau = rnea(&model, &mut data, &q, &qd, &qdd).unwrap().clone();
            let expected = &m * DVector::from_column_slice(&qdd) + &c + &g;
            let err = (&tau - &expected).amax();
            assert!(err < 1e-12 * expected.amax().max(1.0), "{name}: RNEA - (M qdd + c + g) = {err:e}");
            // Special cases of RNEA, as documented.
            let zero = vec![0.0; model.nv()];
            let g_rnea = rnea(&model, &mut data, &q, &zero, &zero).unwrap().clone();
            assert!((&g_rnea - &g).amax() < 1e-13);
            let cg = rnea(&model, &mut data, &q, &qd, &zero).unwrap().clone();
            assert!((&cg - (&c + &g)).amax() < 1e-12);
            for (i, joint) in model.joints.iter().enumerate() {
                if joint.is_virtual {
                    assert_eq!(tau[i], 0.0, "{name}: virtual joint {i} got torque");
                }
            }
        }
    }
}

/// Potential energy V(q) = -sum m_i g0 . c_i, from the model's inertias and body poses.
fn potential_energy(model: &Model, q: &[f64]) -> f64 {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    model
        .inertias
        .iter()
        .zip(&data.base_from_body)
        .map(|(inertia, pose)| {
            let first_moment_world = pose.rotation * inertia.first_moment + pose.translation * inertia.mass;
            -model.gravity.dot(&first_moment_world)
        })
        .sum()
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    let mut rng = Rng(6);
    for (name, model) in common::all_models() {
        let mut data = Data::new(&model);
        for _ in 0..STATES {
            let (q, _, _) = rng.state(&model);
            let g = gravity_torque(&model, &mut data, &q).unwrap().clone();
            for k in 0..model.nv() {
                let fd =
                    (potential_energy(&model, &perturbed(&q, k, STEP)) - potential_energy(&model, &perturbed(&q, k, -STEP))) / (2.0 * STEP);
                assert!((fd - g[k]).abs() < 1e-7, "{name}: g[{k}] = {} but dV/dq = {fd}", g[k]);
            }
        }
        // Configurable gravity: no gravity, no gravity torque.
        let weightless = model.clone().with_gravity(Vector3::zeros());
        let mut data = Data::new(&weightless);
        let (q, _, _) = rng.state(&weightless);
        assert_eq!(gravity_torque(&weightless, &mut data, &q).unwrap().amax(), 0.0);
    }
}

fn mass_matrix_at(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let mut data = Data::new(model);
    crba(model, &mut data, q).unwrap().clone()
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    // C from the Christoffel symbols of FD derivatives of M:
    // C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k.
    let mut rng = Rng(7);
    for (name, model) in common::all_models() {
        let n = model.nv();
        let mut data = Data::new(&model);
        for _ in 0..4 {
            let (q, qd, _) = rng.state(&model);
            let dm: Vec<DMatrix<f64>> = (0..n)
                .map(|k| {
                    (mass_matrix_at(&model, &perturbed(&q, k, STEP)) - mass_matrix_at(&model, &perturbed(&q, k, -STEP))) / (2.0 * STEP)
                })
                .collect();
            let c_matrix =
                DMatrix::from_fn(n, n, |i, j| (0..n).map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k]).sum::<f64>());
            let mdot = (0..n).fold(DMatrix::zeros(n, n), |acc, k| acc + &dm[k] * qd[k]);
            let c = coriolis(&model, &mut data, &q, &qd).unwrap().clone();
            let c_err = (&c_matrix * DVector::from_column_slice(&qd) - &c).amax();
            assert!(c_err < 1e-7, "{name}: C(q, qd) qd differs from RNEA c by {c_err:e}");
            let s = &mdot - &c_matrix * 2.0;
            let skew_err = (&s + s.transpose()).amax();
            assert!(skew_err < 1e-7, "{name}: Mdot - 2C is not skew, |S + S^T| = {skew_err:e}");
        }
    }
}

fn wrench_cases(model: &Model) -> Vec<ExternalWrench> {
    let mid = model.frames.iter().position(|f| f.body == Some(model.nv() / 2)).unwrap();
    vec![
        // Case study 1 form: a force in base axes at the tip (eq. 35).
        ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0)),
        // Case study 2 form: a force along z of a moving frame (eq. 38).
        ExternalWrench::force_at(model.tip, WrenchAxes::Frame(model.tip), Vector3::new(0.0, 0.0, 30.0)),
        // A general wrench at an offset point, in the axes of a mid-chain frame.
        ExternalWrench {
            at: model.tip,
            offset: Vector3::new(0.02, 0.01, -0.04),
            axes: WrenchAxes::Frame(model.frame_at(mid).unwrap()),
            force: Vector3::new(3.0, -7.0, 11.0),
            moment: Vector3::new(0.5, 0.2, -1.3),
        },
    ]
}

fn weights(n: usize) -> Vec<TorqueWeight> {
    let diagonal = DVector::from_fn(n, |i, _| 1.0 / (1.0 + i as f64));
    let a = DMatrix::from_fn(n, n, |i, j| ((i * n + j) as f64 * 0.37).sin());
    let full = &a * a.transpose() + DMatrix::identity(n, n);
    vec![TorqueWeight::Identity, TorqueWeight::diagonal(diagonal).unwrap(), TorqueWeight::full(full).unwrap()]
}

#[test]
fn rnea_with_wrench_adds_j_transpose_nu() {
    let mut rng = Rng(8);
    for (name, model) in common::all_models() {
        let mut data = Data::new(&model);
        for _ in 0..4 {
            let (q, qd, qdd) = rng.state(&model);
            for wrench in wrench_cases(&model) {
                let plain = rnea(&model, &mut data, &q, &qd, &qdd).unwrap().clone();
                let loaded = rnea_with_wrench(&model, &mut data, &q, &qd, &qdd, &wrench).unwrap().clone();
                let tau_r = external_torque(&model, &mut data, &q, &wrench).unwrap().clone();
                let err = (&loaded - &plain - &tau_r).amax();
                assert!(err < 1e-11, "{name}: rnea_with_wrench - rnea - J^T nu = {err:e}");
                // tau_R is J^T R nu (eq. 11) with R_i of eq. (12).
                forward_kinematics(&model, &mut data, &q).unwrap();
                let (f, m) = wrench.in_base(&model, &data);
                let w = nalgebra::Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
                let jac = frame_jacobian(&model, &mut data, wrench.at, &wrench.offset).clone();
                assert!((jac.transpose() * w - &tau_r).amax() < 1e-12);
            }
        }
    }
}

#[test]
fn torque_cost_gradient_matches_finite_differences_and_eq_30() {
    let mut rng = Rng(9);
    for (name, model) in common::all_models() {
        let n = model.nv();
        let mut data = Data::new(&model);
        for _ in 0..4 {
            let (q, _, _) = rng.state(&model);
            for wrench in wrench_cases(&model) {
                for weight in weights(n) {
                    let h = torque_cost_gradient(&model, &mut data, &q, &wrench, &weight).unwrap();
                    let grad = data.torque_cost_gradient.clone();
                    let h_again = torque_cost(&model, &mut data, &q, &wrench, &weight).unwrap();
                    assert_eq!(h, h_again);
                    for k in 0..n {
                        let hp = torque_cost(&model, &mut data, &perturbed(&q, k, STEP), &wrench, &weight).unwrap();
                        let hm = torque_cost(&model, &mut data, &perturbed(&q, k, -STEP), &wrench, &weight).unwrap();
                        let fd = (hp - hm) / (2.0 * STEP);
                        let tol = 1e-6 * h.abs().max(1.0);
                        assert!((fd - grad[k]).abs() < tol, "{name}: dh/dq_{k} = {} but FD gives {fd}", grad[k]);
                    }
                    // Eq. (30) taken literally with the analytic dJ/dq and dR/dq = [z_k]x R.
                    let literal = literal_eq30(&model, &mut data, &q, &wrench, &weight);
                    let err = (&literal - &grad).amax();
                    assert!(err < 1e-10 * grad.amax().max(1.0), "{name}: O(n) gradient vs eq. (30): {err:e}");
                }
            }
        }
    }
}

fn literal_eq30(model: &Model, data: &mut Data, q: &[f64], wrench: &ExternalWrench, weight: &TorqueWeight) -> DVector<f64> {
    let n = model.nv();
    let tau_r = external_torque(model, data, q, wrench).unwrap().clone();
    let mut a_tau = DVector::zeros(n);
    weight.apply(&tau_r, &mut a_tau);
    frame_jacobian_derivatives(model, data, wrench.at, &wrench.offset);
    let jac = data.jacobian.clone();
    let (f, m) = wrench.in_base(model, data);
    let w = nalgebra::Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
    DVector::from_fn(n, |k, _| {
        let turns_axes = match wrench.axes {
            WrenchAxes::Base => false,
            WrenchAxes::Frame(fr) => model.frame(fr).body.is_some_and(|b| k <= b),
        };
        let z = data.world_axes[k];
        let dw = if turns_axes {
            let (df, dm) = (z.cross(&f), z.cross(&m));
            nalgebra::Vector6::new(df.x, df.y, df.z, dm.x, dm.y, dm.z)
        } else {
            nalgebra::Vector6::zeros()
        };
        let dtau = data.jacobian_derivatives[k].transpose() * w + jac.transpose() * dw;
        dtau.dot(&a_tau)
    })
}

#[test]
fn frame_axes_wrench_turns_with_the_frame() {
    // With the wrench along z of the tip frame, tau_R equals J^T [R_0^tip (0,0,F); 0].
    let model = common::arm6_ball();
    let mut data = Data::new(&model);
    let frame6 = model.frame_id("frame6").unwrap();
    let q = [0.3, 0.5, 0.8, -0.4, 0.6, 0.2, 0.4, -0.3, 0.7];
    let nu = ExternalWrench::force_at(frame6, WrenchAxes::Frame(frame6), Vector3::new(0.0, 0.0, 30.0));
    let tau_r = external_torque(&model, &mut data, &q, &nu).unwrap().clone();
    let z6 = frame_rotation(&model, &data, frame6).column(2).into_owned();
    let jac = frame_jacobian(&model, &mut data, frame6, &Vector3::zeros()).clone();
    let expected = jac.fixed_rows::<3>(0).transpose() * z6 * 30.0;
    assert!((&tau_r - expected).amax() < 1e-12);
    // Virtual joints come after frame6: the jet puts no torque on them.
    assert_eq!(tau_r.rows(6, 3).amax(), 0.0);
    // The force acts along the jet through the cleaning point too: same torques via virtual_ee.
    let at_ee = ExternalWrench::force_at(model.tip, WrenchAxes::Frame(frame6), Vector3::new(0.0, 0.0, 30.0));
    let tau_ee = external_torque(&model, &mut data, &q, &at_ee).unwrap().clone();
    assert!((&tau_ee - &tau_r).amax() < 1e-12);
}

#[test]
fn size_and_value_errors_are_reported() {
    let model = common::sawyer();
    let mut data = Data::new(&model);
    let err = rnea(&model, &mut data, &[0.0; 6], &[0.0; 7], &[0.0; 7]).unwrap_err();
    assert_eq!(err, ModelError::WrongLength { what: "q", expected: 7, actual: 6 });
    assert_eq!(err.to_string(), "q has length 6, expected 7");
    let mut q = [0.0; 7];
    q[3] = f64::NAN;
    let err = crba(&model, &mut data, &q).unwrap_err();
    assert!(matches!(err, ModelError::NonFinite { what: "q", index: 3, .. }));
    let err = model.frame_id("nozzle").unwrap_err();
    assert!(err.to_string().contains("no frame named 'nozzle'") && err.to_string().contains("right_hand"));
    let bad = TorqueWeight::diagonal(DVector::from_element(7, -1.0)).unwrap_err();
    assert!(matches!(bad, ModelError::NotPositiveDefinite { .. }));
    let wrong = TorqueWeight::Diagonal(DVector::from_element(3, 1.0));
    let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::z() * 60.0);
    assert!(matches!(torque_cost(&model, &mut data, &[0.0; 7], &nu, &wrong), Err(ModelError::WrongLength { what: "A", .. })));
}
