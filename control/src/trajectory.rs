//! Cartesian pose trajectories: quintic rest-to-rest segments between timed waypoints.
//!
//! Between waypoints `a` and `b` (times `t_a < t_b`, `T = t_b - t_a`, `s = (t - t_a) / T`):
//!
//! ```text
//! sigma(s) = 10 s^3 - 15 s^4 + 6 s^5          (zero velocity and acceleration at both ends)
//! p(t)     = p_a + sigma (p_b - p_a)
//! R(t)     = R_a exp(sigma [u theta]x),       u theta = log(R_a^T R_b)  (same timing as p)
//! omega    = R_a u theta sigma',   omega_dot = R_a u theta sigma''   (base axes)
//! ```
//!
//! Before the first waypoint and after the last the pose is held.

use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};

/// A timed pose the task frame must pass through, at rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// Time (s).
    pub time: f64,
    /// Position of the task point in base coordinates (m).
    pub position: Vector3<f64>,
    /// Orientation of the task frame in the base frame.
    pub rotation: Rotation3<f64>,
}

/// Desired pose, twist and acceleration of the task frame at one instant (base coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskReference {
    /// Desired position (m).
    pub position: Vector3<f64>,
    /// Desired orientation.
    pub rotation: Matrix3<f64>,
    /// Desired twist `[linear (m/s); angular (rad/s)]`.
    pub twist: Vector6<f64>,
    /// Desired acceleration `[linear (m/s^2); angular (rad/s^2)]`.
    pub acceleration: Vector6<f64>,
}

impl TaskReference {
    /// Holding still at a pose.
    pub fn hold(position: Vector3<f64>, rotation: Matrix3<f64>) -> Self {
        Self { position, rotation, twist: Vector6::zeros(), acceleration: Vector6::zeros() }
    }
}

/// Why a list of waypoints is not a trajectory.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// No waypoints.
    #[error("a trajectory needs at least one waypoint")]
    Empty,
    /// Times not strictly increasing.
    #[error("waypoint {index}: time {time} s must be later than the previous waypoint's {previous} s")]
    NotIncreasing {
        /// Waypoint index.
        index: usize,
        /// Its time.
        time: f64,
        /// The previous time.
        previous: f64,
    },
    /// A NaN or infinite number.
    #[error("waypoint {index}: {field} is not finite")]
    NonFinite {
        /// Waypoint index.
        index: usize,
        /// Which field.
        field: &'static str,
    },
}

/// Quintic rest-to-rest interpolation through timed waypoints.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    waypoints: Vec<Waypoint>,
    /// Per segment: `u theta = log(R_a^T R_b)`.
    rotation_steps: Vec<Vector3<f64>>,
}

/// `sigma, sigma', sigma''` of the quintic time scaling for duration `duration`.
#[inline]
fn quintic(s: f64, duration: f64) -> (f64, f64, f64) {
    let s2 = s * s;
    let s3 = s2 * s;
    let sigma = s3 * (10.0 - 15.0 * s + 6.0 * s2);
    let sigma_dot = 30.0 * s2 * (1.0 - 2.0 * s + s2) / duration;
    let sigma_ddot = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (duration * duration);
    (sigma, sigma_dot, sigma_ddot)
}

impl Trajectory {
    /// Validates and prepares the waypoints.
    pub fn new(waypoints: Vec<Waypoint>) -> Result<Self, TrajectoryError> {
        if waypoints.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        for (index, w) in waypoints.iter().enumerate() {
            if !w.time.is_finite() {
                return Err(TrajectoryError::NonFinite { index, field: "time" });
            }
            if w.position.iter().any(|v| !v.is_finite()) {
                return Err(TrajectoryError::NonFinite { index, field: "position" });
            }
            if w.rotation.matrix().iter().any(|v| !v.is_finite()) {
                return Err(TrajectoryError::NonFinite { index, field: "rotation" });
            }
            if index > 0 && w.time <= waypoints[index - 1].time {
                return Err(TrajectoryError::NotIncreasing { index, time: w.time, previous: waypoints[index - 1].time });
            }
        }
        let rotation_steps = waypoints.windows(2).map(|p| rotation_log((p[0].rotation.inverse() * p[1].rotation).matrix())).collect();
        Ok(Self { waypoints, rotation_steps })
    }

    /// The waypoints.
    pub fn waypoints(&self) -> &[Waypoint] {
        &self.waypoints
    }

    /// Time of the last waypoint (s).
    pub fn end_time(&self) -> f64 {
        self.waypoints.last().map_or(0.0, |w| w.time)
    }

    /// Pose, twist and acceleration at time `t` (s). Allocation-free.
    pub fn sample(&self, t: f64) -> TaskReference {
        let first = &self.waypoints[0];
        // A NaN time holds the first pose too.
        if t.is_nan() || t <= first.time || self.waypoints.len() == 1 {
            return TaskReference::hold(first.position, *first.rotation.matrix());
        }
        let last = &self.waypoints[self.waypoints.len() - 1];
        if t >= last.time {
            return TaskReference::hold(last.position, *last.rotation.matrix());
        }
        let k = self.waypoints.partition_point(|w| w.time <= t) - 1;
        let (a, b) = (&self.waypoints[k], &self.waypoints[k + 1]);
        let duration = b.time - a.time;
        let (sigma, sigma_dot, sigma_ddot) = quintic((t - a.time) / duration, duration);
        let dp = b.position - a.position;
        let step = self.rotation_steps[k];
        let axis_base = a.rotation * step;
        let rotation = a.rotation * Rotation3::from_scaled_axis(step * sigma);
        let v = dp * sigma_dot;
        let w = axis_base * sigma_dot;
        let acc = dp * sigma_ddot;
        let alpha = axis_base * sigma_ddot;
        TaskReference {
            position: a.position + dp * sigma,
            rotation: *rotation.matrix(),
            twist: Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z),
            acceleration: Vector6::new(acc.x, acc.y, acc.z, alpha.x, alpha.y, alpha.z),
        }
    }
}

/// Orientation error `vee(log(R_d R^T))` in base axes (rad): the rotation that takes `R` onto `R_d`.
#[inline]
pub fn orientation_error(desired: &Matrix3<f64>, actual: &Matrix3<f64>) -> Vector3<f64> {
    rotation_log(&(desired * actual.transpose()))
}

/// `vee(log(R))`: axis times angle (rad) of a rotation matrix, robust to round-off.
///
/// `theta = atan2(|v|, (tr R - 1) / 2)` with `v = vee(R - R^T) / 2 = sin(theta) u`, which stays
/// finite where `acos` of a cosine pushed past 1 by round-off would give NaN; within 0.05 rad of
/// `pi`, where `v` vanishes, the axis comes from the symmetric part `R + R^T = 2 cos(theta) I + 2 (1 - cos(theta)) u u^T`.
pub fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5;
    let cos = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let sin = v.norm();
    let theta = sin.atan2(cos);
    if theta < std::f64::consts::PI - 0.05 {
        // theta / sin(theta) -> 1 as theta -> 0.
        let scale = if sin > 1e-12 { theta / sin } else { 1.0 };
        return v * scale;
    }
    let b = (r + r.transpose()) * 0.5 - Matrix3::identity() * cos;
    let k = (0..3).max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)])).unwrap_or(0);
    let mut axis: Vector3<f64> = b.column(k).into_owned();
    let norm = axis.norm();
    if norm > 0.0 {
        axis /= norm;
    }
    // Pick the axis sign that agrees with the (small) antisymmetric part.
    if axis.dot(&v) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_trajectory() -> Trajectory {
        Trajectory::new(vec![
            Waypoint { time: 0.0, position: Vector3::new(0.5, 0.0, 0.2), rotation: Rotation3::identity() },
            Waypoint { time: 2.0, position: Vector3::new(0.5, 0.3, 0.4), rotation: Rotation3::from_euler_angles(0.3, -0.2, 0.8) },
            Waypoint { time: 3.5, position: Vector3::new(0.4, 0.3, 0.4), rotation: Rotation3::identity() },
        ])
        .unwrap()
    }

    #[test]
    fn twist_and_acceleration_are_derivatives_of_the_pose() {
        let traj = sample_trajectory();
        let h = 1e-6;
        for &t in &[0.3, 1.0, 1.7, 2.2, 3.1] {
            let (m, p, r) = (traj.sample(t - h), traj.sample(t + h), traj.sample(t));
            let v = (p.position - m.position) / (2.0 * h);
            let w = orientation_error(&p.rotation, &m.rotation) / (2.0 * h);
            assert!((v - r.twist.fixed_rows::<3>(0)).amax() < 1e-7, "t = {t}");
            assert!((w - r.twist.fixed_rows::<3>(3)).amax() < 1e-6, "t = {t}");
            let a = (p.twist - m.twist) / (2.0 * h);
            assert!((a - r.acceleration).amax() < 1e-5, "t = {t}");
        }
    }

    #[test]
    fn passes_through_waypoints_at_rest_and_holds_outside() {
        let traj = sample_trajectory();
        for w in traj.waypoints() {
            let r = traj.sample(w.time);
            assert!((r.position - w.position).amax() < 1e-12);
            assert!(orientation_error(&r.rotation, w.rotation.matrix()).norm() < 1e-12);
            assert!(r.twist.amax() < 1e-12 && r.acceleration.amax() < 1e-9);
        }
        assert_eq!(traj.sample(-1.0).position, traj.waypoints()[0].position);
        assert_eq!(traj.sample(f64::NAN).position, traj.waypoints()[0].position);
        assert_eq!(traj.sample(10.0).position, traj.waypoints()[2].position);
    }

    #[test]
    fn rotation_log_inverts_exp_everywhere() {
        for (axis, angle) in [
            (Vector3::new(0.3, -0.5, 0.8), 0.0),
            (Vector3::new(0.3, -0.5, 0.8), 1e-9),
            (Vector3::new(0.3, -0.5, 0.8), 1.2),
            (Vector3::new(-0.6, 0.1, 0.2), 3.1),
            (Vector3::new(0.0, 0.0, 1.0), std::f64::consts::PI - 1e-7),
        ] {
            let u = axis.normalize();
            let r = Rotation3::from_scaled_axis(u * angle);
            let log = rotation_log(r.matrix());
            assert!((log - u * angle).norm() < 1e-7, "angle {angle}: {log}");
        }
        // Round-off that pushes the cosine past 1 gives a finite (zero) log, not NaN.
        let mut almost = Matrix3::identity();
        almost[(0, 0)] = 1.0 + 1e-15;
        almost[(1, 1)] = 1.0 + 1e-15;
        assert!(rotation_log(&almost).iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bad_waypoints_are_rejected() {
        assert_eq!(Trajectory::new(vec![]), Err(TrajectoryError::Empty));
        let w = Waypoint { time: 1.0, position: Vector3::zeros(), rotation: Rotation3::identity() };
        let err = Trajectory::new(vec![w, w]).unwrap_err();
        assert!(err.to_string().contains("waypoint 1: time 1 s must be later"));
    }
}
