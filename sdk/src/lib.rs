//! A participant of a system on the bus in a few lines (docs/sdk.md): declare its ports, write
//! its step, and [`main`] (or [`run`]) does the rest: it reads the run's settings from the
//! environment the orchestrator gives it, joins the run with the port list, answers every tick
//! in lock-step, paced as the run is, watches for the orchestrator's death and for
//! SIGINT/SIGTERM, and ends with the exit status a shell expects.
//!
//! ```no_run
//! use imp_sdk::{Participant, Port, StepError};
//!
//! /// Passes its input on, doubled, within the same tick.
//! struct Doubler;
//!
//! impl Participant for Doubler {
//!     fn ports(&self) -> Vec<Port> {
//!         vec![Port::input("u", None, 0.0), Port::feedthrough_output("y", None)]
//!     }
//!
//!     fn step(&mut self, _t_s: f64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
//!         outputs[0] = 2.0 * inputs[0];
//!         Ok(())
//!     }
//! }
//!
//! fn main() -> std::process::ExitCode {
//!     imp_sdk::main(Doubler)
//! }
//! ```
//!
//! The participant runs on the same runtime as the built-in ones (`imp_bus::system`), so it
//! has every fault path they have.

use std::process::ExitCode;
use std::time::Duration;

use imp_bus::system::{Request, SeatOptions, SystemParticipant};
use imp_bus::RunId;
use imp_system::{fingerprint, port_list, Location, Master, System};

pub use imp_bus::system::SeatEnvironment;
pub use imp_bus::{BusError, WaitSettings, WaitStrategy};
pub use imp_system::{Port, PortKind, PortType, StepError};

/// One participant: its ports and its step.
pub trait Participant {
    /// Its ports. `step` sees the inputs, and writes the outputs, in this order, an array port
    /// taking as many slots as it has elements. Parameters are not ports of an SDK participant:
    /// it takes its settings as its program does (arguments, files).
    fn ports(&self) -> Vec<Port>;

    /// Called once before joining, with the run's settings (its bus step among them), for a
    /// participant that discretises with the step.
    fn setup(&mut self, environment: &SeatEnvironment) -> Result<(), StepError> {
        let _ = environment;
        Ok(())
    }

    /// Tick k, at `t_s` = k · step: `inputs` hold the tick's input values. Write the outputs
    /// with direct feedthrough of tick k, and those without (the state) of tick k+1, i.e.
    /// after this step. `outputs` holds what was written last (the start values at first);
    /// a slot not written keeps its value. A non-finite output ends the run, naming it.
    fn step(&mut self, t_s: f64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError>;
}

/// A participant from its ports and a closure `step(t_s, inputs, outputs)`.
pub fn from_fn<F>(ports: Vec<Port>, step: F) -> impl Participant
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), StepError>,
{
    struct FnParticipant<F> {
        ports: Vec<Port>,
        step: F,
    }
    impl<F> Participant for FnParticipant<F>
    where
        F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), StepError>,
    {
        fn ports(&self) -> Vec<Port> {
            self.ports.clone()
        }
        fn step(&mut self, t_s: f64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
            (self.step)(t_s, inputs, outputs)
        }
    }
    FnParticipant { ports, step }
}

/// Why a participant did not serve its run to the end.
#[derive(Debug, thiserror::Error)]
pub enum SdkError {
    /// Its ports are not a valid port list (nothing joined).
    #[error("{0}")]
    Ports(String),
    /// The participant's `setup` refused the run's settings (nothing joined).
    #[error("setup: {0}")]
    Setup(String),
    /// The run's settings are missing or malformed (nothing joined).
    #[error("environment: {0}")]
    Environment(String),
    /// Its step failed or wrote a non-finite output, at this tick.
    #[error("participant `{participant}` at tick {tick}: {message}")]
    Step {
        participant: String,
        tick: u64,
        message: String,
    },
    #[error("{0}")]
    Bus(#[from] BusError),
}

/// Exit status for bad input (ports, environment, a refused port list): nothing ran.
pub const EXIT_BAD_INPUT: u8 = 2;

impl SdkError {
    /// The exit status: 2 for bad input, 128 + the signal for SIGINT/SIGTERM, 1 otherwise.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            SdkError::Ports(_)
            | SdkError::Setup(_)
            | SdkError::Environment(_)
            | SdkError::Bus(BusError::Refused(_)) => ExitCode::from(EXIT_BAD_INPUT),
            SdkError::Bus(BusError::Terminated(signal)) => ExitCode::from(128 + *signal as u8),
            _ => ExitCode::FAILURE,
        }
    }

    /// The SIGINT or SIGTERM that ended the participant.
    pub fn signal(&self) -> Option<i32> {
        match self {
            SdkError::Bus(BusError::Terminated(signal)) => Some(*signal),
            _ => None,
        }
    }
}

/// How long [`run`] waits for the run to appear and admit the participant.
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(60);

/// Serves `participant` in the run `environment` names, tick by tick, until the orchestrator's
/// Stop (`Ok`) or the first fault.
pub fn run<P: Participant + ?Sized>(
    participant: &mut P,
    environment: &SeatEnvironment,
) -> Result<(), SdkError> {
    participant
        .setup(environment)
        .map_err(|e| SdkError::Setup(e.to_string()))?;
    let ports = participant.ports();
    let (input_len, outputs_start, slot_names) = layout(&environment.name, &ports)?;
    let options = SeatOptions {
        run_id: RunId::new(&environment.run_id)
            .map_err(|e| SdkError::Environment(format!("{}: {e}", SeatEnvironment::RUN_ID)))?,
        name: environment.name.clone(),
        ports: port_list(&ports),
        fingerprint: fingerprint(&ports),
        input_len,
        outputs_start,
        join_timeout: JOIN_TIMEOUT,
        wait: environment.wait,
        pacing: environment.pacing,
        dt_ns: environment.step_ns(),
    };
    let mut seat = SystemParticipant::join(options)?;
    let mut failure = None;
    let served = seat.serve(|request, outputs| {
        let Request::Step { tick, inputs, .. } = request else {
            // Tick 0's outputs without feedthrough are the start values, already in place.
            return Ok(());
        };
        let t_s = tick as f64 * environment.step_s;
        let outcome = participant
            .step(t_s, inputs, outputs)
            .map_err(|e| e.to_string())
            .and_then(|()| match outputs.iter().position(|v| !v.is_finite()) {
                Some(slot) => Err(format!(
                    "output `{}` is {}: the bus takes finite values only",
                    slot_names[slot], outputs[slot]
                )),
                None => Ok(()),
            });
        outcome.map_err(|message| {
            let error = SdkError::Step {
                participant: environment.name.clone(),
                tick,
                message,
            };
            let text = error.to_string();
            failure = Some(error);
            text
        })
    });
    match (served, failure) {
        (Ok(()), _) => Ok(()),
        (Err(_), Some(step)) => Err(step),
        (Err(bus), None) => Err(bus.into()),
    }
}

/// Reads the run's settings from the environment, serves `participant`, prints what ended it
/// early on stderr and returns the exit status: 0 when the run completed.
pub fn main<P: Participant>(mut participant: P) -> ExitCode {
    let outcome = SeatEnvironment::from_vars(|key| std::env::var(key).ok())
        .map_err(SdkError::Environment)
        .and_then(|environment| run(&mut participant, &environment));
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error}");
            error.exit_code()
        }
    }
}

/// The number of input values, the outputs' start values and a name per output slot
/// (`port` or `port[i]`), after checking the ports as the system model does.
fn layout(name: &str, ports: &[Port]) -> Result<(usize, Vec<f64>, Vec<String>), SdkError> {
    if let Some(port) = ports.iter().find(|p| p.kind == PortKind::Parameter) {
        return Err(SdkError::Ports(format!(
            "`{}` is a parameter: an SDK participant declares inputs and outputs only",
            port.name
        )));
    }
    let alone = System {
        participants: vec![imp_system::Participant {
            name: name.to_string(),
            kind: "sdk".into(),
            ports: ports.to_vec(),
            location: Location::new("the participant's ports", None),
        }],
        connections: Vec::new(),
        master: Master::default(),
    };
    alone.plan().map_err(|e| SdkError::Ports(e.to_string()))?;
    let input_len = ports
        .iter()
        .filter(|p| p.kind == PortKind::Input)
        .map(|p| p.ty.len())
        .sum();
    let outputs = || ports.iter().filter(|p| p.kind == PortKind::Output);
    let start = outputs().flat_map(|p| p.start.iter().copied()).collect();
    let names = outputs()
        .flat_map(|p| match p.ty {
            PortType::Scalar => vec![p.name.clone()],
            PortType::Array(len) => (0..len).map(|i| format!("{}[{i}]", p.name)).collect(),
        })
        .collect();
    Ok((input_len, start, names))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_port_declared_twice_is_refused_before_joining() {
        let ports = vec![
            Port::input("u", None, 0.0),
            Port::feedthrough_output("u", None),
        ];
        let error = layout("twice", &ports).unwrap_err();
        assert!(matches!(error, SdkError::Ports(_)), "{error}");
        assert!(error.to_string().contains("`u` twice"), "{error}");
        assert_eq!(error.exit_code(), ExitCode::from(EXIT_BAD_INPUT));
    }

    #[test]
    fn outputs_are_laid_out_in_declared_order_with_array_slots_named() {
        let ports = vec![
            Port::state_output("x", None).array(2),
            Port::input("u", None, 0.5).array(3),
            Port {
                start: vec![7.0],
                ..Port::feedthrough_output("y", Some("m"))
            },
        ];
        let (inputs, start, names) = layout("p", &ports).unwrap();
        assert_eq!(inputs, 3);
        assert_eq!(start, [0.0, 0.0, 7.0]);
        assert_eq!(names, ["x[0]", "x[1]", "y"]);
    }

    #[test]
    fn parameters_and_missing_settings_are_bad_input() {
        let error = layout("p", &[Port::parameter("gain", None, 1.0)]).unwrap_err();
        assert!(
            error.to_string().contains("`gain` is a parameter"),
            "{error}"
        );
        let error = SeatEnvironment::from_vars(|key| match key {
            SeatEnvironment::STEP_S => Some("fast".into()),
            _ => Some("x".into()),
        })
        .unwrap_err();
        assert!(error.contains("IMP_STEP_S=fast"), "{error}");
        let error = SeatEnvironment::from_vars(|_| None).unwrap_err();
        assert!(error.contains("is not set"), "{error}");
    }
}
