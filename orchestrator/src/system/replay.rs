//! One participant of a system replayed against its run's recording (docs/recording.md,
//! "Replaying a participant of a system"): every other participant gives exactly its recorded
//! outputs, tick by tick, and the participant under test runs live in this process, built from
//! the recorded scenario or from another one; its outputs are compared with the recorded ones
//! bit for bit.

use std::ops::Range;
use std::rc::Rc;
use std::sync::Arc;

use imp_plant::Plant;
use imp_recording::{SystemRecording, SystemRow};
use imp_replay::Comparison;
use imp_system::{
    fingerprint, port_list, Executor, Model, Plan, PortKind, SeatWiring, StepError, System, Wiring,
};

use super::on_bus::{run_system_on_bus, BusSchedule, SeatLaunch, SystemBusOptions};
use super::run::{model, SystemTrace};
use crate::scenario::{Pacing, Scenario, ScenarioSource};

/// Why a replay could not run (bad input: nothing was replayed).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SystemReplayError(String);

/// Why a replay on the bus ended without a comparison.
#[derive(Debug, thiserror::Error)]
pub enum BusReplayError {
    /// Nothing was replayed: the recording, the participant or the run's settings.
    #[error("{0}")]
    BadInput(String),
    /// The replay started and failed (the participant lost, a protocol error).
    #[error("{0}")]
    Failed(String),
}

/// A recorded participant: its outputs of every tick, as the recording has them, where its
/// wiring puts them in a row.
struct RecordedModel {
    rows: Rc<Vec<SystemRow>>,
    wiring: SeatWiring,
}

impl RecordedModel {
    /// Its recorded outputs of `tick` in `slots` (its outputs with or without feedthrough).
    fn write(
        &self,
        tick: u64,
        outputs: &mut [f64],
        slots: &[Range<usize>],
    ) -> Result<(), StepError> {
        let row = self
            .rows
            .get(tick as usize)
            .ok_or_else(|| format!("the recording ends before tick {tick}"))?;
        let recorded = &row.values[self.wiring.outputs.start..];
        for slot in slots {
            outputs[slot.clone()].copy_from_slice(&recorded[slot.clone()]);
        }
        Ok(())
    }
}

impl Model for RecordedModel {
    fn publish(&mut self, tick: u64, outputs: &mut [f64]) -> Result<(), StepError> {
        self.write(tick, outputs, &self.wiring.state)
    }

    fn step(&mut self, tick: u64, _inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        self.write(tick, outputs, &self.wiring.feedthrough)
    }
}

/// The scenario a system recording was made with (its `scenario_toml`); `origin` names the
/// recording in errors.
pub fn recorded_scenario(
    recording: &SystemRecording,
    origin: &str,
) -> Result<(ScenarioSource, Scenario), SystemReplayError> {
    let Some(text) = recording.metadata.get("scenario_toml") else {
        let source = recording.metadata.get("source").map_or("", String::as_str);
        return Err(SystemReplayError(format!(
            "{origin}: a recording of {source}, which is no scenario file: only a scenario's \
             system can be replayed"
        )));
    };
    let source = ScenarioSource {
        name: "replay".into(),
        text: text.clone(),
        origin: format!("{origin} (recorded scenario)"),
    };
    let scenario = source
        .parse()
        .map_err(|e| SystemReplayError(e.to_string()))?;
    Ok((source, scenario))
}

/// Replays participant `name` of `recording` (made with `recorded`), built from `live` (the
/// recorded scenario, or another with a participant of that name and the same ports), into
/// `trace`: every row of the recording, the other participants' outputs recorded, `name`'s
/// live, and `name`'s outputs compared with the recorded ones.
pub fn replay_participant(
    recording: &SystemRecording,
    recorded: (&ScenarioSource, &Scenario),
    name: &str,
    live: (&ScenarioSource, &Scenario),
    trace: &mut SystemTrace,
) -> Result<Comparison, SystemReplayError> {
    let bad = |message: String| SystemReplayError(message);
    let (system, plan, index) = recorded_system(recording, recorded, name)?;
    let (live_system, _) = live
        .0
        .planned_system(live.1)
        .map_err(|e| bad(e.to_string()))?;
    let Some(live_index) = live_system.participants.iter().position(|p| p.name == name) else {
        return Err(bad(format!(
            "{}: there is no participant `{name}` to replay",
            live.0.origin
        )));
    };
    let (ours, theirs) = (
        &system.participants[index],
        &live_system.participants[live_index],
    );
    if fingerprint(&ours.ports) != fingerprint(&theirs.ports) {
        return Err(bad(format!(
            "{}: `{name}` has the ports [{}], the recorded one [{}]",
            live.0.origin,
            port_list(&theirs.ports),
            port_list(&ours.ports)
        )));
    }
    let nominal = Plant::new(&live.1.plant_config(), live.1.dt_s());
    let live_model = model(live.1, &live.1.participant_tables()[live_index], &nominal)
        .map_err(|e| bad(e.to_string()))?;
    let rows = Rc::new(recording.rows.clone());
    let seats = Wiring::new(&system, &plan).seats;
    let own_slots = seats[index].outputs.clone();
    let mut models: Vec<Box<dyn Model>> = seats
        .into_iter()
        .map(|wiring| {
            let rows = rows.clone();
            Box::new(RecordedModel { rows, wiring }) as Box<dyn Model>
        })
        .collect();
    models[index] = live_model;
    trace.keep_rows();
    let mut executor = Executor::new(&system, &plan, models);
    for row in rows.iter() {
        executor
            .tick(row.tick)
            .map_err(|e| bad(format!("replay: {e}")))?;
        trace
            .push(row.tick, row.t_s, executor.outputs())
            .map_err(|e| bad(format!("replay trace: {e}")))?;
    }
    Ok(compare(&system, own_slots, &rows, trace.kept_rows()))
}

/// `replayed` against `recorded`, tick by tick, in the output slots `slots` of `system`'s rows.
fn compare(
    system: &System,
    slots: Range<usize>,
    recorded: &[SystemRow],
    replayed: &[SystemRow],
) -> Comparison {
    let signals = system.signal_names();
    let mut comparison = Comparison::default();
    for (recorded, replayed) in recorded.iter().zip(replayed) {
        let values: Vec<(&str, f64, f64)> = slots
            .clone()
            .map(|at| {
                (
                    signals[at].as_str(),
                    recorded.values[at],
                    replayed.values[at],
                )
            })
            .collect();
        comparison.tick(recorded.tick, &values);
    }
    comparison
}

/// The recorded scenario's system and plan, checked against the recording's port lists, and
/// the index of its participant `name`.
fn recorded_system(
    recording: &SystemRecording,
    (source, scenario): (&ScenarioSource, &Scenario),
    name: &str,
) -> Result<(System, Plan, usize), SystemReplayError> {
    let (system, plan) = source
        .planned_system(scenario)
        .map_err(|e| SystemReplayError(e.to_string()))?;
    check_recorded_ports(recording, &system, &source.origin)?;
    let Some(index) = system.participants.iter().position(|p| p.name == name) else {
        return Err(SystemReplayError(format!(
            "{}: there is no participant `{name}` (participants: {})",
            source.origin,
            system.participant_names()
        )));
    };
    Ok((system, plan, index))
}

/// The recording's participants and output ports are the system's (names and lengths).
fn check_recorded_ports(
    recording: &SystemRecording,
    system: &System,
    origin: &str,
) -> Result<(), SystemReplayError> {
    let recorded: Vec<(String, Vec<(String, usize)>)> = recording
        .participants
        .iter()
        .map(|p| {
            let ports = p.outputs.iter().map(|o| (o.name.clone(), o.len)).collect();
            (p.name.clone(), ports)
        })
        .collect();
    let scenario: Vec<(String, Vec<(String, usize)>)> = system
        .participants
        .iter()
        .map(|p| {
            let ports = p
                .ports_of(PortKind::Output)
                .map(|o| (o.name.clone(), o.ty.len()))
                .collect();
            (p.name.clone(), ports)
        })
        .collect();
    match recorded == scenario {
        true => Ok(()),
        false => Err(SystemReplayError(format!(
            "{origin}: the recording's participants and outputs are not its scenario's"
        ))),
    }
}

/// Replays participant `name` of `recording` (made with `recorded`) on the bus, as fast as
/// possible: `launch` starts it (its command, `orchestrator participant` with `options`'
/// arguments, or by hand), the master gives every other participant's recorded outputs, and
/// the rows go into `trace`; `name`'s outputs in them are then
/// compared with the recorded ones. A participant with other ports than the recorded one is
/// refused at its join.
pub fn replay_participant_on_bus(
    recording: &SystemRecording,
    recorded: (&ScenarioSource, &Scenario),
    name: &str,
    launch: SeatLaunch,
    options: &SystemBusOptions,
    trace: &mut SystemTrace,
) -> Result<Comparison, BusReplayError> {
    let (system, plan, index) =
        recorded_system(recording, recorded, name).map_err(|e| BusReplayError::BadInput(e.0))?;
    let rows = Arc::new(recording.rows.clone());
    let launches = (0..system.participants.len())
        .map(|i| match i == index {
            true => launch.clone(),
            false => SeatLaunch::Recorded(rows.clone()),
        })
        .collect();
    let schedule = BusSchedule {
        dt_s: recorded.1.dt_s(),
        steps: rows.len() as u64,
        pacing: Pacing::Afap,
        launch: launches,
    };
    trace.keep_rows();
    let ran = run_system_on_bus(&schedule, &system, &plan, options, trace);
    trace
        .finish()
        .map_err(|e| BusReplayError::Failed(format!("replay trace: {e}")))?;
    if let Err(failure) = ran {
        return Err(match failure.started || !failure.error.is_bad_input() {
            true => BusReplayError::Failed(failure.error.to_string()),
            false => BusReplayError::BadInput(failure.error.to_string()),
        });
    }
    let own_slots = Wiring::new(&system, &plan).seats[index].outputs.clone();
    Ok(compare(&system, own_slots, &rows, trace.kept_rows()))
}
