//! A minimal FMI 2.0 importer for the tests: loads the built `libbrace_fmu.so` through the C ABI
//! (libloading), never through the Rust API, and wraps one instance.
#![allow(dead_code)]

use brace_control::controllers::Method;
use brace_fmu_package::{stage, write_unpacked, FmuContents};
use libloading::Library;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub type Component = *mut c_void;
type VrPtr = *const u32;

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Callbacks {
    pub logger: *const c_void,
    pub allocate: *const c_void,
    pub free: *const c_void,
    pub step_finished: *const c_void,
    pub env: *mut c_void,
}

pub const OK: c_int = 0;
pub const WARNING: c_int = 1;
pub const DISCARD: c_int = 2;
pub const ERROR: c_int = 3;

/// The built cdylib: beside the test binary (target/<profile>/deps/, which `cargo test` always
/// rebuilds; the copy in target/<profile>/ is refreshed only by `cargo build`).
pub fn library_path() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let path = deps.join("libbrace_fmu.so");
    assert!(path.is_file(), "{} missing: cargo builds it with the tests of brace-fmu-export", path.display());
    path
}

pub fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR")))
}

/// An unpacked FMU (without binaries/) in a temporary folder.
pub struct Unpacked {
    pub dir: brace_testkit::TempDir,
    pub contents: FmuContents,
}

impl Unpacked {
    pub fn new(scenario: &str, method: Method) -> Unpacked {
        let contents = stage(&scenario_path(scenario), method).unwrap();
        let dir = brace_testkit::TempDir::new("fmu-unpacked");
        write_unpacked(&contents, dir.path()).unwrap();
        Unpacked { dir, contents }
    }
    pub fn resource_uri(&self) -> String {
        file_uri(&self.dir.path().join("resources"))
    }
    pub fn vr(&self, name: &str) -> u32 {
        let rt = brace_control::runtime::Runtime::new(
            &self.contents.scenario.controller_setup(),
            brace_control::runtime::RuntimeOptions::new(Method::Proposed),
        )
        .unwrap();
        rt.variables().get(name).unwrap_or_else(|| panic!("no variable {name}")).value_reference
    }
}

/// `file://` URI with %-escapes for everything but unreserved characters and `/`.
pub fn file_uri(path: &Path) -> String {
    let mut s = String::from("file://");
    for b in path.to_str().unwrap().bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

macro_rules! functions {
    ($($field:ident : $sym:literal : $ty:ty),* $(,)?) => {
        pub struct Fmi {
            _lib: Library,
            $(pub $field: $ty,)*
        }
        impl Fmi {
            pub fn load() -> Fmi {
                // SAFETY: our own library; every symbol has the type the FMI 2.0 standard gives it.
                unsafe {
                    let lib = Library::new(library_path()).unwrap();
                    $(let $field: $ty = *lib.get::<$ty>(concat!($sym, "\0").as_bytes()).unwrap_or_else(|e| panic!("{}: {e}", $sym));)*
                    Fmi { _lib: lib, $($field,)* }
                }
            }
        }
    };
}

functions! {
    get_version: "fmi2GetVersion": unsafe extern "C" fn() -> *const c_char,
    get_types_platform: "fmi2GetTypesPlatform": unsafe extern "C" fn() -> *const c_char,
    instantiate: "fmi2Instantiate": unsafe extern "C" fn(*const c_char, c_int, *const c_char, *const c_char, *const Callbacks, c_int, c_int) -> Component,
    free_instance: "fmi2FreeInstance": unsafe extern "C" fn(Component),
    set_debug_logging: "fmi2SetDebugLogging": unsafe extern "C" fn(Component, c_int, usize, *const *const c_char) -> c_int,
    setup_experiment: "fmi2SetupExperiment": unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> c_int,
    enter_init: "fmi2EnterInitializationMode": unsafe extern "C" fn(Component) -> c_int,
    exit_init: "fmi2ExitInitializationMode": unsafe extern "C" fn(Component) -> c_int,
    terminate: "fmi2Terminate": unsafe extern "C" fn(Component) -> c_int,
    reset: "fmi2Reset": unsafe extern "C" fn(Component) -> c_int,
    get_real: "fmi2GetReal": unsafe extern "C" fn(Component, VrPtr, usize, *mut f64) -> c_int,
    get_integer: "fmi2GetInteger": unsafe extern "C" fn(Component, VrPtr, usize, *mut c_int) -> c_int,
    get_boolean: "fmi2GetBoolean": unsafe extern "C" fn(Component, VrPtr, usize, *mut c_int) -> c_int,
    get_string: "fmi2GetString": unsafe extern "C" fn(Component, VrPtr, usize, *mut *const c_char) -> c_int,
    set_real: "fmi2SetReal": unsafe extern "C" fn(Component, VrPtr, usize, *const f64) -> c_int,
    set_integer: "fmi2SetInteger": unsafe extern "C" fn(Component, VrPtr, usize, *const c_int) -> c_int,
    set_boolean: "fmi2SetBoolean": unsafe extern "C" fn(Component, VrPtr, usize, *const c_int) -> c_int,
    set_string: "fmi2SetString": unsafe extern "C" fn(Component, VrPtr, usize, *const *const c_char) -> c_int,
    get_fmu_state: "fmi2GetFMUstate": unsafe extern "C" fn(Component, *mut *mut c_void) -> c_int,
    set_fmu_state: "fmi2SetFMUstate": unsafe extern "C" fn(Component, *mut c_void) -> c_int,
    free_fmu_state: "fmi2FreeFMUstate": unsafe extern "C" fn(Component, *mut *mut c_void) -> c_int,
    serialized_size: "fmi2SerializedFMUstateSize": unsafe extern "C" fn(Component, *mut c_void, *mut usize) -> c_int,
    serialize: "fmi2SerializeFMUstate": unsafe extern "C" fn(Component, *mut c_void, *mut c_char, usize) -> c_int,
    deserialize: "fmi2DeSerializeFMUstate": unsafe extern "C" fn(Component, *const c_char, usize, *mut *mut c_void) -> c_int,
    get_directional_derivative: "fmi2GetDirectionalDerivative": unsafe extern "C" fn(Component, VrPtr, usize, VrPtr, usize, *const f64, *mut f64) -> c_int,
    set_real_input_derivatives: "fmi2SetRealInputDerivatives": unsafe extern "C" fn(Component, VrPtr, usize, *const c_int, *const f64) -> c_int,
    get_real_output_derivatives: "fmi2GetRealOutputDerivatives": unsafe extern "C" fn(Component, VrPtr, usize, *const c_int, *mut f64) -> c_int,
    do_step: "fmi2DoStep": unsafe extern "C" fn(Component, f64, f64, c_int) -> c_int,
    cancel_step: "fmi2CancelStep": unsafe extern "C" fn(Component) -> c_int,
    get_status: "fmi2GetStatus": unsafe extern "C" fn(Component, c_int, *mut c_int) -> c_int,
    get_real_status: "fmi2GetRealStatus": unsafe extern "C" fn(Component, c_int, *mut f64) -> c_int,
    get_integer_status: "fmi2GetIntegerStatus": unsafe extern "C" fn(Component, c_int, *mut c_int) -> c_int,
    get_boolean_status: "fmi2GetBooleanStatus": unsafe extern "C" fn(Component, c_int, *mut c_int) -> c_int,
    get_string_status: "fmi2GetStringStatus": unsafe extern "C" fn(Component, c_int, *mut *const c_char) -> c_int,
}

/// The messages one instance logged: (status, category, message as passed, a printf format).
pub type Log = Mutex<Vec<(c_int, String, String)>>;

// A non-variadic function with the logger's fixed parameters; called through the variadic
// pointer type with no extra arguments, as C importers (and Python's ctypes) do.
unsafe extern "C" fn logger(env: *mut c_void, _name: *const c_char, status: c_int, category: *const c_char, message: *const c_char) {
    // SAFETY: env is the Log the test passed; strings are NUL-terminated.
    unsafe {
        let log = &*(env as *const Log);
        let category = CStr::from_ptr(category).to_string_lossy().into_owned();
        let message = CStr::from_ptr(message).to_string_lossy().into_owned();
        log.lock().unwrap().push((status, category, message));
    }
}

pub struct Instance<'a> {
    pub fmi: &'a Fmi,
    pub c: Component,
    pub log: Box<Log>,
    _callbacks: Box<Callbacks>,
}

pub fn callbacks(log: &Log) -> Box<Callbacks> {
    Box::new(Callbacks {
        logger: logger as *const c_void,
        allocate: std::ptr::null(),
        free: std::ptr::null(),
        step_finished: std::ptr::null(),
        env: log as *const Log as *mut c_void,
    })
}

/// Instantiates; `None` (with the log) when fmi2Instantiate returned NULL.
pub fn instantiate<'a>(
    fmi: &'a Fmi,
    name: &str,
    guid: &str,
    resources: &str,
    fmu_type: c_int,
) -> Result<Instance<'a>, Vec<(c_int, String, String)>> {
    let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let (name, guid, resources) = (CString::new(name).unwrap(), CString::new(guid).unwrap(), CString::new(resources).unwrap());
    // SAFETY: valid C strings and callbacks that outlive the instance.
    let c = unsafe { (fmi.instantiate)(name.as_ptr(), fmu_type, guid.as_ptr(), resources.as_ptr(), &*cb, 0, 1) };
    if c.is_null() {
        return Err(log.lock().unwrap().clone());
    }
    Ok(Instance { fmi, c, log, _callbacks: cb })
}

impl<'a> Instance<'a> {
    pub fn new(fmi: &'a Fmi, fmu: &Unpacked, name: &str) -> Instance<'a> {
        instantiate(fmi, name, &fmu.contents.guid, &fmu.resource_uri(), 1).unwrap_or_else(|log| panic!("instantiate failed: {log:?}"))
    }
    /// setupExperiment(start, no stop), enter and exit initialisation.
    pub fn initialise(&self, start: f64) {
        unsafe {
            assert_eq!((self.fmi.setup_experiment)(self.c, 0, 0.0, start, 0, 0.0), OK);
            assert_eq!((self.fmi.enter_init)(self.c), OK);
            assert_eq!((self.fmi.exit_init)(self.c), OK);
        }
    }
    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> c_int {
        assert_eq!(vrs.len(), values.len());
        unsafe { (self.fmi.set_real)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }
    pub fn get_real(&self, vrs: &[u32]) -> (c_int, Vec<f64>) {
        let mut out = vec![f64::NAN; vrs.len()];
        let s = unsafe { (self.fmi.get_real)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn set_integer(&self, vrs: &[u32], values: &[c_int]) -> c_int {
        unsafe { (self.fmi.set_integer)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }
    pub fn get_integer(&self, vrs: &[u32]) -> (c_int, Vec<c_int>) {
        let mut out = vec![-1; vrs.len()];
        let s = unsafe { (self.fmi.get_integer)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn set_boolean(&self, vrs: &[u32], values: &[c_int]) -> c_int {
        unsafe { (self.fmi.set_boolean)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }
    pub fn do_step(&self, t: f64, h: f64) -> c_int {
        unsafe { (self.fmi.do_step)(self.c, t, h, 0) }
    }
    pub fn get_state(&self) -> *mut c_void {
        let mut s = std::ptr::null_mut();
        assert_eq!(unsafe { (self.fmi.get_fmu_state)(self.c, &mut s) }, OK);
        s
    }
    pub fn set_state(&self, s: *mut c_void) -> c_int {
        unsafe { (self.fmi.set_fmu_state)(self.c, s) }
    }
    pub fn serialize(&self, s: *mut c_void) -> Vec<u8> {
        let mut size = 0usize;
        assert_eq!(unsafe { (self.fmi.serialized_size)(self.c, s, &mut size) }, OK);
        let mut buf = vec![0u8; size];
        assert_eq!(unsafe { (self.fmi.serialize)(self.c, s, buf.as_mut_ptr() as *mut c_char, size) }, OK);
        buf
    }
    pub fn deserialize(&self, bytes: &[u8]) -> (c_int, *mut c_void) {
        let mut s = std::ptr::null_mut();
        let status = unsafe { (self.fmi.deserialize)(self.c, bytes.as_ptr() as *const c_char, bytes.len(), &mut s) };
        (status, s)
    }
    pub fn free_state(&self, mut s: *mut c_void) -> c_int {
        unsafe { (self.fmi.free_fmu_state)(self.c, &mut s) }
    }
    /// Messages logged since the last call.
    pub fn take_log(&self) -> Vec<(c_int, String, String)> {
        std::mem::take(&mut *self.log.lock().unwrap())
    }
    /// The last message logged with this status, as printed (printf `%%` -> `%`).
    pub fn last_message(&self, status: c_int) -> String {
        self.log.lock().unwrap().iter().rev().find(|(s, _, _)| *s == status).map(|(_, _, m)| m.replace("%%", "%")).unwrap_or_default()
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        unsafe { (self.fmi.free_instance)(self.c) };
    }
}
