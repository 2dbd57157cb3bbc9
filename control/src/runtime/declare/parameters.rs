//! The parameters: every controller setting of a scenario, fixed or tunable.

use super::*;
use crate::actuators::{FRICTION_VELOCITY_RANGE, MAX_ARMATURE, MAX_DAMPING, MAX_EFFORT, MAX_FRICTION};
use crate::controllers::{LimitGuard, LimitSwitch};
use crate::observer::MAX_OBSERVER_GAIN;
use crate::runtime::safety::SafetyOptions;
use crate::wrench::TorqueWeight;

/// The parameters, in value-reference order.
pub static PARAMETERS: &[Declaration] = &[
    parameter(
        "method",
        Extent::Scalar,
        VariableType::Enumeration(METHOD_ITEMS),
        Unit::None,
        Variability::Fixed,
        (1.0, METHOD_ITEMS.len() as f64),
        ALL,
        "controller: mke (eq. 14), mke-damped (eq. 15), proposed (Sec. 5), proposed-descent (Sec. 5, ydot = alpha1 W^-1 grad h)",
        |_, o, _| method_value(o.method) as f64,
        |_, o, _, _, v| o.method = method_from_value(v).unwrap_or(o.method),
    ),
    parameter(
        "kp",
        Extent::Axes(TASK_AXES),
        VariableType::Real,
        Unit::Fixed("1/s2"),
        Variability::Tunable,
        (0.0, 1e6),
        ALL,
        "task stiffness Kp, axis {axis}",
        |p, _, k| p.kp[k],
        |p, _, k, _, v| p.kp[k] = v,
    ),
    parameter(
        "kd",
        Extent::Axes(TASK_AXES),
        VariableType::Real,
        Unit::Fixed("1/s"),
        Variability::Tunable,
        (0.0, 1e4),
        ALL,
        "task damping Kd, axis {axis}",
        |p, _, k| p.kd[k],
        |p, _, k, _, v| p.kd[k] = v,
    ),
    parameter(
        "null_space_gain",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("1/s"),
        Variability::Tunable,
        (0.0, 1e4),
        PROPOSED,
        "null-space velocity gain K_N (eq. 17)",
        |p, _, _| p.null_space_gain,
        |p, _, _, _, v| p.null_space_gain = v,
    ),
    parameter(
        "null_space_integral_gain",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("1/s2"),
        Variability::Tunable,
        (0.0, 1e6),
        PROPOSED,
        "null-space integral gain K_I of the null-space velocity error, beyond the paper (0 = off; docs/method.md)",
        |p, _, _| p.null_space_integral_gain,
        |p, _, _, _, v| p.null_space_integral_gain = v,
    ),
    parameter(
        "alpha1",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Tunable,
        (-1e6, 1e6),
        PROPOSED,
        "alpha_1 of eqs. (26), (31), from the scenario's nominal F_R (negative descends h)",
        |p, _, _| p.alpha1,
        |p, _, _, _, v| p.alpha1 = v,
    ),
    parameter(
        "alpha2",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Tunable,
        (-1e6, 1e6),
        PROPOSED,
        "alpha_2 of eq. (31)",
        |p, _, _| p.alpha2,
        |p, _, _, _, v| p.alpha2 = v,
    ),
    parameter(
        "beta",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("1/s"),
        Variability::Tunable,
        (0.0, 1e4),
        MKE_DAMPED,
        "null-space damping beta (eq. 15)",
        |p, _, _| p.beta,
        |p, _, _, _, v| p.beta = v,
    ),
    parameter(
        "joint_limit_gamma",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Tunable,
        (1e-6, 1e6),
        PROPOSED,
        "gamma of the joint-limit weighting (eq. 32)",
        |p, _, _| p.joint_limit_gamma,
        |p, _, _, _, v| p.joint_limit_gamma = v,
    ),
    parameter(
        "torque_weight",
        Extent::AllJoints,
        VariableType::Real,
        Unit::None,
        Variability::Tunable,
        (1e-12, 1e12),
        PROPOSED,
        "weight of joint {joint} in the torque cost, A = diag(torque_weight) of eq. (28)",
        |p, _, i| torque_weight(&p.torque_weight, i),
        |p, _, i, n, v| set_torque_weight(&mut p.torque_weight, i, n, v),
    ),
    parameter(
        "dls_threshold",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Tunable,
        (0.0, 1.0),
        ALL,
        "smallest singular value below which J^+ is damped (eq. 7)",
        |p, _, _| p.singularity_damping.threshold,
        |p, _, _, _, v| p.singularity_damping.threshold = v,
    ),
    parameter(
        "dls_max",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Tunable,
        (0.0, 1.0),
        ALL,
        "damping of J^+ at a singularity (eq. 7)",
        |p, _, _| p.singularity_damping.max,
        |p, _, _, _, v| p.singularity_damping.max = v,
    ),
    parameter(
        "null_velocity_limit",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Tunable,
        (0.0, 10.0),
        PROPOSED,
        "bound on N_W ydot as a fraction of each joint's velocity limit (0 = off)",
        |p, _, _| p.null_velocity_limit.unwrap_or(0.0),
        |p, _, _, _, v| p.null_velocity_limit = (v > 0.0).then_some(v),
    ),
    parameter(
        "limit_guard_band",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Fixed,
        (0.0, 10.0),
        PROPOSED,
        "joint-limit guard: width of the band next to each limit (rad or m) where a null-space velocity pushes the joint back; 0 with limit_guard_speed 0 = off",
        |p, _, _| p.limit_guard.map_or(0.0, |g| g.band),
        |p, _, _, _, v| set_guard(p, Some(v), None),
    ),
    parameter(
        "limit_guard_speed",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Fixed,
        (0.0, 10.0),
        PROPOSED,
        "joint-limit guard: push-back speed at a limit as a fraction of the joint's velocity limit; 0 with limit_guard_band 0 = off",
        |p, _, _| p.limit_guard.map_or(0.0, |g| g.speed),
        |p, _, _, _, v| set_guard(p, None, Some(v)),
    ),
    parameter(
        "limit_switch",
        Extent::Scalar,
        VariableType::Enumeration(LIMIT_SWITCH_ITEMS),
        Unit::None,
        Variability::Fixed,
        (1.0, LIMIT_SWITCH_ITEMS.len() as f64),
        PROPOSED,
        "how the eq. (34) test switches a joint's limit term in W: smooth (blended over limit_blend_time) or literal (the paper's on/off rule)",
        |p, _, _| match p.limit_switch {
            LimitSwitch::Smooth => 1.0,
            LimitSwitch::Literal => 2.0,
        },
        |p, _, _, _, v| p.limit_switch = if v == 2.0 { LimitSwitch::Literal } else { LimitSwitch::Smooth },
    ),
    parameter(
        "limit_blend_time",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("s"),
        Variability::Fixed,
        (1e-6, 10.0),
        PROPOSED,
        "time constant of the smooth eq. (34) joint-limit switch (used when limit_switch = smooth)",
        |p, _, _| p.limit_blend_time,
        |p, _, _, _, v| p.limit_blend_time = v,
    ),
    parameter(
        "payload_model",
        Extent::Scalar,
        VariableType::Enumeration(PAYLOAD_MODEL_ITEMS),
        Unit::None,
        Variability::Fixed,
        (1.0, PAYLOAD_MODEL_ITEMS.len() as f64),
        ALL,
        "the controller's model of the scenario's payload body: wrench (its weight in F_R only, the paper) or inertia (also its inertia in M and c; needs a payload body)",
        |p, _, _| payload_model_value(p.payload_model),
        |p, _, _, _, v| p.payload_model = payload_model_from_value(v).unwrap_or(p.payload_model),
    ),
    parameter(
        "virtual_inertia",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("kg.m2"),
        Variability::Fixed,
        (1e-12, 1.0),
        ALL,
        "inertia added to virtual joints where M is inverted (Sec. 6.2)",
        |p, _, _| p.virtual_inertia,
        |p, _, _, _, v| p.virtual_inertia = v,
    ),
    switch(
        "adaptive_alphas",
        "scale alpha_1, alpha_2 by the load shares (Sec. 7.1)",
        |p, _, _| flag(p.adaptive_alphas),
        |p, _, _, _, v| p.adaptive_alphas = v != 0.0,
    ),
    switch(
        "compensate_damping",
        "add the joint damping D (qd + qdd T/2) to the torque",
        |p, _, _| flag(p.compensate_damping),
        |p, _, _, _, v| p.compensate_damping = v != 0.0,
    ),
    switch(
        "compensate_friction",
        "add the Coulomb friction F_c tanh(v / v_s), v = qd + qdd T/2, to the torque",
        |p, _, _| flag(p.compensate_friction),
        |p, _, _, _, v| p.compensate_friction = v != 0.0,
    ),
    parameter(
        "friction_velocity",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("rad/s"),
        Variability::Fixed,
        FRICTION_VELOCITY_RANGE,
        ALL,
        "v_s of the smooth Coulomb friction F_c tanh(v / v_s) (m/s on a prismatic joint)",
        |p, _, _| p.friction_velocity,
        |p, _, _, _, v| p.friction_velocity = v,
    ),
    parameter(
        "armature",
        Extent::Physical,
        VariableType::Real,
        Unit::JointInertia,
        Variability::Fixed,
        (0.0, MAX_ARMATURE),
        ALL,
        "reflected rotor inertia of joint {joint}'s actuator, added to its diagonal of M",
        |p, _, i| p.actuators[i].armature,
        |p, _, i, _, v| p.actuators[i].armature = v,
    ),
    parameter(
        "damping",
        Extent::Physical,
        VariableType::Real,
        Unit::JointDamping,
        Variability::Fixed,
        (0.0, MAX_DAMPING),
        ALL,
        "viscous damping D of joint {joint} (compensated with compensate_damping)",
        |p, _, i| p.actuators[i].damping,
        |p, _, i, _, v| p.actuators[i].damping = v,
    ),
    parameter(
        "friction",
        Extent::Physical,
        VariableType::Real,
        Unit::JointEffort,
        Variability::Fixed,
        (0.0, MAX_FRICTION),
        ALL,
        "Coulomb friction F_c of joint {joint} (compensated with compensate_friction)",
        |p, _, i| p.actuators[i].friction,
        |p, _, i, _, v| p.actuators[i].friction = v,
    ),
    parameter(
        "effort_limit",
        Extent::Physical,
        VariableType::Real,
        Unit::JointEffort,
        Variability::Fixed,
        (0.0, MAX_EFFORT),
        ALL,
        "effort limit of joint {joint}'s actuator (0 = none given)",
        // A joint without a limit (+inf) reads as 0, "none given", within the bounds.
        |p, _, i| if p.actuators[i].effort.is_finite() { p.actuators[i].effort } else { 0.0 },
        |p, _, i, _, v| p.actuators[i].effort = v,
    ),
    switch(
        "use_external_reference",
        "follow the reference.* inputs instead of the scenario trajectory",
        |_, o, _| flag(o.external_reference),
        |_, o, _, _, v| o.external_reference = v != 0.0,
    ),
    switch(
        "use_measured_wrench",
        "use the wrench.* inputs (a measured wrench) instead of the scenario's; alpha1 stays the scenario's",
        |_, o, _| flag(o.external_wrench),
        |_, o, _, _, v| o.external_wrench = v != 0.0,
    ),
    parameter(
        "observer_gain",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("1/s"),
        Variability::Fixed,
        (0.0, MAX_OBSERVER_GAIN),
        ALL,
        "bandwidth K_O of the disturbance observer of the unmodelled joint torque (0 = off; docs/method.md)",
        |_, o, _| o.observer.gain,
        |_, o, _, _, v| o.observer.gain = v,
    ),
    parameter(
        "observer_limit",
        Extent::Scalar,
        VariableType::Real,
        Unit::None,
        Variability::Fixed,
        (0.0, 1.0),
        ALL,
        "bound of each observer estimate, a fraction of its joint's effort limit (reported in status)",
        |_, o, _| o.observer.limit,
        |_, o, _, _, v| o.observer.limit = v,
    ),
    switch(
        "safety.saturate_effort",
        "saturate each torque to its effort limit (reported in status)",
        |_, o, _| flag(o.safety.saturate_effort),
        |_, o, _, _, v| o.safety.saturate_effort = v != 0.0,
    ),
    switch(
        "safety.null_space_saturation",
        "meet the effort and rate bounds through the redundancy before the exact clamp: a joint that would pass one is held on it, the others take its share through the task's null space; the orientation gives way first, then the position (the proposed methods; the MKE methods keep the clamp alone)",
        |_, o, _| flag(o.safety.null_space_saturation),
        |_, o, _, _, v| o.safety.null_space_saturation = v != 0.0,
    ),
    parameter(
        "safety.torque_rate_limit",
        Extent::Scalar,
        VariableType::Real,
        Unit::Fixed("N.m/s"),
        Variability::Fixed,
        (0.0, 1e7),
        ALL,
        "largest torque change per second per joint (0 = off; reported in status)",
        |_, o, _| torque_rate_limit(&o.safety),
        |_, o, _, _, v| o.safety.torque_rate_limit = (v > 0.0).then_some(v),
    ),];

fn torque_rate_limit(s: &SafetyOptions) -> f64 {
    s.torque_rate_limit.unwrap_or(0.0)
}

/// `A_ii` of the torque weight.
fn torque_weight(a: &TorqueWeight, i: usize) -> f64 {
    match a {
        TorqueWeight::Identity => 1.0,
        TorqueWeight::Diagonal(d) => d[i],
        TorqueWeight::Full(m) => m[(i, i)],
    }
}

/// Sets `A_ii`; `A = I` stays the identity while every entry is 1. A full `A` keeps its
/// off-diagonal entries (scenarios give diagonal ones only).
fn set_torque_weight(a: &mut TorqueWeight, i: usize, n: usize, v: f64) {
    match a {
        TorqueWeight::Identity if v == 1.0 => {}
        TorqueWeight::Identity => {
            let mut d = nalgebra::DVector::from_element(n, 1.0);
            d[i] = v;
            *a = TorqueWeight::Diagonal(d);
        }
        TorqueWeight::Diagonal(d) => {
            if i < d.len() {
                d[i] = v
            }
        }
        TorqueWeight::Full(m) => {
            if i < m.nrows() {
                m[(i, i)] = v
            }
        }
    }
}

/// The guard is off when its band and speed are both 0; setting one keeps the other (the
/// parameters' check refuses one without the other).
fn set_guard(p: &mut ControllerParams, band: Option<f64>, speed: Option<f64>) {
    let (b0, s0) = p.limit_guard.map_or((0.0, 0.0), |g| (g.band, g.speed));
    let (b, s) = (band.unwrap_or(b0), speed.unwrap_or(s0));
    p.limit_guard = (b != 0.0 || s != 0.0).then_some(LimitGuard { band: b, speed: s });
}

/// The enumeration value (1-based) of a payload model.
fn payload_model_value(model: PayloadModel) -> f64 {
    PayloadModel::NAMES.iter().position(|(_, m)| *m == model).map_or(0.0, |i| i as f64 + 1.0)
}

/// The payload model of an enumeration value (1-based).
fn payload_model_from_value(value: f64) -> Option<PayloadModel> {
    if value.fract() != 0.0 || !(1.0..=PayloadModel::NAMES.len() as f64).contains(&value) {
        return None;
    }
    Some(PayloadModel::NAMES[value as usize - 1].1)
}

/// The enumeration value (1-based) of a method.
pub fn method_value(method: Method) -> u32 {
    Method::ALL.iter().position(|m| *m == method).map_or(0, |i| i as u32 + 1)
}

/// The method of an enumeration value (1-based).
pub fn method_from_value(value: f64) -> Option<Method> {
    if value.fract() != 0.0 || !(1.0..=Method::ALL.len() as f64).contains(&value) {
        return None;
    }
    Some(Method::ALL[value as usize - 1])
}
