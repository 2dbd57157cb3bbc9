//! The task: the start configuration (given, or solved by inverse kinematics) and the trajectory of
//! the task frame through the waypoints, relative to the start pose where asked.

use super::spec::{StartSpec, WaypointSpec};
use super::{Fields, ScenarioError};
use crate::ik::inverse_kinematics;
use crate::kinematics::{forward_kinematics, frame_pose};
use crate::limits;
use crate::model::Model;
use crate::trajectory::{Trajectory, Waypoint};
use crate::Data;
use nalgebra::{Rotation3, Vector3};

/// `[start]`: `q`, or `position`, `rpy` and `seed` for inverse kinematics; the configuration is
/// refused outside the joint limits.
pub(super) fn start_configuration(f: Fields, model: &Model, s: &StartSpec) -> Result<Vec<f64>, ScenarioError> {
    let n = model.nv();
    let q0 = match (&s.q, &s.position) {
        (Some(q), None) => {
            for (key, given) in [("start.rpy", s.rpy.is_some()), ("start.seed", s.seed.is_some())] {
                if given {
                    return Err(f.error(
                        key,
                        "is used only with start.position (inverse kinematics); with start.q it would be ignored: remove one".into(),
                    ));
                }
            }
            if q.len() != n {
                return Err(
                    f.error("start.q", format!("has {} values, expected {n} ({})", q.len(), limits::name_list(model.joint_names(), 40)))
                );
            }
            q.clone()
        }
        (None, Some(position)) => {
            let position = f.fixed::<3>("start.position", "[x, y, z] (m)", position)?;
            let rpy = s.rpy.as_ref().ok_or_else(|| f.error("start.rpy", "expected [roll, pitch, yaw] (rad) with start.position".into()))?;
            let rpy = f.fixed::<3>("start.rpy", "[roll, pitch, yaw] (rad)", rpy)?;
            let seed = s.seed.clone().ok_or_else(|| f.error("start.seed", format!("expected {n} joint values with start.position")))?;
            if seed.len() != n {
                return Err(f.error(
                    "start.seed",
                    format!("has {} values, expected {n} ({})", seed.len(), limits::name_list(model.joint_names(), 40)),
                ));
            }
            if let Some((i, v)) = seed.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(f.error("start.seed", format!("entry {i} ({}) is {v}; expected {n} finite joint values", model.joints[i].name)));
            }
            let rotation = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
            inverse_kinematics(model, model.tip, &Vector3::from(position), rotation.matrix(), &seed)
                .map_err(|e| f.error("start.position", e.to_string()))?
        }
        _ => return Err(f.error("start", "give either q = [...] or position, rpy and seed".into())),
    };
    model.check_vector("start.q", &q0).map_err(|e| f.error("start.q", e.to_string()))?;
    if let Some(&(i, amount)) = model.limit_excursions(&q0).first() {
        return Err(f.error("start.q", format!("joint {} = {} is outside its limits by {amount:+.4}", model.joints[i].name, q0[i])));
    }
    Ok(q0)
}

/// `[[waypoints]]`: each at a time >= 0, at an offset from the start position or at a position,
/// with an orientation or the start's. A run of `duration` may stop before the last waypoint but
/// not before the first.
pub(super) fn trajectory(f: Fields, model: &Model, q0: &[f64], spec: &[WaypointSpec], duration: f64) -> Result<Trajectory, ScenarioError> {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q0).map_err(|e| f.error("start.q", e.to_string()))?;
    let start_pose = frame_pose(model, &data, model.tip);
    let start_rotation = Rotation3::from_matrix_unchecked(start_pose.rotation);
    if spec.is_empty() {
        return Err(f.error("waypoints", "expected at least one [[waypoints]] entry".into()));
    }
    let mut waypoints = Vec::with_capacity(spec.len());
    for (i, wp) in spec.iter().enumerate() {
        let key = |name: &str| format!("waypoints[{i}].{name}");
        let position = match (&wp.offset, &wp.position) {
            (Some(o), None) => start_pose.translation + Vector3::from(f.fixed::<3>(&key("offset"), "[dx, dy, dz] (m)", o)?),
            (None, Some(p)) => Vector3::from(f.fixed::<3>(&key("position"), "[x, y, z] (m)", p)?),
            _ => {
                return Err(
                    f.error(&format!("waypoints[{i}]"), "expected exactly one of offset = [dx, dy, dz] or position = [x, y, z]".into())
                )
            }
        };
        let rotation = match &wp.rpy {
            Some(r) => {
                let r = f.fixed::<3>(&key("rpy"), "[roll, pitch, yaw] (rad)", r)?;
                Rotation3::from_euler_angles(r[0], r[1], r[2])
            }
            None => start_rotation,
        };
        // Before the run starts the reference would already be mid-segment at t = 0.
        if !(wp.time.is_finite() && wp.time >= 0.0) {
            return Err(f.error(&key("time"), format!("is {} s; expected a time >= 0 (the run starts at 0 s)", wp.time)));
        }
        // A run may stop before the last waypoint (a shortened run, see `Scenario::cut_short`),
        // but not before the task starts moving.
        if i == 1 && spec[0].time >= duration {
            return Err(f.error(
                "timing.duration",
                format!(
                    "{duration} s ends before the task starts moving (waypoints[0].time = {} s); expected a duration beyond the first waypoint",
                    spec[0].time
                ),
            ));
        }
        waypoints.push(Waypoint { time: wp.time, position, rotation });
    }
    Trajectory::new(waypoints).map_err(|e| f.error("waypoints", e.to_string()))
}

/// A waypoint farther from the base than the chain reaches cannot be tracked.
pub(super) fn check_reach(f: Fields, model: &Model, trajectory: &Trajectory) -> Result<(), ScenarioError> {
    let reach = model.reach_bound();
    for (i, w) in trajectory.waypoints().iter().enumerate() {
        let distance = w.position.norm();
        if distance > reach {
            return Err(f.error(
                &format!("waypoints[{i}]"),
                format!("is {distance:.4} m from the base, beyond the arm's reach of {reach:.4} m (sum of its link lengths): the task would leave the workspace"),
            ));
        }
    }
    Ok(())
}
