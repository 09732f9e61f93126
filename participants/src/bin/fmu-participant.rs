//! `fmu-participant`: a co-simulation FMU (FMI 2.0 or 3.0) as the plant or the controller on
//! the bus. The same lock-step loop as `plant` and `controller` (imp_participants::lockstep);
//! the FMU is set up from the Start message (step dt, stop time steps·dt) and does one doStep
//! per tick (docs/fmi.md, "Import").

use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Parser, ValueEnum};
use imp_loop_wire::Role;
use imp_loop_wire::{ControllerParticipant, PlantParticipant};
use imp_participants::args::ParticipantArgs;
use imp_participants::fmu::{FmuConfig, FmuController, FmuPlant, MappedFmu};
use imp_participants::lockstep;
use imp_plant::Signal;
use imp_schemas::StopReason;
use serde::Deserialize;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum RoleArg {
    Plant,
    Controller,
}

#[derive(Parser, Debug)]
#[command(
    name = "fmu-participant",
    version,
    about = "A co-simulation FMU as plant or controller on the bus (started by the orchestrator)."
)]
struct Cli {
    #[command(flatten)]
    bus: ParticipantArgs,
    #[arg(long, value_enum)]
    role: RoleArg,
    /// {"fmu": <the scenario's [plant] or [controller] FMU keys>, "reference": <[reference]>}
    /// (the reference only for the plant).
    #[arg(long)]
    config: String,
}

impl Cli {
    fn role(&self) -> Role {
        match self.role {
            RoleArg::Plant => Role::Plant,
            RoleArg::Controller => Role::Controller,
        }
    }
}

/// What the orchestrator passes in `--config`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Config {
    fmu: FmuConfig,
    reference: Option<Signal>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    lockstep::exit_code(cli.role().as_str(), run(&cli))
}

fn run(cli: &Cli) -> anyhow::Result<StopReason> {
    let config: Config = serde_json::from_str(&cli.config).context("parsing --config")?;
    let role = cli.role();
    let fmu = config
        .fmu
        .check(role)
        .map_err(|e| anyhow::anyhow!("{}: {}", e.key, e.message))?;
    match role {
        Role::Plant => {
            let reference = config
                .reference
                .context("--config: the plant needs the scenario's reference")?;
            run_plant(cli, &fmu, &reference)
        }
        Role::Controller => run_controller(cli, &fmu),
    }
}

fn run_plant(cli: &Cli, fmu: &MappedFmu, reference: &Signal) -> anyhow::Result<StopReason> {
    let instance = fmu.instantiate(Role::Plant)?;
    let mut bus = PlantParticipant::join_as_plant(&cli.bus.join_options("plant")?)?;
    let start = bus.wait_for_start()?;
    if start.transport_delay_ticks != 0 {
        bail!(
            "an FMU plant runs without transport delay; the run asks for {} ticks",
            start.transport_delay_ticks
        );
    }
    let mut plant = FmuPlant::new(fmu, instance, reference, start.dt_s, start.steps)?;
    let reason = lockstep::run_plant(&mut bus, &start, &mut plant)?;
    plant.terminate()?;
    Ok(reason)
}

fn run_controller(cli: &Cli, fmu: &MappedFmu) -> anyhow::Result<StopReason> {
    let instance = fmu.instantiate(Role::Controller)?;
    let mut bus = ControllerParticipant::join_as_controller(&cli.bus.join_options("controller")?)?;
    let start = bus.wait_for_start()?;
    let mut controller = FmuController::new(fmu, instance, start.dt_s, start.steps)?;
    let reason = lockstep::run_controller(&mut bus, &start, |state| {
        Ok(controller.step(state.tick, state.reference, state.velocity)?)
    })?;
    controller.terminate(start.steps)?;
    Ok(reason)
}
