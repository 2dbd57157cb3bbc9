//! Timing checks: the run's size, the control rate against the gains, the integrator against the
//! model's damping. A run that these refuse would diverge or never end; each refusal says which
//! rate would do.

use super::spec::TimingSpec;
use super::{Fields, ScenarioError};
use crate::controllers::ControllerParams;
use crate::limits;
use crate::model::Model;
use crate::plant::Integrator;
use crate::Data;

/// `[timing]`: duration and rates positive, plant rate a whole multiple of the control rate, the
/// run within [`limits::run_size`]'s bounds.
pub(super) fn timing(f: Fields, t: &TimingSpec) -> Result<(), ScenarioError> {
    limits::run_size(t.duration, t.control_rate, t.plant_rate, t.record_rate).map_err(|e| f.error(e.field, e.problem))?;
    Ok(())
}

/// The sampled task loop: under a zero-order hold of period `T`, the tracking law makes each task
/// axis a double integrator with PD feedback, `e[k+1] = A e[k]` with characteristic polynomial
/// `z^2 - (2 - kd T - kp T^2/2) z + (1 - kd T + kp T^2/2)`. By the Jury test it is stable exactly
/// when `kd T < 2` and `kp T^2 / 2 < kd T`, i.e. `T < min(2 / kd, 2 kd / kp)`. A control rate
/// slower than that diverges whatever the method; refused here rather than run.
pub fn check_control_rate(params: &ControllerParams, control_rate: f64) -> Result<(), String> {
    let period = 1.0 / control_rate;
    for (axis, (&kp, &kd)) in ["x", "y", "z", "rx", "ry", "rz"].iter().zip(params.kp.iter().zip(params.kd.iter())) {
        let mut bound = f64::INFINITY;
        if kd > 0.0 {
            bound = bound.min(2.0 / kd);
        }
        if kp > 0.0 {
            bound = bound.min(2.0 * kd / kp);
        }
        if period >= bound {
            return Err(format!(
                "{control_rate} Hz (period {period:.3e} s) is too slow for controller.kp = {kp}, kd = {kd} on axis {axis}: the sampled task loop is stable only for a period below min(2 / kd, 2 kd / kp) = {bound:.3e} s, i.e. control_rate above {:.4} Hz",
                1.0 / bound
            ));
        }
    }
    Ok(())
}

/// Explicit RK4 on the joint damping: with `M qdd = -D qd + ...` the damping alone decays at the
/// rates `lambda` = eigenvalues of `M^-1 D` (real joints), bounded below by `max_i D_ii / M_ii`, the
/// inverse of the shortest joint time constant `M_ii / D_ii`. RK4's stability interval on the
/// negative real axis ends at `h lambda = 2.785` ([`RK4_STABILITY_LIMIT`]), but `lambda` is
/// evaluated at the start configuration only, `M(q)` changes along the run and the damping couples
/// with the controller's compensation: blasting-b at 2 kHz (`h lambda = 1.9`) ended 21.8 mm off
/// the path, at 4 kHz (`h lambda = 0.95`) 0.06 mm. So brace refuses RK4 above
/// [`RK4_STEP_LIMIT`] `= 1` and says which plant rate would do. Semi-implicit Euler treats the
/// damping implicitly and is stable at any step.
pub fn check_integrator(model: &Model, q0: &[f64], integrator: Integrator, plant_rate: f64) -> Result<(), String> {
    if integrator != Integrator::Rk4 {
        return Ok(());
    }
    let real = model.physical_joints();
    if real.iter().all(|&i| model.joints[i].damping == 0.0) {
        return Ok(());
    }
    let mut data = Data::new(model);
    crate::crba(model, &mut data, q0).map_err(|e| e.to_string())?;
    let m = nalgebra::DMatrix::from_fn(real.len(), real.len(), |r, c| data.mass_matrix[(real[r], real[c])]);
    let Some(chol) = m.clone().cholesky() else {
        return Err("the mass matrix of the real joints is not positive definite at the start configuration".into());
    };
    // Eigenvalues of M^-1 D = those of the symmetric D^1/2 M^-1 D^1/2.
    let sqrt_d = nalgebra::DVector::from_iterator(real.len(), real.iter().map(|&i| model.joints[i].damping.sqrt()));
    let m_inv = chol.inverse();
    let s = nalgebra::DMatrix::from_fn(real.len(), real.len(), |r, c| sqrt_d[r] * m_inv[(r, c)] * sqrt_d[c]);
    let lambda = s.symmetric_eigenvalues().max();
    let (worst, time_constant) = real
        .iter()
        .enumerate()
        .filter(|(_, &i)| model.joints[i].damping > 0.0)
        .map(|(r, &i)| (i, m[(r, r)] / model.joints[i].damping))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::INFINITY));
    let h = 1.0 / plant_rate;
    if h * lambda > RK4_STEP_LIMIT {
        return Err(format!(
            "rk4 at plant_rate = {plant_rate} Hz (step {h:.3e} s) is too coarse for this model's damping: the fastest damping mode decays at lambda = {lambda:.4e} 1/s (eigenvalue of M^-1 D at start.q; joint '{}' has M_ii / D_ii = {time_constant:.3e} s), so h lambda = {:.3} > {RK4_STEP_LIMIT} (RK4's stability limit is {RK4_STABILITY_LIMIT}; see docs/method.md): expected plant_rate >= {:.0} Hz, or integrator = \"semi-implicit-euler\"",
            model.joints[worst].name,
            h * lambda,
            (lambda / RK4_STEP_LIMIT).ceil()
        ));
    }
    Ok(())
}

/// Largest `h lambda` brace accepts for RK4 (see [`check_integrator`]).
pub const RK4_STEP_LIMIT: f64 = 1.0;

/// End of classical RK4's stability interval on the negative real axis (`|R(z)| = 1` at `z = -2.7853`).
pub const RK4_STABILITY_LIMIT: f64 = 2.785;
