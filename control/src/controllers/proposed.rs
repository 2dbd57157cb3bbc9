//! The paper's method (Sec. 5): null-space velocity control (eqs. 16-18) towards the
//! weighted-least-norm desired motion (eqs. 24-25) that descends the torque cost (eqs. 26-31).
//!
//! Per step, with `J^+`, `N` unweighted (and damped, eq. 7) and `J_W^+`, `N_W` weighted by `W`
//! (eqs. 32-34, or 37 with virtual joints):
//!
//! ```text
//! ydot   = alpha1 grad h                  (26)        [proposed-descent: alpha1 W^-1 grad h]
//! ydd    = alpha1 d/dt(grad h) - alpha2 M^-1 (c + tau_R)      (31)
//! qd_d   = J_W^+ xd + N_W ydot                                 (24)
//! qdd_d  = J_W^+ (xdd - Jdot ydot) + Jdot_W^+ (xd - J ydot) + N_W ydd    (25)
//!        = d/dt qd_d - alpha2 N_W M^-1 (c + tau_R),  d/dt by backward difference
//! e_N    = N (qd_d - qd)                                       (18)
//! zdd_N  = N (qdd_d + K_N e_N) - (Jdot^+ + J^+ Jdot J^+) J (qd_d - qd)  (17)
//! qdd    = J^+ (xdd - Jdot qd) + zdd_N                         (16)
//! ```
//!
//! `ydot` is taken from (26) at every step rather than integrated from `ydd` (integrating drifts;
//! docs/method.md). (25) is the exact time derivative of (24), so we evaluate it as a backward
//! difference of `qd_d`: the `alpha1 d/dt(grad h)` of (31) is inside it, and so is the change of
//! `W`, which an analytic (25) with `W` held constant would miss. `Jdot^+` in (17) is analytic
//! (in closed form, see the comment at (17)). `xd` is the reference twist, `xdd`
//! the tracking command.
//!
//! The eq. (34) switch is blended in time by default ([`crate::weighting::LimitSwitch::Smooth`]):
//! `W_ii = M_ii + s_i |d(q_i)|`, `s_i` following the test through a critically damped filter, so
//! `W` and the torque never jump when a joint's velocity changes sign (docs/method.md, "Commands a real arm accepts").
//!
//! Beyond the paper and off by default, `null_space_integral_gain = K_I` adds `K_I z_N` inside the
//! projection of (17), `z_N = N (z_N + e_N dt)` the integral of the null-space velocity error (18)
//! (clamped to `K_I |z_i| <= K_N qd_max,i`): a constant torque error, such as a wrong weight
//! estimate in `F_R`, then leaves no steady velocity error, so the joints do not drift from `qd_d`.

use super::core::Core;
use super::{ControlError, ControlInput, ControlOutput, Controller, ControllerMemory, ControllerParams, Method, MEMORY_VERSION};
use crate::linalg::{CholeskyFactor, FactoredPseudoInverse, Weighting};
use crate::model::Model;
use crate::weighting::{approach_pattern, blended_weighting_matrix, critically_damped_step, LimitSwitch, WeightingRule};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};

#[derive(Clone, Debug)]
struct NullSpaceCore {
    core: Core,
    descent: bool,
    rule: WeightingRule,
    weight: DMatrix<f64>,
    weight_factor: CholeskyFactor,
    weighted_pinv: FactoredPseudoInverse,
    // Memory for backward differences.
    has_previous: bool,
    previous_time: f64,
    previous_desired_velocity: DVector<f64>,
    previous_limit_pattern: Vec<bool>,
    previous_limit_blend: Vec<f64>,
    previous_limit_blend_rate: Vec<f64>,
    previous_null_integral: DVector<f64>,
    // A successful compute not yet committed: its time; its qd_d, pattern and blend are in the scratch below.
    pending: bool,
    pending_time: f64,
    // Scratch.
    limit_pattern: Vec<bool>,
    limit_blend: Vec<f64>,
    limit_blend_rate: Vec<f64>,
    null_integral: DVector<f64>,
    y_velocity: DVector<f64>,
    null_velocity: DVector<f64>,
    desired_velocity: DVector<f64>,
    desired_acceleration: DVector<f64>,
    velocity_error: DVector<f64>,
    null_error: DVector<f64>,
    vector_a: DVector<f64>,
    vector_b: DVector<f64>,
}

impl NullSpaceCore {
    fn new(model: &Model, params: ControllerParams, descent: bool) -> Self {
        let n = model.nv();
        Self {
            core: Core::new(model, params),
            descent,
            rule: WeightingRule::for_model(model),
            weight: DMatrix::zeros(n, n),
            weight_factor: CholeskyFactor::new(n),
            weighted_pinv: FactoredPseudoInverse::new(n),
            has_previous: false,
            previous_time: 0.0,
            previous_desired_velocity: DVector::zeros(n),
            previous_limit_pattern: vec![false; n],
            previous_limit_blend: vec![0.0; n],
            previous_limit_blend_rate: vec![0.0; n],
            previous_null_integral: DVector::zeros(n),
            pending: false,
            pending_time: 0.0,
            limit_pattern: vec![false; n],
            limit_blend: vec![0.0; n],
            limit_blend_rate: vec![0.0; n],
            null_integral: DVector::zeros(n),
            y_velocity: DVector::zeros(n),
            null_velocity: DVector::zeros(n),
            desired_velocity: DVector::zeros(n),
            desired_acceleration: DVector::zeros(n),
            velocity_error: DVector::zeros(n),
            null_error: DVector::zeros(n),
            vector_a: DVector::zeros(n),
            vector_b: DVector::zeros(n),
        }
    }

    fn method(&self) -> Method {
        if self.descent {
            Method::ProposedDescent
        } else {
            Method::Proposed
        }
    }

    /// `(alpha1, alpha2)`, scaled by the load shares when `adaptive_alphas` is on (Sec. 7.1).
    fn alphas(&self) -> (f64, f64) {
        let p = &self.core.params;
        if !p.adaptive_alphas {
            return (p.alpha1, p.alpha2);
        }
        let external = self.core.tau_external.norm();
        let dynamic = self.core.coriolis.norm();
        let share = external / (external + dynamic + 1e-12);
        (p.alpha1 * share, p.alpha2 * (1.0 - share))
    }

    fn compute(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<(), ControlError> {
        self.pending = false;
        let with_coriolis = self.core.params.alpha2 != 0.0 || self.core.params.adaptive_alphas;
        self.core.prepare(model, input, out, true, with_coriolis)?;
        let (alpha1, alpha2) = self.alphas();
        let c = &mut self.core;

        // W (eqs. 32-34 or 37) and the weighted pseudoinverse (eq. 5), kept factored. The eq. (34)
        // test gives a 0/1 target per joint; the literal rule uses it as is, the smooth one filters
        // it (critically damped, exact over dt) so W_ii = M_ii + s_i |d_i| never jumps.
        let dt = input.time - self.previous_time;
        approach_pattern(model, input.q, input.qd, &mut self.limit_pattern);
        if let Some(guard) = c.params.limit_guard {
            // Inside a guard band the limit term stays on whichever way the joint moves: there the
            // guard makes the velocity change sign, and |d| is large, so the (34) test would
            // switch large terms of W on and off (docs/method.md).
            for (on, (joint, &q)) in self.limit_pattern.iter_mut().zip(model.joints.iter().zip(input.q.iter())) {
                let width = guard.band.min(0.5 * (joint.limits.upper - joint.limits.lower));
                if width.is_finite() && (joint.limits.upper - q < width || q - joint.limits.lower < width) {
                    *on = true;
                }
            }
        }
        for i in 0..self.limit_pattern.len() {
            let target = if self.limit_pattern[i] { 1.0 } else { 0.0 };
            (self.limit_blend[i], self.limit_blend_rate[i]) = match c.params.limit_switch {
                LimitSwitch::Smooth if self.has_previous => {
                    let time = c.params.limit_blend_time;
                    critically_damped_step(self.previous_limit_blend[i], self.previous_limit_blend_rate[i], target, 1.0 / time, dt)
                }
                _ => (target, 0.0),
            };
        }
        // The filter can overshoot [0, 1] slightly after a reversal; W uses the clamped blend, so
        // W_ii never drops below M_ii (W stays positive definite) and stays continuous.
        for (clamped, &s) in self.vector_a.iter_mut().zip(self.limit_blend.iter()) {
            *clamped = s.clamp(0.0, 1.0);
        }
        blended_weighting_matrix(
            model,
            self.rule,
            input.q,
            &c.mass,
            c.params.joint_limit_gamma,
            self.vector_a.as_slice(),
            &mut self.weight,
        );
        self.weight_factor.factor(&self.weight, "W")?;
        self.weighted_pinv.compute(&c.jacobian, Weighting::Factored(&self.weight_factor), c.params.singularity_damping)?;

        // ydot = alpha1 grad h (26), or alpha1 W^-1 grad h (proposed-descent).
        self.y_velocity.copy_from(&c.gradient);
        if self.descent {
            self.weight_factor.solve_mut(&mut self.y_velocity);
        }
        self.y_velocity *= alpha1;
        // Its null-space part N_W ydot, the second term of (24).
        self.weighted_pinv.project_null(&c.jacobian, &self.y_velocity, &mut self.null_velocity);
        if let Some(fraction) = c.params.null_velocity_limit {
            // Uniform scaling keeps the direction (and the descent property of proposed-descent).
            // A smooth saturation: a hard min(1, limit / v) has kinks, which the backward difference
            // of (25) turns into torque steps.
            let scale = smooth_velocity_scale(model, &self.null_velocity, fraction);
            self.null_velocity *= scale;
        }
        if let Some(guard) = c.params.limit_guard {
            // The joint-limit guard (beyond the paper): N_W g, from the actual positions q, added
            // after the saturation so that it is never scaled away by a large N_W ydot.
            if limit_guard_velocity(model, input.q, guard, &mut self.vector_a) {
                self.weighted_pinv.project_null(&c.jacobian, &self.vector_a, &mut self.vector_b);
                self.null_velocity += &self.vector_b;
            }
        }

        // qd_d = J_W^+ xd + N_W ydot   (24)
        let reference_twist = input.reference.twist;
        self.weighted_pinv.apply(1.0, &reference_twist, 0.0, &mut self.desired_velocity);
        self.desired_velocity += &self.null_velocity;

        // (25) is the time derivative of (24), with alpha1 d/dt(grad h) of (31) inside it. We take it
        // as a backward difference of qd_d over the time since the previous step: that includes the
        // change of W (M(q) and the joint-limit terms of eqs. 32-34), which the analytic (25) with W
        // held constant misses, and the e_N dynamics (19)-(21) need qdd_d = d/dt qd_d. It is zero at
        // the first step and, with the literal rule, when W switches (a joint turned towards or away
        // from a limit, eq. 34), where the difference would be an impulse; e_N then absorbs the step
        // through K_N. The smooth rule never switches W, so it always differences.
        // The -alpha2 M^-1 (c + tau_R) part of (31) enters through N_W, as in (25).
        let same_weighting = c.params.limit_switch == LimitSwitch::Smooth || self.limit_pattern == self.previous_limit_pattern;
        // A repeated or much shorter step (an FMI event, a jittery service) would divide a small
        // change by a tiny dt: difference only over at least half a control period.
        let differentiate = self.has_previous && same_weighting && dt >= 0.5 * c.params.control_period;
        if differentiate {
            self.desired_acceleration.copy_from(&self.desired_velocity);
            self.desired_acceleration -= &self.previous_desired_velocity;
            self.desired_acceleration /= dt;
        } else {
            self.desired_acceleration.fill(0.0);
        }
        if alpha2 != 0.0 {
            self.vector_a.copy_from(&c.coriolis);
            self.vector_a += &c.tau_external;
            c.mass_factor.solve_mut(&mut self.vector_a);
            self.weighted_pinv.project_null(&c.jacobian, &self.vector_a, &mut self.vector_b);
            self.desired_acceleration.axpy(-alpha2, &self.vector_b, 1.0);
        }
        // e_N = N (qd_d - qd)   (18)
        self.velocity_error.copy_from(&self.desired_velocity);
        self.velocity_error -= &c.joint_velocity;
        c.pinv.project_null(&c.jacobian, &self.velocity_error, &mut self.null_error);
        // Beyond the paper: the integral of e_N, z_N = N (z_N + e_N dt), over the time since the
        // previous step (a repeated or early step adds nothing), kept in the current null space and
        // bounded by K_I |z_i| <= K_N qd_max,i. Stored on commit.
        let integral_gain = c.params.null_space_integral_gain;
        if integral_gain > 0.0 {
            self.vector_a.copy_from(&self.previous_null_integral);
            if self.has_previous && dt >= 0.5 * c.params.control_period {
                self.vector_a.axpy(dt, &self.null_error, 1.0);
            }
            c.pinv.project_null(&c.jacobian, &self.vector_a, &mut self.null_integral);
            for (z, joint) in self.null_integral.iter_mut().zip(model.joints.iter()) {
                let bound = c.params.null_space_gain * joint.limits.velocity / integral_gain;
                if bound.is_finite() {
                    *z = z.clamp(-bound, bound);
                }
            }
        } else {
            self.null_integral.fill(0.0);
        }
        // (17) into (16). With W = I, J^+ = J^T G^-1, and G = J J^T + lambda I held over the step,
        //   (Jdot^+ + J^+ Jdot J^+) s = Jdot^T w - J^+ (J Jdot^T w),   w = G^-1 s,  s = J (qd_d - qd),
        // so qdd = N (qdd_d + K_N e_N) - Jdot^T w + J^+ (J Jdot^T w + xdd - Jdot qd),
        // four products with G^-1 in all.
        self.vector_a.copy_from(&self.desired_acceleration);
        self.vector_a.axpy(c.params.null_space_gain, &self.null_error, 1.0);
        if integral_gain > 0.0 {
            self.vector_a.axpy(integral_gain, &self.null_integral, 1.0);
        }
        c.pinv.project_null(&c.jacobian, &self.vector_a, &mut out.qdd);
        let mut task_velocity_error = Vector6::zeros();
        task_velocity_error.gemv(1.0, &c.jacobian, &self.velocity_error, 0.0);
        let w = c.pinv.gram_solve(&task_velocity_error);
        self.vector_b.gemv_tr(1.0, &c.jacobian_dot, &w, 0.0);
        out.qdd -= &self.vector_b;
        let mut combined: Vector6<f64> = c.task_acceleration - c.jdot_qd;
        combined.gemv(1.0, &c.jacobian, &self.vector_b, 1.0);
        c.pinv.apply(1.0, &combined, 1.0, &mut out.qdd);
        c.finish(model, input.q, input.qd, out)?;
        // Only a successful step can update the memory, and only when committed.
        self.pending = true;
        self.pending_time = input.time;
        Ok(())
    }

    fn commit(&mut self) {
        if !self.pending {
            return;
        }
        self.pending = false;
        self.has_previous = true;
        self.previous_time = self.pending_time;
        self.previous_desired_velocity.copy_from(&self.desired_velocity);
        self.previous_limit_pattern.copy_from_slice(&self.limit_pattern);
        self.previous_limit_blend.copy_from_slice(&self.limit_blend);
        self.previous_limit_blend_rate.copy_from_slice(&self.limit_blend_rate);
        self.previous_null_integral.copy_from(&self.null_integral);
    }

    fn reset(&mut self) {
        self.pending = false;
        self.has_previous = false;
        self.previous_time = 0.0;
        self.previous_desired_velocity.fill(0.0);
        self.previous_limit_pattern.fill(false);
        self.previous_limit_blend.fill(0.0);
        self.previous_limit_blend_rate.fill(0.0);
        self.previous_null_integral.fill(0.0);
    }

    fn memory_into(&self, out: &mut ControllerMemory) {
        fn fill<T: Copy>(to: &mut Vec<T>, from: &[T]) {
            to.clear();
            to.extend_from_slice(from);
        }
        out.version = MEMORY_VERSION;
        out.method = self.method();
        out.has_previous = self.has_previous;
        out.previous_time = self.previous_time;
        fill(&mut out.previous_desired_velocity, self.previous_desired_velocity.as_slice());
        fill(&mut out.previous_limit_pattern, &self.previous_limit_pattern);
        fill(&mut out.previous_limit_blend, &self.previous_limit_blend);
        fill(&mut out.previous_limit_blend_rate, &self.previous_limit_blend_rate);
        fill(&mut out.previous_null_integral, self.previous_null_integral.as_slice());
    }

    fn restore(&mut self, m: &ControllerMemory) -> Result<(), ControlError> {
        let n = self.previous_desired_velocity.len();
        if m.version != MEMORY_VERSION || m.method != self.method() {
            return Err(ControlError::BadMemory(format!(
                "memory of {} version {}, expected {} version {MEMORY_VERSION}",
                m.method,
                m.version,
                self.method()
            )));
        }
        if [
            m.previous_desired_velocity.len(),
            m.previous_limit_pattern.len(),
            m.previous_limit_blend.len(),
            m.previous_limit_blend_rate.len(),
            m.previous_null_integral.len(),
        ]
        .iter()
        .any(|&len| len != n)
        {
            return Err(ControlError::BadMemory(format!("sizes do not match a {n}-joint model")));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(m.previous_time.is_finite()
            && finite(&m.previous_desired_velocity)
            && finite(&m.previous_limit_blend)
            && finite(&m.previous_limit_blend_rate)
            && finite(&m.previous_null_integral))
        {
            return Err(ControlError::BadMemory("non-finite entries".into()));
        }
        self.pending = false;
        self.has_previous = m.has_previous;
        self.previous_time = m.previous_time;
        self.previous_desired_velocity.copy_from_slice(&m.previous_desired_velocity);
        self.previous_limit_pattern.copy_from_slice(&m.previous_limit_pattern);
        self.previous_limit_blend.copy_from_slice(&m.previous_limit_blend);
        self.previous_limit_blend_rate.copy_from_slice(&m.previous_limit_blend_rate);
        self.previous_null_integral.copy_from_slice(&m.previous_null_integral);
        Ok(())
    }
}

/// The guard velocity `g` of [`super::LimitGuard`] into `out`; false when every joint is outside
/// its bands (then `g = 0`). Joints without a finite range are left alone.
fn limit_guard_velocity(model: &Model, q: &[f64], guard: super::LimitGuard, out: &mut DVector<f64>) -> bool {
    let ramp = |x: f64| {
        let x = x.clamp(0.0, 1.0);
        x * x * x * (10.0 + x * (6.0 * x - 15.0))
    };
    let mut any = false;
    for (i, joint) in model.joints.iter().enumerate() {
        let (low, high) = (joint.limits.lower, joint.limits.upper);
        let width = guard.band.min(0.5 * (high - low));
        let speed = guard.speed * joint.limits.velocity;
        out[i] = 0.0;
        if !(width.is_finite() && width > 0.0 && speed.is_finite()) {
            continue;
        }
        let push = ramp(1.0 - (high - q[i]) / width) - ramp(1.0 - (q[i] - low) / width);
        if push != 0.0 {
            any = true;
            out[i] = -speed * push;
        }
    }
    any
}

/// Exponent of the smooth saturation in [`smooth_velocity_scale`].
const SATURATION_EXPONENT: i32 = 8;

/// The factor that scales a null-space velocity `v` so that no joint exceeds `fraction` of its
/// velocity limit, smoothly: with `r_i = |v_i| / (fraction v_max,i)` and `p = 8`,
///
/// ```text
/// scale = (1 + sum_i r_i^p)^(-1/p)
/// ```
///
/// which is 1 - O(r^p) for small velocities, tends to `1 / max_i r_i` for large ones, never lets a
/// scaled `r_i` reach 1, and is smooth in `v` (the hard `min(1, 1 / max r_i)` has kinks where the
/// bound starts to act and where the binding joint changes). Joints without a finite limit are
/// ignored; a zero limit stops the motion.
fn smooth_velocity_scale(model: &Model, v: &DVector<f64>, fraction: f64) -> f64 {
    let ratio = |i: usize| {
        let limit = fraction * model.joints[i].limits.velocity;
        if limit.is_finite() {
            v[i].abs() / limit
        } else {
            0.0
        }
    };
    let largest = (0..v.len()).map(ratio).fold(0.0, f64::max);
    if largest == 0.0 {
        return 1.0;
    }
    if !largest.is_finite() {
        return 0.0;
    }
    // scale = 1 / (m (m^-p + sum (r_i / m)^p)^(1/p)), m = max r_i: no overflow for large ratios.
    let sum: f64 = (0..v.len()).map(|i| (ratio(i) / largest).powi(SATURATION_EXPONENT)).sum();
    let p = f64::from(SATURATION_EXPONENT);
    1.0 / (largest * (largest.powi(-SATURATION_EXPONENT) + sum).powf(1.0 / p))
}

macro_rules! null_space_controller {
    ($name:ident, $descent:expr, $doc:literal) => {
        #[doc = $doc]
        #[derive(Clone, Debug)]
        pub struct $name(NullSpaceCore);

        impl $name {
            /// Builds the controller and its workspace for `model`, after checking `params`.
            pub fn new(model: &Model, params: ControllerParams) -> Result<Self, ControlError> {
                params.validate(model)?;
                Ok(Self(NullSpaceCore::new(model, params, $descent)))
            }
        }

        impl Controller for $name {
            fn method(&self) -> Method {
                self.0.method()
            }
            fn compute(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<(), ControlError> {
                self.0.compute(model, input, out)
            }
            fn commit(&mut self) {
                self.0.commit()
            }
            fn reset(&mut self) {
                self.0.reset()
            }
            fn memory_into(&self, out: &mut ControllerMemory) {
                self.0.memory_into(out)
            }
            fn restore(&mut self, memory: &ControllerMemory) -> Result<(), ControlError> {
                self.0.restore(memory)
            }
            fn params(&self) -> &ControllerParams {
                &self.0.core.params
            }
            fn set_params(&mut self, model: &Model, params: ControllerParams) -> Result<(), ControlError> {
                self.0.core.set_params(model, params)?;
                self.0.pending = false;
                Ok(())
            }
            fn set_wrench(&mut self, force: Vector3<f64>, moment: Vector3<f64>) -> Result<(), ControlError> {
                self.0.core.set_wrench(force, moment)
            }
        }
    };
}

null_space_controller!(Proposed, false, "The paper's method (Sec. 5), with `ydot = alpha1 grad h` (eq. 26).");
null_space_controller!(
    ProposedDescent,
    true,
    "The paper's method with `ydot = alpha1 W^-1 grad h`: `N_W W^-1` is symmetric positive semi-definite, so the null-space motion descends `h` for any `W`."
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_guard_is_zero_outside_its_band_and_pushes_back_inside() {
        let model =
            Model::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand")
                .unwrap();
        let guard = super::super::LimitGuard { band: 0.25, speed: 1.0 };
        let j = 4; // right_j4: [-2.9761, 2.9761] rad, 3.485 rad/s
        let (high, vmax) = (model.joints[j].limits.upper, model.joints[j].limits.velocity);
        let mut out = DVector::zeros(7);
        let g_at = |qj: f64, out: &mut DVector<f64>| {
            let mut q = [0.0; 7];
            q[j] = qj;
            let any = limit_guard_velocity(&model, &q, guard, out);
            (any, out[j])
        };
        // The neutral pose is outside every band: nothing.
        assert_eq!(g_at(0.0, &mut out), (false, 0.0));
        assert_eq!(g_at(high - 0.2501, &mut out), (false, 0.0));
        // Inside: away from the upper limit (negative), the C2 ramp 6x^5 - 15x^4 + 10x^3 at x = 1/2 is 1/2.
        let (any, g) = g_at(high - 0.125, &mut out);
        assert!(any);
        approx::assert_relative_eq!(g, -0.5 * vmax, epsilon = 1e-12);
        // At and past the limit: the full speed; mirrored at the lower limit.
        approx::assert_relative_eq!(g_at(high, &mut out).1, -vmax, epsilon = 1e-12);
        approx::assert_relative_eq!(g_at(high + 0.3, &mut out).1, -vmax, epsilon = 1e-12);
        approx::assert_relative_eq!(g_at(-high + 0.125, &mut out).1, 0.5 * vmax, epsilon = 1e-12);
        // C1 at the band edge: the slope by finite differences vanishes there.
        let h = 1e-4;
        let edge = high - 0.25;
        let slope = (g_at(edge + h, &mut out).1 - g_at(edge, &mut out).1) / h;
        // S'(x) = 30 x^2 (1 - x)^2: 30 h^2 / band^3 at the edge, 1.875 / band mid-band.
        let mid = (g_at(high - 0.125 + h, &mut out).1 - g_at(high - 0.125 - h, &mut out).1) / (2.0 * h);
        approx::assert_relative_eq!(mid, -vmax * 1.875 / 0.25, max_relative = 1e-6);
        assert!(slope.abs() < 1e-4 && slope.abs() < 1e-5 * mid.abs(), "{slope} vs {mid}");
        // Other joints stay untouched.
        assert!((0..7).filter(|&i| i != j).all(|i| out[i] == 0.0));
    }

    #[test]
    fn smooth_velocity_scale_bounds_every_joint_and_is_smooth() {
        let model =
            Model::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand")
                .unwrap();
        let limits: Vec<f64> = model.joints.iter().map(|j| j.limits.velocity).collect();
        let fraction = 0.3;
        let direction = DVector::from_vec(vec![0.3, -1.0, 0.5, 0.8, -0.2, 0.1, 0.6]);
        let scale_at = |a: f64| smooth_velocity_scale(&model, &(&direction * a), fraction);
        // Small: almost untouched; large: the binding joint approaches, never reaches, its bound.
        assert!((scale_at(1e-3) - 1.0).abs() < 1e-12);
        for a in [0.1, 0.5, 1.0, 3.0, 100.0] {
            let v = &direction * a * scale_at(a);
            let worst = (0..7).map(|i| v[i].abs() / (fraction * limits[i])).fold(0.0, f64::max);
            assert!(worst < 1.0, "a = {a}: {worst}");
        }
        let v = &direction * 1e3 * scale_at(1e3);
        let worst = (0..7).map(|i| v[i].abs() / (fraction * limits[i])).fold(0.0, f64::max);
        assert!(worst > 0.99, "{worst}");
        // Smooth: second differences along a ray stay small where the hard rule has a kink.
        let hard = |a: f64| {
            let m = (0..7).map(|i| (direction[i] * a).abs() / (fraction * limits[i])).fold(0.0, f64::max);
            a * m.max(1.0).recip()
        };
        let kink = (0..7).map(|i| fraction * limits[i] / direction[i].abs()).fold(f64::INFINITY, f64::min);
        let h = 1e-3;
        let second = |f: &dyn Fn(f64) -> f64| (f(kink + h) - 2.0 * f(kink) + f(kink - h)) / (h * h);
        let hard_second = second(&hard).abs();
        let smooth_second = second(&|a| a * scale_at(a)).abs();
        assert!(hard_second > 100.0 && smooth_second < 10.0, "hard {hard_second}, smooth {smooth_second}");
        // Degenerate inputs.
        assert_eq!(smooth_velocity_scale(&model, &DVector::zeros(7), fraction), 1.0);
    }
}
