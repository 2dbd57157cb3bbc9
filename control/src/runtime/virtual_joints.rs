//! Virtual joints (paper Sec. 6.2) as the controller's own state.
//!
//! A virtual joint is massless and torque-free: no motor drives it and no sensor measures it. The
//! controller commands its acceleration `qdd_v` and integrates it itself, over each control period
//! `[t, t + h]` with the acceleration held, in `steps = max(1, round(h / plant_step))` sub-steps of
//! `h / steps`, with the scenario's integrator:
//!
//! ```text
//! semi-implicit Euler:  qd' = qd + dt qdd_v,  q' = q + dt qd'
//! RK4 (qdd_v constant): k1 = qd, k2 = k3 = qd + dt/2 qdd_v, k4 = qd + dt qdd_v,
//!                       q' = q + dt/6 k1 + dt/3 k2 + dt/3 k3 + dt/6 k4,  qd' = qd + dt qdd_v
//! ```
//!
//! (the same floating-point operations, in the same order, as the built-in plant applied to these
//! joints when it integrated them). The largest excursion past each joint's URDF limits is tracked
//! at every sub-step.

use crate::model::Model;
use crate::plant::Integrator;
use serde::{Deserialize, Serialize};

/// Positions, velocities and the largest limit excursion of the virtual joints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirtualJointState {
    /// Positions (rad), in chain order of the virtual joints.
    pub q: Vec<f64>,
    /// Velocities (rad/s).
    pub qd: Vec<f64>,
    /// Largest amount past a limit seen since the start (rad; 0 within).
    pub max_excursion: Vec<f64>,
}

impl VirtualJointState {
    /// At rest at `q0`.
    pub fn at_rest(q0: &[f64]) -> Self {
        let n = q0.len();
        Self { q: q0.to_vec(), qd: vec![0.0; n], max_excursion: vec![0.0; n] }
    }

    /// Copies `other` into `self` without allocating (same sizes).
    pub fn copy_from(&mut self, other: &VirtualJointState) {
        self.q.copy_from_slice(&other.q);
        self.qd.copy_from_slice(&other.qd);
        self.max_excursion.copy_from_slice(&other.max_excursion);
    }
}

/// How far `q` is past the limits `[lower, upper]` (0 within).
pub fn limit_excursion(lower: f64, upper: f64, q: f64) -> f64 {
    (lower - q).max(q - upper).max(0.0)
}

/// Integrates the virtual joints `joints` (indices into `model.joints`) over `duration` under the
/// held accelerations `qdd` (indexed like `model.joints`), `sub_step` seconds at most per sub-step.
/// The caller bounds `duration / sub_step`.
pub fn integrate(
    model: &Model,
    joints: &[usize],
    state: &mut VirtualJointState,
    qdd: &[f64],
    integrator: Integrator,
    sub_step: f64,
    duration: f64,
) {
    let steps = ((duration / sub_step).round() as usize).max(1);
    let h = duration / steps as f64;
    for _ in 0..steps {
        for (v, &i) in joints.iter().enumerate() {
            let a = qdd[i];
            match integrator {
                Integrator::SemiImplicitEuler => {
                    state.qd[v] += h * a;
                    state.q[v] += h * state.qd[v];
                }
                Integrator::Rk4 => {
                    let qd = state.qd[v];
                    let k1 = qd;
                    let k2 = 0.5 * h * a + qd;
                    let k3 = 0.5 * h * a + qd;
                    let k4 = h * a + qd;
                    let mut q = state.q[v];
                    q += h / 6.0 * k1;
                    q += h / 3.0 * k2;
                    q += h / 3.0 * k3;
                    q += h / 6.0 * k4;
                    state.q[v] = q;
                    let mut w = qd;
                    w += h / 6.0 * a;
                    w += h / 3.0 * a;
                    w += h / 3.0 * a;
                    w += h / 6.0 * a;
                    state.qd[v] = w;
                }
            }
            let limits = &model.joints[i].limits;
            let excursion = limit_excursion(limits.lower, limits.upper, state.q[v]);
            state.max_excursion[v] = state.max_excursion[v].max(excursion);
        }
    }
}
