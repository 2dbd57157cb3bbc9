//! `[controller]` into [`ControllerParams`]: gains and method parameters (Tables 2 and 4), each
//! checked by name, then the whole set by the library and the control rate against the gains.

use super::checks::check_control_rate;
use super::spec::{ControllerSpec, TorqueWeightSpec};
use super::{Fields, ScenarioError};
use crate::controllers::{ControllerParams, LimitGuard};
use crate::linalg::Damping;
use crate::model::Model;
use crate::wrench::{ExternalWrench, TorqueWeight};
use nalgebra::{DVector, Vector6};

/// The parameters every method shares, for `model` under `wrench` (`F_R`) at `control_rate`.
pub(super) fn controller_params(
    f: Fields,
    model: &Model,
    c: &ControllerSpec,
    wrench: ExternalWrench,
    control_rate: f64,
) -> Result<ControllerParams, ScenarioError> {
    let mut params = ControllerParams::new(model, wrench);
    params.kp = gains(f, "controller.kp", "1/s^2", &c.kp)?;
    params.kd = gains(f, "controller.kd", "1/s", &c.kd)?;
    params.null_space_gain = f.at_least("controller.null_space_gain", c.null_space_gain, 0.0, false)?;
    params.alpha1 = alpha1(f, c.alpha1_fr2, &wrench)?;
    params.alpha2 = f.at_least("controller.alpha2", c.alpha2, f64::MIN, false)?;
    params.beta = f.at_least("controller.beta", c.beta, 0.0, false)?;
    params.null_space_integral_gain = f.at_least("controller.null_space_integral_gain", c.null_space_integral_gain, 0.0, false)?;
    params.joint_limit_gamma = f.at_least("controller.joint_limit_gamma", c.joint_limit_gamma, 0.0, true)?;
    params.singularity_damping = Damping {
        threshold: f.at_least("controller.dls_threshold", c.dls_threshold, 0.0, false)?,
        max: f.at_least("controller.dls_max", c.dls_max, 0.0, false)?,
    };
    params.torque_weight = torque_weight(f, model, &c.torque_weight)?;
    params.adaptive_alphas = c.adaptive_alphas;
    params.compensate_damping = c.compensate_damping;
    params.compensate_friction = c.compensate_friction;
    let (v_min, v_max) = crate::actuators::FRICTION_VELOCITY_RANGE;
    params.friction_velocity = f.at_least("controller.friction_velocity", c.friction_velocity, v_min, false)?;
    if c.friction_velocity > v_max {
        return Err(f.error(
            "controller.friction_velocity",
            format!("expected at most {v_max} (rad/s or m/s), got {}", crate::limits::num(c.friction_velocity)),
        ));
    }
    params.control_period = 1.0 / control_rate;
    params.virtual_inertia = f.at_least("controller.virtual_inertia", c.virtual_inertia, 0.0, true)?;
    params.null_velocity_limit = match c.null_velocity_limit {
        Some(v) => Some(f.at_least("controller.null_velocity_limit", v, 0.0, true)?),
        None => None,
    };
    params.limit_guard = limit_guard(f, c)?;
    params.limit_blend_time = f.at_least("controller.limit_blend_time", c.limit_blend_time, 0.0, true)?;
    params.limit_switch = c.limit_switch;
    // Every field was checked by name above; this is the library's own check of the whole table.
    params.validate(model).map_err(|e| f.error("controller", e.to_string()))?;
    check_control_rate(&params, control_rate).map_err(|problem| f.error("timing.control_rate", problem))?;
    Ok(params)
}

/// Six finite gains >= 0, one per task axis `[x, y, z, rx, ry, rz]`.
fn gains(f: Fields, key: &str, unit: &str, values: &[f64]) -> Result<Vector6<f64>, ScenarioError> {
    let array = f.fixed::<6>(key, &format!("[x, y, z, rx, ry, rz] ({unit})"), values)?;
    for (axis, v) in ["x", "y", "z", "rx", "ry", "rz"].iter().zip(array) {
        if v < 0.0 {
            return Err(f.error(key, format!("axis {axis} is {v}; expected gains >= 0 [x, y, z, rx, ry, rz] ({unit})")));
        }
    }
    Ok(Vector6::from(array))
}

/// `alpha_1 = alpha1_fr2 / |F_R|^2`, the form Tables 2 and 4 give it in (0 without a force).
fn alpha1(f: Fields, alpha1_fr2: f64, wrench: &ExternalWrench) -> Result<f64, ScenarioError> {
    let f2 = wrench.force.norm_squared();
    let alpha1_fr2 = f.at_least("controller.alpha1_fr2", alpha1_fr2, f64::MIN, false)?;
    if f2 == 0.0 && alpha1_fr2 != 0.0 {
        return Err(f.error("controller.alpha1_fr2", "alpha_1 = alpha1_fr2 / |F_R|^2 needs a non-zero wrench.force".into()));
    }
    let alpha1 = if f2 > 0.0 { alpha1_fr2 / f2 } else { 0.0 };
    if !alpha1.is_finite() {
        return Err(f.error(
            "controller.alpha1_fr2",
            format!("{alpha1_fr2} / |F_R|^2 = {alpha1} is not finite; expected a smaller alpha1_fr2 or a larger wrench.force"),
        ));
    }
    Ok(alpha1)
}

/// `A` of eq. (28): the identity, `diag(1 / tau_max^2)` (virtual joints, which carry no torque,
/// weigh 1) or one positive weight per joint.
fn torque_weight(f: Fields, model: &Model, spec: &TorqueWeightSpec) -> Result<TorqueWeight, ScenarioError> {
    let n = model.nv();
    Ok(match spec {
        TorqueWeightSpec::Diagonal(a) => {
            if a.len() != n {
                return Err(f.error("controller.torque_weight", format!("expected {n} weights (one per joint), got {}", a.len())));
            }
            if let Some((i, w)) = a.iter().enumerate().find(|(_, w)| !(w.is_finite() && **w > 0.0)) {
                return Err(f.error(
                    "controller.torque_weight",
                    format!("weight of joint '{}' must be finite and > 0, got {w}", model.joints[i].name),
                ));
            }
            TorqueWeight::diagonal(DVector::from_column_slice(a)).map_err(|e| f.error("controller.torque_weight", e.to_string()))?
        }
        TorqueWeightSpec::Identity => TorqueWeight::Identity,
        TorqueWeightSpec::Capacity => {
            if let Some(j) = model
                .joints
                .iter()
                .find(|j| !j.is_virtual && (j.limits.effort.is_nan() || j.limits.effort <= 0.0 || j.limits.effort.is_infinite()))
            {
                return Err(f.error(
                    "controller.torque_weight",
                    format!("\"capacity\" needs a finite effort limit > 0 on every real joint; joint '{}' has {}", j.name, j.limits.effort),
                ));
            }
            TorqueWeight::diagonal(DVector::from_iterator(
                n,
                model.joints.iter().map(|j| if j.is_virtual { 1.0 } else { 1.0 / (j.limits.effort * j.limits.effort) }),
            ))
            .map_err(|e| f.error("controller.torque_weight", e.to_string()))?
        }
    })
}

/// The joint-limit guard (proposed methods, beyond the paper): band and speed together, or off.
fn limit_guard(f: Fields, c: &ControllerSpec) -> Result<Option<LimitGuard>, ScenarioError> {
    match (c.limit_guard_band, c.limit_guard_speed) {
        (None, None) => Ok(None),
        (Some(band), Some(speed)) => {
            let band = f.at_least("controller.limit_guard_band", band, 0.0, true)?;
            let speed = f.at_least("controller.limit_guard_speed", speed, 0.0, true)?;
            Ok(Some(LimitGuard { band, speed }))
        }
        (Some(_), None) => {
            Err(f.error("controller.limit_guard_speed", "missing: limit_guard_band is given, so the guard needs its speed too".into()))
        }
        (None, Some(_)) => {
            Err(f.error("controller.limit_guard_band", "missing: limit_guard_speed is given, so the guard needs its band too".into()))
        }
    }
}
