//! The FMI 3.0 Co-Simulation face of the same FMI layer: every function of the FMI 3.0 C API,
//! exported with C linkage, over the same [`Instance`]: its state machine, its checks, its
//! runtime calls and its saved states. What differs is only the face: arrays (one value reference
//! for `q`, `tau`, `kp`, ... with its elements in order), `time` at value reference 0,
//! enumerations through `fmi3Get/SetInt64`, `fmi3Boolean` as a C `bool`, the resource path a
//! native path, `fmi3EnterInitializationMode` taking the experiment, `fmi3DoStep`'s
//! out-arguments, and a plain-text log callback. The variables come from
//! [`brace_fmu_package::fmi3::variables`], the function the 3.0 `modelDescription.xml` is written
//! from.
//!
//! Not provided (each refused with `fmi3Error` and a log line naming the call): Model Exchange
//! and Scheduled Execution, event mode (`hasEventMode="false"`; `eventModeUsed` is refused at
//! instantiation), clocks, configuration mode, derivatives, intermediate updates, types this FMU
//! has no variable of.

use crate::ffi::Status;
use crate::instance::{Api, Call, Instance, Kind, LogMessage3, Logger};
use crate::{fmustate, guarded, slice, slice_mut, status_of, text};
use std::ffi::CString;
use std::os::raw::{c_char, c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// `fmi3Instance`.
pub type Instance3 = *mut c_void;
/// `fmi3FMUState`.
pub type FmuState3 = *mut c_void;
/// `fmi3ValueReference`.
pub type Vr = u32;
/// `fmi3String`.
pub type Str = *const c_char;

/// Runs `f` as [`guarded`] does (which serves an instance of the face its call names only).
fn guarded3(c: Instance3, function: &'static str, call: Option<Call>, f: impl FnOnce(&mut Instance) -> Status) -> c_int {
    guarded(c, function, call, f)
}

/// `const char* fmi3GetVersion(void)`.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

fn log_before_instance3(env: *mut c_void, log: Option<LogMessage3>, logging_on: bool, message: &str) {
    if let (true, Some(log)) = (logging_on, log) {
        let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the importer's callback with NUL-terminated strings.
        unsafe { log(env, Status::Error as c_int, c"logStatusError".as_ptr(), message.as_ptr()) };
    }
}

/// `fmi3Instance fmi3InstantiateCoSimulation(instanceName, instantiationToken, resourcePath,
/// visible, loggingOn, eventModeUsed, earlyReturnAllowed, requiredIntermediateVariables[],
/// nRequiredIntermediateVariables, instanceEnvironment, logMessage, intermediateUpdate)`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: Str,
    token: Str,
    resource_path: Str,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate: *const Vr,
    _n_required_intermediate: usize,
    env: *mut c_void,
    log_message: Option<LogMessage3>,
    _intermediate_update: *const c_void,
) -> Instance3 {
    let result = catch_unwind(AssertUnwindSafe(|| {
        let fail = |m: &str| {
            log_before_instance3(env, log_message, logging_on, &format!("fmi3InstantiateCoSimulation: {m}"));
            std::ptr::null_mut()
        };
        // SAFETY: fmi3Strings from the importer.
        let (name, token, path) = unsafe { (text(instance_name), text(token), text(resource_path)) };
        let Some(name) = name.filter(|n| !n.trim().is_empty()) else { return fail("instanceName is null or blank") };
        if event_mode_used {
            return fail(
                "eventModeUsed = true: this FMU has no event mode (hasEventMode=\"false\"); instantiate with eventModeUsed = false",
            );
        }
        let Some(token) = token else { return fail("instantiationToken is null") };
        let Some(path) = path.filter(|p| !p.is_empty()) else {
            return fail("resourcePath is null or empty: it must be the native path of the FMU's resources folder");
        };
        if path.starts_with("file:") {
            return fail(&format!(
                "resourcePath '{path}' is a URI: FMI 3.0 passes the native path of the resources folder (ending in '/'), not a file: URI"
            ));
        }
        let folder = std::path::Path::new(&path);
        if !folder.is_absolute() {
            return fail(&format!("resourcePath '{path}' is not an absolute path"));
        }
        let contents = match brace_fmu_package::load_resources(folder) {
            Ok(c) => c,
            Err(e) => return fail(&format!("cannot read the resources at {path}: {e}")),
        };
        if contents.instantiation_token != token {
            return fail(&format!(
                "instantiationToken {token} does not match this FMU's {} (hash of its FMI 3.0 modelDescription.xml and resources/): modelDescription.xml, resources/ and the binary must come from one `brace fmu --fmi-version 3` run of one brace build",
                contents.instantiation_token
            ));
        }
        let cname = CString::new(name).unwrap_or_default();
        match Instance::new(cname, Logger::Fmi3 { env, log_message }, logging_on, contents) {
            Ok(inst) => Box::into_raw(Box::new(inst)) as Instance3,
            Err(e) => fail(&e),
        }
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// `fmi3InstantiateModelExchange`: not provided (Co-Simulation only); returns NULL.
#[no_mangle]
pub extern "C" fn fmi3InstantiateModelExchange(
    _name: Str,
    _token: Str,
    _path: Str,
    _visible: bool,
    logging_on: bool,
    env: *mut c_void,
    log_message: Option<LogMessage3>,
) -> Instance3 {
    log_before_instance3(env, log_message, logging_on, "fmi3InstantiateModelExchange: this FMU supports Co-Simulation only");
    std::ptr::null_mut()
}

/// `fmi3InstantiateScheduledExecution`: not provided (Co-Simulation only); returns NULL.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn fmi3InstantiateScheduledExecution(
    _name: Str,
    _token: Str,
    _path: Str,
    _visible: bool,
    logging_on: bool,
    env: *mut c_void,
    log_message: Option<LogMessage3>,
    _clock_update: *const c_void,
    _lock: *const c_void,
    _unlock: *const c_void,
) -> Instance3 {
    log_before_instance3(env, log_message, logging_on, "fmi3InstantiateScheduledExecution: this FMU supports Co-Simulation only");
    std::ptr::null_mut()
}

/// `void fmi3FreeInstance(instance)`: an instance of the FMI 3.0 face only.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(c: Instance3) {
    // SAFETY: the same instance type and ownership as the 2.0 face.
    if !unsafe { crate::free_instance(c, Api::Fmi3) } {
        let _ = guarded3(c, "fmi3FreeInstance", None, |_| Status::Error);
    }
}

/// `fmi3Status fmi3SetDebugLogging(instance, loggingOn, nCategories, categories[])`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(c: Instance3, logging_on: bool, n: usize, categories: *const Str) -> c_int {
    // SAFETY: the shared body, same arguments.
    unsafe { crate::set_debug_logging("fmi3SetDebugLogging", c, logging_on, n, categories) }
}

/// `fmi3Status fmi3EnterInitializationMode(instance, toleranceDefined, tolerance, startTime,
/// stopTimeDefined, stopTime)`: the experiment (FMI 2.0's fmi2SetupExperiment), then
/// initialization mode.
#[no_mangle]
pub extern "C" fn fmi3EnterInitializationMode(
    c: Instance3,
    _tolerance_defined: bool,
    _tolerance: f64,
    start: f64,
    stop_defined: bool,
    stop: f64,
) -> c_int {
    guarded3(c, "fmi3EnterInitializationMode", Some(Call::EnterInitializationMode), |inst| {
        match inst.setup_experiment(start, stop_defined.then_some(stop)) {
            Status::Ok => inst.enter_initialization(),
            refused => refused,
        }
    })
}

/// `fmi3Status fmi3ExitInitializationMode(instance)`: into step mode.
#[no_mangle]
pub extern "C" fn fmi3ExitInitializationMode(c: Instance3) -> c_int {
    guarded3(c, "fmi3ExitInitializationMode", Some(Call::ExitInitializationMode), |inst| inst.exit_initialization())
}

/// `fmi3Status fmi3Terminate(instance)`.
#[no_mangle]
pub extern "C" fn fmi3Terminate(c: Instance3) -> c_int {
    guarded3(c, "fmi3Terminate", Some(Call::Terminate), |inst| inst.terminate())
}

/// `fmi3Status fmi3Reset(instance)`.
#[no_mangle]
pub extern "C" fn fmi3Reset(c: Instance3) -> c_int {
    guarded3(c, "fmi3Reset", Some(Call::Reset), |inst| inst.reset())
}

// ---------------------------------------------------------------------------------------------
// Values: Float64, Int64 (the enumerations) and Boolean; arrays element by element.

#[allow(clippy::too_many_arguments)]
unsafe fn get3<T: Copy>(
    c: Instance3,
    function: &'static str,
    kind: Kind,
    vr: *const Vr,
    nvr: usize,
    out: *mut T,
    n_values: usize,
    convert: impl Fn(f64) -> T,
) -> c_int {
    guarded3(c, function, Some(Call::GetValues), |inst| {
        status_of((|| {
            // SAFETY: the importer's arrays of nvr and nValues entries (checked non-null).
            let vrs = unsafe { slice(inst, function, "valueReferences", vr, nvr) }?;
            let out = unsafe { slice_mut(inst, function, "values", out, n_values) }?;
            Ok(inst.get3(function, kind, vrs, n_values, |i, x| out[i] = convert(x)))
        })())
    })
}

#[allow(clippy::too_many_arguments)]
unsafe fn set3<T: Copy>(
    c: Instance3,
    function: &'static str,
    kind: Kind,
    vr: *const Vr,
    nvr: usize,
    values: *const T,
    n_values: usize,
    convert: impl Fn(T) -> f64,
) -> c_int {
    guarded3(c, function, Some(Call::SetValues), |inst| {
        status_of((|| {
            // SAFETY: the importer's arrays of nvr and nValues entries (checked non-null).
            let vrs = unsafe { slice(inst, function, "valueReferences", vr, nvr) }?;
            let values = unsafe { slice(inst, function, "values", values, n_values) }?;
            Ok(inst.set3(function, kind, vrs, n_values, |i| convert(values[i])))
        })())
    })
}

/// `fmi3Status fmi3GetFloat64(instance, valueReferences[], nValueReferences, values[], nValues)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(c: Instance3, vr: *const Vr, nvr: usize, values: *mut f64, n: usize) -> c_int {
    unsafe { get3(c, "fmi3GetFloat64", Kind::Real, vr, nvr, values, n, |x| x) }
}

/// `fmi3Status fmi3SetFloat64(instance, valueReferences[], nValueReferences, values[], nValues)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(c: Instance3, vr: *const Vr, nvr: usize, values: *const f64, n: usize) -> c_int {
    unsafe { set3(c, "fmi3SetFloat64", Kind::Real, vr, nvr, values, n, |x| x) }
}

/// `fmi3Status fmi3GetInt64(...)`: the enumerations, items numbered from 1.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt64(c: Instance3, vr: *const Vr, nvr: usize, values: *mut i64, n: usize) -> c_int {
    unsafe { get3(c, "fmi3GetInt64", Kind::Integer, vr, nvr, values, n, |x| x as i64) }
}

/// `fmi3Status fmi3SetInt64(...)`: the enumerations, items numbered from 1.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt64(c: Instance3, vr: *const Vr, nvr: usize, values: *const i64, n: usize) -> c_int {
    // An i64 beyond 2^53 is no item; as f64 it stays far outside every enumeration's range.
    unsafe { set3(c, "fmi3SetInt64", Kind::Integer, vr, nvr, values, n, |x| x as f64) }
}

/// `fmi3Status fmi3GetBoolean(...)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetBoolean(c: Instance3, vr: *const Vr, nvr: usize, values: *mut bool, n: usize) -> c_int {
    unsafe { get3(c, "fmi3GetBoolean", Kind::Boolean, vr, nvr, values, n, |x| x != 0.0) }
}

/// `fmi3Status fmi3SetBoolean(...)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBoolean(c: Instance3, vr: *const Vr, nvr: usize, values: *const bool, n: usize) -> c_int {
    // SAFETY (of the read): a C bool is one byte, 0 or 1; read as u8 so any other byte is no UB.
    unsafe { set3(c, "fmi3SetBoolean", Kind::Boolean, vr, nvr, values as *const u8, n, |x| if x != 0 { 1.0 } else { 0.0 }) }
}

/// Get and set of a type this FMU has no variable of: refused naming the call.
macro_rules! no_variables_of_type {
    ($($get:ident, $set:ident, $t:ty, $what:literal;)*) => {$(
        #[doc = concat!("`", stringify!($get), "`: this FMU has no ", $what, " variable.")]
        #[no_mangle]
        pub extern "C" fn $get(c: Instance3, _vr: *const Vr, _nvr: usize, _values: *mut $t, _n: usize) -> c_int {
            guarded3(c, stringify!($get), Some(Call::GetValues), |inst| {
                inst.fail(Status::Error, concat!(stringify!($get), ": this FMU has no ", $what, " variable (its variables are Float64, Int64 enumerations and Boolean)"))
            })
        }
        #[doc = concat!("`", stringify!($set), "`: this FMU has no ", $what, " variable.")]
        #[no_mangle]
        pub extern "C" fn $set(c: Instance3, _vr: *const Vr, _nvr: usize, _values: *const $t, _n: usize) -> c_int {
            guarded3(c, stringify!($set), Some(Call::SetValues), |inst| {
                inst.fail(Status::Error, concat!(stringify!($set), ": this FMU has no ", $what, " variable (its variables are Float64, Int64 enumerations and Boolean)"))
            })
        }
    )*};
}

no_variables_of_type! {
    fmi3GetFloat32, fmi3SetFloat32, f32, "Float32";
    fmi3GetInt8, fmi3SetInt8, i8, "Int8";
    fmi3GetUInt8, fmi3SetUInt8, u8, "UInt8";
    fmi3GetInt16, fmi3SetInt16, i16, "Int16";
    fmi3GetUInt16, fmi3SetUInt16, u16, "UInt16";
    fmi3GetInt32, fmi3SetInt32, i32, "Int32";
    fmi3GetUInt32, fmi3SetUInt32, u32, "UInt32";
    fmi3GetUInt64, fmi3SetUInt64, u64, "UInt64";
    fmi3GetString, fmi3SetString, Str, "String";
}

/// `fmi3GetBinary`: this FMU has no Binary variable.
#[no_mangle]
pub extern "C" fn fmi3GetBinary(
    c: Instance3,
    _vr: *const Vr,
    _nvr: usize,
    _sizes: *mut usize,
    _values: *mut *const u8,
    _n: usize,
) -> c_int {
    guarded3(c, "fmi3GetBinary", Some(Call::GetValues), |inst| inst.fail(Status::Error, "fmi3GetBinary: this FMU has no Binary variable"))
}

/// `fmi3SetBinary`: this FMU has no Binary variable.
#[no_mangle]
pub extern "C" fn fmi3SetBinary(
    c: Instance3,
    _vr: *const Vr,
    _nvr: usize,
    _sizes: *const usize,
    _values: *const *const u8,
    _n: usize,
) -> c_int {
    guarded3(c, "fmi3SetBinary", Some(Call::SetValues), |inst| inst.fail(Status::Error, "fmi3SetBinary: this FMU has no Binary variable"))
}

// ---------------------------------------------------------------------------------------------
// Stepping.

/// `fmi3Status fmi3DoStep(instance, currentCommunicationPoint, communicationStepSize,
/// noSetFMUStatePriorToCurrentPoint, *eventHandlingNeeded, *terminateSimulation, *earlyReturn,
/// *lastSuccessfulTime)`: the whole step, never an early return, never an event.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    c: Instance3,
    t: f64,
    h: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> c_int {
    guarded3(c, "fmi3DoStep", Some(Call::DoStep), |inst| {
        if event_handling_needed.is_null() || terminate_simulation.is_null() || early_return.is_null() || last_successful_time.is_null() {
            return inst.fail(
                Status::Error,
                "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn and lastSuccessfulTime must be non-null pointers; the instance is unchanged",
            );
        }
        let status = inst.do_step(t, h);
        // SAFETY: the importer's out-variables (checked non-null).
        unsafe {
            *event_handling_needed = false;
            *terminate_simulation = false;
            *early_return = false;
            *last_successful_time = inst.last_successful_time();
        }
        status
    })
}

// ---------------------------------------------------------------------------------------------
// FMU state: the shared entry points (the same saved states, registered with the instance).

/// `fmi3Status fmi3GetFMUState(instance, fmi3FMUState* FMUState)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(c: Instance3, state: *mut FmuState3) -> c_int {
    // SAFETY: the shared entry point, same arguments.
    unsafe { fmustate::get_state("fmi3GetFMUState", c, state) }
}

/// `fmi3Status fmi3SetFMUState(instance, FMUState)`.
#[no_mangle]
pub extern "C" fn fmi3SetFMUState(c: Instance3, state: FmuState3) -> c_int {
    fmustate::set_state("fmi3SetFMUState", c, state)
}

/// `fmi3Status fmi3FreeFMUState(instance, fmi3FMUState* FMUState)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(c: Instance3, state: *mut FmuState3) -> c_int {
    // SAFETY: the shared entry point, same arguments.
    unsafe { fmustate::free_state("fmi3FreeFMUState", c, state) }
}

/// `fmi3Status fmi3SerializedFMUStateSize(instance, FMUState, size_t* size)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(c: Instance3, state: FmuState3, size: *mut usize) -> c_int {
    // SAFETY: the shared entry point, same arguments.
    unsafe { fmustate::serialized_size("fmi3SerializedFMUStateSize", c, state, size) }
}

/// `fmi3Status fmi3SerializeFMUState(instance, FMUState, fmi3Byte serializedState[], size)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(c: Instance3, state: FmuState3, out: *mut u8, size: usize) -> c_int {
    // SAFETY: the shared entry point; fmi3Byte and fmi2Byte are both one byte.
    unsafe { fmustate::serialize("fmi3SerializeFMUState", c, state, out as *mut crate::ffi::Byte, size) }
}

/// `fmi3Status fmi3DeserializeFMUState(instance, const fmi3Byte serializedState[], size, fmi3FMUState* FMUState)`.
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(c: Instance3, bytes: *const u8, size: usize, state: *mut FmuState3) -> c_int {
    // SAFETY: the shared entry point; fmi3Byte and fmi2Byte are both one byte.
    unsafe { fmustate::deserialize("fmi3DeserializeFMUState", c, bytes as *const crate::ffi::Byte, size, state) }
}

// ---------------------------------------------------------------------------------------------
// Not provided: each refused with fmi3Error and a reason, with the standard's parameters.

macro_rules! not_provided {
    ($($name:ident ( $($arg:ident : $t:ty),* ) $why:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not provided; ", $why, ".")]
        #[no_mangle]
        #[allow(clippy::too_many_arguments)]
        pub extern "C" fn $name(c: Instance3 $(, $arg: $t)*) -> c_int {
            $(let _ = $arg;)*
            guarded3(c, stringify!($name), None, |inst| inst.fail(Status::Error, concat!(stringify!($name), ": not provided by this FMU: ", $why)))
        }
    )*};
}

not_provided! {
    fmi3EnterEventMode() "it has no event mode (hasEventMode=\"false\")";
    fmi3EnterStepMode() "it has no event mode, so it is always in step mode after initialization";
    fmi3EnterConfigurationMode() "it has no structural parameters";
    fmi3ExitConfigurationMode() "it has no structural parameters";
    fmi3GetNumberOfVariableDependencies(_vr: Vr, _n: *mut usize) "dependencies are in modelDescription.xml's ModelStructure";
    fmi3GetVariableDependencies(_dependent: Vr, _element: *mut usize, _independents: *mut Vr, _elements: *mut usize, _kinds: *mut c_int, _n: usize) "dependencies are in modelDescription.xml's ModelStructure";
    fmi3GetDirectionalDerivative(_unknowns: *const Vr, _nu: usize, _knowns: *const Vr, _nk: usize, _seed: *const f64, _ns: usize, _sensitivity: *mut f64, _nsens: usize) "providesDirectionalDerivatives=\"false\"";
    fmi3GetAdjointDerivative(_unknowns: *const Vr, _nu: usize, _knowns: *const Vr, _nk: usize, _seed: *const f64, _ns: usize, _sensitivity: *mut f64, _nsens: usize) "providesAdjointDerivatives=\"false\"";
    fmi3GetClock(_vr: *const Vr, _nvr: usize, _values: *mut bool) "it has no clocks";
    fmi3SetClock(_vr: *const Vr, _nvr: usize, _values: *const bool) "it has no clocks";
    fmi3GetIntervalDecimal(_vr: *const Vr, _nvr: usize, _intervals: *mut f64, _qualifiers: *mut c_int) "it has no clocks";
    fmi3GetIntervalFraction(_vr: *const Vr, _nvr: usize, _counters: *mut u64, _resolutions: *mut u64, _qualifiers: *mut c_int) "it has no clocks";
    fmi3GetShiftDecimal(_vr: *const Vr, _nvr: usize, _shifts: *mut f64) "it has no clocks";
    fmi3GetShiftFraction(_vr: *const Vr, _nvr: usize, _counters: *mut u64, _resolutions: *mut u64) "it has no clocks";
    fmi3SetIntervalDecimal(_vr: *const Vr, _nvr: usize, _intervals: *const f64) "it has no clocks";
    fmi3SetIntervalFraction(_vr: *const Vr, _nvr: usize, _counters: *const u64, _resolutions: *const u64) "it has no clocks";
    fmi3SetShiftDecimal(_vr: *const Vr, _nvr: usize, _shifts: *const f64) "it has no clocks";
    fmi3SetShiftFraction(_vr: *const Vr, _nvr: usize, _counters: *const u64, _resolutions: *const u64) "it has no clocks";
    fmi3EvaluateDiscreteStates() "providesEvaluateDiscreteStates=\"false\"";
    fmi3UpdateDiscreteStates(_update: *mut bool, _terminate: *mut bool, _nominals: *mut bool, _values: *mut bool, _defined: *mut bool, _next: *mut f64) "it has no event mode";
    fmi3EnterContinuousTimeMode() "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3CompletedIntegratorStep(_no_set: bool, _enter_event: *mut bool, _terminate: *mut bool) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3SetTime(_time: f64) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3SetContinuousStates(_x: *const f64, _n: usize) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3GetContinuousStateDerivatives(_dx: *mut f64, _n: usize) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3GetEventIndicators(_z: *mut f64, _n: usize) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3GetContinuousStates(_x: *mut f64, _n: usize) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3GetNominalsOfContinuousStates(_x: *mut f64, _n: usize) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3GetNumberOfEventIndicators(_n: *mut usize) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3GetNumberOfContinuousStates(_n: *mut usize) "it is a Co-Simulation FMU (no Model Exchange)";
    fmi3GetOutputDerivatives(_vr: *const Vr, _nvr: usize, _orders: *const i32, _values: *mut f64, _n: usize) "maxOutputDerivativeOrder=\"0\"";
    fmi3ActivateModelPartition(_clock: Vr, _time: f64) "it is no Scheduled Execution FMU";
}
