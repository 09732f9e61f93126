//! `orchestrator`: the command line over the orchestrator library, the plots, the plant tools
//! and the benchmarks. Each subcommand lives in its own module and returns a `Result`; only
//! [`main`] turns errors into messages and exit codes ([`error`]).

mod error;
mod figures;
mod participant;
mod participant_config;
mod rates;
mod replay;
mod run;
mod ssp;
mod sweep;
mod system;

use clap::{Parser, Subcommand};
use error::CliError;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "orchestrator",
    version,
    about = "Runs IMP velocity-loop co-simulations: plant and controller as separate processes over iceoryx2, or in one process."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario and write its trace, summary, recording and latency into one directory (--out).
    Run(Box<run::RunArgs>),
    /// Fit the §6.2 flow and torque coefficients to Appendix B and print them beside Table 6.1.
    Identify,
    /// Find the bus rate a scenario needs to reproduce its continuous-time response: runs it
    /// in-process at base·2^i Hz and compares each velocity trace with a much faster run.
    Rates(rates::RatesArgs),
    /// Latency benchmarks: transport floors, step costs, afap and realtime lock-step; prints the
    /// table (docs/performance.md) and writes it as JSON.
    Bench(imp_bench::BenchArgs),
    /// Plot runs: one run's time panels (and latency histogram), or several runs overlaid.
    Plot(figures::PlotArgs),
    /// Draw the 8 steady-state pump maps (Figs. 6.7 and 6.9-6.16, 6.11-6.12 in one; not 6.8,
    /// for which Appendix B has two speeds only): model with Table 6.1 and with our fit,
    /// Appendix B measurements as markers.
    PumpMaps(figures::PumpMapsArgs),
    /// Run scenarios over a grid of one or two parameters; writes sweep.csv and the plot of
    /// overshoot, settling time and IAE against the first parameter.
    Sweep(sweep::SweepArgs),
    /// Show a recording (run.mcap): channels, message counts, time range, ticks, summary figures.
    Inspect(replay::InspectArgs),
    /// Feed a recording's states to a controller (or its commands to the plant) tick by tick and
    /// compare the answers with the recorded ones; exit 0 only when identical.
    Replay(replay::ReplayArgs),
    /// Print the system a scenario or an SSP file means: participants, their ports with units,
    /// the connections, the master algorithm and the step order.
    System(system::SystemArgs),
    /// Print the `--config` JSON the orchestrator gives a spawned plant or controller, for
    /// starting it by hand on another host (docs/cross-host.md).
    ParticipantConfig(participant_config::ParticipantConfigArgs),
    /// One participant of a system scenario, as `orchestrator run` spawns it (docs/systems.md).
    #[command(hide = true)]
    Participant(participant::ParticipantArgs),
}

fn main() -> ExitCode {
    let outcome = match Cli::parse().command {
        Command::Run(args) => run::run(*args),
        Command::Identify => {
            println!("{}", imp_plant::identification::report());
            Ok(())
        }
        Command::Rates(args) => rates::rates(args),
        Command::Bench(args) => imp_bench::main(args).map_err(|e| match e {
            imp_bench::BenchError::Scenario(e) => CliError::bad_input(e),
            other => CliError::failed(other),
        }),
        Command::Plot(args) => figures::plot(args),
        Command::PumpMaps(args) => figures::pump_maps(args),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Inspect(args) => replay::inspect(args),
        Command::Replay(args) => replay::replay(args),
        Command::System(args) => system::system(args),
        Command::ParticipantConfig(args) => participant_config::participant_config(args),
        Command::Participant(args) => participant::participant(args),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => error.report(),
    }
}
