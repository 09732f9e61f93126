//! One participant of a system in its own process: `orchestrator participant` builds that
//! participant's model from the scenario or the SSP file, joins the run with its port list and
//! answers the orchestrator's inputs until Stop (docs/protocol.md, "Systems on the bus").

use std::path::Path;
use std::time::Duration;

use imp_bus::system::{Request, SeatOptions, SystemParticipant};
use imp_bus::{BusError, RunId, WaitSettings};
use imp_plant::Plant;
use imp_schemas::Pacing;
use imp_system::{fingerprint, port_list, Model, Participant, PortKind};

use super::run::{model, SystemRunError};
use super::ParticipantTable;
use crate::fmu_model::FmuModelError;
use crate::scenario::{Scenario, ScenarioError, ScenarioSource};
use crate::ssp_system::{check_ssp_component, SspOptions};

/// Why a participant process could not serve its run.
#[derive(Debug, thiserror::Error)]
pub enum ParticipantError {
    /// The scenario, the name or the run id is bad input (nothing joined).
    #[error("{0}")]
    BadInput(String),
    #[error("{0}")]
    Build(#[from] SystemRunError),
    #[error("{0}")]
    Bus(#[from] BusError),
    #[error("{0}")]
    Fmu(#[from] FmuModelError),
}

impl From<ScenarioError> for ParticipantError {
    fn from(error: ScenarioError) -> Self {
        ParticipantError::BadInput(error.to_string())
    }
}

/// Serves participant `name` of the system `scenario` means in run `run_id`.
pub fn serve_participant(
    source: &ScenarioSource,
    scenario: &Scenario,
    name: &str,
    run_id: &str,
    wait: WaitSettings,
    join_timeout: Duration,
) -> Result<(), ParticipantError> {
    let (system, _plan) = source.planned_system(scenario)?;
    let tables = scenario.participant_tables();
    let Some(index) = system.participants.iter().position(|p| p.name == name) else {
        return Err(ParticipantError::BadInput(format!(
            "{}: there is no participant `{name}` (participants: {})",
            source.origin,
            system.participant_names()
        )));
    };
    let participant = &system.participants[index];
    if let ParticipantTable::External { command, .. } = &tables[index] {
        let how = match command {
            Some(command) => format!("the orchestrator starts `{}`", command.join(" ")),
            None => "start its own program (docs/sdk.md)".to_string(),
        };
        return Err(ParticipantError::BadInput(format!(
            "{}: participant `{name}` is external: {how}",
            source.origin
        )));
    }
    let nominal = Plant::new(&scenario.plant_config(), scenario.dt_s());
    let model = model(scenario, &tables[index], &nominal)?;
    let seat = Seat {
        run_id,
        pacing: scenario.bus.pacing,
        dt_s: scenario.dt_s(),
        wait,
        join_timeout,
    };
    serve(participant, model, &seat)
}

/// Serves component `name` of the SSP system at `path` (its FMU, with the bound parameter
/// values) in run `run_id`, at the file's step size.
pub fn serve_ssp_participant(
    path: &Path,
    options: &SspOptions,
    name: &str,
    run_id: &str,
    pacing: Pacing,
    wait: WaitSettings,
    join_timeout: Duration,
) -> Result<(), ParticipantError> {
    let ssp = check_ssp_component(path, options, name)
        .map_err(|e| ParticipantError::BadInput(e.to_string()))?;
    let dt_s = ssp.step_size_s;
    let participant = ssp.system.participants[0].clone();
    let model = ssp
        .instantiate_one(name, &options.preload)
        .expect("the component checked")?;
    let seat = Seat {
        run_id,
        pacing,
        dt_s,
        wait,
        join_timeout,
    };
    serve(&participant, model, &seat)
}

/// How a participant's process takes its seat in the run.
struct Seat<'a> {
    run_id: &'a str,
    pacing: Pacing,
    /// The bus step [s].
    dt_s: f64,
    wait: WaitSettings,
    join_timeout: Duration,
}

/// Joins `seat`'s run as `participant`, with its port list, and steps `model` for every
/// request of the orchestrator until Stop.
fn serve(
    participant: &Participant,
    mut model: Box<dyn Model>,
    seat: &Seat,
) -> Result<(), ParticipantError> {
    let name = &participant.name;
    let outputs_start: Vec<f64> = participant
        .ports_of(PortKind::Output)
        .flat_map(|port| port.start.iter().copied())
        .collect();
    let input_len = participant
        .ports_of(PortKind::Input)
        .map(|port| port.ty.len())
        .sum();
    let options = SeatOptions {
        run_id: RunId::new(seat.run_id).map_err(|e| ParticipantError::BadInput(e.to_string()))?,
        name: name.clone(),
        ports: port_list(&participant.ports),
        fingerprint: fingerprint(&participant.ports),
        input_len,
        outputs_start,
        join_timeout: seat.join_timeout,
        wait: seat.wait,
        pacing: seat.pacing,
        dt_ns: (seat.dt_s * 1e9).round() as u64,
    };
    let mut seat = SystemParticipant::join(options)?;
    seat.serve(|request, outputs| {
        let (tick, result) = match request {
            Request::Publish { tick } => (tick, model.publish(tick, outputs)),
            Request::Step { tick, inputs, last } => (
                tick,
                model.step(tick, inputs, outputs).and_then(|()| match last {
                    true => Ok(()),
                    false => model.publish(tick + 1, outputs),
                }),
            ),
        };
        result.map_err(|e| format!("participant `{name}` at tick {tick}: {e}"))
    })?;
    Ok(())
}
