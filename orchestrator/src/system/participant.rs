//! One participant of a system scenario in its own process: `orchestrator participant`
//! builds that participant's model from the scenario, joins the run with its port list and
//! answers the orchestrator's inputs until Stop (docs/protocol.md, "Systems on the bus").

use std::time::Duration;

use imp_bus::system::{Request, SeatOptions, SystemParticipant};
use imp_bus::{BusError, RunId, WaitSettings};
use imp_plant::Plant;
use imp_system::{fingerprint, port_list, PortKind};

use super::run::{model, SystemRunError};
use super::ParticipantTable;
use crate::scenario::{Scenario, ScenarioError, ScenarioSource};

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
        let known: Vec<&str> = system
            .participants
            .iter()
            .map(|p| p.name.as_str())
            .collect();
        return Err(ParticipantError::BadInput(format!(
            "{}: there is no participant `{name}` (participants: {})",
            source.origin,
            known.join(", ")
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
    let mut model = model(scenario, &tables[index], &nominal)?;
    let outputs_start: Vec<f64> = participant
        .ports_of(PortKind::Output)
        .flat_map(|port| port.start.iter().copied())
        .collect();
    let input_len = participant
        .ports_of(PortKind::Input)
        .map(|port| port.ty.len())
        .sum();
    let options = SeatOptions {
        run_id: RunId::new(run_id).map_err(|e| ParticipantError::BadInput(e.to_string()))?,
        name: name.to_string(),
        ports: port_list(&participant.ports),
        fingerprint: fingerprint(&participant.ports),
        input_len,
        outputs_start,
        join_timeout,
        wait,
        pacing: scenario.bus.pacing,
        dt_ns: (scenario.dt_s() * 1e9).round() as u64,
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
