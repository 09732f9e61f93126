//! Runs a system scenario in this process: one model per participant, stepped by
//! [`imp_system::Executor`], one trace row per tick with a column per signal.

use super::models::{ControllerModel, PlantModel, SensorModel, ValveModel};
use super::{open_fmu, ParticipantTable};
use crate::inprocess::command_limits;
use crate::row_file::RowFile;
use crate::scenario::Scenario;
use imp_plant::{Plant, StandaloneValve};
use imp_recording::{RecordedParticipant, RecordedPort, RecordingError, SystemRecorder, SystemRow};
use imp_system::{Executor, ExecutorError, Location, Model, Plan, PortKind, PortType, System};
use std::collections::BTreeMap;
use std::io::{self, Write};
use std::path::Path;

/// Why a system run could not start or stopped early.
#[derive(Debug, thiserror::Error)]
pub enum SystemRunError {
    #[error("participant `{participant}`: {message}")]
    Build {
        participant: String,
        message: String,
    },
    #[error("{0}")]
    Step(#[from] ExecutorError),
    #[error("output file: {0}")]
    Trace(#[from] io::Error),
}

/// trace.csv of a system run: `tick,t_s`, then one column per output value,
/// `participant.port` (arrays `participant.port[i]`), written in whole rows; and, when asked
/// for, run.mcap with the same values, one message per participant per row
/// ([`SystemRecorder`]).
pub struct SystemTrace {
    file: RowFile,
    recorder: Option<SystemRecorder>,
    /// Every row pushed, for a caller that compares or measures them ([`SystemTrace::keep_rows`]).
    kept: Option<Vec<SystemRow>>,
    last_tick: Option<u64>,
}

impl SystemTrace {
    pub fn create(path: &Path, system: &System) -> io::Result<SystemTrace> {
        let header = ["tick".to_string(), "t_s".to_string()]
            .into_iter()
            .chain(system.signal_names())
            .collect::<Vec<_>>()
            .join(",");
        Ok(SystemTrace {
            file: RowFile::create(path, &header)?,
            recorder: None,
            kept: None,
            last_tick: None,
        })
    }

    /// Also records every row into `path` (run.mcap), with `metadata` in its `system` record.
    pub fn record(
        &mut self,
        path: &Path,
        system: &System,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), RecordingError> {
        let participants: Vec<RecordedParticipant> = system
            .participants
            .iter()
            .map(|participant| RecordedParticipant {
                name: participant.name.clone(),
                outputs: participant
                    .ports_of(PortKind::Output)
                    .map(|port| RecordedPort {
                        name: port.name.clone(),
                        unit: port.unit.clone(),
                        len: port.ty.len(),
                        array: matches!(port.ty, PortType::Array(_)),
                    })
                    .collect(),
            })
            .collect();
        self.recorder = Some(SystemRecorder::create(path, &participants, metadata)?);
        Ok(())
    }

    /// Also keeps every row pushed from now on in memory ([`SystemTrace::kept_rows`]).
    pub fn keep_rows(&mut self) {
        self.kept.get_or_insert_with(Vec::new);
    }

    /// The rows kept since [`SystemTrace::keep_rows`] (none without it).
    pub fn kept_rows(&self) -> &[SystemRow] {
        self.kept.as_deref().unwrap_or_default()
    }

    /// Appends tick `tick` at `t_s` with `values` (f64 printed shortest round-trip, as in the
    /// loop's trace, so equal values give equal bytes), and records it.
    pub fn push(&mut self, tick: u64, t_s: f64, values: &[f64]) -> io::Result<()> {
        self.file.push(tick, |text| {
            write!(text, "{tick},{t_s}")?;
            for value in values {
                write!(text, ",{value}")?;
            }
            writeln!(text)
        })?;
        if let Some(recorder) = &mut self.recorder {
            recorder
                .row(tick, t_s, values)
                .map_err(|e| io::Error::other(e.to_string()))?;
        }
        if let Some(kept) = &mut self.kept {
            kept.push(SystemRow {
                tick,
                t_s,
                values: values.to_vec(),
            });
        }
        self.last_tick = Some(tick);
        Ok(())
    }

    /// Whether the rows go into run.mcap too.
    pub fn records(&self) -> bool {
        self.recorder.is_some()
    }

    /// The last tick whose row was pushed.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// Hands every whole row to the file.
    pub fn finish(&mut self) -> io::Result<()> {
        self.file.flush()
    }

    /// Ends run.mcap, if the run records one, with the run's summary.json text.
    pub fn finish_recording(&mut self, summary_json: &str) -> Result<(), RecordingError> {
        match self.recorder.take() {
            Some(recorder) => recorder.finish(Some(summary_json)),
            None => Ok(()),
        }
    }
}

/// One model per participant of a system scenario (or of the loop, with our plant and law).
fn models(scenario: &Scenario) -> Result<Vec<Box<dyn Model>>, SystemRunError> {
    let nominal = Plant::new(&scenario.plant_config(), scenario.dt_s());
    scenario
        .participant_tables()
        .iter()
        .map(|table| model(scenario, table, &nominal))
        .collect()
}

/// The model of one participant. `nominal` is the scenario's whole plant (with its valve): the
/// controller's time scale and limits, as in the loop.
pub(crate) fn model(
    scenario: &Scenario,
    table: &ParticipantTable,
    nominal: &Result<Plant, imp_plant::PlantConfigError>,
) -> Result<Box<dyn Model>, SystemRunError> {
    let dt_s = scenario.dt_s();
    let failed = |message: String| SystemRunError::Build {
        participant: table.name().to_string(),
        message,
    };
    let model: Box<dyn Model> = match table {
        ParticipantTable::ImpPlant { valve, .. } => {
            let mut plant = Plant::new(&scenario.plant_config_for(*valve), dt_s)
                .map_err(|e| failed(e.to_string()))?;
            plant.set_transport_delay_ticks(scenario.transport_delay_ticks() as usize);
            Box::new(PlantModel(plant))
        }
        ParticipantTable::Valve { .. } => Box::new(ValveModel(
            StandaloneValve::new(&scenario.plant_config(), dt_s)
                .map_err(|e| failed(e.to_string()))?,
        )),
        ParticipantTable::Controller { .. } => {
            let plant = nominal.as_ref().map_err(|e| failed(e.to_string()))?;
            let law = scenario
                .controller
                .law()
                .ok_or_else(|| failed("the controller is not one of our laws".into()))?;
            let dt_nd = dt_s / plant.time_constant_s();
            Box::new(ControllerModel(
                imp_controller::build(law, dt_nd, command_limits(scenario, plant))
                    .map_err(|e| failed(e.to_string()))?,
            ))
        }
        ParticipantTable::Sensor {
            time_constant_s,
            resolution,
            start,
            channels,
            ..
        } => Box::new(SensorModel::new(
            *time_constant_s,
            *resolution,
            *start,
            channels.unwrap_or(1),
            dt_s,
        )),
        ParticipantTable::Fmu {
            name,
            path,
            preload,
            parameters,
        } => {
            let location = Location::new(&path.display().to_string(), None);
            let fmu = open_fmu(name, path, parameters, location).map_err(|(_, e)| failed(e))?;
            let stop_time_s = scenario.steps() as f64 * dt_s;
            Box::new(
                fmu.instantiate(dt_s, stop_time_s, preload)
                    .map_err(|e| failed(e.to_string()))?,
            )
        }
        ParticipantTable::External { .. } => {
            return Err(failed(
                "an external participant is a program of its own: it runs on the bus only \
                 (without --in-process)"
                    .into(),
            ))
        }
    };
    Ok(model)
}

/// The executor of a planned system scenario, its models built.
pub(crate) fn executor(
    scenario: &Scenario,
    system: &System,
    plan: &Plan,
) -> Result<Executor, SystemRunError> {
    Ok(Executor::new(system, plan, models(scenario)?))
}

/// Runs every tick of a system scenario, one row per tick into `trace`. The rows of the ticks
/// done stay in `trace` when a participant fails.
pub fn run_system(
    scenario: &Scenario,
    system: &System,
    plan: &Plan,
    trace: &mut SystemTrace,
) -> Result<(), SystemRunError> {
    run_system_rows(scenario, system, plan, |tick, t_s, values| {
        trace.push(tick, t_s, values)
    })
}

/// Runs every tick of a system scenario in this process, handing each tick's output values
/// (a trace row) to `row(tick, t_s, values)`.
pub fn run_system_rows(
    scenario: &Scenario,
    system: &System,
    plan: &Plan,
    row: impl FnMut(u64, f64, &[f64]) -> io::Result<()>,
) -> Result<(), SystemRunError> {
    let mut executor = executor(scenario, system, plan)?;
    run_ticks(&mut executor, scenario.steps(), scenario.dt_s(), row)
}

/// Steps `executor` through ticks 0..`ticks` (t_k = k·`step_s`), each tick's output values to
/// `row(tick, t_s, values)`. The rows of the ticks done are handed over before a participant
/// fails.
pub fn run_ticks(
    executor: &mut Executor,
    ticks: u64,
    step_s: f64,
    mut row: impl FnMut(u64, f64, &[f64]) -> io::Result<()>,
) -> Result<(), SystemRunError> {
    for tick in 0..ticks {
        executor.tick(tick)?;
        row(tick, tick as f64 * step_s, executor.outputs())?;
    }
    Ok(())
}
