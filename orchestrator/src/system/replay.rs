//! One participant of a system replayed against its run's recording (docs/recording.md,
//! "Replaying a participant of a system"): every other participant gives exactly its recorded
//! outputs, tick by tick, and the participant under test runs live in this process, built from
//! the recorded scenario or from another one; its outputs are compared with the recorded ones
//! bit for bit.

use std::path::Path;
use std::rc::Rc;
use std::sync::Arc;

use imp_plant::Plant;
use imp_recording::{SystemRecording, SystemRow};
use imp_replay::Comparison;
use imp_system::{fingerprint, port_list, Executor, Model, PortKind, StepError, System};

use super::on_bus::{run_system_on_bus, BusSchedule, RecordedSeat, SeatLaunch, SystemBusOptions};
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

/// A recorded participant: its outputs of every tick, as the recording has them.
struct RecordedModel {
    rows: Rc<Vec<SystemRow>>,
    /// Where its outputs start in a row.
    offset: usize,
    /// Its output slots with and without feedthrough.
    feedthrough: Vec<bool>,
}

impl RecordedModel {
    fn write(&self, tick: u64, outputs: &mut [f64], feedthrough: bool) -> Result<(), StepError> {
        let row = self
            .rows
            .get(tick as usize)
            .ok_or_else(|| format!("the recording ends before tick {tick}"))?;
        for (slot, output) in outputs.iter_mut().enumerate() {
            if self.feedthrough[slot] == feedthrough {
                *output = row.values[self.offset + slot];
            }
        }
        Ok(())
    }
}

impl Model for RecordedModel {
    fn publish(&mut self, tick: u64, outputs: &mut [f64]) -> Result<(), StepError> {
        self.write(tick, outputs, false)
    }

    fn step(&mut self, tick: u64, _inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        self.write(tick, outputs, true)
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
    let (system, plan) = recorded
        .0
        .planned_system(recorded.1)
        .map_err(|e| bad(e.to_string()))?;
    check_recorded_ports(recording, &system, &recorded.0.origin)?;
    let Some(index) = system.participants.iter().position(|p| p.name == name) else {
        return Err(bad(no_participant(recorded.0, &system, name)));
    };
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
    let mut live_model = Some(
        model(live.1, &live.1.participant_tables()[live_index], &nominal)
            .map_err(|e| bad(e.to_string()))?,
    );
    let rows = Rc::new(recording.rows.clone());
    let mut offset = 0;
    let mut models: Vec<Box<dyn Model>> = Vec::with_capacity(system.participants.len());
    let mut own_slots = 0..0;
    for (i, participant) in system.participants.iter().enumerate() {
        let feedthrough: Vec<bool> = participant
            .ports_of(PortKind::Output)
            .flat_map(|port| std::iter::repeat_n(port.feedthrough, port.ty.len()))
            .collect();
        let width = feedthrough.len();
        if i == index {
            own_slots = offset..offset + width;
            models.extend(live_model.take());
        } else {
            models.push(Box::new(RecordedModel {
                rows: rows.clone(),
                offset,
                feedthrough,
            }));
        }
        offset += width;
    }
    let signals = system.signal_names();
    let mut executor = Executor::new(&system, &plan, models);
    let mut comparison = Comparison::default();
    for row in rows.iter() {
        executor
            .tick(row.tick)
            .map_err(|e| bad(format!("replay: {e}")))?;
        let values = executor.outputs();
        trace
            .push(row.tick, row.t_s, values)
            .map_err(|e| bad(format!("replay trace: {e}")))?;
        let compared: Vec<(&str, f64, f64)> = own_slots
            .clone()
            .map(|at| (signals[at].as_str(), row.values[at], values[at]))
            .collect();
        comparison.tick(row.tick, &compared);
    }
    Ok(comparison)
}

/// The message for a participant `name` that `system` (of `source`) does not have.
fn no_participant(source: &ScenarioSource, system: &System, name: &str) -> String {
    format!(
        "{}: there is no participant `{name}` (participants: {})",
        source.origin,
        system.participant_names()
    )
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
/// the rows go into `trace` (written to `trace_path`); `name`'s outputs in them are then
/// compared with the recorded ones. A participant with other ports than the recorded one is
/// refused at its join.
pub fn replay_participant_on_bus(
    recording: &SystemRecording,
    recorded: (&ScenarioSource, &Scenario),
    name: &str,
    launch: SeatLaunch,
    options: &SystemBusOptions,
    (trace, trace_path): (&mut SystemTrace, &Path),
) -> Result<Comparison, BusReplayError> {
    let bad = |message: String| BusReplayError::BadInput(message);
    let (system, plan) = recorded
        .0
        .planned_system(recorded.1)
        .map_err(|e| bad(e.to_string()))?;
    check_recorded_ports(recording, &system, &recorded.0.origin).map_err(|e| bad(e.0))?;
    let rows = Arc::new(recording.rows.clone());
    let mut offset = 0;
    let mut own_slots = None;
    let mut launches = Vec::with_capacity(system.participants.len());
    for participant in &system.participants {
        let width: usize = participant
            .ports_of(PortKind::Output)
            .map(|port| port.ty.len())
            .sum();
        if participant.name == name {
            own_slots = Some(offset..offset + width);
            launches.push(launch.clone());
        } else {
            launches.push(SeatLaunch::Recorded(RecordedSeat {
                rows: rows.clone(),
                offset,
            }));
        }
        offset += width;
    }
    let Some(own_slots) = own_slots else {
        return Err(bad(no_participant(recorded.0, &system, name)));
    };
    let schedule = BusSchedule {
        dt_s: recorded.1.dt_s(),
        steps: rows.len() as u64,
        pacing: Pacing::Afap,
        launch: launches,
    };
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
    let text = std::fs::read_to_string(trace_path)
        .map_err(|e| BusReplayError::Failed(format!("{}: {e}", trace_path.display())))?;
    let signals = system.signal_names();
    let mut comparison = Comparison::default();
    for (line, row) in text.lines().skip(1).zip(rows.iter()) {
        let replayed: Vec<f64> = line
            .split(',')
            .skip(2)
            .map(|cell| cell.parse().unwrap_or(f64::NAN))
            .collect();
        let compared: Vec<(&str, f64, f64)> = own_slots
            .clone()
            .map(|at| (signals[at].as_str(), row.values[at], replayed[at]))
            .collect();
        comparison.tick(row.tick, &compared);
    }
    Ok(comparison)
}
