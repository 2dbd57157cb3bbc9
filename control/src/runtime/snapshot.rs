//! The whole state of a runtime as a versioned, self-describing value, and its restore.

use super::error::RuntimeError;
use super::state::RunState;
use super::variables::{Variability, VariableKind};
use super::Runtime;
use crate::controllers::{ControllerMemory, Method};
use serde::{Deserialize, Serialize};

/// Version of [`RuntimeSnapshot`]'s layout.
/// 3: the run state as one value ([`RunState`]).
pub const SNAPSHOT_VERSION: u32 = 4;
const SNAPSHOT_MAGIC: &[u8; 8] = b"BRACERT\0";
/// The largest snapshot `from_bytes` reads.
pub const SNAPSHOT_MAX_BYTES: usize = 16 << 20;

/// The whole state of a runtime: the run state, the controller memory and the tunables, with
/// what it was taken from. Versioned; [`RuntimeSnapshot::to_bytes`] gives a self-describing blob.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuntimeSnapshot {
    /// [`SNAPSHOT_VERSION`].
    pub version: u32,
    /// Scenario name, checked on restore.
    pub scenario: String,
    /// Joint names of the model, checked on restore.
    pub joints: Vec<String>,
    /// The method.
    pub method: Method,
    /// Controller memory.
    pub memory: ControllerMemory,
    /// Every tunable, by name.
    pub tunables: Vec<(String, f64)>,
    /// Inputs, virtual joints, torque memory, time, the last outputs.
    pub state: RunState,
}

impl RuntimeSnapshot {
    /// `BRACERT\0`, the version (u32 little-endian), then JSON (floats round-trip exactly).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = SNAPSHOT_MAGIC.to_vec();
        bytes.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        // Serialising plain data with finite floats cannot fail.
        bytes.extend_from_slice(&serde_json::to_vec(self).unwrap_or_default());
        bytes
    }

    /// Reads [`RuntimeSnapshot::to_bytes`]; refuses other magic, versions, sizes, corrupt JSON.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RuntimeError> {
        if bytes.len() > SNAPSHOT_MAX_BYTES {
            return Err(RuntimeError::Snapshot(format!("{} bytes, at most {SNAPSHOT_MAX_BYTES}", bytes.len())));
        }
        if bytes.len() < 12 || &bytes[..8] != SNAPSHOT_MAGIC {
            return Err(RuntimeError::Snapshot("not a Brace runtime snapshot (bad magic)".into()));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != SNAPSHOT_VERSION {
            return Err(RuntimeError::Snapshot(format!("layout version {version}, expected {SNAPSHOT_VERSION}")));
        }
        let s: RuntimeSnapshot = serde_json::from_slice(&bytes[12..]).map_err(|e| RuntimeError::Snapshot(format!("corrupt: {e}")))?;
        if s.version != SNAPSHOT_VERSION {
            return Err(RuntimeError::Snapshot(format!("layout version {} inside, expected {SNAPSHOT_VERSION}", s.version)));
        }
        Ok(s)
    }
}

impl Runtime {
    /// The whole state.
    pub fn snapshot(&self) -> RuntimeSnapshot {
        RuntimeSnapshot {
            version: SNAPSHOT_VERSION,
            scenario: self.scenario_name.clone(),
            joints: self.model.joints.iter().map(|j| j.name.clone()).collect(),
            method: self.options.method,
            memory: self.controller.memory(),
            tunables: self.tunables().collect(),
            state: self.state.clone(),
        }
    }

    /// Restores a snapshot of this scenario and method; checked in full before anything changes:
    /// its sizes, and every number as strictly as the input, output or time it stands for.
    pub fn restore(&mut self, s: &RuntimeSnapshot) -> Result<(), RuntimeError> {
        let bad = |m: String| Err(RuntimeError::Snapshot(m));
        if s.version != SNAPSHOT_VERSION {
            return bad(format!("layout version {}, expected {SNAPSHOT_VERSION}", s.version));
        }
        if s.scenario != self.scenario_name || s.method != self.options.method {
            return bad(format!(
                "taken from scenario '{}' with {}, this runtime runs '{}' with {}",
                s.scenario, s.method, self.scenario_name, self.options.method
            ));
        }
        let joints: Vec<&str> = self.model.joints.iter().map(|j| j.name.as_str()).collect();
        if s.joints.iter().map(String::as_str).ne(joints.iter().copied()) {
            return bad(format!("joints {:?} do not match this robot's {:?}", s.joints, joints));
        }
        if let Some(problem) = s.state.misfit(&self.state) {
            return bad(problem);
        }
        if let Err(problem) = self.plausible.saved(&self.variables, &s.state, &s.memory, &self.physical) {
            return bad(problem);
        }
        // Parameters: every tunable once, checked against bounds and by the controller, on a copy.
        let names: Vec<String> = self.tunables().map(|(name, _)| name).collect();
        for (i, (name, _)) in s.tunables.iter().enumerate() {
            if s.tunables[..i].iter().any(|(other, _)| other == name) {
                return bad(format!("tunable '{name}' is given twice"));
            }
        }
        if let Some(missing) = names.iter().find(|n| !s.tunables.iter().any(|(name, _)| name == *n)) {
            return bad(format!("tunable '{missing}' is missing"));
        }
        let mut params = self.controller.params().clone();
        let mut options = self.options.clone();
        for (name, value) in &s.tunables {
            let Some(VariableKind::Parameter(p)) =
                self.variables.get(name).filter(|v| v.variability == Variability::Tunable).map(|v| v.kind)
            else {
                return bad(format!("'{name}' is not a tunable of this runtime"));
            };
            p.check(name, *value).map_err(|e| RuntimeError::Snapshot(e.to_string()))?;
            p.set(&mut params, &mut options, *value);
        }
        params.validate(&self.model).map_err(|e| RuntimeError::Snapshot(format!("parameters: {e}")))?;
        // Memory: restore checks before changing; the parameters go back if they are refused.
        let old_memory = self.controller.memory();
        self.controller.restore(&s.memory).map_err(|e| RuntimeError::Snapshot(e.to_string()))?;
        if let Err(e) = self.controller.set_params(&self.model, params) {
            let _ = self.controller.restore(&old_memory);
            return bad(format!("parameters: {e}"));
        }
        self.options = options;
        self.state.copy_from(&s.state);
        self.reference_checked = self.state.reference.to_task_reference().ok();
        // The controller's uncommitted compute is not part of the memory: the next advance recomputes.
        self.pending = false;
        Ok(())
    }
}
