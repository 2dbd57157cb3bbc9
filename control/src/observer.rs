//! A disturbance observer of the joint torque the model does not explain: friction, damping and
//! armature known only roughly, a payload heavier than told. Off unless its gain is set.
//!
//! The plant obeys `M qdd + n = u + d`: `u` the torque sent, `n` everything the model holds apart
//! from inertia (eq. 8's `c + g + tau_R` and the actuator terms), `d` the unmodelled joint torque.
//! The generalised momentum `p = M qd` of the plant changes as `p' = u + d - n + M' qd`; over one
//! control period `T` from step `j` to step `k`, with the accelerations the controller commanded,
//! `qdd_c` (for which its model gives the torque `tau_c`: `M qdd_c + n = tau_c`),
//!
//! ```text
//! e_k = M_e (qd_k - qd_j) / T - M_e qdd_c,j + (tau_c,j - u_j)      the momentum residual, per joint
//! r_k = clamp(r_j + g (e_k - r_j), -r_max, r_max)                  g = min(K_O T, 1)
//! ```
//!
//! `e_k` is `(p_k - p_j - (M_k - M_j) qd_k) / T` minus what the model predicts for the torque
//! sent: the discrete generalised-momentum residual (De Luca's observer) without differentiating
//! `qd` more than once per period, and `r` low-passes it at `K_O` rad/s. `M_e` is the torque's
//! slope in `qdd` (`ControlOutput::torque_slope`: `M` with the armature and the compensated
//! damping and friction's slopes). The runtime sends `u = tau_c - r` (then bounds and clamps it).
//!
//! Anti-windup: `e` compares the plant with the torque actually sent, after the bounds and the
//! clamp (the `tau_c - u` term), so a saturated joint does not make `r` grow; and `|r_i|` never
//! passes `r_max,i = limit * effort_i`, so a wrong estimate can take at most that share of a
//! joint's range. An estimate on its bound is reported (`status` `observer_limited`).

use serde::{Deserialize, Serialize};

/// The observer's settings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObserverOptions {
    /// `K_O` (1/s); 0 is off.
    pub gain: f64,
    /// `r_max` as a fraction of each joint's effort limit, in (0, 1].
    pub limit: f64,
}

/// The largest observer gain (1/s); `K_O T` is capped at 1 whatever the period.
pub const MAX_OBSERVER_GAIN: f64 = 1e4;

impl ObserverOptions {
    /// Whether the observer runs.
    pub fn on(&self) -> bool {
        self.gain > 0.0
    }

    /// Why these settings cannot be used with joints of these effort limits (`names`), or `None`.
    pub fn problem(&self, names: &[String], effort: &[f64]) -> Option<(&'static str, String)> {
        if !(self.gain.is_finite() && (0.0..=MAX_OBSERVER_GAIN).contains(&self.gain)) {
            return Some(("observer_gain", format!("must be in [0, {MAX_OBSERVER_GAIN}] 1/s, got {}", self.gain)));
        }
        if !self.on() {
            return None;
        }
        if !(self.limit.is_finite() && self.limit > 0.0 && self.limit <= 1.0) {
            return Some(("observer_limit", format!("must be in (0, 1] (a fraction of each effort limit), got {}", self.limit)));
        }
        names
            .iter()
            .zip(effort)
            .find(|(_, e)| !(e.is_finite() && **e > 0.0))
            .map(|(name, _)| ("observer_gain", format!("the observer is bounded by each joint's effort limit, and joint {name} has none")))
    }
}

/// What the observer remembers between steps, physical joints except `qd` and `qdd` (every joint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverState {
    /// The estimate `r` (N m or N) committed last.
    pub estimate: Vec<f64>,
    /// Whether a previous step exists.
    pub has_previous: bool,
    /// `qd_j`, every joint.
    pub previous_qd: Vec<f64>,
    /// `qdd_c,j`, every joint.
    pub previous_qdd: Vec<f64>,
    /// `tau_c,j - u_j`, physical joints.
    pub previous_gap: Vec<f64>,
}

impl ObserverState {
    /// Nothing observed yet, for `physical` of `n` joints.
    pub fn new(n: usize, physical: usize) -> Self {
        Self {
            estimate: vec![0.0; physical],
            has_previous: false,
            previous_qd: vec![0.0; n],
            previous_qdd: vec![0.0; n],
            previous_gap: vec![0.0; physical],
        }
    }

    /// Copies `other` (same sizes) without allocating.
    pub fn copy_from(&mut self, other: &ObserverState) {
        self.estimate.copy_from_slice(&other.estimate);
        self.has_previous = other.has_previous;
        self.previous_qd.copy_from_slice(&other.previous_qd);
        self.previous_qdd.copy_from_slice(&other.previous_qdd);
        self.previous_gap.copy_from_slice(&other.previous_gap);
    }

    /// Whether the vectors have these sizes and hold finite numbers.
    pub fn fits(&self, n: usize, physical: usize) -> Result<(), &'static str> {
        let sizes = self.estimate.len() == physical
            && self.previous_gap.len() == physical
            && self.previous_qd.len() == n
            && self.previous_qdd.len() == n;
        if !sizes {
            return Err("observer has vectors of the wrong length");
        }
        let finite =
            [&self.estimate, &self.previous_qd, &self.previous_qdd, &self.previous_gap].iter().all(|v| v.iter().all(|x| x.is_finite()));
        if finite {
            Ok(())
        } else {
            Err("observer holds a non-finite number")
        }
    }
}

/// The estimate at step `k` into `estimate` (physical joints): `qd` the velocities now (every
/// joint), `dt` the time since the committed step, `slope` this step's `M_e`, `physical` the
/// physical joints' indices, `bound` `r_max` per physical joint. Returns whether any estimate is
/// on its bound. Zero before the first committed step or when `dt <= 0`. Allocation-free.
#[allow(clippy::too_many_arguments)]
pub fn estimate(
    options: &ObserverOptions,
    state: &ObserverState,
    qd: &[f64],
    dt: f64,
    slope: &nalgebra::DMatrix<f64>,
    physical: &[usize],
    bound: &[f64],
    estimate: &mut [f64],
) -> bool {
    if !options.on() {
        estimate.fill(0.0);
        return false;
    }
    if !(state.has_previous && dt > 0.0) {
        estimate.copy_from_slice(&state.estimate);
        return estimate.iter().zip(bound).any(|(r, b)| r.abs() >= *b);
    }
    let g = (options.gain * dt).min(1.0);
    let mut limited = false;
    for (k, &i) in physical.iter().enumerate() {
        let mut residual = state.previous_gap[k];
        for c in 0..qd.len() {
            residual += slope[(i, c)] * ((qd[c] - state.previous_qd[c]) / dt - state.previous_qdd[c]);
        }
        let r = state.estimate[k] + g * (residual - state.estimate[k]);
        let b = bound[k];
        estimate[k] = r.clamp(-b, b);
        limited |= r.abs() >= b;
    }
    limited
}
