//! What `fmi2GetFMUstate` saves and `fmi2SerializeFMUstate` writes: the instance's machine state,
//! its clock and the runtime's snapshot, as `BRACEFMU`, a layout version and JSON.

use crate::instance::State;
use brace_control::runtime::RuntimeSnapshot;
use serde::{Deserialize, Serialize};

/// Time since `startTime`. While every step has had the same size `h` it is `n h` (so a master
/// stepping by the control period sees the same instants as `brace simulate`, `k / rate`);
/// after a step of another size it accumulates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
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
        if s.state == State::Fatal {
            return Err("serialized state is fatal".into());
        }
        Ok(s)
    }
}
