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

/// How the eq. (34) test turns a joint's limit term on and off.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LimitSwitch {
    /// The paper's rule: `W_ii = M_ii + |d(q_i)|` while the joint approaches its nearer limit, `M_ii`
    /// otherwise. `W` jumps whenever a joint's velocity changes sign.
    Literal,
    /// `W_ii = M_ii + s_i |d(q_i)|` with the blend `s_i` following the eq. (34) test (0 or 1)
    /// through a critically damped second-order filter of time constant `T`
    /// ([`crate::controllers::ControllerParams::limit_blend_time`], s): `s_i` and its rate are
    /// continuous in time, so `W` changes with bounded rate and acceleration; `s` covers 90% of a
    /// switch in about `3.9 T`. The default.
    #[default]
    Smooth,
}

impl LimitSwitch {
    /// Every rule, with its name as scenario files and runtime parameters spell it.
    pub const NAMES: [(&'static str, LimitSwitch); 2] = [("smooth", LimitSwitch::Smooth), ("literal", LimitSwitch::Literal)];
}

/// The default time constant of [`LimitSwitch::Smooth`] (s).
pub const DEFAULT_LIMIT_BLEND_TIME: f64 = 0.05;

/// The eq. (34) test of every joint into `approaching` (n): [`approaching_limit`].
pub fn approach_pattern(model: &Model, q: &[f64], qd: &[f64], approaching: &mut [bool]) {
    for ((i, joint), flag) in model.joints.iter().enumerate().zip(approaching.iter_mut()) {
        *flag = approaching_limit(q[i], qd[i], joint.limits.lower, joint.limits.upper);
    }
}

/// One step of the critically damped filter `s'' = omega^2 (target - s) - 2 omega s'`, solved
/// exactly over `dt` (any `dt >= 0` is stable; `dt = 0` returns the state unchanged):
///
/// ```text
/// e = s - target,   e(dt) = (e0 + (e0' + omega e0) dt) exp(-omega dt),
///                   e'(dt) = (e0' - omega (e0' + omega e0) dt) exp(-omega dt)
/// ```
///
/// Returns `(s, s')` at `dt`.
#[inline]
pub fn critically_damped_step(s: f64, rate: f64, target: f64, omega: f64, dt: f64) -> (f64, f64) {
    if dt <= 0.0 {
        return (s, rate);
    }
    let e0 = s - target;
    let k = rate + omega * e0;
    let decay = (-omega * dt).exp();
    (target + (e0 + k * dt) * decay, (rate - omega * k * dt) * decay)
}

/// Builds `W` into `out` (n x n) from `M(q)` (`mass_matrix`, used by eqs. 33-34 only), `q`, the
/// `gamma` of eq. (32) and a blend `s_i` in [0, 1] per joint: `W_ii += s_i |d(q_i)|`. The paper's
/// rule is `s_i = 1` for joints approaching a limit, 0 otherwise ([`weighting_matrix`]).
pub fn blended_weighting_matrix(
    model: &Model,
    rule: WeightingRule,
    q: &[f64],
    mass_matrix: &DMatrix<f64>,
    gamma: f64,
    blend: &[f64],
    out: &mut DMatrix<f64>,
) {
    match rule {
        WeightingRule::InertiaAndLimits => out.copy_from(mass_matrix),
        WeightingRule::IdentityAndLimits => out.fill_with_identity(),
    }
    for ((i, joint), &s) in model.joints.iter().enumerate().zip(blend.iter()) {
        if s != 0.0 {
            out[(i, i)] += s * joint_limit_gradient(q[i], joint.limits.lower, joint.limits.upper, gamma).abs();
        }
    }
}

/// Builds `W` into `out` (n x n) from `M(q)` (`mass_matrix`, used by eqs. 33-34 only), the state and
/// the per-joint `gamma` of eq. (32), with the paper's switching rule. `approaching` (n) receives
/// the eq. (34) test of each joint, the pattern that decides which diagonal entries carry `|d(q_i)|`.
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
    approach_pattern(model, q, qd, approaching);
    match rule {
        WeightingRule::InertiaAndLimits => out.copy_from(mass_matrix),
        WeightingRule::IdentityAndLimits => out.fill_with_identity(),
    }
    for ((i, joint), &flag) in model.joints.iter().enumerate().zip(approaching.iter()) {
        if flag {
            out[(i, i)] += joint_limit_gradient(q[i], joint.limits.lower, joint.limits.upper, gamma).abs();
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
    fn critically_damped_step_solves_the_filter_exactly() {
        // Against a fine RK4 integration of s'' = w^2 (target - s) - 2 w s'.
        let (omega, target) = (20.0, 1.0);
        let (mut s, mut v) = (0.2, -3.0);
        let h = 1e-5;
        for _ in 0..5000 {
            let f = |s: f64, v: f64| (v, omega * omega * (target - s) - 2.0 * omega * v);
            let (a1, b1) = f(s, v);
            let (a2, b2) = f(s + 0.5 * h * a1, v + 0.5 * h * b1);
            let (a3, b3) = f(s + 0.5 * h * a2, v + 0.5 * h * b2);
            let (a4, b4) = f(s + h * a3, v + h * b3);
            s += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            v += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        }
        let (se, ve) = critically_damped_step(0.2, -3.0, target, omega, 0.05);
        assert!((se - s).abs() < 1e-10 && (ve - v).abs() < 1e-8, "{se} {ve} vs {s} {v}");
        // Two half steps equal one step (the solution is exact), and dt = 0 changes nothing.
        let (s1, v1) = critically_damped_step(0.2, -3.0, target, omega, 0.025);
        let (s2, v2) = critically_damped_step(s1, v1, target, omega, 0.025);
        assert!((s2 - se).abs() < 1e-14 && (v2 - ve).abs() < 1e-12);
        assert_eq!(critically_damped_step(0.3, 0.7, 1.0, omega, 0.0), (0.3, 0.7));
    }

    #[test]
    fn approaching_means_moving_towards_the_nearer_limit() {
        assert!(approaching_limit(1.5, 0.1, -1.0, 2.0));
        assert!(!approaching_limit(1.5, -0.1, -1.0, 2.0));
        assert!(approaching_limit(-0.5, -0.1, -1.0, 2.0));
        assert!(!approaching_limit(-0.5, 0.1, -1.0, 2.0));
    }
}
