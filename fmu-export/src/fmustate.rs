//! The FMU-state functions of FMI 2.0 (`canGetAndSetFMUstate`, `canSerializeFMUstate`): a saved
//! state is a boxed [`SavedState`] registered with its instance, so a pointer the importer made
//! up, freed or took from another instance is refused.

use crate::ffi::Status;
use crate::ffi::{self, Component, FmuState};
use crate::guarded;
use crate::instance;
use crate::instance::{Call, Instance, SavedState};
use std::os::raw::c_int;

fn registered(inst: &Instance, state: FmuState) -> bool {
    !state.is_null() && inst.states.contains(&(state as usize))
}

/// `fmi2Status fmi2GetFMUstate(c, fmi2FMUstate* FMUstate)`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, state: *mut FmuState) -> c_int {
    // SAFETY: the same arguments.
    unsafe { get_state("fmi2GetFMUstate", c, state) }
}

/// The body of `fmi2GetFMUstate`, under the name of the face that calls it.
pub(crate) unsafe fn get_state(function: &'static str, c: Component, state: *mut FmuState) -> c_int {
    guarded(c, function, Some(Call::FmuState), |inst| {
        if state.is_null() {
            return inst.fail(Status::Error, "fmi2GetFMUstate: FMUstate is a null pointer");
        }
        let saved = inst.save();
        // SAFETY: state points at the importer's fmi2FMUstate variable (non-null).
        let existing = unsafe { *state };
        if registered(inst, existing) {
            // SAFETY: a state this instance made and still owns.
            unsafe { *(existing as *mut SavedState) = saved };
        } else {
            let ptr = Box::into_raw(Box::new(saved));
            inst.states.push(ptr as usize);
            // SAFETY: as above.
            unsafe { *state = ptr as FmuState };
        }
        Status::Ok
    })
}

/// `fmi2Status fmi2SetFMUstate(c, fmi2FMUstate FMUstate)`.
#[no_mangle]
pub extern "C" fn fmi2SetFMUstate(c: Component, state: FmuState) -> c_int {
    set_state("fmi2SetFMUstate", c, state)
}

/// The body of `fmi2SetFMUstate`, under the name of the face that calls it.
pub(crate) fn set_state(function: &'static str, c: Component, state: FmuState) -> c_int {
    guarded(c, function, Some(Call::FmuState), |inst| {
        if !registered(inst, state) {
            return inst.fail(Status::Error, "fmi2SetFMUstate: FMUstate is null or not a state of this instance (made by fmi2GetFMUstate or fmi2DeSerializeFMUstate, not yet freed)");
        }
        // SAFETY: a state this instance made and still owns.
        let saved = unsafe { (*(state as *const SavedState)).clone() };
        inst.restore(&saved)
    })
}

/// `fmi2Status fmi2FreeFMUstate(c, fmi2FMUstate* FMUstate)`.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, state: *mut FmuState) -> c_int {
    // SAFETY: the same arguments.
    unsafe { free_state("fmi2FreeFMUstate", c, state) }
}

/// The body of `fmi2FreeFMUstate`, under the name of the face that calls it.
pub(crate) unsafe fn free_state(function: &'static str, c: Component, state: *mut FmuState) -> c_int {
    guarded(c, function, Some(Call::FmuState), |inst| {
        if state.is_null() {
            return Status::Ok;
        }
        // SAFETY: the importer's fmi2FMUstate variable.
        let s = unsafe { *state };
        if s.is_null() {
            return Status::Ok;
        }
        if !registered(inst, s) {
            return inst.fail(Status::Error, "fmi2FreeFMUstate: not a state of this instance (already freed?)");
        }
        inst.states.retain(|&p| p != s as usize);
        // SAFETY: made by Box::into_raw here, removed from the registry above.
        drop(unsafe { Box::from_raw(s as *mut SavedState) });
        unsafe { *state = std::ptr::null_mut() };
        Status::Ok
    })
}

/// `fmi2Status fmi2SerializedFMUstateSize(c, FMUstate, size_t* size)`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: Component, state: FmuState, size: *mut usize) -> c_int {
    // SAFETY: the same arguments.
    unsafe { serialized_size("fmi2SerializedFMUstateSize", c, state, size) }
}

/// The body of `fmi2SerializedFMUstateSize`, under the name of the face that calls it.
pub(crate) unsafe fn serialized_size(function: &'static str, c: Component, state: FmuState, size: *mut usize) -> c_int {
    guarded(c, function, Some(Call::FmuState), |inst| {
        if !registered(inst, state) || size.is_null() {
            return inst
                .fail(Status::Error, "fmi2SerializedFMUstateSize: FMUstate is not a state of this instance, or size is a null pointer");
        }
        // SAFETY: a state this instance owns; size non-null.
        unsafe { *size = (*(state as *const SavedState)).to_bytes().len() };
        Status::Ok
    })
}

/// `fmi2Status fmi2SerializeFMUstate(c, FMUstate, fmi2Byte serializedState[], size_t size)`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(c: Component, state: FmuState, out: *mut ffi::Byte, size: usize) -> c_int {
    // SAFETY: the same arguments.
    unsafe { serialize("fmi2SerializeFMUstate", c, state, out, size) }
}

/// The body of `fmi2SerializeFMUstate`, under the name of the face that calls it.
pub(crate) unsafe fn serialize(function: &'static str, c: Component, state: FmuState, out: *mut ffi::Byte, size: usize) -> c_int {
    guarded(c, function, Some(Call::FmuState), |inst| {
        if !registered(inst, state) {
            return inst.fail(Status::Error, "fmi2SerializeFMUstate: FMUstate is not a state of this instance");
        }
        // SAFETY: a state this instance owns.
        let bytes = unsafe { (*(state as *const SavedState)).to_bytes() };
        if size < bytes.len() {
            return inst.fail(
                Status::Error,
                &format!("fmi2SerializeFMUstate: size = {size}, the state needs {} bytes (fmi2SerializedFMUstateSize)", bytes.len()),
            );
        }
        if out.is_null() {
            return inst.fail(Status::Error, "fmi2SerializeFMUstate: serializedState is a null pointer");
        }
        // SAFETY: the importer's buffer of at least `size` >= bytes.len() bytes.
        unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), out as *mut u8, bytes.len()) };
        Status::Ok
    })
}

/// `fmi2Status fmi2DeSerializeFMUstate(c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate* FMUstate)`.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(c: Component, bytes: *const ffi::Byte, size: usize, state: *mut FmuState) -> c_int {
    // SAFETY: the same arguments.
    unsafe { deserialize("fmi2DeSerializeFMUstate", c, bytes, size, state) }
}

/// The body of `fmi2DeSerializeFMUstate`, under the name of the face that calls it.
pub(crate) unsafe fn deserialize(
    function: &'static str,
    c: Component,
    bytes: *const ffi::Byte,
    size: usize,
    state: *mut FmuState,
) -> c_int {
    guarded(c, function, Some(Call::FmuState), |inst| {
        if state.is_null() || (bytes.is_null() && size > 0) {
            return inst.fail(Status::Error, "fmi2DeSerializeFMUstate: serializedState or FMUstate is a null pointer");
        }
        if size > instance::MAX_STATE_BYTES {
            return inst.fail(Status::Error, &format!("fmi2DeSerializeFMUstate: {size} bytes, at most {}", instance::MAX_STATE_BYTES));
        }
        // SAFETY: `size` readable bytes at `bytes`.
        let data = if size == 0 { &[][..] } else { unsafe { std::slice::from_raw_parts(bytes as *const u8, size) } };
        let saved = match SavedState::from_bytes(data, inst.guid()) {
            Ok(s) => s,
            Err(e) => return inst.fail(Status::Error, &format!("fmi2DeSerializeFMUstate: {e}")),
        };
        // Check it restores before handing it out.
        if let Err(e) = inst.restored(&saved) {
            return inst.fail(Status::Error, &format!("fmi2DeSerializeFMUstate: {e}"));
        }
        let ptr = Box::into_raw(Box::new(saved));
        inst.states.push(ptr as usize);
        // SAFETY: the importer's fmi2FMUstate variable.
        unsafe { *state = ptr as FmuState };
        Status::Ok
    })
}

// ---------------------------------------------------------------------------------------------
// Not provided (declared so in modelDescription.xml): refused with a reason.
