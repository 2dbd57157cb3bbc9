//! The weighting matrix `W` of the weighted-least-norm motion (Woolfrey et al., eqs. 32-34, 37),
//! after Chan and Dubey (the paper's ref. [18]).

use crate::model::Model;
use nalgebra::DMatrix;

/// Joint-limit cost gradient `d(q_i)` (eq. 32):
///
/// ```text
/// d(q) = (q_max - q_min)(2 q - q_max - q_min) / (gamma (q_max - q)^2 (q - q_min)^2)
/// ```
///
/// Zero at mid-range, growing without bound at either limit. Joints with an infinite range give 0,
/// and so do joints narrower than [`crate::limits::MIN_JOINT_RANGE`] (the URDF loader refuses those
/// on the chain; for a hand-built model, a joint that cannot move has no limit to be steered from,
/// and eq. 32 would be of order `range^-2`, far beyond any usable weight).
/// Positions at or past a limit are evaluated a hair inside it (1e-9 of the range), so the result
/// stays finite and huge instead of changing sign.
#[inline]
pub fn joint_limit_gradient(q: f64, lower: f64, upper: f64, gamma: f64) -> f64 {
    let range = upper - lower;
    if !range.is_finite() || range < crate::limits::MIN_JOINT_RANGE {
        return 0.0;
    }
    let margin = 1e-9 * range;
    let q = q.clamp(lower + margin, upper - margin);
    let (to_upper, from_lower) = (upper - q, q - lower);
    range * (2.0 * q - upper - lower) / (gamma * to_upper * to_upper * from_lower * from_lower)
}

/// Whether `|d(q_i)|` is growing, i.e. the joint moves towards the limit it is nearer to.
///
/// The paper's test "Delta d(q_i) > 0" (eq. 34) is read as Chan and Dubey's
/// `Delta |dH/dq_i| > 0`: penalise a joint only while it approaches a limit. Because `d` is
/// increasing in `q`, `d/dt |d| = sign(d) d'(q) qd > 0` exactly when `sign(2q - q_max - q_min) qd > 0`;
/// we use that instantaneous form rather than a difference between control steps.
#[inline]
pub fn approaching_limit(q: f64, qd: f64, lower: f64, upper: f64) -> bool {
    (2.0 * q - upper - lower) * qd > 0.0
}

/// Which weighting the model calls for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightingRule {
    /// Eqs. (33)-(34): `W = M` plus `|d(q_i)|` on the diagonal of joints approaching a limit.
    InertiaAndLimits,
    /// Eq. (37): `W = diag(1 + |d(q_i)|)` for joints approaching a limit, `1` otherwise. Used when the
    /// model has virtual joints, whose zero inertia makes eq. (33) singular.
    IdentityAndLimits,
}

impl WeightingRule {
    /// Eq. (37) for models with virtual joints, eqs. (33)-(34) otherwise.
    pub fn for_model(model: &Model) -> Self {
        if model.has_virtual_joints() {
            WeightingRule::IdentityAndLimits
        } else {
            WeightingRule::InertiaAndLimits
        }
    }
}

/// Builds `W` into `out` (n x n) from `M(q)` (`mass_matrix`, used by eqs. 33-34 only), the state and
/// the per-joint `gamma` of eq. (32). `approaching` (n) receives the eq. (34) test of each joint,
/// the pattern that decides which diagonal entries carry `|d(q_i)|`.
#[allow(clippy::too_many_arguments)]
pub fn weighting_matrix(
    model: &Model,
    rule: WeightingRule,
    q: &[f64],
    qd: &[f64],
    mass_matrix: &DMatrix<f64>,
    gamma: f64,
    out: &mut DMatrix<f64>,
    approaching: &mut [bool],
) {
    match rule {
        WeightingRule::InertiaAndLimits => out.copy_from(mass_matrix),
        WeightingRule::IdentityAndLimits => out.fill_with_identity(),
    }
    for ((i, joint), flag) in model.joints.iter().enumerate().zip(approaching.iter_mut()) {
        let (lo, hi) = (joint.limits.lower, joint.limits.upper);
        *flag = approaching_limit(q[i], qd[i], lo, hi);
        if *flag {
            out[(i, i)] += joint_limit_gradient(q[i], lo, hi, gamma).abs();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_is_the_derivative_of_the_chan_dubey_cost() {
        // H(q) = (q_max - q_min)^2 / (gamma' (q_max - q)(q - q_min)); with gamma' chosen so that
        // dH/dq equals eq. (32): dH/dq = range^2 (2q - max - min) / (gamma' (max-q)^2 (q-min)^2),
        // i.e. gamma' = gamma range.
        let (lo, hi, gamma) = (-1.0, 2.0, 3.0);
        let cost = |q: f64| (hi - lo) * (hi - lo) / (gamma * (hi - lo) * (hi - q) * (q - lo));
        for &q in &[-0.9, -0.2, 0.5, 1.3, 1.95] {
            let h = 1e-6;
            let fd = (cost(q + h) - cost(q - h)) / (2.0 * h);
            let d = joint_limit_gradient(q, lo, hi, gamma);
            assert!((fd - d).abs() < 1e-5 * d.abs().max(1.0), "q = {q}: {d} vs {fd}");
        }
        assert_eq!(joint_limit_gradient(0.5, lo, hi, gamma), 0.0);
        assert!(joint_limit_gradient(5.0, lo, hi, gamma).is_finite());
        assert_eq!(joint_limit_gradient(1.0, f64::NEG_INFINITY, f64::INFINITY, gamma), 0.0);
        // Zero and sub-MIN_JOINT_RANGE ranges: no gradient, never NaN.
        assert_eq!(joint_limit_gradient(0.3, 0.3, 0.3, gamma), 0.0);
        assert_eq!(joint_limit_gradient(0.3, 0.3, 0.3 + 1e-7, gamma), 0.0);
        assert!(joint_limit_gradient(0.3, 0.3, 0.3 + 3e-6, gamma).is_finite());
    }

    #[test]
    fn approaching_means_moving_towards_the_nearer_limit() {
        assert!(approaching_limit(1.5, 0.1, -1.0, 2.0));
        assert!(!approaching_limit(1.5, -0.1, -1.0, 2.0));
        assert!(approaching_limit(-0.5, -0.1, -1.0, 2.0));
        assert!(!approaching_limit(-0.5, 0.1, -1.0, 2.0));
    }
}
