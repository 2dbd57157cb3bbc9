//! The optional safety layer: effort saturation and a torque-rate limit, off by default.
//!
//! With `null_space_saturation` the bounds below are first met through the redundancy
//! ([`crate::saturation`]): a joint that would pass one is held on it and the other joints take
//! its share through the null space of the task. Then, as the exact last word, in this order:
//!
//! ```text
//! rate limit:  tau_i <- clamp(tau_i, tau_prev_i - r dt, tau_prev_i + r dt)   (r in N m/s, dt = t - t_prev,
//!                                                                             r dt a part in 1e9 short)
//! saturation:  tau_i <- clamp(tau_i, -effort_i, effort_i)                   (URDF effort limits)
//! ```
//!
//! `tau_prev` is the torque committed at the previous step (after this layer), `dt` the time since.
//! The rate limit does nothing at the first step and when `dt <= 0`. Every joint the layer changed
//! is reported ([`SafetyReport`]); the runtime's `status` output is then `safety_active`.

use serde::{Deserialize, Serialize};

/// Which safety functions are on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SafetyOptions {
    /// Clamp each torque to its effort limit (joints without a positive finite limit are left alone).
    pub saturate_effort: bool,
    /// Largest torque change per second per joint (N m/s), e.g. 1000 as libfranka applies.
    pub torque_rate_limit: Option<f64>,
    /// Meet the two bounds above through the redundancy before clamping ([`crate::saturation`]).
    #[serde(default)]
    pub null_space_saturation: bool,
}

impl SafetyOptions {
    /// Both sets at once: saturation if either saturates, the lower rate limit of the two.
    pub fn stricter(self, other: SafetyOptions) -> SafetyOptions {
        SafetyOptions {
            saturate_effort: self.saturate_effort || other.saturate_effort,
            null_space_saturation: self.null_space_saturation || other.null_space_saturation,
            torque_rate_limit: match (self.torque_rate_limit, other.torque_rate_limit) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
        }
    }
}

/// What the safety layer did this step, per physical joint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyReport {
    /// Joints clamped to their effort limit.
    pub saturated: Vec<bool>,
    /// Joints whose change was limited by the torque-rate limit.
    pub rate_limited: Vec<bool>,
}

impl SafetyReport {
    /// Nothing acted, for `n` joints.
    pub fn new(n: usize) -> Self {
        Self { saturated: vec![false; n], rate_limited: vec![false; n] }
    }

    /// Whether any joint was changed.
    pub fn acted(&self) -> bool {
        self.saturated.iter().chain(self.rate_limited.iter()).any(|&b| b)
    }
}

/// The largest change over `dt` at `rate`, a part in 1e9 inside it: `prev + step` is rounded,
/// and a torque a part in 1e15 over the rate is still over it for a checker dividing by `dt`.
fn rate_step(rate: f64, dt: f64) -> f64 {
    rate * dt * (1.0 - 1e-9)
}

/// The bounds of this step for each physical joint, into `lower` and `upper`: the effort limit
/// (when saturating and the joint has a positive finite one) intersected with the rate limit's
/// box around `previous` (when given and `dt > 0`); infinite where nothing bounds the joint.
pub fn bounds(options: &SafetyOptions, effort: &[f64], previous: Option<(&[f64], f64)>, lower: &mut [f64], upper: &mut [f64]) {
    lower.fill(f64::NEG_INFINITY);
    upper.fill(f64::INFINITY);
    if options.saturate_effort {
        for i in 0..lower.len() {
            let e = effort[i];
            if e.is_finite() && e > 0.0 {
                lower[i] = -e;
                upper[i] = e;
            }
        }
    }
    if let (Some(rate), Some((prev, dt))) = (options.torque_rate_limit, previous) {
        if dt > 0.0 {
            let step = rate_step(rate, dt);
            for i in 0..lower.len() {
                let (lo, hi) = (lower[i].max(prev[i] - step), upper[i].min(prev[i] + step));
                // A previous torque outside the effort range (a limit lowered since) still
                // leaves one admissible value: the rate box's end nearest the range.
                (lower[i], upper[i]) = if lo <= hi {
                    (lo, hi)
                } else {
                    let v = hi.clamp(lower[i], upper[i]);
                    (v, v)
                };
            }
        }
    }
}

/// Applies the layer to `tau` in place. `previous` is `Some((tau_prev, dt))` when a previous
/// committed torque exists. Allocation-free.
pub fn apply(options: &SafetyOptions, effort: &[f64], previous: Option<(&[f64], f64)>, tau: &mut [f64], report: &mut SafetyReport) {
    report.saturated.fill(false);
    report.rate_limited.fill(false);
    if let (Some(rate), Some((prev, dt))) = (options.torque_rate_limit, previous) {
        if dt > 0.0 {
            let step = rate_step(rate, dt);
            for i in 0..tau.len() {
                let limited = tau[i].clamp(prev[i] - step, prev[i] + step);
                if limited != tau[i] {
                    tau[i] = limited;
                    report.rate_limited[i] = true;
                }
            }
        }
    }
    if options.saturate_effort {
        for i in 0..tau.len() {
            let e = effort[i];
            if e.is_finite() && e > 0.0 {
                let limited = tau[i].clamp(-e, e);
                if limited != tau[i] {
                    tau[i] = limited;
                    report.saturated[i] = true;
                }
            }
        }
    }
}
