//! The outputs: the torque command and the diagnostics of each step.

use super::*;
use crate::runtime::outputs::Status;

/// The outputs, in value-reference order.
pub static OUTPUTS: &[Declaration] = &[
    Declaration {
        message_field: Some("effort"),
        ..output(
            "tau",
            Extent::Physical,
            Unit::JointEffort,
            "commanded torque of joint {joint} (eq. 8)",
            |o, i| o.tau[i],
            |o, i, v| o.tau[i] = v,
            ALL_INPUTS,
        )
    },
    output(
        "tau_R",
        Extent::Physical,
        Unit::JointEffort,
        "torque of joint {joint} that holds the wrench, J^T R nu (eq. 11)",
        |o, i| o.tau_external[i],
        |o, i, v| o.tau_external[i] = v,
        &[InputGroup::Position, InputGroup::Wrench],
    ),
    output(
        "h",
        Extent::Scalar,
        Unit::None,
        "torque cost h = tau_R^T A tau_R / 2 (eq. 28)",
        |o, _| o.torque_cost,
        |o, _, v| o.torque_cost = v,
        &[InputGroup::Position, InputGroup::Wrench],
    ),
    output(
        "sum_abs_tau",
        Extent::Scalar,
        Unit::Fixed("N.m"),
        "sum over the physical joints of |tau|",
        |o, _| o.sum_abs_tau,
        |o, _, v| o.sum_abs_tau = v,
        ALL_INPUTS,
    ),
    output(
        "position_error",
        Extent::Scalar,
        Unit::Fixed("m"),
        "task position error |p_d - p|",
        |o, _| o.position_error,
        |o, _, v| o.position_error = v,
        &[InputGroup::Position, InputGroup::Reference],
    ),
    output(
        "orientation_error",
        Extent::Scalar,
        Unit::Fixed("rad"),
        "task orientation error |log(R_d R^T)|",
        |o, _| o.orientation_error,
        |o, _, v| o.orientation_error = v,
        &[InputGroup::Position, InputGroup::Reference],
    ),
    output(
        "null_space_velocity",
        Extent::Scalar,
        Unit::Fixed("rad/s"),
        "|N qd|, the joint velocity in the null space of J",
        |o, _| o.null_space_velocity,
        |o, _, v| o.null_space_velocity = v,
        &[InputGroup::Position, InputGroup::Velocity],
    ),
    output(
        "min_singular_value",
        Extent::Scalar,
        Unit::None,
        "lower bound on the smallest singular value of the task Jacobian",
        |o, _| o.min_singular_value,
        |o, _, v| o.min_singular_value = v,
        &[InputGroup::Position],
    ),
    output(
        "singularity_damping",
        Extent::Scalar,
        Unit::None,
        "damped-least-squares damping applied to J^+ (eq. 7)",
        |o, _| o.singularity_damping,
        |o, _, v| o.singularity_damping = v,
        &[InputGroup::Position],
    ),
    output(
        "q_virtual",
        Extent::Virtual,
        Unit::Fixed("rad"),
        "position of virtual joint {joint}, integrated by the controller (Sec. 6.2)",
        |o, i| o.q_virtual[i],
        |o, i, v| o.q_virtual[i] = v,
        &[],
    ),
    output(
        "qd_virtual",
        Extent::Virtual,
        Unit::Fixed("rad/s"),
        "velocity of virtual joint {joint}, integrated by the controller (Sec. 6.2), at the same instant as q_virtual.{joint}",
        |o, i| o.qd_virtual[i],
        |o, i, v| o.qd_virtual[i] = v,
        &[],
    ),
    output(
        "virtual_limit_excursion",
        Extent::Virtual,
        Unit::Fixed("rad"),
        "amount virtual joint {joint} is past its limit (0 within)",
        |o, i| o.virtual_limit_excursion[i],
        |o, i, v| o.virtual_limit_excursion[i] = v,
        &[],
    ),
    Declaration {
        ty: VariableType::Boolean,
        variability: Variability::Discrete,
        ..output(
            "saturated",
            Extent::Physical,
            Unit::None,
            "the safety layer clamped the torque of joint {joint} to its effort limit this step",
            |o, i| flag(o.safety.saturated[i]),
            |o, i, v| o.safety.saturated[i] = v != 0.0,
            ALL_INPUTS,
        )
    },
    Declaration {
        ty: VariableType::Boolean,
        variability: Variability::Discrete,
        ..output(
            "rate_limited",
            Extent::Physical,
            Unit::None,
            "the safety layer limited the torque change of joint {joint} this step",
            |o, i| flag(o.safety.rate_limited[i]),
            |o, i, v| o.safety.rate_limited[i] = v != 0.0,
            ALL_INPUTS,
        )
    },
    Declaration {
        ty: VariableType::Enumeration(STATUS_ITEMS),
        variability: Variability::Discrete,
        ..output(
            "status",
            Extent::Scalar,
            Unit::None,
            "ok; safety_active: the safety layer changed a torque this step; failed: the last step failed and no torque is given",
            |o, _| o.status.value(),
            |o, _, v| o.status = Status::from_value(v),
            ALL_INPUTS,
        )
    },
];
