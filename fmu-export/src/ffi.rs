//! The FMI 2.0 C types, written from the standard's definitions (fmi2TypesPlatform.h and
//! fmi2FunctionTypes.h of FMI 2.0, "default" platform): plain C scalars, pointers and one struct
//! of callbacks.

use std::os::raw::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: the instance pointer returned by `fmi2Instantiate`.
pub type Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the importer's pointer handed back to its callbacks.
pub type ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`.
pub type FmuState = *mut c_void;
/// `fmi2ValueReference` (unsigned int).
pub type ValueReference = c_uint;
/// `fmi2Real` (double).
pub type Real = f64;
/// `fmi2Integer` (int).
pub type Integer = c_int;
/// `fmi2Boolean` (int; 0 false, 1 true).
pub type Boolean = c_int;
/// `fmi2String` (const char*).
pub type FmiString = *const c_char;
/// `fmi2Byte` (char).
pub type Byte = c_char;

/// `fmi2True`.
pub const TRUE: Boolean = 1;
/// `fmi2False`.
pub const FALSE: Boolean = 0;

/// `fmi2Status` (an enum: int-sized).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    /// `fmi2OK`.
    Ok = 0,
    /// `fmi2Warning`.
    Warning = 1,
    /// `fmi2Discard`.
    Discard = 2,
    /// `fmi2Error`.
    Error = 3,
    /// `fmi2Fatal`.
    Fatal = 4,
    /// `fmi2Pending`.
    Pending = 5,
}

impl Status {
    /// The status name as the standard spells it.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "fmi2OK",
            Status::Warning => "fmi2Warning",
            Status::Discard => "fmi2Discard",
            Status::Error => "fmi2Error",
            Status::Fatal => "fmi2Fatal",
            Status::Pending => "fmi2Pending",
        }
    }
}

/// `fmi2Type`: `fmi2ModelExchange` = 0, `fmi2CoSimulation` = 1.
pub type FmuType = c_int;
/// `fmi2CoSimulation`.
pub const CO_SIMULATION: FmuType = 1;

/// `fmi2StatusKind`: `fmi2DoStepStatus` = 0, `fmi2PendingStatus` = 1,
/// `fmi2LastSuccessfulTime` = 2, `fmi2Terminated` = 3.
pub type StatusKind = c_int;
/// `fmi2DoStepStatus`.
pub const DO_STEP_STATUS: StatusKind = 0;
/// `fmi2PendingStatus`.
pub const PENDING_STATUS: StatusKind = 1;
/// `fmi2LastSuccessfulTime`.
pub const LAST_SUCCESSFUL_TIME: StatusKind = 2;
/// `fmi2Terminated`.
pub const TERMINATED: StatusKind = 3;

/// `fmi2CallbackLogger`: `void (*)(env, instanceName, status, category, message, ...)`, C-variadic;
/// `message` is a printf format.
pub type Logger = unsafe extern "C" fn(ComponentEnvironment, FmiString, c_int, FmiString, FmiString, ...);
/// `fmi2CallbackAllocateMemory`: `void* (*)(size_t nobj, size_t size)`.
pub type AllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
/// `fmi2CallbackFreeMemory`: `void (*)(void* obj)`.
pub type FreeMemory = unsafe extern "C" fn(*mut c_void);
/// `fmi2StepFinished`: `void (*)(env, fmi2Status)`.
pub type StepFinished = unsafe extern "C" fn(ComponentEnvironment, c_int);

/// `fmi2CallbackFunctions`, in the standard's field order.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct CallbackFunctions {
    /// Logger (may be null: then nothing is logged).
    pub logger: Option<Logger>,
    /// Not used (`canNotUseMemoryManagementFunctions="true"`).
    pub allocate_memory: Option<AllocateMemory>,
    /// Not used.
    pub free_memory: Option<FreeMemory>,
    /// Not used (no asynchronous steps).
    pub step_finished: Option<StepFinished>,
    /// Handed back to the logger.
    pub component_environment: ComponentEnvironment,
}
