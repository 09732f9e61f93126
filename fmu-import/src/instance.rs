//! One instance of an FMU's model: instantiate, initialise, set/get, doStep, terminate, free.

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::PathBuf;
use std::sync::Mutex;

use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_LOCAL, RTLD_NOW};

use crate::api::{self, Fmi2, Fmi2CallbackFunctions, Fmi3, Status, ValueReference};
use crate::{Fmu, FmuError, Variable, VariableType};

const OK_OR_WARNING: Status = 1;
const FATAL: Status = 4;
/// How many of the FMU's latest log messages a failure report quotes.
const LOG_KEPT: usize = 8;
/// fmi2Type fmi2CoSimulation.
const FMI2_CO_SIMULATION: i32 = 1;

/// A value to set: Float64/Real, or Int64/Integer/Enumeration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Float(f64),
    Integer(i64),
}

/// What the FMU logged; its callbacks get a pointer to it as their environment.
#[derive(Default)]
struct LogSink {
    messages: Mutex<Vec<String>>,
}

impl LogSink {
    fn push(&self, status: Status, category: *const c_char, message: *const c_char) {
        let text = |s: *const c_char| {
            if s.is_null() {
                String::new()
            } else {
                // SAFETY: the FMU passes NUL-terminated strings valid for the call.
                unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
            }
        };
        let category = text(category);
        let separator = if category.is_empty() { "" } else { " " };
        // One line per message, so that a report's last line holds all of it.
        let message = text(message)
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ");
        let line = format!(
            "[{}{separator}{category}] {message}",
            api::status_name(status)
        );
        if let Ok(mut messages) = self.messages.lock() {
            // The latest ones explain a failure; an FMU that logs every step must not grow this.
            if messages.len() == LOG_KEPT {
                messages.remove(0);
            }
            messages.push(line);
        }
    }

    fn take(&self) -> Vec<String> {
        self.messages
            .lock()
            .map(|mut m| std::mem::take(&mut *m))
            .unwrap_or_default()
    }
}

unsafe extern "C" fn fmi2_logger(
    environment: *mut c_void,
    _instance_name: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: `environment` is the LogSink the instance owns for its whole life.
    if let Some(sink) = unsafe { environment.cast::<LogSink>().as_ref() } {
        sink.push(status, category, message);
    }
}

unsafe extern "C" fn fmi3_log_message(
    environment: *mut c_void,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: as in fmi2_logger.
    if let Some(sink) = unsafe { environment.cast::<LogSink>().as_ref() } {
        sink.push(status, category, message);
    }
}

unsafe extern "C" fn allocate_memory(count: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc has no preconditions.
    unsafe { libc::calloc(count, size) }
}

unsafe extern "C" fn free_memory(pointer: *mut c_void) {
    // SAFETY: `pointer` came from allocate_memory (calloc) or is null.
    unsafe { libc::free(pointer) }
}

enum Functions {
    V2(Fmi2),
    V3(Fmi3),
}

/// Where the instance is in the standard's state machine, as far as cleanup needs it.
#[derive(PartialEq)]
enum Phase {
    Instantiated,
    Initialised,
    Terminated,
    /// A call returned Fatal: FMI 2.0 allows no further call, FMI 3.0 only freeing.
    Fatal,
}

/// An instantiated model. Dropping it terminates (if initialised) and frees it.
pub struct Instance<'f> {
    fmu: &'f Fmu,
    functions: Functions,
    handle: *mut c_void,
    phase: Phase,
    sink: Box<LogSink>,
    /// FMI 2.0 keeps a pointer to the callbacks.
    _callbacks: Option<Box<Fmi2CallbackFunctions>>,
    // Dropped after the instance is freed (fields drop after `Drop::drop`).
    _library: Library,
    _preloaded: Vec<Library>,
}

fn load(fmu: &Fmu, path: &std::path::Path, flags: i32) -> Result<Library, FmuError> {
    // SAFETY: loading a library runs its initialisers: the FMU's (or a library it needs) code,
    // which the user chose to run.
    unsafe { Library::open(Some(path), flags) }.map_err(|e| {
        let mut message = e.to_string();
        if message.contains("undefined symbol") {
            message.push_str(
                "; the binary expects a library it does not link to be loaded first: preload \
                 that library (docs/fmi.md, \"Preloading libraries\")",
            );
        }
        FmuError::Load {
            fmu: fmu.name.clone(),
            library: path.display().to_string(),
            message,
        }
    })
}

impl<'f> Instance<'f> {
    pub(crate) fn new(
        fmu: &'f Fmu,
        instance_name: &str,
        preload: &[PathBuf],
    ) -> Result<Instance<'f>, FmuError> {
        let preloaded = preload
            .iter()
            .map(|path| load(fmu, path, RTLD_NOW | RTLD_GLOBAL))
            .collect::<Result<Vec<_>, _>>()?;
        let library = load(fmu, &fmu.binary, RTLD_NOW | RTLD_LOCAL)?;
        let md = &fmu.model_description;
        let load_error = |message: String| FmuError::Load {
            fmu: fmu.name.clone(),
            library: fmu.binary.display().to_string(),
            message,
        };
        let functions = match md.fmi_version {
            crate::FmiVersion::V2 => Functions::V2(Fmi2::resolve(&library).map_err(load_error)?),
            crate::FmiVersion::V3 => Functions::V3(Fmi3::resolve(&library).map_err(load_error)?),
        };
        let c_string = |text: &str| CString::new(text).unwrap_or_default();
        let name = c_string(instance_name);
        let token = c_string(&md.instantiation_token);
        let resources = fmu.directory().join("resources");
        let sink = Box::new(LogSink::default());
        let environment = (&*sink as *const LogSink).cast_mut().cast::<c_void>();
        let mut callbacks = None;
        let (handle, call) = match &functions {
            Functions::V2(f) => {
                let location = c_string(&format!("file://{}", resources.display()));
                let boxed = Box::new(Fmi2CallbackFunctions {
                    logger: fmi2_logger,
                    allocate_memory,
                    free_memory,
                    step_finished: None,
                    component_environment: environment,
                });
                // SAFETY: valid NUL-terminated strings and callbacks that outlive the instance.
                let handle = unsafe {
                    (f.instantiate)(
                        name.as_ptr(),
                        FMI2_CO_SIMULATION,
                        token.as_ptr(),
                        location.as_ptr(),
                        &*boxed,
                        0,
                        1,
                    )
                };
                callbacks = Some(boxed);
                (handle, "fmi2Instantiate")
            }
            Functions::V3(f) => {
                let path = c_string(&format!("{}/", resources.display()));
                // SAFETY: valid strings, no intermediate variables, a callback and environment
                // that outlive the instance.
                let handle = unsafe {
                    (f.instantiate_co_simulation)(
                        name.as_ptr(),
                        token.as_ptr(),
                        path.as_ptr(),
                        false,
                        true,
                        false,
                        false,
                        std::ptr::null(),
                        0,
                        environment,
                        fmi3_log_message,
                        std::ptr::null(),
                    )
                };
                (handle, "fmi3InstantiateCoSimulation")
            }
        };
        if handle.is_null() {
            return Err(FmuError::Call {
                fmu: fmu.name.clone(),
                call: call.into(),
                status: "NULL (no instance)".into(),
                log: sink.take(),
            });
        }
        Ok(Instance {
            fmu,
            functions,
            handle,
            phase: Phase::Instantiated,
            sink,
            _callbacks: callbacks,
            _library: library,
            _preloaded: preloaded,
        })
    }

    /// Status → result; Discard, Error and Fatal are errors naming `call`.
    fn check(&mut self, call: &str, status: Status) -> Result<(), FmuError> {
        if status <= OK_OR_WARNING {
            return Ok(());
        }
        if status == FATAL {
            self.phase = Phase::Fatal;
        }
        Err(FmuError::Call {
            fmu: self.fmu.name.clone(),
            call: call.into(),
            status: api::status_name(status),
            log: self.sink.take(),
        })
    }

    /// Starts initialisation at time 0 (FMI 2.0: fmi2SetupExperiment and
    /// fmi2EnterInitializationMode). Parameters are set between this and
    /// [`Instance::exit_initialization`].
    pub fn enter_initialization(&mut self, stop_time_s: f64) -> Result<(), FmuError> {
        match &self.functions {
            Functions::V2(f) => {
                let (setup, enter) = (f.setup_experiment, f.enter_initialization_mode);
                // SAFETY: a live instance; no tolerance, start 0, stop time defined.
                let status = unsafe { setup(self.handle, 0, 0.0, 0.0, 1, stop_time_s) };
                self.check("fmi2SetupExperiment", status)?;
                // SAFETY: a live instance.
                let status = unsafe { enter(self.handle) };
                self.check("fmi2EnterInitializationMode", status)
            }
            Functions::V3(f) => {
                let enter = f.enter_initialization_mode;
                // SAFETY: a live instance; no tolerance, start 0, stop time defined.
                let status = unsafe { enter(self.handle, false, 0.0, 0.0, true, stop_time_s) };
                self.check("fmi3EnterInitializationMode", status)
            }
        }
    }

    pub fn exit_initialization(&mut self) -> Result<(), FmuError> {
        let (exit, call) = match &self.functions {
            Functions::V2(f) => (f.exit_initialization_mode, "fmi2ExitInitializationMode"),
            Functions::V3(f) => (f.exit_initialization_mode, "fmi3ExitInitializationMode"),
        };
        // SAFETY: a live instance.
        let status = unsafe { exit(self.handle) };
        self.check(call, status)?;
        self.phase = Phase::Initialised;
        Ok(())
    }

    /// Sets one variable, checking the value's kind against the variable's type.
    pub fn set(&mut self, variable: &Variable, value: Value) -> Result<(), FmuError> {
        let wrong = |expected: &str| FmuError::WrongType {
            fmu: self.fmu.name.clone(),
            name: variable.name.clone(),
            actual: variable.variable_type.clone(),
            expected: expected.into(),
        };
        let vr = [variable.value_reference];
        match (&variable.variable_type, value) {
            (VariableType::Float64, Value::Float(x)) => self.set_float64(&vr, &[x]),
            (VariableType::Float64, Value::Integer(i)) => self.set_float64(&vr, &[i as f64]),
            (VariableType::Integer | VariableType::Enumeration(_), Value::Integer(i)) => {
                self.set_integer(&vr, i)
            }
            (VariableType::Integer | VariableType::Enumeration(_), Value::Float(_)) => {
                Err(wrong("it takes an integer, not a real number"))
            }
            (VariableType::Other(_), _) => Err(wrong(
                "only Float64/Real, integers and enumerations can be set",
            )),
        }
    }

    fn set_integer(&mut self, vr: &[ValueReference], value: i64) -> Result<(), FmuError> {
        match &self.functions {
            Functions::V2(f) => {
                let set = f.set_integer;
                let narrow = i32::try_from(value).map_err(|_| FmuError::Call {
                    fmu: self.fmu.name.clone(),
                    call: "fmi2SetInteger".into(),
                    status: format!("not called: {value} does not fit a 32-bit fmi2Integer"),
                    log: Vec::new(),
                })?;
                // SAFETY: a live instance, one value reference and one value.
                let status = unsafe { set(self.handle, vr.as_ptr(), 1, &narrow) };
                self.check("fmi2SetInteger", status)
            }
            Functions::V3(f) => {
                let set = f.set_int64;
                // SAFETY: a live instance, one value reference and one value.
                let status = unsafe { set(self.handle, vr.as_ptr(), 1, &value, 1) };
                self.check("fmi3SetInt64", status)
            }
        }
    }

    /// Sets Float64/Real variables: `values[i]` to `vrs[i]`.
    pub fn set_float64(&mut self, vrs: &[ValueReference], values: &[f64]) -> Result<(), FmuError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        let (status, call) = match &self.functions {
            // SAFETY: a live instance and arrays of the length passed.
            Functions::V2(f) => (
                unsafe { (f.set_real)(self.handle, vrs.as_ptr(), vrs.len(), values.as_ptr()) },
                "fmi2SetReal",
            ),
            // SAFETY: as above; scalar variables, so one value per reference.
            Functions::V3(f) => (
                unsafe {
                    (f.set_float64)(
                        self.handle,
                        vrs.as_ptr(),
                        vrs.len(),
                        values.as_ptr(),
                        values.len(),
                    )
                },
                "fmi3SetFloat64",
            ),
        };
        self.check(call, status)
    }

    /// Reads Float64/Real variables into `values` (`values[i]` from `vrs[i]`).
    pub fn get_float64(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [f64],
    ) -> Result<(), FmuError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        let (status, call) = match &self.functions {
            // SAFETY: a live instance and arrays of the length passed.
            Functions::V2(f) => (
                unsafe { (f.get_real)(self.handle, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) },
                "fmi2GetReal",
            ),
            // SAFETY: as above; scalar variables, so one value per reference.
            Functions::V3(f) => (
                unsafe {
                    (f.get_float64)(
                        self.handle,
                        vrs.as_ptr(),
                        vrs.len(),
                        values.as_mut_ptr(),
                        values.len(),
                    )
                },
                "fmi3GetFloat64",
            ),
        };
        self.check(call, status)
    }

    /// One communication step [t, t + h) [s].
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), FmuError> {
        match &self.functions {
            Functions::V2(f) => {
                let step = f.do_step;
                // SAFETY: a live, initialised instance.
                let status = unsafe { step(self.handle, t_s, h_s, 1) };
                self.check("fmi2DoStep", status)
            }
            Functions::V3(f) => {
                let step = f.do_step;
                let (mut event, mut terminate, mut early) = (false, false, false);
                let mut last_time = 0.0;
                // SAFETY: a live, initialised instance and valid out-pointers.
                let status = unsafe {
                    step(
                        self.handle,
                        t_s,
                        h_s,
                        true,
                        &mut event,
                        &mut terminate,
                        &mut early,
                        &mut last_time,
                    )
                };
                self.check("fmi3DoStep", status)?;
                if terminate {
                    return Err(FmuError::Call {
                        fmu: self.fmu.name.clone(),
                        call: "fmi3DoStep".into(),
                        status: "OK with terminateSimulation set".into(),
                        log: self.sink.take(),
                    });
                }
                Ok(())
            }
        }
    }

    /// Terminates the simulation (the instance is freed on drop).
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        if self.phase != Phase::Initialised {
            return Ok(());
        }
        self.phase = Phase::Terminated;
        let (terminate, call) = match &self.functions {
            Functions::V2(f) => (f.terminate, "fmi2Terminate"),
            Functions::V3(f) => (f.terminate, "fmi3Terminate"),
        };
        // SAFETY: a live, initialised instance.
        let status = unsafe { terminate(self.handle) };
        self.check(call, status)
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        // A failed terminate is not reported here: the run already ended, and freeing follows.
        let _ = self.terminate();
        let free = match &self.functions {
            Functions::V2(_) if self.phase == Phase::Fatal => return,
            Functions::V2(f) => f.free_instance,
            Functions::V3(f) => f.free_instance,
        };
        // SAFETY: a live instance, freed once.
        unsafe { free(self.handle) };
    }
}
