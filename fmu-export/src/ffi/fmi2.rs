//! The FMI 2.0 C interface (fmi2Functions.h, co-simulation), over the same instance as FMI 3.0:
//! Real for the Float64 variables, Integer for the enumerations, and the FMU-state calls.

use std::ffi::{c_char, c_int, c_void, CString};
use std::panic::catch_unwind;

use super::{
    free_state, guard, no_variables_of_type, saved, serialize_into, slice, slice_mut, store, text,
    write, Handle, Log, Status, ERROR, OK,
};
use crate::instance::{CallResult, PlantFmu, SavedState};
use crate::model_description::instantiation_token;

/// fmi2Boolean and fmi2Integer are C ints.
type Fmi2Boolean = c_int;
type Fmi2Integer = c_int;

/// fmi2Type: fmi2ModelExchange = 0, fmi2CoSimulation = 1.
const CO_SIMULATION: c_int = 1;

/// fmi2CallbackLogger: variadic, the message is a printf format.
type LoggerFn = unsafe extern "C" fn(
    component_environment: *mut c_void,
    instance_name: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
    ...
);
type Logger = Option<LoggerFn>;

/// fmi2CallbackFunctions; this FMU uses only the logger and the environment (it allocates
/// with Rust's allocator).
#[repr(C)]
pub struct CallbackFunctions {
    logger: Logger,
    allocate_memory: *const c_void,
    free_memory: *const c_void,
    step_finished: *const c_void,
    component_environment: *mut c_void,
}

fn log(logger: Logger, environment: *mut c_void, name: &str, status: Status, message: &str) {
    let Some(callback) = logger else { return };
    let category = if status == OK {
        c"logEvents"
    } else {
        c"logStatusError"
    };
    // The message is a format string: a literal '%' is written "%%".
    let format = CString::new(message.replace('\0', " ").replace('%', "%%")).unwrap_or_default();
    let name = CString::new(name.replace('\0', " ")).unwrap_or_default();
    // SAFETY: the importer's callback, with valid NUL-terminated strings and a format without
    // conversions.
    unsafe {
        callback(
            environment,
            name.as_ptr(),
            status,
            category.as_ptr(),
            format.as_ptr(),
        )
    };
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    component: *mut c_void,
    _logging_on: Fmi2Boolean,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    // Errors are always logged; there is nothing else to log.
    unsafe { guard(component, "fmi2SetDebugLogging", |_| Ok(())) }
}

/// # Safety
/// FMI 2.0 calling convention: `functions` is null or points to the importer's callbacks,
/// which outlive the instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    _resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: Fmi2Boolean,
    _logging_on: Fmi2Boolean,
) -> *mut c_void {
    let result = catch_unwind(|| {
        // SAFETY: NUL-terminated strings and the callbacks from the importer.
        let (name, guid) = unsafe { (text(instance_name), text(guid)) };
        let (logger, environment) = match unsafe { functions.as_ref() } {
            Some(f) => (f.logger, f.component_environment),
            None => (None, std::ptr::null_mut()),
        };
        let refuse = |message: String| {
            log(
                logger,
                environment,
                &name,
                ERROR,
                &format!("fmi2Instantiate: {message}"),
            );
            std::ptr::null_mut()
        };
        if fmu_type != CO_SIMULATION {
            return refuse("this FMU implements co-simulation only".into());
        }
        if guid != instantiation_token() {
            return refuse(format!(
                "GUID {guid} does not match this binary's {} (modelDescription.xml from another \
                 build?)",
                instantiation_token()
            ));
        }
        let log: Log =
            Box::new(move |status, message| log(logger, environment, &name, status, message));
        Handle::new_instance(log)
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(component: *mut c_void) {
    // SAFETY: allocated by fmi2Instantiate.
    unsafe { Handle::free(component) }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    component: *mut c_void,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: Fmi2Boolean,
    _stop_time: f64,
) -> Status {
    unsafe {
        guard(component, "fmi2SetupExperiment", |fmu| {
            fmu.check_start_time(start_time)
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(component: *mut c_void) -> Status {
    // fmi2SetupExperiment checked the start time.
    unsafe {
        guard(component, "fmi2EnterInitializationMode", |fmu| {
            fmu.enter_initialization(0.0)
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(component: *mut c_void) -> Status {
    unsafe {
        guard(
            component,
            "fmi2ExitInitializationMode",
            PlantFmu::exit_initialization,
        )
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(component: *mut c_void) -> Status {
    unsafe { guard(component, "fmi2Terminate", PlantFmu::terminate) }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(component: *mut c_void) -> Status {
    unsafe {
        guard(component, "fmi2Reset", |fmu| {
            fmu.reset();
            Ok(())
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    component: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut f64,
) -> Status {
    unsafe {
        guard(component, "fmi2GetReal", |fmu| {
            fmu.get_float64(
                slice(value_references, n_value_references)?,
                slice_mut(values, n_value_references)?,
            )
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    component: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *const f64,
) -> Status {
    unsafe {
        guard(component, "fmi2SetReal", |fmu| {
            fmu.set_float64(
                slice(value_references, n_value_references)?,
                slice(values, n_value_references)?,
            )
        })
    }
}

/// The enumerations, read as item indices (they fit an fmi2Integer).
fn get_integer(fmu: &PlantFmu, references: &[u32], values: &mut [Fmi2Integer]) -> CallResult<()> {
    let mut wide = vec![0i64; references.len()];
    fmu.get_int64(references, &mut wide)?;
    for (value, index) in values.iter_mut().zip(wide) {
        *value = Fmi2Integer::try_from(index).map_err(|e| format!("item index {index}: {e}"))?;
    }
    Ok(())
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    component: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut Fmi2Integer,
) -> Status {
    unsafe {
        guard(component, "fmi2GetInteger", |fmu| {
            get_integer(
                fmu,
                slice(value_references, n_value_references)?,
                slice_mut(values, n_value_references)?,
            )
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    component: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *const Fmi2Integer,
) -> Status {
    unsafe {
        guard(component, "fmi2SetInteger", |fmu| {
            let wide: Vec<i64> = slice(values, n_value_references)?
                .iter()
                .map(|&v| i64::from(v))
                .collect();
            fmu.set_int64(slice(value_references, n_value_references)?, &wide)
        })
    }
}

/// Accessors of variable types this FMU has none of: fine for zero value references.
macro_rules! no_variables_of_type {
    ($($name:ident: $type_name:literal ($values:ident: $ty:ty);)*) => {$(
        /// # Safety
        /// FMI 2.0 calling convention.
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            component: *mut c_void,
            value_references: *const u32,
            n_value_references: usize,
            $values: $ty,
        ) -> Status {
            let _ = $values;
            unsafe {
                guard(component, stringify!($name), |_| {
                    no_variables_of_type(
                        value_references,
                        n_value_references,
                        $type_name,
                        "Real, and Integer for the enumerations",
                    )
                })
            }
        }
    )*};
}

no_variables_of_type! {
    fmi2GetBoolean: "Boolean" (values: *mut Fmi2Boolean);
    fmi2SetBoolean: "Boolean" (values: *const Fmi2Boolean);
    fmi2GetString: "String" (values: *mut *const c_char);
    fmi2SetString: "String" (values: *const *const c_char);
}

/// Functions of features this FMU does not declare (derivatives, asynchronous steps): an
/// importer that calls them anyway gets fmi2Error and a message.
macro_rules! unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        /// # Safety
        /// FMI 2.0 calling convention.
        #[no_mangle]
        pub unsafe extern "C" fn $name(component: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            unsafe {
                guard(component, stringify!($name), |_| {
                    Err("not supported: this FMU steps synchronously and provides no \
                         derivatives"
                        .into())
                })
            }
        }
    )*};
}

unsupported! {
    fmi2GetDirectionalDerivative(
        unknowns: *const u32,
        n_unknowns: usize,
        knowns: *const u32,
        n_knowns: usize,
        seed: *const f64,
        sensitivity: *mut f64
    );
    fmi2SetRealInputDerivatives(
        value_references: *const u32,
        n_value_references: usize,
        orders: *const Fmi2Integer,
        values: *const f64
    );
    fmi2GetRealOutputDerivatives(
        value_references: *const u32,
        n_value_references: usize,
        orders: *const Fmi2Integer,
        values: *mut f64
    );
    fmi2CancelStep();
    fmi2GetStatus(kind: c_int, value: *mut Status);
    fmi2GetRealStatus(kind: c_int, value: *mut f64);
    fmi2GetIntegerStatus(kind: c_int, value: *mut Fmi2Integer);
    fmi2GetBooleanStatus(kind: c_int, value: *mut Fmi2Boolean);
    fmi2GetStringStatus(kind: c_int, value: *mut *const c_char);
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    component: *mut c_void,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
) -> Status {
    unsafe {
        guard(component, "fmi2DoStep", |fmu| {
            fmu.do_step(current_communication_point, communication_step_size)
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    component: *mut c_void,
    state: *mut *mut c_void,
) -> Status {
    unsafe { guard(component, "fmi2GetFMUstate", |fmu| store(state, fmu.save())) }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(component: *mut c_void, state: *mut c_void) -> Status {
    unsafe {
        guard(component, "fmi2SetFMUstate", |fmu| {
            fmu.restore(saved(state)?)
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    component: *mut c_void,
    state: *mut *mut c_void,
) -> Status {
    unsafe { guard(component, "fmi2FreeFMUstate", |_| free_state(state)) }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    component: *mut c_void,
    state: *mut c_void,
    size: *mut usize,
) -> Status {
    unsafe {
        guard(component, "fmi2SerializedFMUstateSize", |_| {
            write(size, saved(state)?.serialize().len())
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    component: *mut c_void,
    state: *mut c_void,
    serialized_state: *mut u8,
    size: usize,
) -> Status {
    unsafe {
        guard(component, "fmi2SerializeFMUstate", |_| {
            serialize_into(state, serialized_state, size)
        })
    }
}

/// # Safety
/// FMI 2.0 calling convention.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    component: *mut c_void,
    serialized_state: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> Status {
    unsafe {
        guard(component, "fmi2DeSerializeFMUstate", |_| {
            let restored = SavedState::deserialize(slice(serialized_state, size)?)?;
            store(state, restored)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::reference_of;
    use std::ffi::CStr;
    use std::sync::Mutex;

    /// The messages of one test: the component environment of its instances.
    type Messages = Mutex<Vec<String>>;

    /// Stores the format string as given (this FMU's messages have no conversions). Rust
    /// cannot define a variadic function; on x86_64 System V a function with the five fixed
    /// arguments receives them in the same registers.
    unsafe extern "C" fn collect(
        environment: *mut c_void,
        instance_name: *const c_char,
        _status: Status,
        _category: *const c_char,
        message: *const c_char,
    ) {
        let [name, text] =
            [instance_name, message].map(|s| unsafe { CStr::from_ptr(s) }.to_string_lossy());
        let messages = unsafe { &*(environment as *const Messages) };
        messages.lock().unwrap().push(format!("{name}: {text}"));
    }

    type FixedLogger =
        unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char);

    fn collector() -> Logger {
        // SAFETY: see `collect`.
        Some(unsafe { std::mem::transmute::<FixedLogger, LoggerFn>(collect as FixedLogger) })
    }

    fn last(messages: &Messages) -> String {
        messages.lock().unwrap().last().cloned().unwrap_or_default()
    }

    fn environment(messages: &Messages) -> *mut c_void {
        messages as *const Messages as *mut c_void
    }

    fn instantiate(messages: &Messages, fmu_type: c_int, guid: &CStr) -> *mut c_void {
        // fmi2Instantiate keeps the logger and the environment, not the struct.
        let callbacks = CallbackFunctions {
            logger: collector(),
            allocate_memory: std::ptr::null(),
            free_memory: std::ptr::null(),
            step_finished: std::ptr::null(),
            component_environment: environment(messages),
        };
        unsafe {
            fmi2Instantiate(
                c"probe".as_ptr(),
                fmu_type,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            )
        }
    }

    #[test]
    fn misuse_returns_errors_with_messages_and_states_round_trip() {
        let messages = Messages::default();
        let last_message = || last(&messages);
        let guid = CString::new(instantiation_token()).unwrap();
        assert!(instantiate(&messages, 0, &guid).is_null());
        assert!(
            last_message().contains("co-simulation only"),
            "{}",
            last_message()
        );
        assert!(instantiate(&messages, CO_SIMULATION, c"{not this FMU}").is_null());
        assert!(last_message().contains("GUID"), "{}", last_message());

        let component = instantiate(&messages, CO_SIMULATION, &guid);
        assert!(!component.is_null());
        assert_eq!(unsafe { fmi2DoStep(component, 0.0, 1e-3, 1) }, ERROR);
        assert!(
            last_message().starts_with("probe: fmi2DoStep: not allowed"),
            "{}",
            last_message()
        );
        assert_eq!(
            unsafe { fmi2SetupExperiment(component, 0, 0.0, 0.5, 0, 0.0) },
            ERROR
        );
        assert!(last_message().contains("startTime"), "{}", last_message());

        // The enumerations through fmi2Integer: a bad item index is refused, named.
        let preset = [reference_of("valve.preset")];
        assert_eq!(
            unsafe { fmi2SetInteger(component, preset.as_ptr(), 1, [7].as_ptr()) },
            ERROR
        );
        assert!(
            last_message().contains("valve.preset"),
            "{}",
            last_message()
        );
        assert_eq!(
            unsafe { fmi2SetInteger(component, preset.as_ptr(), 1, [2].as_ptr()) },
            OK
        );
        let mut read = [0];
        assert_eq!(
            unsafe { fmi2GetInteger(component, preset.as_ptr(), 1, read.as_mut_ptr()) },
            OK
        );
        assert_eq!(read, [2]);
        let mut real = [0.0];
        assert_eq!(
            unsafe { fmi2GetReal(component, preset.as_ptr(), 1, real.as_mut_ptr()) },
            ERROR
        );
        assert_eq!(
            unsafe { fmi2GetBoolean(component, preset.as_ptr(), 0, std::ptr::null_mut()) },
            OK
        );
        assert_eq!(
            unsafe { fmi2GetBoolean(component, preset.as_ptr(), 1, std::ptr::null_mut()) },
            ERROR
        );
        assert_eq!(unsafe { fmi2CancelStep(component) }, ERROR);

        assert_eq!(
            unsafe { fmi2SetupExperiment(component, 0, 0.0, 0.0, 0, 0.0) },
            OK
        );
        assert_eq!(unsafe { fmi2EnterInitializationMode(component) }, OK);
        assert_eq!(unsafe { fmi2ExitInitializationMode(component) }, OK);
        let command = [reference_of("command")];
        let velocity = [reference_of("velocity")];
        let mut run = |from: usize| -> Vec<u64> {
            (from..from + 20)
                .map(|k| {
                    let u = [0.5 + 0.3 * (k as f64 * 0.2).sin()];
                    unsafe {
                        assert_eq!(fmi2SetReal(component, command.as_ptr(), 1, u.as_ptr()), OK);
                        assert_eq!(fmi2DoStep(component, k as f64 * 1e-3, 1e-3, 0), OK);
                        assert_eq!(
                            fmi2GetReal(component, velocity.as_ptr(), 1, real.as_mut_ptr()),
                            OK
                        );
                    }
                    real[0].to_bits()
                })
                .collect()
        };
        run(0);

        // get, size, serialise, run on; deserialise, set, run again: the same bits.
        let mut state: *mut c_void = std::ptr::null_mut();
        assert_eq!(unsafe { fmi2GetFMUstate(component, &mut state) }, OK);
        let mut size = 0;
        assert_eq!(
            unsafe { fmi2SerializedFMUstateSize(component, state, &mut size) },
            OK
        );
        let mut bytes = vec![0u8; size];
        assert_eq!(
            unsafe { fmi2SerializeFMUstate(component, state, bytes.as_mut_ptr(), size + 1) },
            ERROR
        );
        assert_eq!(
            unsafe { fmi2SerializeFMUstate(component, state, bytes.as_mut_ptr(), size) },
            OK
        );
        let continuation = run(20);
        let mut restored: *mut c_void = std::ptr::null_mut();
        assert_eq!(
            unsafe { fmi2DeSerializeFMUstate(component, bytes.as_ptr(), size, &mut restored) },
            OK
        );
        assert_eq!(unsafe { fmi2SetFMUstate(component, restored) }, OK);
        assert_eq!(run(20), continuation);
        assert_eq!(unsafe { fmi2SetFMUstate(component, state) }, OK);
        assert_eq!(run(20), continuation);
        for mut s in [state, restored] {
            assert_eq!(unsafe { fmi2FreeFMUstate(component, &mut s) }, OK);
            assert!(s.is_null());
        }
        assert_eq!(unsafe { fmi2Terminate(component) }, OK);
        unsafe { fmi2FreeInstance(component) };
    }

    #[test]
    fn a_percent_sign_is_escaped_in_the_format_string() {
        let messages = Messages::default();
        log(
            collector(),
            environment(&messages),
            "probe",
            ERROR,
            "50% open",
        );
        assert_eq!(last(&messages), "probe: 50%% open");
    }
}
