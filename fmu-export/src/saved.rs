//! What `fmi2GetFMUstate` saves and `fmi2SerializeFMUstate` writes: the instance's machine state,
//! its clock and the runtime's snapshot, as `BRACEFMU`, a layout version and JSON.

use crate::instance::State;
use brace_control::runtime::{RuntimeSnapshot, MAX_TIME};
use serde::{Deserialize, Serialize};

/// Time since `startTime`. While every step has had the same size `h` it is `n h` (so a master
/// stepping by the control period sees the same instants as `brace simulate`, `k / rate`);
/// after a step of another size it accumulates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clock {
    /// Elapsed time (s).
    pub elapsed: f64,
    /// The step size so far, while constant.
    pub step: Option<f64>,
    /// Steps taken.
    pub steps: u64,
    /// A step of another size was taken.
    pub variable: bool,
}

impl Clock {
    pub(crate) fn advance(&mut self, h: f64) {
        self.steps += 1;
        if !self.variable && self.step.is_none_or(|s| s == h) {
            self.step = Some(h);
            self.elapsed = self.steps as f64 * h;
        } else {
            self.variable = true;
            self.elapsed += h;
        }
    }
}

/// What `fmi2GetFMUstate` saves.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedState {
    /// The FMU it belongs to.
    pub guid: String,
    /// Machine state at the time.
    pub state: State,
    /// Start of the run (s).
    pub start_time: f64,
    /// Stop time, if defined.
    pub stop_time: Option<f64>,
    /// Time since the start.
    pub clock: Clock,
    /// Outputs show the last values until an input is set.
    pub show_last: bool,
    /// Parameters set before initialisation.
    pub overrides: Vec<(String, f64)>,
    /// Last successful communication point.
    pub last_successful_time: f64,
    /// The runtime.
    pub runtime: RuntimeSnapshot,
}

const STATE_MAGIC: &[u8; 8] = b"BRACEFMU";
const STATE_VERSION: u32 = 1;
/// Largest serialized state `fmi2DeSerializeFMUstate` reads.
pub const MAX_STATE_BYTES: usize = 32 << 20;

impl SavedState {
    /// `BRACEFMU`, version (u32 LE), JSON.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = STATE_MAGIC.to_vec();
        b.extend_from_slice(&STATE_VERSION.to_le_bytes());
        b.extend_from_slice(&serde_json::to_vec(self).unwrap_or_default());
        b
    }

    /// Reads [`SavedState::to_bytes`] of the FMU `guid`.
    pub fn from_bytes(bytes: &[u8], guid: &str) -> Result<SavedState, String> {
        if bytes.len() > MAX_STATE_BYTES {
            return Err(format!("{} bytes, at most {MAX_STATE_BYTES}", bytes.len()));
        }
        if bytes.len() < 12 || &bytes[..8] != STATE_MAGIC {
            return Err("not a serialized state of a Brace FMU (bad magic)".into());
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != STATE_VERSION {
            return Err(format!("serialized state layout {version}, this FMU reads {STATE_VERSION}"));
        }
        let s: SavedState = serde_json::from_slice(&bytes[12..]).map_err(|e| format!("corrupt serialized state: {e}"))?;
        if s.guid != guid {
            return Err(format!("serialized state of FMU {}, this FMU is {guid}", s.guid));
        }
        s.check()?;
        Ok(s)
    }

    /// Why this state cannot be one an instance of this FMU reached; `Ok` when it can. Every
    /// time bounded by [`MAX_TIME`] and in order (start, last success, now, stop), the clock
    /// consistent with itself and with the runtime's, no machine state a run cannot be left in.
    /// The runtime snapshot is checked by [`brace_control::runtime::Runtime::restore`].
    pub fn check(&self) -> Result<(), String> {
        match self.state {
            State::Fatal => return Err("the state is fatal".into()),
            State::StepCanceled => return Err("the state is stepCanceled, which this FMU never enters (its steps are synchronous)".into()),
            _ => {}
        }
        let bounded = |what: &str, t: f64| {
            if t.is_finite() && t.abs() <= MAX_TIME {
                Ok(())
            } else {
                Err(format!("{what} = {t} s is not a finite time within {MAX_TIME:e} s"))
            }
        };
        bounded("startTime", self.start_time)?;
        let c = &self.clock;
        bounded("the clock's elapsed time", c.elapsed)?;
        if c.elapsed < 0.0 {
            return Err(format!("the clock's elapsed time {} s is negative", c.elapsed));
        }
        if let Some(h) = c.step {
            if !(h.is_finite() && h > 0.0) {
                return Err(format!("the clock's step {h} s is not finite and > 0"));
            }
            if !c.variable && c.elapsed != c.steps as f64 * h {
                return Err(format!("the clock's elapsed time {} s is not its {} steps of {h} s", c.elapsed, c.steps));
            }
        } else if c.steps != 0 || c.elapsed != 0.0 {
            return Err(format!("the clock has {} steps and {} s elapsed but no step size", c.steps, c.elapsed));
        }
        let now = self.start_time + c.elapsed;
        // What one rounding of `start + elapsed` can add, and a millionth of a step.
        let slack = 8.0 * (now.abs() * f64::EPSILON) + c.step.map_or(0.0, |h| 1e-6 * h);
        if let Some(stop) = self.stop_time {
            bounded("stopTime", stop)?;
            if stop < self.start_time {
                return Err(format!("stopTime = {stop} s is before startTime = {} s", self.start_time));
            }
            if now > stop + slack {
                return Err(format!("the communication point {now} s is past stopTime = {stop} s"));
            }
        }
        let last = self.last_successful_time;
        bounded("lastSuccessfulTime", last)?;
        if last < self.start_time - slack || last > now + slack {
            return Err(format!("lastSuccessfulTime = {last} s is outside [startTime, now] = [{}, {now}] s", self.start_time));
        }
        let rs = &self.runtime.state;
        if rs.steps != c.steps {
            return Err(format!("the runtime took {} steps, the clock {}", rs.steps, c.steps));
        }
        if c.steps > 0 && (rs.time - c.elapsed).abs() > 8.0 * (c.elapsed.abs() * f64::EPSILON) + slack {
            return Err(format!("the runtime's time {} s is not the clock's {} s", rs.time, c.elapsed));
        }
        Ok(())
    }
}
