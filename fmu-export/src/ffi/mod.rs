//! The C interfaces of the FMU: FMI 3.0 (`fmi3*`, [`fmi3`]) and FMI 2.0 (`fmi2*`, [`fmi2`]),
//! both exported by the one shared library over the same [`PlantFmu`]. The two standards'
//! names do not overlap, so an importer of either version finds its functions in the same
//! binary; only the calling conventions and status values below are shared.
//!
//! Each call runs under `catch_unwind`, so no input can abort the host: failures are logged
//! through the importer's callback and returned as Error, a panic as Fatal (after which the
//! instance refuses every call but FreeInstance).

mod fmi2;
mod fmi3;

use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::instance::{CallResult, PlantFmu, SavedState};

/// fmi2Status / fmi3Status: the values this FMU returns are the same in both standards.
type Status = i32;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;

/// Sends one message to the importer's logging callback, in the callback's own convention.
type Log = Box<dyn Fn(Status, &str)>;

/// What an fmi2Component / fmi3Instance points to.
struct Handle {
    fmu: PlantFmu,
    log: Log,
    /// Set by a panic: the instance state can no longer be trusted.
    broken: bool,
}

impl Handle {
    fn new_instance(log: Log) -> *mut c_void {
        Box::into_raw(Box::new(Handle {
            fmu: PlantFmu::new(),
            log,
            broken: false,
        })) as *mut c_void
    }

    /// # Safety
    /// `instance` is null or a pointer from [`Handle::new_instance`] not yet freed.
    unsafe fn free(instance: *mut c_void) {
        if !instance.is_null() {
            // SAFETY: by the contract above; the importer frees it once.
            let handle = unsafe { Box::from_raw(instance as *mut Handle) };
            let _ = catch_unwind(AssertUnwindSafe(move || drop(handle)));
        }
    }
}

fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `body` on the instance behind `instance`, turning errors and panics into statuses.
///
/// # Safety
/// `instance` is null or a pointer from [`Handle::new_instance`] not yet freed.
unsafe fn guard(
    instance: *mut c_void,
    call: &str,
    body: impl FnOnce(&mut PlantFmu) -> CallResult<()>,
) -> Status {
    if instance.is_null() {
        return ERROR;
    }
    // SAFETY: by the contract above.
    let handle = unsafe { &mut *(instance as *mut Handle) };
    if handle.broken {
        (handle.log)(
            ERROR,
            &format!("{call}: the instance failed earlier; free it"),
        );
        return ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut handle.fmu))) {
        Ok(Ok(())) => OK,
        Ok(Err(message)) => {
            (handle.log)(ERROR, &format!("{call}: {message}"));
            ERROR
        }
        Err(panic) => {
            handle.broken = true;
            (handle.log)(
                FATAL,
                &format!("{call}: internal error: {}", panic_text(&*panic)),
            );
            FATAL
        }
    }
}

/// A C array as a slice (an empty one for n = 0, whatever the pointer).
///
/// # Safety
/// For n > 0, `pointer` points to n valid elements.
unsafe fn slice<'a, T>(pointer: *const T, n: usize) -> CallResult<&'a [T]> {
    match (n, pointer.is_null()) {
        (0, _) => Ok(&[]),
        (_, true) => Err("null array".into()),
        // SAFETY: by the contract above.
        _ => Ok(unsafe { std::slice::from_raw_parts(pointer, n) }),
    }
}

/// # Safety
/// As `slice`, and the elements are writable.
unsafe fn slice_mut<'a, T>(pointer: *mut T, n: usize) -> CallResult<&'a mut [T]> {
    match (n, pointer.is_null()) {
        (0, _) => Ok(&mut []),
        (_, true) => Err("null array".into()),
        // SAFETY: by the contract above.
        _ => Ok(unsafe { std::slice::from_raw_parts_mut(pointer, n) }),
    }
}

/// # Safety
/// `pointer` is null or a valid writable pointer.
unsafe fn write<T>(pointer: *mut T, value: T) -> CallResult<()> {
    if pointer.is_null() {
        return Err("null output pointer".into());
    }
    // SAFETY: by the contract above.
    unsafe { pointer.write(value) };
    Ok(())
}

/// # Safety
/// `text` is null or NUL-terminated.
unsafe fn text(text: *const c_char) -> String {
    if text.is_null() {
        String::new()
    } else {
        // SAFETY: by the contract above.
        unsafe { CStr::from_ptr(text) }
            .to_string_lossy()
            .into_owned()
    }
}

/// The FMU state behind an fmi2FMUstate / fmi3FMUState.
///
/// # Safety
/// `state` is null or a pointer [`store`] wrote and [`free_state`] has not freed.
unsafe fn saved<'a>(state: *mut c_void) -> CallResult<&'a SavedState> {
    if state.is_null() {
        Err("null FMU state".into())
    } else {
        // SAFETY: by the contract above.
        Ok(unsafe { &*(state as *const SavedState) })
    }
}

/// Stores `state` at `target`, replacing (and freeing) a state already there.
///
/// # Safety
/// `target` is writable; `*target` is null or an FMU state of this FMU.
unsafe fn store(target: *mut *mut c_void, state: SavedState) -> CallResult<()> {
    if target.is_null() {
        return Err("null FMU state pointer".into());
    }
    // SAFETY: by the contract above.
    unsafe {
        if (*target).is_null() {
            *target = Box::into_raw(Box::new(state)) as *mut c_void;
        } else {
            *(*target as *mut SavedState) = state;
        }
    }
    Ok(())
}

/// Frees the state at `*state` (if any) and sets it to null.
///
/// # Safety
/// `state` is null or writable; `*state` is null or an FMU state of this FMU.
unsafe fn free_state(state: *mut *mut c_void) -> CallResult<()> {
    // SAFETY: by the contract above.
    unsafe {
        if !state.is_null() && !(*state).is_null() {
            drop(Box::from_raw(*state as *mut SavedState));
            *state = std::ptr::null_mut();
        }
    }
    Ok(())
}

/// The serialised form of `state` into `buffer` of `size` bytes (which must be the size the
/// SerializedFMUStateSize call reported).
///
/// # Safety
/// As [`saved`]; `buffer` points to `size` writable bytes.
unsafe fn serialize_into(state: *mut c_void, buffer: *mut u8, size: usize) -> CallResult<()> {
    // SAFETY: by the contract above.
    let bytes = unsafe { saved(state)? }.serialize();
    if bytes.len() != size {
        return Err(format!(
            "buffer of {size} bytes, the state needs {} (SerializedFMUStateSize)",
            bytes.len()
        ));
    }
    // SAFETY: by the contract above.
    unsafe { slice_mut(buffer, size)? }.copy_from_slice(&bytes);
    Ok(())
}

/// The message of a call to an accessor for a type this FMU has no variables of: fine for
/// zero value references.
///
/// # Safety
/// As [`slice`].
unsafe fn no_variables_of_type(
    value_references: *const u32,
    n_value_references: usize,
    type_name: &str,
    types: &str,
) -> CallResult<()> {
    // SAFETY: by the contract above.
    match unsafe { slice(value_references, n_value_references)? }.first() {
        None => Ok(()),
        Some(reference) => Err(format!(
            "value reference {reference}: this FMU has no {type_name} variables ({types})"
        )),
    }
}
