//! The standard's C functions an importer calls, FMI 2.0 (fmi2FunctionTypes.h) and FMI 3.0
//! (fmi3FunctionTypes.h), co-simulation only, resolved from the FMU's binary by name.

use std::ffi::{c_char, c_void};

use libloading::os::unix::Library;

/// fmi2Status / fmi3Status: OK, Warning, Discard, Error, Fatal (and FMI 2.0's Pending).
pub type Status = i32;
pub type ValueReference = u32;

pub fn status_name(status: Status) -> String {
    match status {
        0 => "OK".into(),
        1 => "Warning".into(),
        2 => "Discard".into(),
        3 => "Error".into(),
        4 => "Fatal".into(),
        5 => "Pending".into(),
        other => format!("status {other}"),
    }
}

/// FMI 2.0 `fmi2CallbackLogger`. The standard declares it variadic (the message is a printf
/// format); it is defined here with the five fixed arguments, which the x86_64 System V calling
/// convention passes the same way, and the message is shown as written.
pub type Fmi2Logger = unsafe extern "C" fn(
    environment: *mut c_void,
    instance_name: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
);

/// `fmi2CallbackFunctions`; the FMU may keep the pointer, so it lives as long as the instance.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    pub logger: Fmi2Logger,
    pub allocate_memory: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    pub free_memory: unsafe extern "C" fn(*mut c_void),
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    pub component_environment: *mut c_void,
}

/// `fmi3LogMessageCallback`.
pub type Fmi3LogMessage = unsafe extern "C" fn(
    environment: *mut c_void,
    status: Status,
    category: *const c_char,
    message: *const c_char,
);

pub struct Fmi2 {
    pub instantiate: unsafe extern "C" fn(
        instance_name: *const c_char,
        fmu_type: i32,
        guid: *const c_char,
        resource_location: *const c_char,
        functions: *const Fmi2CallbackFunctions,
        visible: i32,
        logging_on: i32,
    ) -> *mut c_void,
    pub setup_experiment: unsafe extern "C" fn(*mut c_void, i32, f64, f64, i32, f64) -> Status,
    pub enter_initialization_mode: unsafe extern "C" fn(*mut c_void) -> Status,
    pub exit_initialization_mode: unsafe extern "C" fn(*mut c_void) -> Status,
    pub set_real:
        unsafe extern "C" fn(*mut c_void, *const ValueReference, usize, *const f64) -> Status,
    pub get_real:
        unsafe extern "C" fn(*mut c_void, *const ValueReference, usize, *mut f64) -> Status,
    pub set_integer:
        unsafe extern "C" fn(*mut c_void, *const ValueReference, usize, *const i32) -> Status,
    pub do_step: unsafe extern "C" fn(*mut c_void, f64, f64, i32) -> Status,
    pub terminate: unsafe extern "C" fn(*mut c_void) -> Status,
    pub free_instance: unsafe extern "C" fn(*mut c_void),
}

pub struct Fmi3 {
    #[allow(clippy::type_complexity)]
    pub instantiate_co_simulation: unsafe extern "C" fn(
        instance_name: *const c_char,
        instantiation_token: *const c_char,
        resource_path: *const c_char,
        visible: bool,
        logging_on: bool,
        event_mode_used: bool,
        early_return_allowed: bool,
        required_intermediate_variables: *const ValueReference,
        n_required_intermediate_variables: usize,
        instance_environment: *mut c_void,
        log_message: Fmi3LogMessage,
        intermediate_update: *const c_void,
    ) -> *mut c_void,
    pub enter_initialization_mode:
        unsafe extern "C" fn(*mut c_void, bool, f64, f64, bool, f64) -> Status,
    pub exit_initialization_mode: unsafe extern "C" fn(*mut c_void) -> Status,
    pub set_float64: unsafe extern "C" fn(
        *mut c_void,
        *const ValueReference,
        usize,
        *const f64,
        usize,
    ) -> Status,
    pub get_float64:
        unsafe extern "C" fn(*mut c_void, *const ValueReference, usize, *mut f64, usize) -> Status,
    pub set_int64: unsafe extern "C" fn(
        *mut c_void,
        *const ValueReference,
        usize,
        *const i64,
        usize,
    ) -> Status,
    #[allow(clippy::type_complexity)]
    pub do_step: unsafe extern "C" fn(
        *mut c_void,
        f64,
        f64,
        bool,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut f64,
    ) -> Status,
    pub terminate: unsafe extern "C" fn(*mut c_void) -> Status,
    pub free_instance: unsafe extern "C" fn(*mut c_void),
}

/// Resolves `name` in `library` as a function pointer of type `F`; the error names the symbol.
///
/// # Safety
/// `F` must be the C signature the standard gives the symbol `name`.
unsafe fn symbol<F: Copy>(library: &Library, name: &str) -> Result<F, String> {
    let mut c_name = name.as_bytes().to_vec();
    c_name.push(0);
    // SAFETY: by the contract above.
    unsafe { library.get::<F>(&c_name) }
        .map(|s| *s)
        .map_err(|e| format!("no function {name} ({e})"))
}

impl Fmi2 {
    pub fn resolve(library: &Library) -> Result<Fmi2, String> {
        // SAFETY: each type is the one fmi2FunctionTypes.h declares for that name.
        unsafe {
            Ok(Fmi2 {
                instantiate: symbol(library, "fmi2Instantiate")?,
                setup_experiment: symbol(library, "fmi2SetupExperiment")?,
                enter_initialization_mode: symbol(library, "fmi2EnterInitializationMode")?,
                exit_initialization_mode: symbol(library, "fmi2ExitInitializationMode")?,
                set_real: symbol(library, "fmi2SetReal")?,
                get_real: symbol(library, "fmi2GetReal")?,
                set_integer: symbol(library, "fmi2SetInteger")?,
                do_step: symbol(library, "fmi2DoStep")?,
                terminate: symbol(library, "fmi2Terminate")?,
                free_instance: symbol(library, "fmi2FreeInstance")?,
            })
        }
    }
}

impl Fmi3 {
    pub fn resolve(library: &Library) -> Result<Fmi3, String> {
        // SAFETY: each type is the one fmi3FunctionTypes.h declares for that name.
        unsafe {
            Ok(Fmi3 {
                instantiate_co_simulation: symbol(library, "fmi3InstantiateCoSimulation")?,
                enter_initialization_mode: symbol(library, "fmi3EnterInitializationMode")?,
                exit_initialization_mode: symbol(library, "fmi3ExitInitializationMode")?,
                set_float64: symbol(library, "fmi3SetFloat64")?,
                get_float64: symbol(library, "fmi3GetFloat64")?,
                set_int64: symbol(library, "fmi3SetInt64")?,
                do_step: symbol(library, "fmi3DoStep")?,
                terminate: symbol(library, "fmi3Terminate")?,
                free_instance: symbol(library, "fmi3FreeInstance")?,
            })
        }
    }
}
