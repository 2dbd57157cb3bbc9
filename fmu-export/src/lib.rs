//! The Brace controller as an FMI 2.0 Co-Simulation FMU: every function of the FMI 2.0
//! Co-Simulation interface, exported with C linkage, over one [`brace_control::runtime::Runtime`]
//! per instance. No global state: instances are independent.
//!
//! Every entry point checks its pointers, runs inside `catch_unwind` (a panic becomes `fmi2Fatal`
//! for that instance, never an abort of the importer), and checks the call against the
//! instance's state ([`instance::State`]). See docs/fmu.md for the call order.
//!
//! Direct feedthrough: outputs at a communication point answer the inputs set at that point;
//! `fmi2DoStep(t, h)` commits that answer and advances the runtime over `[t, t + h]`; after it the
//! outputs keep their values until an input is set.

#![allow(clippy::missing_safety_doc)]

pub mod ffi;
pub mod fmi3;
pub mod fmustate;
pub mod instance;
pub mod saved;
pub mod uri;

use ffi::{Boolean, CallbackFunctions, Component, FmiString, Integer, Real, Status, StatusKind, ValueReference};
use instance::{Api, Call, Instance, Kind, SavedState, MAGIC, MAX_CATEGORIES, MAX_VALUE_REFERENCES};
use std::ffi::{CStr, CString};
use std::os::raw::{c_char, c_int};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The instance behind a component pointer, if it is one of ours and alive.
pub(crate) unsafe fn instance_mut<'a>(c: Component) -> Option<&'a mut Instance> {
    if c.is_null() || (c as usize) % std::mem::align_of::<Instance>() != 0 {
        return None;
    }
    // SAFETY: the importer passes what fmi2Instantiate returned; the tag tells a live instance.
    let inst = unsafe { &mut *(c as *mut Instance) };
    (inst.magic == MAGIC).then_some(inst)
}

/// Runs `f` on the instance inside `catch_unwind`, after checking `call` against its state.
pub(crate) fn guarded(c: Component, function: &'static str, call: Option<Call>, f: impl FnOnce(&mut Instance) -> Status) -> c_int {
    // SAFETY: see instance_mut.
    let Some(inst) = (unsafe { instance_mut(c) }) else {
        return Status::Error as c_int;
    };
    let ptr: *mut Instance = inst;
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: ptr is the live instance checked above; nothing else borrows it during the call.
        let inst = unsafe { &mut *ptr };
        // Each face serves the instances it made: the call's name says which face it is.
        let face = if function.starts_with("fmi3") { Api::Fmi3 } else { Api::Fmi2 };
        if inst.api != face {
            return inst.fail(Status::Error, &cross_face(function, inst.api));
        }
        if let Some(call) = call {
            if let Err(s) = inst.check(call, function) {
                return s;
            }
        }
        inst.trace(|| format!("{function} (state {})", inst.state.name()));
        f(inst)
    }));
    match result {
        Ok(status) => status as c_int,
        Err(_) => {
            // SAFETY: as above; the closure that borrowed it has unwound.
            let inst = unsafe { &mut *ptr };
            inst.set_fatal();
            let _ = catch_unwind(AssertUnwindSafe(|| {
                inst.log(Status::Fatal, &format!("{function}: internal error (panic); the instance is now fatal"))
            }));
            Status::Fatal as c_int
        }
    }
}

/// Why a call of one face is refused on an instance of the other, in words that survive the 3.0
/// face's renaming of FMI 2.0 names.
fn cross_face(function: &str, made_by: Api) -> String {
    match made_by {
        Api::Fmi3 => format!(
            "{} is a call of the FMI 2.0 API, and this instance was made by fmi3InstantiateCoSimulation: use the FMI 3.0 calls",
            function.trim_start_matches("fmi2")
        ),
        Api::Fmi2 => {
            format!("{function}: this instance was made by the FMI 2.0 instantiation call: use the FMI 2.0 calls; nothing was done")
        }
    }
}

/// A slice from an importer's pointer and count, or an error naming the argument.
pub(crate) unsafe fn slice<'a, T>(inst: &Instance, function: &str, what: &str, ptr: *const T, n: usize) -> Result<&'a [T], Status> {
    if n == 0 {
        return Ok(&[]);
    }
    if n > MAX_VALUE_REFERENCES {
        return Err(inst.fail(Status::Error, &format!("{function}: {what} has {n} entries, at most {MAX_VALUE_REFERENCES}")));
    }
    if ptr.is_null() {
        return Err(inst.fail(Status::Error, &format!("{function}: {what} is a null pointer with {n} entries")));
    }
    // SAFETY: the importer promises n readable entries at ptr (checked non-null above).
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

pub(crate) unsafe fn slice_mut<'a, T>(inst: &Instance, function: &str, what: &str, ptr: *mut T, n: usize) -> Result<&'a mut [T], Status> {
    if n == 0 {
        return Ok(&mut []);
    }
    if n > MAX_VALUE_REFERENCES {
        return Err(inst.fail(Status::Error, &format!("{function}: {what} has {n} entries, at most {MAX_VALUE_REFERENCES}")));
    }
    if ptr.is_null() {
        return Err(inst.fail(Status::Error, &format!("{function}: {what} is a null pointer with {n} entries")));
    }
    // SAFETY: the importer promises n writable entries at ptr.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

pub(crate) fn status_of(r: Result<Status, Status>) -> Status {
    r.unwrap_or_else(|s| s)
}

// ---------------------------------------------------------------------------------------------
// Inquiry, instantiation, logging.

/// `const char* fmi2GetTypesPlatform(void)`.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `const char* fmi2GetVersion(void)`.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

fn log_before_instance(callbacks: &CallbackFunctions, name: *const c_char, logging_on: bool, message: &str) {
    if !logging_on {
        return;
    }
    if let Some(logger) = callbacks.logger {
        let message = CString::new(message.replace('%', "%%").replace('\0', " ")).unwrap_or_default();
        let fallback = c"brace";
        let name = if name.is_null() { fallback.as_ptr() } else { name };
        // SAFETY: the importer's logger with NUL-terminated strings.
        unsafe { logger(callbacks.component_environment, name, Status::Error as c_int, c"logStatusError".as_ptr(), message.as_ptr()) };
    }
}

pub(crate) unsafe fn text(s: FmiString) -> Option<String> {
    // SAFETY: a non-null fmi2String is NUL-terminated (the standard's contract).
    (!s.is_null()).then(|| unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned())
}

/// `fmi2Component fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn)`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: FmiString,
    fmu_type: ffi::FmuType,
    guid: FmiString,
    resource_location: FmiString,
    functions: *const CallbackFunctions,
    _visible: Boolean,
    logging_on: Boolean,
) -> Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: non-null, the importer's callback struct; copied.
        let callbacks = unsafe { *functions };
        let logging = logging_on != 0;
        let fail = |m: &str| {
            log_before_instance(&callbacks, instance_name, logging, &format!("fmi2Instantiate: {m}"));
            std::ptr::null_mut()
        };
        // SAFETY: fmi2Strings from the importer.
        let (name, guid, location) = unsafe { (text(instance_name), text(guid), text(resource_location)) };
        let Some(name) = name.filter(|n| !n.is_empty()) else { return fail("instanceName is null or empty") };
        if fmu_type != ffi::CO_SIMULATION {
            return fail(&format!("fmuType = {fmu_type}: this FMU supports Co-Simulation (fmi2CoSimulation = 1) only"));
        }
        let Some(guid) = guid else { return fail("fmuGUID is null") };
        let Some(location) = location else { return fail("fmuResourceLocation is null") };
        let path = match uri::file_uri_to_path(&location) {
            Ok(p) => p,
            Err(e) => return fail(&e),
        };
        let contents = match brace_fmu_package::load_resources(&path) {
            Ok(c) => c,
            Err(e) => return fail(&format!("cannot read the resources at {}: {e}", path.display())),
        };
        if contents.guid != guid {
            return fail(&format!(
                "fmuGUID {guid} does not match this FMU's {} (hash of modelDescription.xml and resources/): modelDescription.xml, resources/ and the binary must come from one `brace fmu` run of one brace build",
                contents.guid
            ));
        }
        let cname = CString::new(name).unwrap_or_default();
        match Instance::new(cname, instance::Logger::Fmi2(callbacks), logging, contents) {
            Ok(inst) => Box::into_raw(Box::new(inst)) as Component,
            Err(e) => fail(&e),
        }
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// `void fmi2FreeInstance(fmi2Component c)`: an instance of the FMI 2.0 face only.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    // SAFETY: see instance_mut.
    if unsafe { free_instance(c, Api::Fmi2) } {
        return;
    }
    // An instance of the other face (or none): refused, logged when it is one.
    let _ = guarded(c, "fmi2FreeInstance", None, |_| Status::Error);
}

/// Frees `c` if it is a live instance made by the face `api`; whether it did.
pub(crate) unsafe fn free_instance(c: Component, api: Api) -> bool {
    // SAFETY: see instance_mut.
    if unsafe { instance_mut(c) }.is_none_or(|inst| inst.api != api) {
        return false;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: a live instance made by Box::into_raw in fmi2Instantiate.
        let mut inst = unsafe { Box::from_raw(c as *mut Instance) };
        inst.magic = 0;
        for s in inst.states.drain(..) {
            // SAFETY: states registered by this instance were made by Box::into_raw.
            drop(unsafe { Box::from_raw(s as *mut SavedState) });
        }
    }));
    true
}

/// `fmi2Status fmi2SetDebugLogging(c, loggingOn, nCategories, categories[])`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(c: Component, logging_on: Boolean, n: usize, categories: *const FmiString) -> c_int {
    // SAFETY: the same arguments.
    unsafe { set_debug_logging("fmi2SetDebugLogging", c, logging_on != 0, n, categories) }
}

/// The body of `fmi2SetDebugLogging`, under the name of the face that calls it.
pub(crate) unsafe fn set_debug_logging(
    function: &'static str,
    c: Component,
    logging_on: bool,
    n: usize,
    categories: *const FmiString,
) -> c_int {
    guarded(c, function, Some(Call::SetDebugLogging), |inst| {
        if n > MAX_CATEGORIES {
            return inst.fail(Status::Error, &format!("fmi2SetDebugLogging: {n} categories, at most {MAX_CATEGORIES}"));
        }
        // SAFETY: n pointers at categories (checked).
        let list = match unsafe { slice(inst, "fmi2SetDebugLogging", "categories", categories, n) } {
            Ok(l) => l,
            Err(s) => return s,
        };
        let mut names = Vec::with_capacity(n);
        for (i, &p) in list.iter().enumerate() {
            // SAFETY: fmi2String from the importer.
            match unsafe { text(p) } {
                Some(t) => names.push(t),
                None => return inst.fail(Status::Error, &format!("fmi2SetDebugLogging: categories[{i}] is a null pointer")),
            }
        }
        inst.set_debug_logging(logging_on, &names)
    })
}

// ---------------------------------------------------------------------------------------------
// Experiment set-up and the state machine.

/// `fmi2Status fmi2SetupExperiment(c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)`.
#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tolerance_defined: Boolean,
    _tolerance: Real,
    start: Real,
    stop_defined: Boolean,
    stop: Real,
) -> c_int {
    guarded(c, "fmi2SetupExperiment", Some(Call::SetupExperiment), |inst| inst.setup_experiment(start, (stop_defined != 0).then_some(stop)))
}

/// `fmi2Status fmi2EnterInitializationMode(c)`.
#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: Component) -> c_int {
    guarded(c, "fmi2EnterInitializationMode", Some(Call::EnterInitializationMode), |inst| inst.enter_initialization())
}

/// `fmi2Status fmi2ExitInitializationMode(c)`.
#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: Component) -> c_int {
    guarded(c, "fmi2ExitInitializationMode", Some(Call::ExitInitializationMode), |inst| inst.exit_initialization())
}

/// `fmi2Status fmi2Terminate(c)`.
#[no_mangle]
pub extern "C" fn fmi2Terminate(c: Component) -> c_int {
    guarded(c, "fmi2Terminate", Some(Call::Terminate), |inst| inst.terminate())
}

/// `fmi2Status fmi2Reset(c)`.
#[no_mangle]
pub extern "C" fn fmi2Reset(c: Component) -> c_int {
    guarded(c, "fmi2Reset", Some(Call::Reset), |inst| inst.reset())
}

// ---------------------------------------------------------------------------------------------
// Values.

unsafe fn get_values<T: Copy>(
    c: Component,
    function: &'static str,
    kind: Kind,
    vr: *const ValueReference,
    n: usize,
    out: *mut T,
    convert: impl Fn(f64) -> T,
) -> c_int {
    guarded(c, function, Some(Call::GetValues), |inst| {
        status_of((|| {
            // SAFETY: the importer's arrays of n entries (checked non-null).
            let vrs = unsafe { slice(inst, function, "vr", vr, n) }?;
            let out = unsafe { slice_mut(inst, function, "value", out, n) }?;
            Ok(inst.get(function, kind, vrs, |i, x| out[i] = convert(x)))
        })())
    })
}

unsafe fn set_values<T: Copy>(
    c: Component,
    function: &'static str,
    kind: Kind,
    vr: *const ValueReference,
    n: usize,
    values: *const T,
    convert: impl Fn(T) -> f64,
) -> c_int {
    guarded(c, function, Some(Call::SetValues), |inst| {
        status_of((|| {
            // SAFETY: the importer's arrays of n entries (checked non-null).
            let vrs = unsafe { slice(inst, function, "vr", vr, n) }?;
            let values = unsafe { slice(inst, function, "value", values, n) }?;
            Ok(inst.set(function, kind, vrs, |i| convert(values[i])))
        })())
    })
}

/// `fmi2Status fmi2GetReal(c, vr[], nvr, value[])`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: Component, vr: *const ValueReference, n: usize, value: *mut Real) -> c_int {
    unsafe { get_values(c, "fmi2GetReal", Kind::Real, vr, n, value, |x| x) }
}

/// `fmi2Status fmi2GetInteger(c, vr[], nvr, value[])`: the enumerations `method` and `status`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(c: Component, vr: *const ValueReference, n: usize, value: *mut Integer) -> c_int {
    unsafe { get_values(c, "fmi2GetInteger", Kind::Integer, vr, n, value, |x| x as Integer) }
}

/// `fmi2Status fmi2GetBoolean(c, vr[], nvr, value[])`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(c: Component, vr: *const ValueReference, n: usize, value: *mut Boolean) -> c_int {
    unsafe { get_values(c, "fmi2GetBoolean", Kind::Boolean, vr, n, value, |x| if x != 0.0 { ffi::TRUE } else { ffi::FALSE }) }
}

/// `fmi2Status fmi2GetString(c, vr[], nvr, value[])`: this FMU has no String variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: Component, vr: *const ValueReference, n: usize, value: *mut FmiString) -> c_int {
    unsafe { get_values(c, "fmi2GetString", Kind::String, vr, n, value, |_| std::ptr::null()) }
}

/// `fmi2Status fmi2SetReal(c, vr[], nvr, value[])`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: Component, vr: *const ValueReference, n: usize, value: *const Real) -> c_int {
    unsafe { set_values(c, "fmi2SetReal", Kind::Real, vr, n, value, |x| x) }
}

/// `fmi2Status fmi2SetInteger(c, vr[], nvr, value[])`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(c: Component, vr: *const ValueReference, n: usize, value: *const Integer) -> c_int {
    unsafe { set_values(c, "fmi2SetInteger", Kind::Integer, vr, n, value, |x| x as f64) }
}

/// `fmi2Status fmi2SetBoolean(c, vr[], nvr, value[])`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(c: Component, vr: *const ValueReference, n: usize, value: *const Boolean) -> c_int {
    unsafe { set_values(c, "fmi2SetBoolean", Kind::Boolean, vr, n, value, |x| if x != 0 { 1.0 } else { 0.0 }) }
}

/// `fmi2Status fmi2SetString(c, vr[], nvr, value[])`: this FMU has no String variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(c: Component, vr: *const ValueReference, n: usize, value: *const FmiString) -> c_int {
    unsafe { set_values(c, "fmi2SetString", Kind::String, vr, n, value, |_| f64::NAN) }
}

/// `fmi2GetDirectionalDerivative`: not provided (`providesDirectionalDerivative="false"`).
#[no_mangle]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: Component,
    _u: *const ValueReference,
    _nu: usize,
    _k: *const ValueReference,
    _nk: usize,
    _dk: *const Real,
    _du: *mut Real,
) -> c_int {
    guarded(c, "fmi2GetDirectionalDerivative", Some(Call::GetDirectionalDerivative), |inst| {
        inst.fail(Status::Error, "fmi2GetDirectionalDerivative: not provided by this FMU (providesDirectionalDerivative=\"false\")")
    })
}

/// `fmi2SetRealInputDerivatives`: not provided (`canInterpolateInputs="false"`).
#[no_mangle]
pub extern "C" fn fmi2SetRealInputDerivatives(
    c: Component,
    _vr: *const ValueReference,
    _n: usize,
    _order: *const Integer,
    _value: *const Real,
) -> c_int {
    guarded(c, "fmi2SetRealInputDerivatives", Some(Call::SetRealInputDerivatives), |inst| {
        inst.fail(Status::Error, "fmi2SetRealInputDerivatives: this FMU does not interpolate inputs (canInterpolateInputs=\"false\")")
    })
}

/// `fmi2GetRealOutputDerivatives`: not provided (`maxOutputDerivativeOrder="0"`).
#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: Component,
    _vr: *const ValueReference,
    _n: usize,
    _order: *const Integer,
    _value: *mut Real,
) -> c_int {
    guarded(c, "fmi2GetRealOutputDerivatives", Some(Call::GetRealOutputDerivatives), |inst| {
        inst.fail(Status::Error, "fmi2GetRealOutputDerivatives: this FMU provides no output derivatives (maxOutputDerivativeOrder=\"0\")")
    })
}

// ---------------------------------------------------------------------------------------------
// Stepping.

/// `fmi2Status fmi2DoStep(c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)`.
#[no_mangle]
pub extern "C" fn fmi2DoStep(c: Component, t: Real, h: Real, _no_set_prior: Boolean) -> c_int {
    guarded(c, "fmi2DoStep", Some(Call::DoStep), |inst| inst.do_step(t, h))
}

/// `fmi2CancelStep`: steps are synchronous, so there is never one to cancel.
#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: Component) -> c_int {
    guarded(c, "fmi2CancelStep", Some(Call::CancelStep), |_| Status::Error)
}

fn status_kind_name(kind: StatusKind) -> String {
    match kind {
        ffi::DO_STEP_STATUS => "fmi2DoStepStatus".into(),
        ffi::PENDING_STATUS => "fmi2PendingStatus".into(),
        ffi::LAST_SUCCESSFUL_TIME => "fmi2LastSuccessfulTime".into(),
        ffi::TERMINATED => "fmi2Terminated".into(),
        other => format!("unknown status kind {other}"),
    }
}

/// `fmi2GetStatus(c, kind, fmi2Status*)`: steps are synchronous, so no status is pending.
#[no_mangle]
pub extern "C" fn fmi2GetStatus(c: Component, kind: StatusKind, _value: *mut c_int) -> c_int {
    guarded(c, "fmi2GetStatus", Some(Call::GetStatus), |inst| {
        inst.fail(
            Status::Discard,
            &format!("fmi2GetStatus({}): not available; fmi2DoStep is synchronous and never returns fmi2Pending", status_kind_name(kind)),
        )
    })
}

/// `fmi2GetRealStatus(c, kind, fmi2Real*)`: `fmi2LastSuccessfulTime`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, kind: StatusKind, value: *mut Real) -> c_int {
    guarded(c, "fmi2GetRealStatus", Some(Call::GetStatus), |inst| {
        if kind != ffi::LAST_SUCCESSFUL_TIME {
            return inst.fail(
                Status::Discard,
                &format!("fmi2GetRealStatus({}): not available; only fmi2LastSuccessfulTime", status_kind_name(kind)),
            );
        }
        if value.is_null() {
            return inst.fail(Status::Error, "fmi2GetRealStatus: value is a null pointer");
        }
        // SAFETY: non-null pointer to the importer's fmi2Real.
        unsafe { *value = inst.last_successful_time() };
        Status::Ok
    })
}

/// `fmi2GetIntegerStatus`: no integer status exists.
#[no_mangle]
pub extern "C" fn fmi2GetIntegerStatus(c: Component, kind: StatusKind, _value: *mut Integer) -> c_int {
    guarded(c, "fmi2GetIntegerStatus", Some(Call::GetStatus), |inst| {
        inst.fail(Status::Discard, &format!("fmi2GetIntegerStatus({}): not available", status_kind_name(kind)))
    })
}

/// `fmi2GetBooleanStatus(c, kind, fmi2Boolean*)`: `fmi2Terminated` (this FMU never asks to stop).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: Component, kind: StatusKind, value: *mut Boolean) -> c_int {
    guarded(c, "fmi2GetBooleanStatus", Some(Call::GetStatus), |inst| {
        if kind != ffi::TERMINATED {
            return inst
                .fail(Status::Discard, &format!("fmi2GetBooleanStatus({}): not available; only fmi2Terminated", status_kind_name(kind)));
        }
        if value.is_null() {
            return inst.fail(Status::Error, "fmi2GetBooleanStatus: value is a null pointer");
        }
        // SAFETY: non-null pointer to the importer's fmi2Boolean.
        unsafe { *value = ffi::FALSE };
        Status::Ok
    })
}

/// `fmi2GetStringStatus`: no string status exists (nothing is pending).
#[no_mangle]
pub extern "C" fn fmi2GetStringStatus(c: Component, kind: StatusKind, _value: *mut FmiString) -> c_int {
    guarded(c, "fmi2GetStringStatus", Some(Call::GetStatus), |inst| {
        inst.fail(Status::Discard, &format!("fmi2GetStringStatus({}): not available", status_kind_name(kind)))
    })
}

/// Every function this library exports, for tests (`nm -D`) and importers.
pub const EXPORTED: &[&str] = &[
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];
