//! `controller`: a control law as a bus participant. Joins a run, waits for Start, then answers
//! every state sample k with command k (docs/protocol.md). With `--replay` it answers with the
//! commands of a recording instead (a plant replay over the bus).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use imp_bus::clock::monotonic_ns;
use imp_controller::{ControllerConfig, Measurement};
use imp_loop_wire::CommandSample;
use imp_loop_wire::ControllerParticipant;
use imp_participants::args::ParticipantArgs;
use imp_participants::lockstep;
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
    /// Answer with the commands recorded in this run.mcap instead of computing them (plant
    /// replay over the bus: the plant sees a live run).
    #[arg(long, value_name = "RUN.mcap")]
    replay: Option<std::path::PathBuf>,
}

/// Where the commands come from.
enum Source {
    Law(ControllerConfig),
    Recording(Vec<CommandSample>),
}

fn main() -> ExitCode {
    lockstep::exit_code("controller", run(&Cli::parse()))
}

fn run(cli: &Cli) -> anyhow::Result<StopReason> {
    // Read before joining, so a bad table or recording fails before the run starts. A replay
    // answers from the recording whatever the table says (it may name an FMU).
    let source = match &cli.replay {
        None => Source::Law(serde_json::from_str(&cli.config).context("parsing --config")?),
        Some(path) => Source::Recording(recorded_commands(path)?),
    };
    let mut bus = ControllerParticipant::join_as_controller(&cli.bus.join_options("controller")?)?;
    let start = bus.wait_for_start()?;
    // Same expression as the in-process runner, so the discretisation is bit-identical.
    let dt_nd = start.dt_s / start.tau_s;
    let limits = imp_controller::CommandLimits {
        range: start.command_range,
        area_limit: start.area_limit_command_range,
    };
    match source {
        Source::Law(law) => {
            let mut controller = imp_controller::build(&law, dt_nd, limits)?;
            lockstep::run_controller(&mut bus, &start, |state| {
                Ok(controller.step(&Measurement {
                    tick: state.tick,
                    reference: state.reference,
                    velocity: state.velocity,
                }))
            })
        }
        // What the recorded controller sent after state k, duplicates and stale ticks included,
        // up to its first command for tick k.
        Source::Recording(commands) => {
            let mut recorded = commands.into_iter();
            lockstep::answer_states(&mut bus, &start, |state, bus| loop {
                let sample = recorded.next().with_context(|| {
                    format!("the recording has no command for tick {}", state.tick)
                })?;
                bus.send(CommandSample {
                    published_ns: monotonic_ns(),
                    ..sample
                })?;
                if sample.tick == state.tick {
                    return Ok(());
                }
            })
        }
    }
}

/// Every command sample of a complete recording, in recorded order.
fn recorded_commands(path: &std::path::Path) -> anyhow::Result<Vec<CommandSample>> {
    let recording = imp_recording::Recording::read(path)?.require_complete(path)?;
    Ok(recording
        .commands
        .iter()
        .map(|stamped| stamped.sample)
        .collect())
}
