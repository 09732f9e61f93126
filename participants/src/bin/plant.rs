//! `plant`: the physics as a bus participant. Joins a run, waits for Start, then per tick k
//! publishes state k, waits for command k and integrates one bus step (docs/protocol.md). Bad
//! commands are filtered by `imp_loop_wire::CommandGate` before they reach the physics.

use std::process::ExitCode;

use anyhow::{ensure, Context};
use clap::Parser;
use imp_loop_wire::PlantParticipant;
use imp_participants::args::ParticipantArgs;
use imp_participants::fmu::FmuRunError;
use imp_participants::lockstep;
use imp_participants::stepped::SteppedPlant;
use imp_plant::{Plant, PlantConfig, PlantOutput, Signal, ValveConfig};
use imp_schemas::StopReason;
use serde::Deserialize;

#[derive(Parser, Debug)]
#[command(
    name = "plant",
    version,
    about = "IMP plant as a co-simulation bus participant (started by the orchestrator)."
)]
struct Cli {
    #[command(flatten)]
    bus: ParticipantArgs,
    /// The scenario's plant tables as JSON:
    /// {"plant": {..}, "valve": {..}, "reference": {..}, "disturbance": {..}}.
    #[arg(long)]
    config: String,
    /// Publish the states recorded in this run.mcap instead of integrating (controller replay
    /// over the bus: the controller sees a live run). Commands are received, checked and ignored.
    #[arg(long, value_name = "RUN.mcap")]
    replay: Option<std::path::PathBuf>,
}

/// The scenario tables the plant library needs, as the orchestrator serialises them.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlantTables {
    plant: serde_json::Value,
    valve: ValveConfig,
    reference: Signal,
    disturbance: Signal,
}

fn plant_config(json: &str) -> anyhow::Result<PlantConfig> {
    let tables: PlantTables = serde_json::from_str(json).context("parsing --config")?;
    let mut config: PlantConfig =
        serde_json::from_value(tables.plant).context("parsing --config .plant")?;
    config.valve = tables.valve;
    config.reference = tables.reference;
    config.disturbance = tables.disturbance;
    Ok(config)
}

fn main() -> ExitCode {
    lockstep::exit_code("plant", run(&Cli::parse()))
}

fn run(cli: &Cli) -> anyhow::Result<StopReason> {
    let config = plant_config(&cli.config)?;
    let mut bus = PlantParticipant::join_as_plant(&cli.bus.join_options("plant")?)?;
    let start = bus.wait_for_start()?;
    let mut plant = Plant::new(&config, start.dt_s)?;
    ensure!(
        plant.time_constant_s().to_bits() == start.tau_s.to_bits(),
        "plant time constant {} s differs from the run's {} s (different plant config?)",
        plant.time_constant_s(),
        start.tau_s
    );
    plant.set_transport_delay_ticks(start.transport_delay_ticks as usize);

    let mut stepped = Integrated {
        plant,
        replayed: match &cli.replay {
            Some(path) => Some(recorded_outputs(path, start.steps)?),
            None => None,
        },
    };
    lockstep::run_plant(&mut bus, &start, &mut stepped)
}

/// The plant library, or the states of a recording in its place (`--replay`: commands are
/// received, checked and ignored).
struct Integrated {
    plant: Plant,
    replayed: Option<Vec<PlantOutput>>,
}

impl SteppedPlant for Integrated {
    fn output(&mut self, tick: u64) -> Result<PlantOutput, FmuRunError> {
        Ok(match &self.replayed {
            Some(outputs) => outputs[tick as usize],
            None => self.plant.output(),
        })
    }

    fn step(&mut self, _tick: u64, command: f64) -> Result<(), FmuRunError> {
        if self.replayed.is_none() {
            self.plant.step(command);
        }
        Ok(())
    }
}

/// The plant outputs of every recorded state, the final one included (`steps + 1`).
fn recorded_outputs(path: &std::path::Path, steps: u64) -> anyhow::Result<Vec<PlantOutput>> {
    let recording = imp_recording::Recording::read(path)?.require_complete(path)?;
    let outputs: Vec<PlantOutput> = recording
        .states
        .iter()
        .map(|stamped| imp_participants::wire::plant_output(&stamped.sample))
        .collect();
    ensure!(
        outputs.len() as u64 == steps + 1
            && outputs.iter().enumerate().all(|(k, o)| o.tick == k as u64),
        "{}: {} recorded states, the run has {steps} ticks (+ final)",
        path.display(),
        outputs.len()
    );
    Ok(outputs)
}
