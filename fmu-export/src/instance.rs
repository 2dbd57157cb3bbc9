//! One FMU instance: the call-state machine of FMI 2.0 Co-Simulation over a controller runtime.
//!
//! States and the calls each allows follow the standard's state table for Co-Simulation
//! (instantiated, initialisation mode, step complete, step failed, step canceled, terminated,
//! error, fatal; no asynchronous "step in progress"). A call in a state that does not allow it
//! returns `fmi2Error`, logs which call and state, and changes nothing. A refused argument (a
//! null pointer, an unknown value reference, a value of the wrong type, NaN, a parameter out of
//! bounds, a step at the wrong time) also returns `fmi2Error` with a message and leaves the
//! instance as it was. A controller step that cannot be computed returns `fmi2Error` from
//! `fmi2GetReal` (state error) or `fmi2Discard` from `fmi2DoStep` (state step failed); in both
//! no torque is given. From there `fmi2Reset` or `fmi2SetFMUstate` continue.

use crate::ffi::{self, Status};
use brace_control::runtime::{Causality, Param, Runtime, RuntimeOptions, Variability, Variable, VariableKind, VariableType, MAX_TIME};
use brace_control::scenario::ControllerSetup;
use brace_fmu_package::{FmuContents, LOG_CATEGORIES};
use serde::{Deserialize, Serialize};
use std::ffi::CString;
use std::os::raw::{c_char, c_int, c_void};

pub use crate::saved::{Clock, SavedState, MAX_STATE_BYTES};

/// Where an instance is in the FMI 2.0 Co-Simulation state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Ready for `fmi2DoStep`.
    StepComplete,
    /// `fmi2DoStep` returned `fmi2Discard`.
    StepFailed,
    /// `fmi2CancelStep` (never reached: steps are synchronous).
    StepCanceled,
    /// After `fmi2Terminate`.
    Terminated,
    /// A call returned `fmi2Error` after a failed computation.
    Error,
    /// A call panicked: only `fmi2FreeInstance` is allowed.
    Fatal,
}

impl State {
    fn bit(self) -> u16 {
        1 << (self as u16)
    }
    /// The standard's name of the state.
    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initializationMode",
            State::StepComplete => "stepComplete",
            State::StepFailed => "stepFailed",
            State::StepCanceled => "stepCanceled",
            State::Terminated => "terminated",
            State::Error => "error",
            State::Fatal => "fatal",
        }
    }
}

const INST: u16 = 1 << State::Instantiated as u16;
const INIT: u16 = 1 << State::InitializationMode as u16;
const COMPLETE: u16 = 1 << State::StepComplete as u16;
const FAILED: u16 = 1 << State::StepFailed as u16;
const CANCELED: u16 = 1 << State::StepCanceled as u16;
const TERMINATED: u16 = 1 << State::Terminated as u16;
const ERROR: u16 = 1 << State::Error as u16;

/// The calls the state machine knows, with the states each is allowed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetValues,
    SetValues,
    FmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
}

impl Call {
    fn allowed(self) -> u16 {
        match self {
            Call::SetDebugLogging => INST | INIT | COMPLETE | FAILED | CANCELED | TERMINATED | ERROR,
            Call::SetupExperiment | Call::EnterInitializationMode => INST,
            Call::ExitInitializationMode => INIT,
            Call::Terminate => COMPLETE | FAILED,
            Call::Reset | Call::FmuState => INST | INIT | COMPLETE | FAILED | CANCELED | TERMINATED | ERROR,
            Call::GetValues | Call::GetDirectionalDerivative => INIT | COMPLETE | FAILED | CANCELED | TERMINATED | ERROR,
            Call::SetValues | Call::SetRealInputDerivatives => INST | INIT | COMPLETE,
            Call::GetRealOutputDerivatives => COMPLETE | FAILED | CANCELED | TERMINATED | ERROR,
            Call::DoStep => COMPLETE,
            Call::CancelStep => 0,
            Call::GetStatus => COMPLETE | FAILED | CANCELED | TERMINATED,
        }
    }
}

/// The value types of `fmi2Get*` / `fmi2Set*`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
}

impl Kind {
    /// FMI 3.0's name of the type.
    fn name3(self) -> &'static str {
        match self {
            Kind::Real => "Float64",
            Kind::Integer => "Int64 (an enumeration)",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
        }
    }
    fn name(self) -> &'static str {
        match self {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
        }
    }
    fn matches(self, ty: VariableType) -> bool {
        matches!(
            (self, ty),
            (Kind::Real, VariableType::Real) | (Kind::Integer, VariableType::Enumeration(_)) | (Kind::Boolean, VariableType::Boolean)
        )
    }
}

/// Log category bits, in [`LOG_CATEGORIES`] order.
const CAT_WARNING: u8 = 1 << 0;
const CAT_DISCARD: u8 = 1 << 1;
const CAT_ERROR: u8 = 1 << 2;
const CAT_FATAL: u8 = 1 << 3;
const CAT_CALLS: u8 = 1 << 4;
const CAT_ALL: u8 = 0b1_1111;

/// Largest number of value references one call may pass (bounds the loops an importer controls).
pub const MAX_VALUE_REFERENCES: usize = 1 << 20;
/// Largest number of categories `fmi2SetDebugLogging` reads.
pub const MAX_CATEGORIES: usize = 1024;

/// Which face of the FMI layer an instance was made through.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Api {
    /// FMI 2.0 (`fmi2Instantiate`).
    Fmi2,
    /// FMI 3.0 (`fmi3InstantiateCoSimulation`).
    Fmi3,
}

/// FMI 3.0's `fmi3LogMessageCallback`: `void (*)(instanceEnvironment, status, category, message)`,
/// not variadic; `message` is plain text.
pub type LogMessage3 = unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char);

/// Where an instance's messages go: the importer's callback of its face.
#[derive(Clone, Copy)]
pub enum Logger {
    /// FMI 2.0's callbacks (a printf-style logger).
    Fmi2(ffi::CallbackFunctions),
    /// FMI 3.0's log-message callback and instance environment.
    Fmi3 {
        /// `instanceEnvironment`.
        env: *mut c_void,
        /// `logMessage`; none: no messages.
        log_message: Option<LogMessage3>,
    },
}

/// The shared layer names calls and states as FMI 2.0 does; the 3.0 face's messages name them as
/// FMI 3.0 does. Longest first: each is applied in turn.
const FMI3_NAMES: &[(&str, &str)] = &[
    ("fmi2Instantiate", "fmi3InstantiateCoSimulation"),
    ("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
    ("fmi2GetReal", "fmi3GetFloat64"),
    ("fmi2SetReal", "fmi3SetFloat64"),
    ("fmi2GetInteger", "fmi3GetInt64"),
    ("fmi2SetInteger", "fmi3SetInt64"),
    ("fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"),
    ("FMUstate", "FMUState"),
    ("fmi2", "fmi3"),
    ("stepComplete", "stepMode"),
];

/// `message` in the words of `api`.
fn in_words_of(api: Api, message: &str) -> std::borrow::Cow<'_, str> {
    match api {
        Api::Fmi2 => std::borrow::Cow::Borrowed(message),
        Api::Fmi3 => {
            let mut m = message.to_string();
            for (from, to) in FMI3_NAMES {
                if m.contains(from) {
                    m = m.replace(from, to);
                }
            }
            std::borrow::Cow::Owned(m)
        }
    }
}

/// One instance.
pub struct Instance {
    /// Tag checked before every use of a component pointer.
    pub magic: u64,
    /// The face it was made through.
    pub api: Api,
    name: CString,
    logger: Logger,
    logging_on: bool,
    categories: u8,
    /// Machine state.
    pub state: State,
    /// The GUID of the FMU it was instantiated from.
    guid: String,
    /// What every runtime of this instance is built from (instantiation, reset, fixed parameters,
    /// a restored state): the controller's part of the packaged scenario.
    setup: ControllerSetup,
    method: brace_control::controllers::Method,
    overrides: Vec<(String, f64)>,
    runtime: Runtime,
    start_time: f64,
    stop_time: Option<f64>,
    clock: Clock,
    show_last: bool,
    last_successful_time: f64,
    /// The master's last communication point and step (`t`, `h` of the last successful
    /// `fmi2DoStep`): the next point is expected at `t + h` as the master computes it.
    last_point: Option<(f64, f64)>,
    /// Addresses of the FMU states this instance handed out and not yet freed.
    pub states: Vec<usize>,
    /// The FMI 3.0 face's variables by FMI 3.0 value reference (from 1; 0 is `time`): the
    /// runtime value reference of the first element, the element count and the type. Empty for an
    /// FMI 2.0 instance.
    fmi3: Vec<(u32, usize, VariableType)>,
    /// Runtime value references of one FMI 3.0 call, and where each value goes (sized once).
    scratch_vrs: Vec<u32>,
    scratch_at: Vec<usize>,
}

/// Where `time` goes among the expanded value references of an FMI 3.0 call.
const TIME_SLOT: u32 = u32::MAX;

/// The gap between `|x|` and the next larger double.
fn ulp(x: f64) -> f64 {
    let a = x.abs();
    f64::from_bits(a.to_bits() + 1) - a
}

/// The tag of a live instance.
pub const MAGIC: u64 = 0x4252_4143_4546_4d55;

fn percent_escaped(message: &str) -> CString {
    let escaped = message.replace('%', "%%").replace('\0', " ");
    CString::new(escaped).unwrap_or_default()
}

impl Instance {
    /// Builds an instance from checked contents.
    pub fn new(name: CString, logger: Logger, logging_on: bool, contents: FmuContents) -> Result<Instance, String> {
        let method = contents.method;
        let setup = contents.scenario.controller_setup();
        let runtime = Runtime::new(&setup, RuntimeOptions::new(method)).map_err(|e| e.to_string())?;
        let fmi3 = match logger {
            Logger::Fmi2(_) => Vec::new(),
            Logger::Fmi3 { .. } => {
                brace_fmu_package::fmi3::variables(runtime.variables()).iter().map(|v| (v.first, v.count, v.ty)).collect()
            }
        };
        let elements = runtime.variables().len() + 1;
        Ok(Instance {
            magic: MAGIC,
            api: match logger {
                Logger::Fmi2(_) => Api::Fmi2,
                Logger::Fmi3 { .. } => Api::Fmi3,
            },
            name,
            logger,
            logging_on,
            categories: CAT_ALL & !CAT_CALLS,
            state: State::Instantiated,
            guid: contents.guid,
            setup,
            method,
            overrides: Vec::new(),
            runtime,
            start_time: 0.0,
            stop_time: None,
            clock: Clock::default(),
            show_last: false,
            last_successful_time: 0.0,
            last_point: None,
            states: Vec::new(),
            fmi3,
            scratch_vrs: Vec::with_capacity(elements),
            scratch_at: Vec::with_capacity(elements),
        })
    }

    /// The FMU's GUID.
    pub fn guid(&self) -> &str {
        &self.guid
    }

    /// Sends a message to the importer's logger when logging and the category are on.
    pub fn log(&self, status: Status, message: &str) {
        let (bit, category) = match status {
            Status::Ok | Status::Pending => (CAT_CALLS, "logCalls"),
            Status::Warning => (CAT_WARNING, "logStatusWarning"),
            Status::Discard => (CAT_DISCARD, "logStatusDiscard"),
            Status::Error => (CAT_ERROR, "logStatusError"),
            Status::Fatal => (CAT_FATAL, "logStatusFatal"),
        };
        if !self.logging_on || self.categories & bit == 0 {
            return;
        }
        let category = CString::new(category).unwrap_or_default();
        match self.logger {
            Logger::Fmi2(callbacks) => {
                if let Some(logger) = callbacks.logger {
                    let message = percent_escaped(message);
                    // SAFETY: the importer's logger, called with NUL-terminated strings that live across the call.
                    unsafe {
                        logger(callbacks.component_environment, self.name.as_ptr(), status as i32, category.as_ptr(), message.as_ptr())
                    };
                }
            }
            Logger::Fmi3 { env, log_message: Some(log) } => {
                let message = CString::new(in_words_of(Api::Fmi3, message).replace('\0', " ")).unwrap_or_default();
                // SAFETY: the importer's callback, called with NUL-terminated strings that live across the call.
                unsafe { log(env, status as i32, category.as_ptr(), message.as_ptr()) };
            }
            Logger::Fmi3 { log_message: None, .. } => {}
        }
    }

    /// Logs a call (category logCalls).
    pub fn trace(&self, message: impl FnOnce() -> String) {
        if self.logging_on && self.categories & CAT_CALLS != 0 {
            self.log(Status::Ok, &message());
        }
    }

    /// Logs and returns `status`.
    pub fn fail(&self, status: Status, message: &str) -> Status {
        self.log(status, message);
        status
    }

    /// Checks that `call` is allowed now; logs and refuses it otherwise.
    pub fn check(&self, call: Call, function: &str) -> Result<(), Status> {
        if self.state == State::Fatal {
            return Err(self.fail(
                Status::Error,
                &format!("{function}: the instance is in state fatal after an internal error; only fmi2FreeInstance is allowed"),
            ));
        }
        if call.allowed() & self.state.bit() == 0 {
            return Err(
                self.fail(Status::Error, &format!("{function} is not allowed in state {}; the instance is unchanged", self.state.name()))
            );
        }
        Ok(())
    }

    /// The FMI 3.0 value references `vrs` as runtime value references (`TIME_SLOT` for `time`)
    /// into `scratch_vrs`, checked: each known, of type `kind`, and `n_values` the number of their
    /// elements. `settable`: `time` is refused (it is the independent variable).
    fn expand3(&mut self, function: &str, kind: Kind, vrs: &[u32], n_values: usize, settable: bool) -> Result<(), Status> {
        self.scratch_vrs.clear();
        for &vr in vrs {
            if vr == brace_fmu_package::fmi3::TIME_VR {
                if settable {
                    return Err(self.fail(
                        Status::Error,
                        &format!("{function}: value reference 0 is time, the independent variable: it cannot be set; nothing was set"),
                    ));
                }
                if kind != Kind::Real {
                    return Err(self.fail(Status::Error, &format!("{function}: value reference 0 is time, a Float64")));
                }
                self.scratch_vrs.push(TIME_SLOT);
                continue;
            }
            let Some(&(first, count, ty)) = self.fmi3.get(vr as usize - 1) else {
                return Err(self.fail(
                    Status::Error,
                    &format!("{function}: value reference {vr} is not a variable of this FMU (0 to {})", self.fmi3.len()),
                ));
            };
            if !kind.matches(ty) {
                let name = self.runtime.variables().by_reference(first).map_or("", |v| v.declaration.name);
                return Err(self.fail(Status::Error, &format!("{function}: value reference {vr} ('{name}') is not a {}", kind.name3())));
            }
            if self.scratch_vrs.len() + count > MAX_VALUE_REFERENCES {
                return Err(self.fail(Status::Error, &format!("{function}: more than {MAX_VALUE_REFERENCES} values")));
            }
            self.scratch_vrs.extend(first..first + count as u32);
        }
        if self.scratch_vrs.len() != n_values {
            return Err(self.fail(
                Status::Error,
                &format!(
                    "{function}: nValues = {n_values}, the {} value references given have {} values; nothing was done",
                    vrs.len(),
                    self.scratch_vrs.len()
                ),
            ));
        }
        Ok(())
    }

    /// `fmi3Get{Float64,Int64,Boolean}` into `write` (as f64; the face converts): arrays element
    /// by element, `time` the current communication point.
    pub fn get3(&mut self, function: &str, kind: Kind, vrs: &[u32], n_values: usize, mut write: impl FnMut(usize, f64)) -> Status {
        if let Err(s) = self.expand3(function, kind, vrs, n_values, false) {
            return s;
        }
        let mut expanded = std::mem::take(&mut self.scratch_vrs);
        let mut at = std::mem::take(&mut self.scratch_at);
        at.clear();
        let now = self.now();
        // Compacted in place (k <= i): the runtime's value references, and where each value goes.
        let mut k = 0;
        let mut i = 0;
        while i < expanded.len() {
            let vr = expanded[i];
            if vr == TIME_SLOT {
                write(i, now);
            } else {
                expanded[k] = vr;
                at.push(i);
                k += 1;
            }
            i += 1;
        }
        expanded.truncate(k);
        let status = self.get(function, kind, &expanded, |j, v| write(at[j], v));
        self.scratch_vrs = expanded;
        self.scratch_at = at;
        status
    }

    /// `fmi3Set{Float64,Int64,Boolean}` from `read` (as f64): arrays element by element.
    pub fn set3(&mut self, function: &str, kind: Kind, vrs: &[u32], n_values: usize, read: impl Fn(usize) -> f64) -> Status {
        if let Err(s) = self.expand3(function, kind, vrs, n_values, true) {
            return s;
        }
        let expanded = std::mem::take(&mut self.scratch_vrs);
        let status = self.set(function, kind, &expanded, read);
        self.scratch_vrs = expanded;
        status
    }

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Status {
        if categories.is_empty() {
            self.logging_on = on;
            if on {
                self.categories = CAT_ALL & !CAT_CALLS;
            }
            return Status::Ok;
        }
        let mut bits = 0u8;
        for c in categories {
            let Some(i) = LOG_CATEGORIES.iter().position(|(n, _)| n == c) else {
                let names: Vec<&str> = LOG_CATEGORIES.iter().map(|(n, _)| *n).collect();
                return self
                    .fail(Status::Error, &format!("fmi2SetDebugLogging: unknown category '{c}'; categories are {}", names.join(", ")));
            };
            bits |= if LOG_CATEGORIES[i].0 == "logAll" { CAT_ALL } else { 1 << i };
        }
        if on {
            self.logging_on = true;
            self.categories |= bits;
        } else {
            self.categories &= !bits;
        }
        Status::Ok
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Status {
        if !(start.is_finite() && start.abs() <= MAX_TIME) {
            return self
                .fail(Status::Error, &format!("fmi2SetupExperiment: startTime = {start} is not a finite time within {MAX_TIME:e} s"));
        }
        if let Some(stop) = stop {
            if !(stop.is_finite() && stop >= start && stop <= MAX_TIME) {
                return self.fail(
                    Status::Error,
                    &format!("fmi2SetupExperiment: stopTime = {stop} must be finite, >= startTime = {start} and <= {MAX_TIME:e}"),
                );
            }
        }
        self.start_time = start;
        self.stop_time = stop;
        self.clock = Clock::default();
        self.last_successful_time = start;
        self.last_point = None;
        Status::Ok
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization(&mut self) -> Status {
        self.state = State::InitializationMode;
        self.clock = Clock::default();
        self.last_point = None;
        Status::Ok
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization(&mut self) -> Status {
        self.state = State::StepComplete;
        Status::Ok
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Status {
        self.state = State::Terminated;
        Status::Ok
    }

    /// `fmi2Reset`: as after `fmi2Instantiate` (parameters back to their start values).
    pub fn reset(&mut self) -> Status {
        match Runtime::new(&self.setup, RuntimeOptions::new(self.method)) {
            Ok(rt) => {
                self.runtime = rt;
                self.overrides.clear();
                self.state = State::Instantiated;
                self.start_time = 0.0;
                self.stop_time = None;
                self.clock = Clock::default();
                self.show_last = false;
                self.last_successful_time = 0.0;
                self.last_point = None;
                Status::Ok
            }
            Err(e) => self.fail(Status::Error, &format!("fmi2Reset: {e}")),
        }
    }

    fn variable(&self, function: &str, vr: u32, kind: Kind) -> Result<&Variable, Status> {
        let v = self.runtime.variables().by_reference(vr).ok_or_else(|| {
            self.fail(
                Status::Error,
                &format!(
                    "{function}: unknown value reference {vr} (this FMU has 0..={}); nothing was done",
                    self.runtime.variables().len().saturating_sub(1)
                ),
            )
        })?;
        if !kind.matches(v.ty) {
            return Err(self.fail(
                Status::Error,
                &format!("{function}: value reference {vr} is '{}', not of type {}; nothing was done", v.name, kind.name()),
            ));
        }
        Ok(v)
    }

    /// `fmi2Get{Real,Integer,Boolean}` into `out` (as f64; the caller converts).
    pub fn get(&mut self, function: &str, kind: Kind, vrs: &[u32], mut write: impl FnMut(usize, f64)) -> Status {
        let mut wants_output = false;
        for &vr in vrs {
            match self.runtime.kind(vr) {
                Some((k, ty)) if kind.matches(ty) => wants_output |= matches!(k, VariableKind::Output(_)),
                // The slow path names what is wrong.
                _ => {
                    if let Err(s) = self.variable(function, vr, kind) {
                        return s;
                    }
                }
            }
        }
        if wants_output && !self.show_last && matches!(self.state, State::InitializationMode | State::StepComplete) {
            if let Err(e) = self.runtime.outputs(self.clock.elapsed) {
                self.state = State::Error;
                return self.fail(Status::Error, &format!("{function}: the controller could not answer the inputs at t = {} s: {e}; no torque is given (state error: fmi2Reset or fmi2SetFMUstate)", self.now()));
            }
        }
        for (i, &vr) in vrs.iter().enumerate() {
            write(i, self.runtime.value(vr).unwrap_or(f64::NAN));
        }
        if wants_output && self.runtime.last_outputs().status == brace_control::runtime::Status::Failed {
            return self.fail(Status::Warning, &format!("{function}: the last step failed: outputs are not an answer (status = failed)"));
        }
        Status::Ok
    }

    /// `fmi2Set{Real,Integer,Boolean}` from `values` (as f64).
    pub fn set(&mut self, function: &str, kind: Kind, vrs: &[u32], read: impl Fn(usize) -> f64) -> Status {
        // The per-step case, inputs only: one checked pass in the runtime (nothing is set on error).
        if kind == Kind::Real && vrs.iter().all(|&vr| matches!(self.runtime.kind(vr), Some((k, VariableType::Real)) if !matches!(k, VariableKind::Output(_) | VariableKind::Parameter(_)))) {
            return match self.runtime.set_inputs(vrs, &read) {
                Ok(()) => {
                    self.show_last = false;
                    Status::Ok
                }
                Err(e) => self.fail(Status::Error, &format!("{function}: {e}; nothing was set")),
            };
        }
        // Check everything before changing anything.
        let before_init = matches!(self.state, State::Instantiated | State::InitializationMode);
        let mut rebuild = false;
        for (i, &vr) in vrs.iter().enumerate() {
            let value = read(i);
            let v = match self.variable(function, vr, kind) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if !value.is_finite() {
                return self.fail(Status::Error, &format!("{function}: {} = {value} is not finite; nothing was set", v.name));
            }
            match (v.causality, v.kind) {
                (Causality::Output, _) => {
                    return self.fail(Status::Error, &format!("{function}: '{}' is an output and cannot be set; nothing was set", v.name))
                }
                (Causality::Parameter, _) => {
                    if !before_init && v.variability != Variability::Tunable {
                        return self.fail(Status::Error, &format!("{function}: '{}' is a fixed parameter: it can only be set before fmi2ExitInitializationMode (state is {}); nothing was set", v.name, self.state.name()));
                    }
                    // Bounds and the controller's own checks are the runtime's (Runtime::new for
                    // the overrides, Runtime::set_tunables after initialisation).
                    rebuild |= before_init;
                }
                _ => {}
            }
        }
        if rebuild {
            let mut overrides = self.overrides.clone();
            for (i, &vr) in vrs.iter().enumerate() {
                let value = read(i);
                let v = &self.runtime.variables().by_reference(vr).expect("checked above");
                if v.causality == Causality::Parameter {
                    overrides.retain(|(n, _)| *n != v.name);
                    overrides.push((v.name.clone(), value));
                }
            }
            if let Err(s) = self.rebuild(function, overrides) {
                return s;
            }
        }
        if !rebuild {
            // Tunables after initialisation: all of this call's at once, checked before any is applied.
            let tunables: Vec<(String, f64)> = vrs
                .iter()
                .enumerate()
                .filter_map(|(i, &vr)| {
                    let v = self.runtime.variables().by_reference(vr)?;
                    (v.causality == Causality::Parameter).then(|| (v.name.clone(), read(i)))
                })
                .collect();
            let changes: Vec<(&str, f64)> = tunables.iter().map(|(n, x)| (n.as_str(), *x)).collect();
            if let Err(e) = self.runtime.set_tunables(&changes) {
                return self.fail(Status::Error, &format!("{function}: {e}; nothing was set"));
            }
        }
        for (i, &vr) in vrs.iter().enumerate() {
            let kind = self.runtime.variables().by_reference(vr).expect("checked above").kind;
            if !matches!(kind, VariableKind::Parameter(_)) {
                if let Err(e) = self.runtime.set_input(vr, read(i)) {
                    return self.fail(Status::Error, &format!("{function}: value reference {vr}: {e}"));
                }
            }
        }
        self.show_last = false;
        Status::Ok
    }

    /// A new runtime with these parameter overrides, keeping the inputs set so far.
    fn rebuild(&mut self, function: &str, overrides: Vec<(String, f64)>) -> Result<(), Status> {
        let mut options = RuntimeOptions::new(self.method);
        options.overrides = overrides.clone();
        let mut rt =
            Runtime::new(&self.setup, options).map_err(|e| self.fail(Status::Error, &format!("{function}: {e}; nothing was set")))?;
        let inputs: Vec<u32> = self.runtime.variables().inputs().map(|v| v.value_reference).collect();
        for vr in inputs {
            if let Some(x) = self.runtime.value(vr) {
                rt.set_input(vr, x).map_err(|e| self.fail(Status::Error, &format!("{function}: {e}")))?;
            }
        }
        self.runtime = rt;
        self.overrides = overrides;
        Ok(())
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        if !(t.is_finite() && h.is_finite() && h > 0.0) {
            use brace_control::limits::num;
            return self.fail(Status::Error, &format!("fmi2DoStep: currentCommunicationPoint = {}, communicationStepSize = {}: the point must be finite and the step finite and > 0; the instance is unchanged", num(t), num(h)));
        }
        // Where the master's point should be: its previous point plus its previous step, as it
        // computes them (`t += h` rounds at |t|); within a few ulp of that and a millionth of h.
        // After instantiation, a reset or a restored state there is no previous point: our own
        // clock then, allowing the rounding a master's sum can have gathered over the steps so
        // far. Never a tolerance relative to |t| (1e-9 |t| is 1.7 s at t = 1.7e9 s).
        let (expected, tolerance) = match self.last_point {
            Some((t0, h0)) => (t0 + h0, 8.0 * ulp(t0 + h0) + 1e-6 * h),
            None => {
                let now = self.now();
                (now, (self.clock.steps as f64 + 8.0) * ulp(now) + 1e-6 * h)
            }
        };
        if (t - expected).abs() > tolerance {
            return self.fail(
                Status::Error,
                &format!(
                    "fmi2DoStep: currentCommunicationPoint = {t} s, expected {expected} s (the end of the previous step, within {tolerance:.1e} s); the instance is unchanged"
                ),
            );
        }
        if let Some(stop) = self.stop_time {
            if t + h > stop + 8.0 * ulp(stop) + 1e-6 * h {
                return self.fail(
                    Status::Error,
                    &format!("fmi2DoStep: t + h = {} s is past stopTime = {stop} s; the instance is unchanged", t + h),
                );
            }
        }
        // The instance's own clock (not the master's t, equal within the tolerance above), so the
        // committed answer is the one fmi2GetReal showed.
        match self.runtime.advance(self.clock.elapsed, h) {
            Ok(()) => {
                self.clock.advance(h);
                self.last_point = Some((t, h));
                self.last_successful_time = self.now();
                self.show_last = true;
                Status::Ok
            }
            Err(e @ brace_control::runtime::RuntimeError::BadTime { .. }) => {
                self.fail(Status::Error, &format!("fmi2DoStep: {e}; the instance is unchanged"))
            }
            Err(e) => {
                self.state = State::StepFailed;
                self.last_successful_time = t;
                self.fail(
                    Status::Discard,
                    &format!("fmi2DoStep({t}, {h}): {e}; no torque is given, state stepFailed (fmi2Reset or fmi2SetFMUstate to go on)"),
                )
            }
        }
    }

    /// The current communication point (s).
    pub fn now(&self) -> f64 {
        self.start_time + self.clock.elapsed
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`.
    pub fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }

    /// The saved state of `fmi2GetFMUstate`.
    pub fn save(&self) -> SavedState {
        SavedState {
            guid: self.guid.clone(),
            state: self.state,
            start_time: self.start_time,
            stop_time: self.stop_time,
            clock: self.clock,
            show_last: self.show_last,
            overrides: self.overrides.clone(),
            last_successful_time: self.last_successful_time,
            runtime: self.runtime.snapshot(),
        }
    }

    /// A runtime in the state `s` holds, checked in full ([`SavedState::check`], then the
    /// runtime's own restore of its snapshot): what `fmi2SetFMUstate` installs and what
    /// `fmi2DeSerializeFMUstate` tries before it hands a state out.
    pub fn restored(&self, s: &SavedState) -> Result<Runtime, String> {
        s.check()?;
        let mut options = RuntimeOptions::new(self.method);
        options.overrides = s.overrides.clone();
        let mut rt = Runtime::new(&self.setup, options).map_err(|e| e.to_string())?;
        rt.restore(&s.runtime).map_err(|e| e.to_string())?;
        Ok(rt)
    }

    /// `fmi2SetFMUstate`: checked in full; on error nothing changes.
    pub fn restore(&mut self, s: &SavedState) -> Status {
        if s.guid != self.guid {
            return self.fail(
                Status::Error,
                &format!("fmi2SetFMUstate: the state belongs to FMU {}, this is {}; the instance is unchanged", s.guid, self.guid),
            );
        }
        let rt = match self.restored(s) {
            Ok(rt) => rt,
            Err(problem) => return self.fail(Status::Error, &format!("fmi2SetFMUstate: {problem}; the instance is unchanged")),
        };
        self.runtime = rt;
        self.overrides = s.overrides.clone();
        self.state = s.state;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.clock = s.clock;
        self.show_last = s.show_last;
        self.last_successful_time = s.last_successful_time;
        self.last_point = None;
        Status::Ok
    }

    /// Marks the instance fatal (after a caught panic).
    pub fn set_fatal(&mut self) {
        self.state = State::Fatal;
    }

    /// The runtime (for tests and benchmarks in process).
    pub fn runtime(&self) -> &Runtime {
        &self.runtime
    }
}

/// The parameters an importer may not set as Real (for messages).
pub fn is_parameter(v: &Variable) -> Option<Param> {
    match v.kind {
        VariableKind::Parameter(p) => Some(p),
        _ => None,
    }
}
