//! The torque rate of a command stream: what a torque-controlled arm checks before it accepts a
//! command (libfranka, for one, refuses more than 1000 N m/s on any joint).
//!
//! ```text
//! rate_k,i = |tau_k,i - tau_k-1,i| / (t_k - t_k-1),   k >= 1 (the first command has no rate)
//! ```
//!
//! [`TorqueRateMeter`] is fed one command at a time, at every control step whatever a recorder
//! keeps, and allocates nothing after [`TorqueRateMeter::new`]: the simulation, the FMU and the
//! service all call it on the commands they send.

use serde::{Deserialize, Serialize};

/// A libfranka-style bound on the commanded torque rate of each joint (N m/s).
pub const TORQUE_RATE_LIMIT: f64 = 1000.0;

/// The largest rate seen: how large, at which joint, when.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TorqueRatePeak {
    /// `|dtau_i / dt|` (N m/s, or N/s for a prismatic joint).
    pub rate: f64,
    /// Joint index.
    pub joint: usize,
    /// Time of the later of the two commands (s).
    pub time: f64,
}

/// A command the meter cannot take.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TorqueRateError {
    /// Another number of joints than the meter was built for.
    #[error("torque rate: tau has {actual} entries, expected {expected}")]
    WrongLength {
        /// Joints at construction.
        expected: usize,
        /// Entries given.
        actual: usize,
    },
    /// A NaN or infinite torque or time.
    #[error("torque rate: {what} is {value}, not a finite number")]
    NonFinite {
        /// `time` or `tau[i]`.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A command not later than the previous one.
    #[error("torque rate: command at t = {time} s is not after the previous one at {previous} s")]
    NotIncreasing {
        /// This command's time.
        time: f64,
        /// The previous command's time.
        previous: f64,
    },
}

/// Tracks the largest torque rate over a stream of commands, per joint and overall.
#[derive(Clone, Debug)]
pub struct TorqueRateMeter {
    previous: Vec<f64>,
    previous_time: f64,
    has_previous: bool,
    joint_peaks: Vec<f64>,
    peak: Option<TorqueRatePeak>,
    over_limit: usize,
}

impl TorqueRateMeter {
    /// A meter for `n` joints, with no command seen yet.
    pub fn new(n: usize) -> Self {
        Self { previous: vec![0.0; n], previous_time: 0.0, has_previous: false, joint_peaks: vec![0.0; n], peak: None, over_limit: 0 }
    }

    /// Takes the command `tau` sent at `time` and returns its largest joint rate (0 for the first
    /// command). A refused command changes nothing.
    pub fn observe(&mut self, time: f64, tau: &[f64]) -> Result<f64, TorqueRateError> {
        if tau.len() != self.previous.len() {
            return Err(TorqueRateError::WrongLength { expected: self.previous.len(), actual: tau.len() });
        }
        if !time.is_finite() {
            return Err(TorqueRateError::NonFinite { what: "time", value: time });
        }
        if let Some(&value) = tau.iter().find(|v| !v.is_finite()) {
            return Err(TorqueRateError::NonFinite { what: "tau", value });
        }
        if self.has_previous && time <= self.previous_time {
            return Err(TorqueRateError::NotIncreasing { time, previous: self.previous_time });
        }
        let mut step_peak = 0.0;
        if self.has_previous {
            let dt = time - self.previous_time;
            let mut step_joint = 0;
            for (i, (&now, &before)) in tau.iter().zip(self.previous.iter()).enumerate() {
                let rate = (now - before).abs() / dt;
                self.joint_peaks[i] = self.joint_peaks[i].max(rate);
                if rate > step_peak {
                    step_peak = rate;
                    step_joint = i;
                }
            }
            if step_peak > TORQUE_RATE_LIMIT {
                self.over_limit += 1;
            }
            if self.peak.is_none_or(|p| step_peak > p.rate) {
                self.peak = Some(TorqueRatePeak { rate: step_peak, joint: step_joint, time });
            }
        }
        self.previous.copy_from_slice(tau);
        self.previous_time = time;
        self.has_previous = true;
        Ok(step_peak)
    }

    /// The largest rate so far; `None` before the second command.
    pub fn peak(&self) -> Option<TorqueRatePeak> {
        self.peak
    }

    /// The largest rate of each joint so far (N m/s).
    pub fn joint_peaks(&self) -> &[f64] {
        &self.joint_peaks
    }

    /// How many commands had a joint over [`TORQUE_RATE_LIMIT`].
    pub fn steps_over_limit(&self) -> usize {
        self.over_limit
    }

    /// Forgets every command (as new).
    pub fn reset(&mut self) {
        self.previous.fill(0.0);
        self.previous_time = 0.0;
        self.has_previous = false;
        self.joint_peaks.fill(0.0);
        self.peak = None;
        self.over_limit = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_is_the_largest_difference_over_time_with_its_joint_and_time() {
        let mut m = TorqueRateMeter::new(2);
        assert_eq!(m.observe(0.0, &[1.0, -1.0]).unwrap(), 0.0);
        assert_eq!(m.peak(), None);
        // 1 ms steps: 0.2 N m on joint 1 is 200 N m/s.
        assert!((m.observe(1e-3, &[1.05, -1.2]).unwrap() - 200.0).abs() < 1e-9);
        // An uneven step of 2 ms: 1.5 N m on joint 0 is 750 N m/s.
        assert!((m.observe(3e-3, &[2.55, -1.2]).unwrap() - 750.0).abs() < 1e-9);
        assert!((m.observe(4e-3, &[1.45, -1.2]).unwrap() - 1100.0).abs() < 1e-9);
        m.observe(5e-3, &[1.45, -1.2]).unwrap();
        let p = m.peak().unwrap();
        assert!((p.rate - 1100.0).abs() < 1e-9 && p.joint == 0 && p.time == 4e-3, "{p:?}");
        assert!((m.joint_peaks()[0] - 1100.0).abs() < 1e-9 && (m.joint_peaks()[1] - 200.0).abs() < 1e-9);
        assert_eq!(m.steps_over_limit(), 1);
        m.reset();
        assert_eq!((m.peak(), m.steps_over_limit(), m.joint_peaks()), (None, 0, &[0.0, 0.0][..]));
    }

    #[test]
    fn bad_commands_are_refused_and_change_nothing() {
        let mut m = TorqueRateMeter::new(2);
        m.observe(1.0, &[0.0, 0.0]).unwrap();
        assert!(matches!(m.observe(1.0, &[1.0, 0.0]), Err(TorqueRateError::NotIncreasing { .. })));
        assert!(matches!(m.observe(0.5, &[1.0, 0.0]), Err(TorqueRateError::NotIncreasing { .. })));
        assert!(matches!(m.observe(2.0, &[f64::NAN, 0.0]), Err(TorqueRateError::NonFinite { what: "tau", .. })));
        assert!(matches!(m.observe(f64::INFINITY, &[0.0, 0.0]), Err(TorqueRateError::NonFinite { what: "time", .. })));
        assert!(matches!(m.observe(2.0, &[0.0]), Err(TorqueRateError::WrongLength { expected: 2, actual: 1 })));
        assert_eq!(m.peak(), None);
        assert_eq!(m.observe(2.0, &[0.5, 0.0]).unwrap(), 0.5);
    }
}
