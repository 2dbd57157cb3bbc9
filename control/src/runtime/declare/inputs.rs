//! The inputs: the measured physical state, the measured wrench, an external reference.
//!
//! Each has plausibility bounds, checked on every set (with finiteness) before anything is
//! changed. They refuse garbage (a velocity of 3e154 rad/s, a reference 1e300 m away) and no
//! state a run reaches: over every shipped scenario and method, on every plant, the largest
//! values are |q| 9.5 rad (mke on the heavy lift, far past right_j4's limit), |qd| 3.9 rad/s and
//! |F| 60 N; each bound is at least 250 times larger. A prismatic joint's bounds are the same
//! numbers in m and m/s.

use super::*;

/// The inputs, in value-reference order.
pub static INPUTS: &[Declaration] = &[
    // Inputs: the measured physical state, the measured wrench, an external reference.
    input(
        "q",
        Extent::Physical,
        Unit::JointPosition,
        (-1e4, 1e4),
        "measured position of joint {joint}",
        Access::Input { slot: InputSlot::Position, start: |s, i| s.q[i] },
    ),
    input(
        "qd",
        Extent::Physical,
        Unit::JointVelocity,
        (-1e3, 1e3),
        "measured velocity of joint {joint}",
        Access::Input { slot: InputSlot::Velocity, start: |_, _| 0.0 },
    ),
    input(
        "wrench.force",
        Extent::Axes(XYZ),
        Unit::Fixed("N"),
        (-1e6, 1e6),
        "measured wrench the robot exerts, force along the scenario's wrench axes (used when use_measured_wrench)",
        Access::Input { slot: InputSlot::Wrench(0), start: |s, i| s.wrench[i] },
    ),
    input(
        "wrench.moment",
        Extent::Axes(XYZ),
        Unit::Fixed("N.m"),
        (-1e6, 1e6),
        "measured wrench the robot exerts, moment along the scenario's wrench axes (used when use_measured_wrench)",
        Access::Input { slot: InputSlot::Wrench(3), start: |s, i| s.wrench[3 + i] },
    ),
    input(
        "reference.position",
        Extent::Axes(XYZ),
        Unit::Fixed("m"),
        (-1e3, 1e3),
        "desired task-point position, base axes (used when use_external_reference)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Position), start: |s, i| s.reference_position[i] },
    ),
    input(
        "reference.orientation",
        Extent::Axes(WXYZ),
        Unit::None,
        // A normalised quaternion may have a component of 1 + a few ulp; the norm is checked to 1e-3.
        (-1.001, 1.001),
        "desired task-frame orientation, unit quaternion [w, x, y, z] in the base frame (used when use_external_reference)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Orientation), start: |s, i| s.reference_orientation[i] },
    ),
    input(
        "reference.velocity",
        Extent::Axes(XYZ),
        Unit::Fixed("m/s"),
        (-1e2, 1e2),
        "desired task velocity, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Twist), start: |_, _| 0.0 },
    ),
    input(
        "reference.angular_velocity",
        Extent::Axes(XYZ),
        Unit::Fixed("rad/s"),
        (-1e3, 1e3),
        "desired task angular velocity, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(|k| ReferencePart::Twist(3 + k)), start: |_, _| 0.0 },
    ),
    input(
        "reference.acceleration",
        Extent::Axes(XYZ),
        Unit::Fixed("m/s2"),
        (-1e4, 1e4),
        "desired task acceleration, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(ReferencePart::Acceleration), start: |_, _| 0.0 },
    ),
    input(
        "reference.angular_acceleration",
        Extent::Axes(XYZ),
        Unit::Fixed("rad/s2"),
        (-1e5, 1e5),
        "desired task angular acceleration, base axes (used when use_external_reference; 0 when not given)",
        Access::Input { slot: InputSlot::Reference(|k| ReferencePart::Acceleration(3 + k)), start: |_, _| 0.0 },
    ),
];
