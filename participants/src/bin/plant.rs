//! `plant`: the physics as a bus participant. Joins a run, waits for Start, then per tick k
//! publishes state k, waits for command k and integrates one bus step (docs/protocol.md). Bad
//! commands are filtered by `imp_bus::CommandGate` before they reach the physics.

use std::process::ExitCode;

use anyhow::{ensure, Context};
use clap::Parser;
use imp_bus::clock::monotonic_ns;
use imp_bus::{BusError, CommandGate, PlantParticipant};
use imp_participants::args::ParticipantArgs;
use imp_plant::{Plant, PlantConfig, PlantOutput, Signal, ValveConfig};
use imp_schemas::{Pacing, StateSample, StopReason, STATE_FLAG_FINAL};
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

/// When the previous tick's command arrived, and how long after its state.
#[derive(Default, Clone, Copy)]
struct PreviousTick {
    command_received_ns: u64,
    loop_latency_ns: u64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(StopReason::Completed) => ExitCode::SUCCESS,
        Ok(reason) => {
            eprintln!("plant: run stopped by the orchestrator ({reason:?})");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("plant: {e:#}");
            ExitCode::FAILURE
        }
    }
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

    let replayed = match &cli.replay {
        Some(path) => Some(recorded_outputs(path, start.steps)?),
        None => None,
    };
    let output = |plant: &Plant, tick: u64| match &replayed {
        Some(outputs) => outputs[tick as usize],
        None => plant.output(),
    };

    // Bad commands never reach the physics (imp_bus::command_gate has the policy).
    let mut gate = CommandGate::new(start.command_range);
    let mut previous = PreviousTick::default();
    for tick in 0..start.steps {
        if start.pacing == Pacing::Realtime {
            bus.wait_until(start.tick_start_ns(tick))?;
        }
        let published_ns = publish(&mut bus, &output(&plant, tick), 0, previous)?;
        let command = loop {
            let sample = match bus.receive() {
                Err(BusError::Stopped(reason)) => return Ok(reason),
                other => other?,
            };
            if let Some(command) = gate.admit(&sample)? {
                break command;
            }
        };
        let received_ns = monotonic_ns();
        previous = PreviousTick {
            command_received_ns: received_ns,
            loop_latency_ns: received_ns - published_ns,
        };
        if replayed.is_none() {
            plant.step(command);
        }
    }
    publish(
        &mut bus,
        &output(&plant, start.steps),
        STATE_FLAG_FINAL,
        previous,
    )?;
    Ok(bus.await_stop()?)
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

/// Publishes the outputs of the current tick; returns the publish timestamp [ns].
fn publish(
    bus: &mut PlantParticipant,
    output: &PlantOutput,
    flags: u32,
    previous: PreviousTick,
) -> Result<u64, BusError> {
    let published_ns = monotonic_ns();
    bus.send(StateSample {
        flags,
        published_ns,
        prev_command_received_ns: previous.command_received_ns,
        prev_loop_latency_ns: previous.loop_latency_ns,
        ..imp_participants::wire::state_sample(output)
    })?;
    Ok(published_ns)
}
