//! `controller`: a control law as a bus participant. Joins a run, waits for Start, then answers
//! every state sample k with command k (docs/protocol.md).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use imp_bus::ControllerParticipant;
use imp_controller::{ControllerConfig, Measurement};
use imp_participants::args::ParticipantArgs;
use imp_schemas::StopReason;

#[derive(Parser, Debug)]
#[command(
    name = "controller",
    version,
    about = "IMP controller as a co-simulation bus participant (started by the orchestrator)."
)]
struct Cli {
    #[command(flatten)]
    bus: ParticipantArgs,
    /// The scenario's [controller] table as JSON, e.g. {"kind": "pid", ...}.
    #[arg(long)]
    config: String,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(StopReason::Completed) => ExitCode::SUCCESS,
        Ok(reason) => {
            eprintln!("controller: run stopped by the orchestrator ({reason:?})");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("controller: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: &Cli) -> anyhow::Result<StopReason> {
    let config: ControllerConfig = serde_json::from_str(&cli.config).context("parsing --config")?;
    let mut bus = ControllerParticipant::join_as_controller(&cli.bus.join_options("controller")?)?;
    let start = bus.wait_for_start()?;
    // Same expression as the in-process runner, so the discretisation is bit-identical.
    let dt_nd = start.dt_s / start.tau_s;
    let limits = imp_controller::CommandLimits {
        range: start.command_range,
        area_limit: start.area_limit_command_range,
    };
    let mut controller = imp_controller::build(&config, dt_nd, limits)?;

    imp_participants::lockstep::run_controller(&mut bus, &start, |state| {
        Ok(controller.step(&Measurement {
            tick: state.tick,
            reference: state.reference,
            velocity: state.velocity,
        }))
    })
}
