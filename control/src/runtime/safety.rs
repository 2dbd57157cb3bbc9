//! The optional safety layer: effort saturation and a torque-rate limit, off by default.
//!
//! Applied to the controller's torque after it is computed, in this order:
//!
//! ```text
//! rate limit:  tau_i <- clamp(tau_i, tau_prev_i - r dt, tau_prev_i + r dt)   (r in N m/s, dt = t - t_prev)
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
}

impl SafetyOptions {
    /// Both sets at once: saturation if either saturates, the lower rate limit of the two.
    pub fn stricter(self, other: SafetyOptions) -> SafetyOptions {
        SafetyOptions {
            saturate_effort: self.saturate_effort || other.saturate_effort,
            torque_rate_limit: match (self.torque_rate_limit, other.torque_rate_limit) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
        }
    }
}

/// What the safety layer did this step, per physical joint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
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

/// Applies the layer to `tau` in place. `previous` is `Some((tau_prev, dt))` when a previous
/// committed torque exists. Allocation-free.
pub fn apply(options: &SafetyOptions, effort: &[f64], previous: Option<(&[f64], f64)>, tau: &mut [f64], report: &mut SafetyReport) {
    report.saturated.fill(false);
    report.rate_limited.fill(false);
    if let (Some(rate), Some((prev, dt))) = (options.torque_rate_limit, previous) {
        if dt > 0.0 {
            let step = rate * dt;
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
