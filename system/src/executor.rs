//! Steps a planned system in this process, tick by tick, with no allocation per tick.
//!
//! One tick k, both masters:
//! 1. every participant publishes its outputs without feedthrough (the state at t_k);
//! 2. Gauss-Seidel: in [`Plan::order`], each participant reads its inputs (the values of this
//!    tick), writes its outputs with feedthrough and advances to t_{k+1}.
//!    Jacobi: every participant first reads its inputs as they stand after step 1 (outputs with
//!    feedthrough still hold the previous tick's values, their start values at tick 0), then
//!    each writes its feedthrough outputs and advances.
//!
//! After the tick, [`Executor::outputs`] holds every output of tick k.

use crate::model::{Master, PortKind, PortRef, PortType, System};
use crate::plan::Plan;
use std::ops::Range;

/// Why a participant could not step.
pub type StepError = Box<dyn std::error::Error + Send + Sync>;

/// One participant's behaviour. Values are flat f64 slices: every port of a kind in declared
/// order, an array port taking as many slots as it has elements.
pub trait Model {
    /// Writes the outputs without feedthrough for the state at the start of `tick`. Slots of
    /// outputs with feedthrough must be left alone.
    fn publish(&mut self, tick: u64, outputs: &mut [f64]) -> Result<(), StepError>;
    /// Reads this tick's `inputs`, writes the outputs with feedthrough (and only those), and
    /// advances over one bus step.
    fn step(&mut self, tick: u64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError>;
}

/// A model that failed, with the participant named.
#[derive(Debug, thiserror::Error)]
#[error("participant `{participant}` at tick {tick}: {source}")]
pub struct ExecutorError {
    pub participant: String,
    pub tick: u64,
    pub source: StepError,
}

/// Copy `len` values from the output buffer at `from` into a participant's inputs at `to`:
/// one connection, whose ends name it when it carries a value the bus does not take.
#[derive(Debug, Clone)]
struct Copy {
    from: usize,
    to: usize,
    len: usize,
    /// Whether the ports are arrays, whose elements are named `port[i]`.
    array: bool,
    output: PortRef,
    input: PortRef,
}

/// A NaN or an infinity on a connection. Both masters stop the run with it: a value that is
/// not a number would otherwise reach the participants downstream and the trace unnoticed.
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "output `{}{}` is {value}, read by `{input}`: the bus takes finite values only",
    output.port,
    element.map_or(String::new(), |i| format!("[{i}]"))
)]
pub struct NonFiniteValue {
    pub output: PortRef,
    /// The element of an array port.
    pub element: Option<usize>,
    pub input: PortRef,
    pub value: f64,
}

impl NonFiniteValue {
    /// The run's error: the participant that wrote the value, at the tick that read it.
    pub fn at(self, tick: u64) -> ExecutorError {
        ExecutorError {
            participant: self.output.participant.clone(),
            tick,
            source: Box::new(self),
        }
    }
}

/// Where one participant's values live: its slots in the system's output buffer, its inputs'
/// start values, and which output values each of its inputs copies.
#[derive(Debug, Clone)]
pub struct SeatWiring {
    /// The participant's outputs in the system's output buffer.
    pub outputs: Range<usize>,
    /// Its outputs with direct feedthrough, relative to `outputs.start`.
    pub feedthrough: Vec<Range<usize>>,
    /// Its outputs without feedthrough (the state at t_k), relative to `outputs.start`.
    pub state: Vec<Range<usize>>,
    /// Every input value before anything is received (an unconnected one keeps it).
    pub inputs_start: Vec<f64>,
    copies: Vec<Copy>,
}

impl SeatWiring {
    /// Copies every connected input from `outputs` (the system's output buffer) into `inputs`;
    /// a connection that carries a non-finite value is the error.
    pub fn read(&self, outputs: &[f64], inputs: &mut [f64]) -> Result<(), NonFiniteValue> {
        for copy in &self.copies {
            let values = &outputs[copy.from..copy.from + copy.len];
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(NonFiniteValue {
                    output: copy.output.clone(),
                    element: copy.array.then_some(i),
                    input: copy.input.clone(),
                    value: values[i],
                });
            }
            inputs[copy.to..copy.to + copy.len].copy_from_slice(values);
        }
        Ok(())
    }
}

/// The value buffers of a planned system: one output buffer of every participant's outputs
/// (participants and ports in declaration order) and each participant's [`SeatWiring`].
#[derive(Debug, Clone)]
pub struct Wiring {
    pub seats: Vec<SeatWiring>,
    /// The output buffer before the first tick: every output's start values.
    pub outputs_start: Vec<f64>,
}

impl Wiring {
    pub fn new(system: &System, plan: &Plan) -> Wiring {
        // Start offset of every output port in the output buffer.
        let mut outputs_start = Vec::new();
        let mut output_at: Vec<Vec<usize>> = Vec::new();
        for participant in &system.participants {
            let mut at = Vec::with_capacity(participant.ports.len());
            for port in &participant.ports {
                at.push(outputs_start.len());
                if port.kind == PortKind::Output {
                    outputs_start.extend_from_slice(&port.start);
                }
            }
            output_at.push(at);
        }
        let mut seats = Vec::with_capacity(system.participants.len());
        let mut first_output = 0;
        for (p, participant) in system.participants.iter().enumerate() {
            let mut inputs_start = Vec::new();
            let mut copies = Vec::new();
            let (mut feedthrough, mut state) = (Vec::new(), Vec::new());
            for (i, port) in participant.ports.iter().enumerate() {
                match port.kind {
                    PortKind::Input => {
                        if let Some(source) = plan.sources[p][i] {
                            let producer = &system.participants[source.participant];
                            copies.push(Copy {
                                from: output_at[source.participant][source.port],
                                to: inputs_start.len(),
                                len: port.ty.len(),
                                array: matches!(port.ty, PortType::Array(_)),
                                output: PortRef::new(
                                    &producer.name,
                                    &producer.ports[source.port].name,
                                ),
                                input: PortRef::new(&participant.name, &port.name),
                            });
                        }
                        inputs_start.extend_from_slice(&port.start);
                    }
                    PortKind::Output => {
                        let at = output_at[p][i] - first_output;
                        let slots = at..at + port.ty.len();
                        match port.feedthrough {
                            true => feedthrough.push(slots),
                            false => state.push(slots),
                        }
                    }
                    PortKind::Parameter => {}
                }
            }
            let width: usize = participant
                .ports_of(PortKind::Output)
                .map(|port| port.ty.len())
                .sum();
            seats.push(SeatWiring {
                outputs: first_output..first_output + width,
                feedthrough,
                state,
                inputs_start,
                copies,
            });
            first_output += width;
        }
        Wiring {
            seats,
            outputs_start,
        }
    }
}

struct Seat {
    name: String,
    model: Box<dyn Model>,
    wiring: SeatWiring,
    inputs: Vec<f64>,
}

/// The system's participants with their models and value buffers.
pub struct Executor {
    seats: Vec<Seat>,
    order: Vec<usize>,
    master: Master,
    /// Every output of every participant, participants in declaration order.
    outputs: Vec<f64>,
}

impl Executor {
    /// `models[i]` runs `system.participants[i]`.
    ///
    /// # Panics
    /// When the number of models differs from the number of participants.
    pub fn new(system: &System, plan: &Plan, models: Vec<Box<dyn Model>>) -> Executor {
        assert_eq!(models.len(), system.participants.len(), "one model each");
        let Wiring {
            seats,
            outputs_start,
        } = Wiring::new(system, plan);
        let seats = system
            .participants
            .iter()
            .zip(models)
            .zip(seats)
            .map(|((participant, model), wiring)| Seat {
                name: participant.name.clone(),
                model,
                inputs: wiring.inputs_start.clone(),
                wiring,
            })
            .collect();
        Executor {
            seats,
            order: plan.order.clone(),
            master: plan.master,
            outputs: outputs_start,
        }
    }

    /// Runs tick `tick` (see the module documentation).
    pub fn tick(&mut self, tick: u64) -> Result<(), ExecutorError> {
        let Executor {
            seats,
            order,
            master,
            outputs,
        } = self;
        for seat in seats.iter_mut() {
            let result = seat
                .model
                .publish(tick, &mut outputs[seat.wiring.outputs.clone()]);
            result.map_err(|source| failed(seat, tick, source))?;
        }
        if *master == Master::Jacobi {
            for seat in seats.iter_mut() {
                seat.read(outputs).map_err(|e| e.at(tick))?;
            }
        }
        for &p in order.iter() {
            let seat = &mut seats[p];
            if *master == Master::GaussSeidel {
                seat.read(outputs).map_err(|e| e.at(tick))?;
            }
            let result = seat.model.step(
                tick,
                &seat.inputs,
                &mut outputs[seat.wiring.outputs.clone()],
            );
            result.map_err(|source| failed(seat, tick, source))?;
        }
        Ok(())
    }

    /// Every output after the last tick, participants and ports in declaration order.
    pub fn outputs(&self) -> &[f64] {
        &self.outputs
    }
}

impl Seat {
    fn read(&mut self, outputs: &[f64]) -> Result<(), NonFiniteValue> {
        self.wiring.read(outputs, &mut self.inputs)
    }
}

fn failed(seat: &Seat, tick: u64, source: StepError) -> ExecutorError {
    ExecutorError {
        participant: seat.name.clone(),
        tick,
        source,
    }
}
