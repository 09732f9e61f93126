//! The FMI 3.0 C interface (fmi3Functions.h, co-simulation): every function an importer may
//! look up is exported, over the instance and the guards of the parent module.

use std::ffi::{c_char, c_void, CString};
use std::panic::catch_unwind;

use super::{
    free_state, guard, no_variables_of_type, saved, serialize_into, slice, slice_mut, store, text,
    write, Handle, Log, Status, ERROR, OK,
};
use crate::instance::{PlantFmu, SavedState};
use crate::model_description::instantiation_token;

/// fmi3LogMessageCallback.
type LogMessage = Option<
    unsafe extern "C" fn(
        instance_environment: *mut c_void,
        status: Status,
        category: *const c_char,
        message: *const c_char,
    ),
>;

fn log(log_message: LogMessage, environment: *mut c_void, status: Status, message: &str) {
    let Some(callback) = log_message else { return };
    let category = if status == OK {
        c"logEvents"
    } else {
        c"logStatusError"
    };
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    // SAFETY: the importer's callback, with two valid NUL-terminated strings.
    unsafe { callback(environment, status, category.as_ptr(), text.as_ptr()) };
}

/// The instance's logger: every message is prefixed with the instance name.
fn logger(log_message: LogMessage, environment: *mut c_void, name: String) -> Log {
    Box::new(move |status, message| {
        log(
            log_message,
            environment,
            status,
            &format!("{name}: {message}"),
        )
    })
}

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: *mut c_void,
    _logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    // Errors are always logged; there is nothing else to log.
    unsafe { guard(instance, "fmi3SetDebugLogging", |_| Ok(())) }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    _event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const u32,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: LogMessage,
    _intermediate_update: *const c_void,
) -> *mut c_void {
    let result = catch_unwind(|| {
        // SAFETY: NUL-terminated strings from the importer.
        let (name, token) = unsafe { (text(instance_name), text(token)) };
        if token != instantiation_token() {
            log(
                log_message,
                instance_environment,
                ERROR,
                &format!(
                    "{name}: fmi3InstantiateCoSimulation: instantiation token {token} does not \
                     match this binary's {} (modelDescription.xml from another build?)",
                    instantiation_token()
                ),
            );
            return std::ptr::null_mut();
        }
        Handle::new_instance(logger(log_message, instance_environment, name))
    });
    result.unwrap_or(std::ptr::null_mut())
}

fn refuse_interface(log_message: LogMessage, environment: *mut c_void, call: &str) -> *mut c_void {
    log(
        log_message,
        environment,
        ERROR,
        &format!("{call}: this FMU implements co-simulation only"),
    );
    std::ptr::null_mut()
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: LogMessage,
) -> *mut c_void {
    refuse_interface(
        log_message,
        instance_environment,
        "fmi3InstantiateModelExchange",
    )
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: LogMessage,
    _clock_update: *const c_void,
    _lock_preemption: *const c_void,
    _unlock_preemption: *const c_void,
) -> *mut c_void {
    refuse_interface(
        log_message,
        instance_environment,
        "fmi3InstantiateScheduledExecution",
    )
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: *mut c_void) {
    // SAFETY: allocated by fmi3InstantiateCoSimulation.
    unsafe { Handle::free(instance) }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    unsafe {
        guard(instance, "fmi3EnterInitializationMode", |fmu| {
            fmu.enter_initialization(start_time)
        })
    }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: *mut c_void) -> Status {
    unsafe {
        guard(
            instance,
            "fmi3ExitInitializationMode",
            PlantFmu::exit_initialization,
        )
    }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: *mut c_void) -> Status {
    unsafe { guard(instance, "fmi3Terminate", PlantFmu::terminate) }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: *mut c_void) -> Status {
    unsafe {
        guard(instance, "fmi3Reset", |fmu| {
            fmu.reset();
            Ok(())
        })
    }
}

/// The accessors of the types this FMU has variables of: Float64, and Int64 for the
/// enumerations.
macro_rules! accessors {
    ($($get:ident, $set:ident: $ty:ty => $getter:ident, $setter:ident;)*) => {$(
        /// # Safety
        /// FMI 3.0 calling convention.
        #[no_mangle]
        pub unsafe extern "C" fn $get(
            instance: *mut c_void,
            value_references: *const u32,
            n_value_references: usize,
            values: *mut $ty,
            n_values: usize,
        ) -> Status {
            unsafe {
                guard(instance, stringify!($get), |fmu| {
                    fmu.$getter(
                        slice(value_references, n_value_references)?,
                        slice_mut(values, n_values)?,
                    )
                })
            }
        }

        /// # Safety
        /// FMI 3.0 calling convention.
        #[no_mangle]
        pub unsafe extern "C" fn $set(
            instance: *mut c_void,
            value_references: *const u32,
            n_value_references: usize,
            values: *const $ty,
            n_values: usize,
        ) -> Status {
            unsafe {
                guard(instance, stringify!($set), |fmu| {
                    fmu.$setter(
                        slice(value_references, n_value_references)?,
                        slice(values, n_values)?,
                    )
                })
            }
        }
    )*};
}

accessors! {
    fmi3GetFloat64, fmi3SetFloat64: f64 => get_float64, set_float64;
    fmi3GetInt64, fmi3SetInt64: i64 => get_int64, set_int64;
}

/// Accessors of variable types this FMU has none of: fine for zero value references.
macro_rules! no_variables_of_type {
    ($($name:ident: $type_name:literal ($($arg:ident: $ty:ty),*);)*) => {$(
        /// # Safety
        /// FMI 3.0 calling convention.
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: *mut c_void,
            value_references: *const u32,
            n_value_references: usize,
            $($arg: $ty),*
        ) -> Status {
            $(let _ = $arg;)*
            unsafe {
                guard(instance, stringify!($name), |_| {
                    no_variables_of_type(
                        value_references,
                        n_value_references,
                        $type_name,
                        "Float64, and Int64 for the enumerations",
                    )
                })
            }
        }
    )*};
}

no_variables_of_type! {
    fmi3GetFloat32: "Float32" (values: *mut f32, n_values: usize);
    fmi3SetFloat32: "Float32" (values: *const f32, n_values: usize);
    fmi3GetInt8: "Int8" (values: *mut i8, n_values: usize);
    fmi3SetInt8: "Int8" (values: *const i8, n_values: usize);
    fmi3GetUInt8: "UInt8" (values: *mut u8, n_values: usize);
    fmi3SetUInt8: "UInt8" (values: *const u8, n_values: usize);
    fmi3GetInt16: "Int16" (values: *mut i16, n_values: usize);
    fmi3SetInt16: "Int16" (values: *const i16, n_values: usize);
    fmi3GetUInt16: "UInt16" (values: *mut u16, n_values: usize);
    fmi3SetUInt16: "UInt16" (values: *const u16, n_values: usize);
    fmi3GetInt32: "Int32" (values: *mut i32, n_values: usize);
    fmi3SetInt32: "Int32" (values: *const i32, n_values: usize);
    fmi3GetUInt32: "UInt32" (values: *mut u32, n_values: usize);
    fmi3SetUInt32: "UInt32" (values: *const u32, n_values: usize);
    fmi3GetUInt64: "UInt64" (values: *mut u64, n_values: usize);
    fmi3SetUInt64: "UInt64" (values: *const u64, n_values: usize);
    fmi3GetBoolean: "Boolean" (values: *mut bool, n_values: usize);
    fmi3SetBoolean: "Boolean" (values: *const bool, n_values: usize);
    fmi3GetString: "String" (values: *mut *const c_char, n_values: usize);
    fmi3SetString: "String" (values: *const *const c_char, n_values: usize);
    fmi3GetBinary: "Binary" (value_sizes: *mut usize, values: *mut *const u8, n_values: usize);
    fmi3SetBinary: "Binary" (value_sizes: *const usize, values: *const *const u8, n_values: usize);
    fmi3GetClock: "Clock" (values: *mut bool);
    fmi3SetClock: "Clock" (values: *const bool);
    fmi3GetIntervalDecimal: "Clock" (intervals: *mut f64, qualifiers: *mut i32);
    fmi3GetIntervalFraction: "Clock" (counters: *mut u64, resolutions: *mut u64, qualifiers: *mut i32);
    fmi3GetShiftDecimal: "Clock" (shifts: *mut f64);
    fmi3GetShiftFraction: "Clock" (counters: *mut u64, resolutions: *mut u64);
    fmi3SetIntervalDecimal: "Clock" (intervals: *const f64);
    fmi3SetIntervalFraction: "Clock" (counters: *const u64, resolutions: *const u64);
    fmi3SetShiftDecimal: "Clock" (shifts: *const f64);
    fmi3SetShiftFraction: "Clock" (counters: *const u64, resolutions: *const u64);
}

/// Functions of features this FMU does not declare (events, clocks, derivatives, model
/// exchange): an importer that calls them anyway gets fmi3Error and a message.
macro_rules! unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        /// # Safety
        /// FMI 3.0 calling convention.
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            unsafe {
                guard(instance, stringify!($name), |_| {
                    Err("not supported: this FMU is co-simulation only, without event mode, \
                         clocks, dependencies or derivatives"
                        .into())
                })
            }
        }
    )*};
}

unsupported! {
    fmi3EnterEventMode();
    fmi3EnterStepMode();
    fmi3EnterConfigurationMode();
    fmi3ExitConfigurationMode();
    fmi3EvaluateDiscreteStates();
    fmi3UpdateDiscreteStates(
        discrete_states_need_update: *mut bool,
        terminate_simulation: *mut bool,
        nominals_changed: *mut bool,
        values_changed: *mut bool,
        next_event_time_defined: *mut bool,
        next_event_time: *mut f64
    );
    fmi3GetNumberOfVariableDependencies(value_reference: u32, n_dependencies: *mut usize);
    fmi3GetVariableDependencies(
        dependent: u32,
        element_indices_of_dependent: *mut usize,
        independents: *mut u32,
        element_indices_of_independents: *mut usize,
        dependency_kinds: *mut i32,
        n_dependencies: usize
    );
    fmi3GetDirectionalDerivative(
        unknowns: *const u32,
        n_unknowns: usize,
        knowns: *const u32,
        n_knowns: usize,
        seed: *const f64,
        n_seed: usize,
        sensitivity: *mut f64,
        n_sensitivity: usize
    );
    fmi3GetAdjointDerivative(
        unknowns: *const u32,
        n_unknowns: usize,
        knowns: *const u32,
        n_knowns: usize,
        seed: *const f64,
        n_seed: usize,
        sensitivity: *mut f64,
        n_sensitivity: usize
    );
    fmi3GetOutputDerivatives(
        value_references: *const u32,
        n_value_references: usize,
        orders: *const i32,
        values: *mut f64,
        n_values: usize
    );
    fmi3EnterContinuousTimeMode();
    fmi3CompletedIntegratorStep(
        no_set_fmu_state_prior: bool,
        enter_event_mode: *mut bool,
        terminate_simulation: *mut bool
    );
    fmi3SetTime(time: f64);
    fmi3SetContinuousStates(states: *const f64, n_states: usize);
    fmi3GetContinuousStateDerivatives(derivatives: *mut f64, n_states: usize);
    fmi3GetEventIndicators(indicators: *mut f64, n_indicators: usize);
    fmi3GetContinuousStates(states: *mut f64, n_states: usize);
    fmi3GetNominalsOfContinuousStates(nominals: *mut f64, n_states: usize);
    fmi3GetNumberOfEventIndicators(n_indicators: *mut usize);
    fmi3GetNumberOfContinuousStates(n_states: *mut usize);
    fmi3ActivateModelPartition(clock_reference: u32, activation_time: f64);
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: *mut c_void,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    unsafe {
        guard(instance, "fmi3DoStep", |fmu| {
            let result = fmu.do_step(current_communication_point, communication_step_size);
            let reached = if result.is_ok() {
                current_communication_point + communication_step_size
            } else {
                current_communication_point
            };
            write(event_handling_needed, false)?;
            write(terminate_simulation, false)?;
            write(early_return, false)?;
            write(last_successful_time, reached)?;
            result
        })
    }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(instance: *mut c_void, state: *mut *mut c_void) -> Status {
    unsafe { guard(instance, "fmi3GetFMUState", |fmu| store(state, fmu.save())) }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(instance: *mut c_void, state: *mut c_void) -> Status {
    unsafe {
        guard(instance, "fmi3SetFMUState", |fmu| {
            fmu.restore(saved(state)?)
        })
    }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: *mut c_void,
    state: *mut *mut c_void,
) -> Status {
    unsafe { guard(instance, "fmi3FreeFMUState", |_| free_state(state)) }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: *mut c_void,
    state: *mut c_void,
    size: *mut usize,
) -> Status {
    unsafe {
        guard(instance, "fmi3SerializedFMUStateSize", |_| {
            write(size, saved(state)?.serialize().len())
        })
    }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: *mut c_void,
    state: *mut c_void,
    serialized_state: *mut u8,
    size: usize,
) -> Status {
    unsafe {
        guard(instance, "fmi3SerializeFMUState", |_| {
            serialize_into(state, serialized_state, size)
        })
    }
}

/// # Safety
/// FMI 3.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: *mut c_void,
    serialized_state: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> Status {
    unsafe {
        guard(instance, "fmi3DeserializeFMUState", |_| {
            let restored = SavedState::deserialize(slice(serialized_state, size)?)?;
            store(state, restored)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CStr;
    use std::sync::Mutex;

    static MESSAGES: Mutex<Vec<String>> = Mutex::new(Vec::new());

    unsafe extern "C" fn collect(
        _environment: *mut c_void,
        _status: Status,
        _category: *const c_char,
        message: *const c_char,
    ) {
        let text = unsafe { CStr::from_ptr(message) }
            .to_string_lossy()
            .into_owned();
        MESSAGES.lock().unwrap().push(text);
    }

    fn instantiate(token: &CStr) -> *mut c_void {
        unsafe {
            fmi3InstantiateCoSimulation(
                c"probe".as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                Some(collect),
                std::ptr::null(),
            )
        }
    }

    fn last_message() -> String {
        MESSAGES.lock().unwrap().last().cloned().unwrap_or_default()
    }

    #[test]
    fn misuse_returns_errors_with_messages_and_never_aborts() {
        assert!(instantiate(c"{not this FMU}").is_null());
        assert!(
            last_message().contains("instantiation token"),
            "{}",
            last_message()
        );

        let token = CString::new(instantiation_token()).unwrap();
        let instance = instantiate(&token);
        assert!(!instance.is_null());
        let mut flags = [false; 3];
        let mut reached = 0.0;
        let mut step = |instance| unsafe {
            fmi3DoStep(
                instance,
                0.0,
                1e-3,
                false,
                &mut flags[0],
                &mut flags[1],
                &mut flags[2],
                &mut reached,
            )
        };
        assert_eq!(step(instance), ERROR);
        assert!(last_message().contains("fmi3DoStep"), "{}", last_message());
        assert_eq!(step(std::ptr::null_mut()), ERROR);

        let mut value = 0.0;
        let missing = [9999u32];
        assert_eq!(
            unsafe { fmi3GetFloat64(instance, missing.as_ptr(), 1, &mut value, 1) },
            ERROR
        );
        assert!(last_message().contains("9999"), "{}", last_message());
        assert_eq!(
            unsafe { fmi3GetInt8(instance, missing.as_ptr(), 0, std::ptr::null_mut(), 0) },
            OK
        );
        assert_eq!(unsafe { fmi3EnterEventMode(instance) }, ERROR);

        // A state through the C interface: get, size, serialise, deserialise, set, free.
        let mut state: *mut c_void = std::ptr::null_mut();
        assert_eq!(unsafe { fmi3GetFMUState(instance, &mut state) }, OK);
        let mut size = 0;
        assert_eq!(
            unsafe { fmi3SerializedFMUStateSize(instance, state, &mut size) },
            OK
        );
        let mut bytes = vec![0u8; size];
        assert_eq!(
            unsafe { fmi3SerializeFMUState(instance, state, bytes.as_mut_ptr(), size - 1) },
            ERROR
        );
        assert_eq!(
            unsafe { fmi3SerializeFMUState(instance, state, bytes.as_mut_ptr(), size) },
            OK
        );
        let mut restored: *mut c_void = std::ptr::null_mut();
        assert_eq!(
            unsafe { fmi3DeserializeFMUState(instance, bytes.as_ptr(), size, &mut restored) },
            OK
        );
        assert_eq!(unsafe { fmi3SetFMUState(instance, restored) }, OK);
        assert_eq!(
            unsafe { fmi3DeserializeFMUState(instance, bytes.as_ptr(), 3, &mut restored) },
            ERROR
        );
        for mut s in [state, restored] {
            assert_eq!(unsafe { fmi3FreeFMUState(instance, &mut s) }, OK);
            assert!(s.is_null());
        }
        unsafe { fmi3FreeInstance(instance) };
    }
}
