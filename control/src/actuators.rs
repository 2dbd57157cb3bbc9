//! Actuator facts of each joint: armature, viscous damping, Coulomb friction and the effort limit.
//!
//! A real joint is driven through a gearbox: the rotor's inertia, reflected through the gear
//! ratio, adds to the joint's own (the *armature* `I_a`, on the diagonal of `M(q)`); the gearbox
//! loses torque to viscous damping `D qd` and to Coulomb friction; the motor gives at most the
//! effort limit. The joint torque the controller must command is then
//!
//! ```text
//! tau = (M(q) + diag(I_a)) qdd + c + g + tau_R + D v + F_c tanh(v / v_s),   v = qd + qdd T/2
//! ```
//!
//! `v` is the velocity expected in the middle of the control period `T` over which the torque is
//! held. Coulomb friction `F_c sign(v)` is discontinuous at rest; the controller compensates it
//! with `F_c tanh(v / v_s)`, which is within 1 % of `F_c sign(v)` once `|v| > 2.65 v_s` and
//! changes smoothly through zero, so a joint at rest with a noisy velocity gets no torque chatter
//! of `2 F_c` (the torque changes by at most `F_c / v_s` per unit of velocity).
//!
//! The URDF gives damping (`<dynamics damping>`), friction (`<dynamics friction>`) and effort
//! (`<limit effort>`); a scenario's `[actuators.<joint>]` overrides any of them and adds the
//! armature, which URDF has not. [`Actuator`]s are indexed by physical joint (virtual joints,
//! Sec. 6.2, have no actuator), in chain order.

use crate::model::Model;

/// The actuator facts of one physical joint. Units are those of the joint: rotational (kg m^2,
/// N m s/rad, N m) for a revolute joint, linear (kg, N s/m, N) for a prismatic one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuator {
    /// Reflected rotor inertia `I_a`, added to `M_ii` (>= 0).
    pub armature: f64,
    /// Viscous damping `D` (>= 0).
    pub damping: f64,
    /// Coulomb friction `F_c` (>= 0).
    pub friction: f64,
    /// Effort limit (>= 0): the largest torque or force the actuator gives; 0 or `+inf` when none
    /// is given (URDF's `effort="0"`, a continuous joint without `<limit>`): then no limit is
    /// enforced or reported.
    pub effort: f64,
}

impl Actuator {
    /// The facts `model` holds for joint `i`.
    pub fn of(model: &Model, i: usize) -> Actuator {
        let j = &model.joints[i];
        Actuator { armature: j.armature, damping: j.damping, friction: j.friction, effort: j.limits.effort }
    }

    /// The first fact that is not a finite number in its range, with its name and the range.
    pub fn invalid(&self) -> Option<(&'static str, f64, &'static str)> {
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        [
            ("armature", self.armature, nonneg(self.armature), ">= 0"),
            ("damping", self.damping, nonneg(self.damping), ">= 0"),
            ("friction", self.friction, nonneg(self.friction), ">= 0"),
            ("effort", self.effort, !self.effort.is_nan() && self.effort >= 0.0, ">= 0 (or +inf, no limit)"),
        ]
        .into_iter()
        .find(|(_, _, ok, _)| !ok)
        .map(|(name, value, _, range)| (name, value, range))
    }
}

/// Largest armature a scenario or a runtime parameter accepts (kg m^2 or kg).
pub const MAX_ARMATURE: f64 = 1e4;
/// Largest viscous damping accepted (N m s/rad or N s/m).
pub const MAX_DAMPING: f64 = 1e6;
/// Largest Coulomb friction accepted (N m or N).
pub const MAX_FRICTION: f64 = 1e6;
/// Largest effort limit accepted (N m or N).
pub const MAX_EFFORT: f64 = 1e7;
/// Range of the smooth-friction velocity `v_s` (rad/s or m/s).
pub const FRICTION_VELOCITY_RANGE: (f64, f64) = (1e-6, 10.0);

/// The facts of every physical joint of `model`, chain order.
pub fn actuators_of(model: &Model) -> Vec<Actuator> {
    model.physical_joints().into_iter().map(|i| Actuator::of(model, i)).collect()
}

/// `model` with `actuators` (one per physical joint, chain order) written into its joints.
/// Refuses a list of the wrong length or a fact out of its range: the error is the fact's name
/// (`"actuators"` for the length) and a message naming the joint.
pub fn with_actuators(model: &Model, actuators: &[Actuator]) -> Result<Model, (&'static str, String)> {
    let physical = model.physical_joints();
    if actuators.len() != physical.len() {
        return Err(("actuators", format!("{} actuators for {} physical joints", actuators.len(), physical.len())));
    }
    let mut out = model.clone();
    for (&i, a) in physical.iter().zip(actuators) {
        if let Some((field, value, range)) = a.invalid() {
            return Err((
                field,
                format!("joint '{}': {field} must be a finite number {range}, got {}", crate::limits::num(value), model.joints[i].name),
            ));
        }
        let j = &mut out.joints[i];
        j.armature = a.armature;
        j.damping = a.damping;
        j.friction = a.friction;
        j.limits.effort = a.effort;
    }
    Ok(out)
}

/// Smooth Coulomb friction `F_c tanh(v / v_s)` (see the module docs); `F_c sign(v)` as
/// `v_s -> 0`. Zero when `friction` is zero, whatever `v`.
#[inline]
pub fn smooth_coulomb(friction: f64, velocity: f64, smoothing: f64) -> f64 {
    if friction == 0.0 {
        0.0
    } else {
        friction * (velocity / smoothing).tanh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_coulomb_is_odd_bounded_and_tends_to_the_sign() {
        for &v in &[-1.0, -0.1, -1e-3, 0.0, 1e-3, 0.1, 1.0] {
            let f = smooth_coulomb(0.3, v, 0.01);
            assert!(f.abs() <= 0.3);
            assert_eq!(f, -smooth_coulomb(0.3, -v, 0.01));
        }
        assert!((smooth_coulomb(0.3, 0.0265, 0.01) - 0.3).abs() < 0.01 * 0.3);
        assert_eq!(smooth_coulomb(0.0, 1.0, 0.01), 0.0);
        // Slope at rest F_c / v_s.
        let h = 1e-7;
        let slope = (smooth_coulomb(0.3, h, 0.01) - smooth_coulomb(0.3, -h, 0.01)) / (2.0 * h);
        assert!((slope - 30.0).abs() < 1e-6, "{slope}");
    }
}
