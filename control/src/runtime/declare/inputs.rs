//! The inputs: the measured physical state, the measured wrench, an external reference.

use super::*;

/// The inputs, in value-reference order.
pub static INPUTS: &[Declaration] = &[
    // Inputs: the measured physical state, the measured wrench, an external reference.
    input(
        "q",
        Extent::Physical,
        Unit::JointPosition,
        None,
        "measured position of joint {joint}",
        Access::Input { slot: InputSlot::Position, start: |s, i| s.q[i] },
    ),
    input(
        "qd",
        Extent::Physical,
        Unit::JointVelocity,
        None,
        "measured velocity of joint {joint}",
        Access::Input { slot: InputSlot::Velocity, start: |_, _| 0.0 },
    ),
    input(
        "wrench.force",
        Extent::Axes(XYZ),
        Unit::Fixed("N"),
        None,
        "measured wrench the robot exerts, force along the scenario's wrench axes (used when use_measured_wrench)",
        Access::Input { slot: InputSlot::Wrench(0), start: |s, i| s.wrench[i] },
    ),
    input(
        "wrench.moment",
        Extent::Axes(XYZ),
        Unit::Fixed("N.m"),
        None,
        "measured wrench the robot exerts, moment along the scenario's wrench axes (used when use_measured_wrench)",
        Access::Input { slot: InputSlot::Wrench(3), start: |s, i| s.wrench[3 + i] },
    ),
    input(
        "reference.position",
        Extent::Axes(XYZ),
        Unit::Fixed("m"),
        None,
        "desired task-point position, base axes (used when use_external_reference)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Position), start: |s, i| s.reference_position[i] },
    ),
    input(
        "reference.orientation",
        Extent::Axes(WXYZ),
        Unit::None,
        Some((-1.0, 1.0)),
        "desired task-frame orientation, unit quaternion [w, x, y, z] in the base frame (used when use_external_reference)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Orientation), start: |s, i| s.reference_orientation[i] },
    ),
    input(
        "reference.velocity",
        Extent::Axes(XYZ),
        Unit::Fixed("m/s"),
        None,
        "desired task velocity, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Twist), start: |_, _| 0.0 },
    ),
    input(
        "reference.angular_velocity",
        Extent::Axes(XYZ),
        Unit::Fixed("rad/s"),
        None,
        "desired task angular velocity, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(|k| ReferencePart::Twist(3 + k)), start: |_, _| 0.0 },
    ),
    input(
        "reference.acceleration",
        Extent::Axes(XYZ),
        Unit::Fixed("m/s2"),
        None,
        "desired task acceleration, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Acceleration), start: |_, _| 0.0 },
    ),
    input(
        "reference.angular_acceleration",
        Extent::Axes(XYZ),
        Unit::Fixed("rad/s2"),
        None,
        "desired task angular acceleration, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(|k| ReferencePart::Acceleration(3 + k)), start: |_, _| 0.0 },
    ),
];
