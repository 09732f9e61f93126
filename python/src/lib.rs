//! `imp_cosim`: a participant of a system on the bus written in Python (docs/sdk.md). A
//! participant is any object with a `ports` list and a `step(t, inputs, outputs)` method (and
//! optionally `setup(run)`); [`run`] serves it on the Rust SDK's runtime (`imp_sdk`), so it
//! has every fault path of a built-in participant. The interpreter lock is released while the
//! participant waits for its next tick, and taken for each step.
//!
//! `inputs` and `outputs` are numpy float64 arrays, the same two arrays for the whole run: tick
//! after tick their values are replaced in place, so the SDK allocates nothing per tick. The
//! values are copied in and out (a memcpy of the slots) rather than lent as a view of the
//! loaned sample, because an array kept past its tick (appended to a list, say) would then
//! read the next tick's sample or memory given back to the bus. A participant with
//! `by_name = True` gets two dicts instead, port name → float (an array port: a numpy array),
//! built each tick; what it leaves in the outputs dict is checked and sent.

mod scenario;

use std::collections::HashMap;
use std::ops::Range;

use imp_sdk::{Participant, Port, PortKind, PortType, SdkError, SeatEnvironment, StepError};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PySystemExit, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyString};

create_exception!(
    imp_cosim,
    Error,
    PyException,
    "What ended a participant's run early, other than its own step's exception."
);
create_exception!(
    imp_cosim,
    RefusedError,
    Error,
    "Bad input, nothing ran: the ports, the run's settings, or the port list the run refused."
);
create_exception!(
    imp_cosim,
    BusError,
    Error,
    "The run failed on the bus: the orchestrator gone, a time-out, a shared-memory error."
);
create_exception!(
    imp_cosim,
    OutputError,
    Error,
    "The step wrote an output the bus cannot carry: NaN or infinite; by name, also one taken out, one of another name, a non-number, or an array of another length."
);
create_exception!(
    imp_cosim,
    Terminated,
    Error,
    "SIGTERM ended the participant (SIGINT raises KeyboardInterrupt); `signal` holds the number."
);

/// One port: made by [`input`] or [`output`].
#[pyclass(frozen, name = "Port", module = "imp_cosim")]
#[derive(Clone)]
struct PyPort {
    port: Port,
}

#[pymethods]
impl PyPort {
    #[getter]
    fn name(&self) -> &str {
        &self.port.name
    }

    /// `"input"` or `"output"`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.port.kind.as_str()
    }

    #[getter]
    fn unit(&self) -> Option<&str> {
        self.port.unit.as_deref()
    }

    #[getter]
    fn start(&self) -> Vec<f64> {
        self.port.start.clone()
    }

    /// The number of f64 values: 1 for a scalar.
    #[getter]
    fn len(&self) -> usize {
        self.port.ty.len()
    }

    #[getter]
    fn feedthrough(&self) -> bool {
        self.port.feedthrough
    }

    fn __repr__(&self) -> String {
        let mut text = format!("{}({:?}", self.kind(), self.port.name);
        if let Some(unit) = &self.port.unit {
            text += &format!(", unit={unit:?}");
        }
        if let PortType::Array(len) = self.port.ty {
            text += &format!(", len={len}");
        }
        if self.port.feedthrough {
            text += ", feedthrough=True";
        }
        text + ")"
    }
}

fn port(mut port: Port, start: f64, len: Option<usize>, feedthrough: bool) -> PyResult<PyPort> {
    if port.name.is_empty() {
        return Err(PyValueError::new_err("a port needs a name"));
    }
    if !start.is_finite() {
        return Err(PyValueError::new_err(format!(
            "port `{}`: start is {start}; the bus takes finite values only",
            port.name
        )));
    }
    port.start = vec![start];
    port.feedthrough = feedthrough;
    if let Some(len) = len {
        if len == 0 {
            return Err(PyValueError::new_err(format!(
                "port `{}`: an array needs len ≥ 1",
                port.name
            )));
        }
        port = port.array(len);
    }
    Ok(PyPort { port })
}

/// An input: its value `start` until its source sends one (for the whole run when it is not
/// connected); `len` makes it an array of that many values.
#[pyfunction]
#[pyo3(signature = (name, unit = None, start = 0.0, len = None))]
fn input(name: &str, unit: Option<&str>, start: f64, len: Option<usize>) -> PyResult<PyPort> {
    port(Port::input(name, unit, start), start, len, false)
}

/// An output: `start` before the first step; with `feedthrough` its value answers the same
/// tick's inputs, without it the value is the participant's state at the start of the tick.
#[pyfunction]
#[pyo3(signature = (name, unit = None, start = 0.0, len = None, feedthrough = false))]
fn output(
    name: &str,
    unit: Option<&str>,
    start: f64,
    len: Option<usize>,
    feedthrough: bool,
) -> PyResult<PyPort> {
    port(Port::state_output(name, unit), start, len, feedthrough)
}

/// A step function with its ports: what `@participant(ports)` makes of a function.
#[pyclass(frozen, name = "FunctionParticipant", module = "imp_cosim")]
struct FunctionParticipant {
    #[pyo3(get)]
    ports: Py<PyAny>,
    /// Whether `step` reads and writes dicts by port name instead of arrays.
    #[pyo3(get)]
    by_name: bool,
    function: Py<PyAny>,
}

#[pymethods]
impl FunctionParticipant {
    fn step(
        &self,
        py: Python<'_>,
        t: f64,
        inputs: Bound<'_, PyAny>,
        outputs: Bound<'_, PyAny>,
    ) -> PyResult<()> {
        self.function.bind(py).call1((t, inputs, outputs)).map(drop)
    }

    /// The decorated function stays callable as it was.
    #[pyo3(signature = (*args, **kwargs))]
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        args: &Bound<'py, pyo3::types::PyTuple>,
        kwargs: Option<&Bound<'py, pyo3::types::PyDict>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.function.bind(py).call(args, kwargs)
    }
}

/// `@participant(ports)` over `def step(t, inputs, outputs)`: a participant without state of
/// its own beyond what the function closes over.
#[pyclass(frozen, name = "ParticipantDecorator", module = "imp_cosim")]
struct ParticipantDecorator {
    ports: Py<PyAny>,
    by_name: bool,
}

#[pymethods]
impl ParticipantDecorator {
    fn __call__(
        &self,
        py: Python<'_>,
        function: Bound<'_, PyAny>,
    ) -> PyResult<FunctionParticipant> {
        if !function.is_callable() {
            return Err(PyTypeError::new_err(
                "@participant(ports) decorates a function step(t, inputs, outputs)",
            ));
        }
        Ok(FunctionParticipant {
            ports: self.ports.clone_ref(py),
            by_name: self.by_name,
            function: function.unbind(),
        })
    }
}

/// Makes a participant of a step function: `@imp_cosim.participant([input(...), output(...)])`;
/// with `by_name=True` the function gets dicts by port name instead of arrays.
#[pyfunction]
#[pyo3(signature = (ports, by_name = false))]
fn participant(ports: Bound<'_, PyAny>, by_name: bool) -> PyResult<ParticipantDecorator> {
    port_list(&ports)?;
    Ok(ParticipantDecorator {
        ports: ports.unbind(),
        by_name,
    })
}

/// The run's settings as `setup(run)` sees them.
#[pyclass(frozen, name = "Run", module = "imp_cosim")]
struct PyRun {
    #[pyo3(get)]
    run_id: String,
    /// The participant's name in the system.
    #[pyo3(get)]
    name: String,
    /// The bus step [s]: tick k is at t = k · step_s.
    #[pyo3(get)]
    step_s: f64,
    /// `"realtime"` or `"afap"`.
    #[pyo3(get)]
    pacing: String,
}

/// A Python participant as an `imp_sdk::Participant`: its calls take the interpreter lock,
/// and the first Python exception is kept, to be raised again when the run has ended.
struct Bridge {
    object: Py<PyAny>,
    ports: Vec<Port>,
    values: Values,
    raised: Option<PyErr>,
}

/// How `step` sees the tick's values.
enum Values {
    /// Two float64 arrays, one slot per value, replaced in place every tick.
    Arrays {
        inputs: Py<PyArray1<f64>>,
        outputs: Py<PyArray1<f64>>,
    },
    /// Two dicts by port name, built every tick.
    ByName {
        inputs: Vec<NamedSlots>,
        outputs: Vec<NamedSlots>,
    },
}

/// One port's slots among the inputs or the outputs.
struct NamedSlots {
    name: Py<PyString>,
    slots: Range<usize>,
    array: bool,
}

/// Every port of `kind` with its slots, in declared order.
fn named_slots(py: Python<'_>, ports: &[Port], kind: PortKind) -> Vec<NamedSlots> {
    let mut at = 0;
    ports
        .iter()
        .filter(|port| port.kind == kind)
        .map(|port| {
            let slots = at..at + port.ty.len();
            at = slots.end;
            NamedSlots {
                name: PyString::new(py, &port.name).unbind(),
                slots,
                array: matches!(port.ty, PortType::Array(_)),
            }
        })
        .collect()
}

/// A dict of `named`'s values: floats, numpy arrays for array ports.
fn values_by_name<'py>(
    py: Python<'py>,
    named: &[NamedSlots],
    values: &[f64],
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for port in named {
        let slots = &values[port.slots.clone()];
        match port.array {
            true => dict.set_item(port.name.bind(py), PyArray1::from_slice(py, slots))?,
            false => dict.set_item(port.name.bind(py), PyFloat::new(py, slots[0]))?,
        }
    }
    Ok(dict)
}

/// Reads the outputs back from the dict the step wrote: every output present, a number for a
/// scalar, as many numbers as the port has for an array, no other key.
fn outputs_by_name(
    py: Python<'_>,
    named: &[NamedSlots],
    dict: &Bound<'_, PyDict>,
    outputs: &mut [f64],
) -> Result<(), String> {
    for port in named {
        let name = port.name.bind(py);
        let value = dict
            .get_item(name)
            .map_err(|e| e.to_string())?
            .ok_or_else(|| format!("output `{name}` was taken out of the outputs"))?;
        let slots = &mut outputs[port.slots.clone()];
        if port.array {
            // The array it was given (written in place), another array, or a sequence.
            let values: PyArrayLike1<f64, AllowTypeChange> = value.extract().map_err(|_| {
                format!(
                    "output `{name}` must be {} numbers, got {value:?}",
                    slots.len()
                )
            })?;
            let values = values.as_array();
            if values.len() != slots.len() {
                return Err(format!(
                    "output `{name}` has {} values; the port has {}",
                    values.len(),
                    slots.len()
                ));
            }
            slots
                .iter_mut()
                .zip(values)
                .for_each(|(slot, v)| *slot = *v);
        } else {
            slots[0] = value
                .extract()
                .map_err(|_| format!("output `{name}` must be a number, got {value:?}"))?;
        }
    }
    if dict.len() != named.len() {
        let known: Vec<String> = named.iter().map(|p| p.name.to_string()).collect();
        let stranger = dict
            .keys()
            .iter()
            .map(|key| key.to_string())
            .find(|key| !known.contains(key))
            .unwrap_or_default();
        return Err(format!(
            "`{stranger}` is no output of this participant (outputs: {})",
            known.join(", ")
        ));
    }
    Ok(())
}

/// Keeps the participant's exception in `raised`, to be raised again when the run has ended;
/// returns its text for the bus's message.
fn keep(py: Python<'_>, raised: &mut Option<PyErr>, error: PyErr) -> StepError {
    let name = error
        .get_type(py)
        .name()
        .map_or_else(|_| "exception".to_string(), |name| name.to_string());
    let text = match error.value(py).str() {
        Ok(message) if !message.to_string_lossy().is_empty() => {
            format!("{name}: {}", message.to_string_lossy())
        }
        _ => name,
    };
    *raised = Some(error);
    text.into()
}

impl Participant for Bridge {
    fn ports(&self) -> Vec<Port> {
        self.ports.clone()
    }

    fn setup(&mut self, environment: &SeatEnvironment) -> Result<(), StepError> {
        Python::attach(|py| {
            let object = self.object.bind(py);
            let outcome = match object.hasattr("setup") {
                Ok(false) => return Ok(()),
                Ok(true) => PyRun {
                    run_id: environment.run_id.clone(),
                    name: environment.name.clone(),
                    step_s: environment.step_s,
                    pacing: environment.pacing.to_string(),
                }
                .into_pyobject(py)
                .and_then(|run| object.call_method1("setup", (run,))),
                Err(error) => Err(error),
            };
            outcome
                .map(drop)
                .map_err(|error| keep(py, &mut self.raised, error))
        })
    }

    fn step(&mut self, t_s: f64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        Python::attach(|py| {
            let Bridge {
                object,
                values,
                raised,
                ..
            } = self;
            let object = object.bind(py);
            match values {
                Values::Arrays {
                    inputs: input_array,
                    outputs: output_array,
                } => {
                    let (input_array, output_array) = (input_array.bind(py), output_array.bind(py));
                    input_array
                        .try_readwrite()
                        .map_err(|e| format!("the inputs array is in use: {e}"))?
                        .as_slice_mut()
                        .map_err(|e| e.to_string())?
                        .copy_from_slice(inputs);
                    object
                        .call_method1("step", (t_s, input_array, output_array))
                        .map_err(|error| keep(py, raised, error))?;
                    outputs.copy_from_slice(
                        output_array
                            .try_readonly()
                            .map_err(|e| format!("the outputs array is in use: {e}"))?
                            .as_slice()
                            .map_err(|e| e.to_string())?,
                    );
                    Ok(())
                }
                Values::ByName {
                    inputs: input_ports,
                    outputs: output_ports,
                } => {
                    let called = values_by_name(py, input_ports, inputs).and_then(|ins| {
                        let outs = values_by_name(py, output_ports, outputs)?;
                        object.call_method1("step", (t_s, ins, &outs))?;
                        Ok(outs)
                    });
                    let outs = called.map_err(|error| keep(py, raised, error))?;
                    Ok(outputs_by_name(py, output_ports, &outs, outputs)?)
                }
            }
        })
    }
}

/// The ports of `participant.ports` (a list, or a method returning one).
fn declared_ports(participant: &Bound<'_, PyAny>) -> PyResult<Vec<Port>> {
    let ports = participant.getattr("ports").map_err(|_| {
        PyTypeError::new_err(
            "a participant needs `ports`: a list of imp_cosim.input(...) and imp_cosim.output(...)",
        )
    })?;
    let ports = match ports.is_callable() {
        true => ports.call0()?,
        false => ports,
    };
    port_list(&ports)
}

/// The ports of a list of `input(...)` and `output(...)`.
fn port_list(ports: &Bound<'_, PyAny>) -> PyResult<Vec<Port>> {
    ports
        .try_iter()?
        .map(|item| {
            let item = item?;
            item.cast::<PyPort>()
                .map(|port| port.get().port.clone())
                .map_err(|_| {
                    PyTypeError::new_err(format!(
                        "ports: {} is not an imp_cosim.input(...) or imp_cosim.output(...)",
                        item.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                    ))
                })
        })
        .collect()
}

/// The Python exception for an SDK error that is not the participant's own.
fn exception(py: Python<'_>, error: &SdkError) -> PyErr {
    match error {
        SdkError::Bus(imp_sdk::BusError::Terminated(signal)) if *signal == libc::SIGINT => {
            PyKeyboardInterrupt::new_err(error.to_string())
        }
        SdkError::Bus(imp_sdk::BusError::Terminated(signal)) => {
            let raised = Terminated::new_err(error.to_string());
            let _ = raised.value(py).setattr("signal", *signal);
            raised
        }
        SdkError::Ports(_)
        | SdkError::Setup(_)
        | SdkError::Environment(_)
        | SdkError::Bus(imp_sdk::BusError::Refused(_)) => RefusedError::new_err(error.to_string()),
        SdkError::Step { .. } => OutputError::new_err(error.to_string()),
        SdkError::Bus(_) => BusError::new_err(error.to_string()),
    }
}

/// Serves `participant` in the run its environment names (the `IMP_*` variables the
/// orchestrator sets, or `env` in their place), tick by tick, until the run ends. Raises the
/// participant's own exception if its step raised one (with a note naming the tick),
/// `RefusedError` for bad input (an exception of `setup` its cause), `BusError` for a failed run, `KeyboardInterrupt` for SIGINT
/// and `Terminated` for SIGTERM.
#[pyfunction]
#[pyo3(signature = (participant, env = None))]
fn run(
    py: Python<'_>,
    participant: Bound<'_, PyAny>,
    env: Option<HashMap<String, String>>,
) -> PyResult<()> {
    let ports = declared_ports(&participant)?;
    let environment = SeatEnvironment::from_vars(|key| match &env {
        Some(env) => env.get(key).cloned(),
        None => std::env::var(key).ok(),
    })
    .map_err(|e| RefusedError::new_err(format!("environment: {e}")))?;
    // One slot per value, an array port's elements in order, each at its start value.
    let starts = |kind| {
        let ports = ports.iter().filter(move |p| p.kind == kind);
        ports
            .flat_map(|p| p.start.iter().copied())
            .collect::<Vec<f64>>()
    };
    let by_name = match participant.getattr("by_name") {
        Ok(flag) => flag.is_truthy()?,
        Err(_) => false,
    };
    let values = match by_name {
        true => Values::ByName {
            inputs: named_slots(py, &ports, PortKind::Input),
            outputs: named_slots(py, &ports, PortKind::Output),
        },
        false => Values::Arrays {
            inputs: PyArray1::from_vec(py, starts(PortKind::Input)).unbind(),
            outputs: PyArray1::from_vec(py, starts(PortKind::Output)).unbind(),
        },
    };
    let mut bridge = Bridge {
        object: participant.unbind(),
        ports,
        values,
        raised: None,
    };
    let outcome = py.detach(|| imp_sdk::run(&mut bridge, &environment));
    match (outcome, bridge.raised.take()) {
        (Ok(()), _) => Ok(()),
        (Err(error @ SdkError::Setup(_)), Some(raised)) => {
            // The participant refused the run's settings: bad input, with its reason as cause.
            let refused = RefusedError::new_err(error.to_string());
            refused.set_cause(py, Some(raised));
            Err(refused)
        }
        (Err(error), Some(raised)) => {
            // Python 3.11 and later show notes under the traceback; older ones have none.
            let _ = raised
                .value(py)
                .call_method1("add_note", (error.to_string(),));
            Err(raised)
        }
        (Err(error), None) => Err(exception(py, &error)),
    }
}

/// [`run`], then the exit status a shell expects: returns on a completed run; otherwise
/// prints what ended it on stderr and raises `SystemExit` with 2 for bad input, 130 for
/// SIGINT, 128 + the signal for SIGTERM, 1 for anything else.
#[pyfunction]
fn main(py: Python<'_>, participant: Bound<'_, PyAny>) -> PyResult<()> {
    let Err(error) = run(py, participant, None) else {
        return Ok(());
    };
    let code: i32 = if error.is_instance_of::<RefusedError>(py) {
        imp_sdk::EXIT_BAD_INPUT.into()
    } else if error.is_instance_of::<PyKeyboardInterrupt>(py) {
        128 + libc::SIGINT
    } else if error.is_instance_of::<Terminated>(py) {
        error
            .value(py)
            .getattr("signal")
            .and_then(|signal| signal.extract::<i32>())
            .map_or(1, |signal| 128 + signal)
    } else {
        1
    };
    if error.is_instance_of::<PyKeyboardInterrupt>(py) {
        // Raised by the bus's wait or by Python inside a step: the same one line either way.
        eprintln!("error: {}", imp_sdk::BusError::Terminated(libc::SIGINT));
    } else if error.is_instance_of::<Error>(py) {
        eprintln!("error: {}", error.value(py));
    } else {
        error.print(py);
    }
    Err(PySystemExit::new_err(code))
}

#[pymodule]
fn imp_cosim(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<PyPort>()?;
    module.add_class::<PyRun>()?;
    module.add_class::<FunctionParticipant>()?;
    module.add_class::<ParticipantDecorator>()?;
    module.add_function(wrap_pyfunction!(participant, module)?)?;
    module.add_function(wrap_pyfunction!(input, module)?)?;
    module.add_function(wrap_pyfunction!(output, module)?)?;
    module.add_function(wrap_pyfunction!(run, module)?)?;
    module.add_function(wrap_pyfunction!(main, module)?)?;
    module.add_function(wrap_pyfunction!(scenario::run_scenario, module)?)?;
    let py = module.py();
    module.add("Error", py.get_type::<Error>())?;
    module.add("RefusedError", py.get_type::<RefusedError>())?;
    module.add("BusError", py.get_type::<BusError>())?;
    module.add("OutputError", py.get_type::<OutputError>())?;
    module.add("Terminated", py.get_type::<Terminated>())?;
    Ok(())
}
