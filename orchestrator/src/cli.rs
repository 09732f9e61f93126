//! Command line of the `orchestrator` binary. The binary only calls [`main`].

use crate::inprocess::run_in_process;
use crate::scenario::{Pacing, Scenario, ScenarioError};
use crate::summary::Summary;
use crate::trace::TraceWriter;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The scenario run when `orchestrator run` gets no file: the slow (real) valve with the PI
/// controller of §5.4.2.2, 1 kHz realtime, 3 s. See scenarios/default.toml.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/default.toml");

/// Exit code for bad input (scenario or command line): nothing was started.
pub const EXIT_BAD_INPUT: u8 = 2;

#[derive(Parser, Debug)]
#[command(name = "orchestrator", version, about = "Runs IMP velocity-loop co-simulations: plant and controller as separate processes over iceoryx2, or in one process.")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scenario and write trace.csv and summary.json.
    Run(RunArgs),
    /// Fit the §6.2 flow and torque coefficients to Appendix B and print them beside Table 6.1.
    Identify,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML). Default: the built-in scenarios/default.toml.
    pub scenario: Option<PathBuf>,
    /// Output directory for trace.csv and summary.json [default: runs/<scenario name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run plant and controller in this process instead of as separate processes.
    #[arg(long)]
    pub in_process: bool,
    /// Override the scenario's pacing (realtime: tick k at k·dt of wall clock; afap: as fast as possible).
    #[arg(long, value_enum)]
    pub pacing: Option<Pacing>,
    /// Override the scenario's bus rate [Hz].
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Override the scenario's duration [s].
    #[arg(long)]
    pub duration_s: Option<f64>,
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => run(args),
        Command::Identify => {
            println!("{}", imp_plant::identification::report());
            ExitCode::SUCCESS
        }
    }
}

/// A scenario with its name and command-line overrides applied, re-validated.
pub fn load_scenario(args: &RunArgs) -> Result<(String, Scenario), ScenarioError> {
    let (name, text, origin) = match &args.scenario {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
                path: path.display().to_string(),
                source,
            })?;
            let name = path.file_stem().map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
            (name, text, path.display().to_string())
        }
        None => ("default".to_string(), DEFAULT_SCENARIO.to_string(), "scenarios/default.toml (built in)".to_string()),
    };
    let mut scenario = Scenario::parse(&text, &origin)?;
    if let Some(pacing) = args.pacing {
        scenario.bus.pacing = pacing;
    }
    if let Some(rate_hz) = args.rate_hz {
        scenario.bus.rate_hz = rate_hz;
    }
    if let Some(duration_s) = args.duration_s {
        scenario.duration_s = duration_s;
    }
    // Overrides go through the same checks as the file's own values.
    scenario.check(&origin)?;
    Ok((name, scenario))
}

fn run(args: RunArgs) -> ExitCode {
    let (name, scenario) = match load_scenario(&args) {
        Ok(loaded) => loaded,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    let out_dir = args.out.clone().unwrap_or_else(|| Path::new("runs").join(&name));
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        eprintln!("error: cannot create {}: {e}", out_dir.display());
        return ExitCode::FAILURE;
    }
    let mut trace = match TraceWriter::create(&out_dir.join("trace.csv")) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot write {}: {e}", out_dir.join("trace.csv").display());
            return ExitCode::FAILURE;
        }
    };
    let outcome = run_in_process(&scenario, &mut trace);
    let flushed = trace.finish();
    let mut summary = Summary::new(&name, &scenario, "in_process", trace.rows());
    let code = match (outcome, flushed) {
        (Ok(()), Ok(())) => ExitCode::SUCCESS,
        (Err(e), _) => {
            eprintln!("error: {e}");
            summary = summary.failed(e.to_string());
            ExitCode::FAILURE
        }
        (Ok(()), Err(e)) => {
            eprintln!("error: writing trace: {e}");
            summary = summary.failed(format!("writing trace: {e}"));
            ExitCode::FAILURE
        }
    };
    if let Err(e) = summary.write(&out_dir.join("summary.json")) {
        eprintln!("error: cannot write summary: {e}");
        return ExitCode::FAILURE;
    }
    print_summary(&summary, &out_dir);
    code
}

fn print_summary(summary: &Summary, out_dir: &Path) {
    println!("scenario {} ({}, {}, {}), dt = {} s", summary.scenario, summary.mode, summary.fidelity, summary.controller, summary.dt_s);
    if let Some(m) = &summary.metrics {
        println!(
            "  overshoot {:.2} %  settling {}  steady-state error {:.4}  final velocity {:.5}  IAE {:.5}  steps {}",
            m.overshoot_pct,
            m.settling_time_s.map_or("not settled".into(), |t| format!("{t:.4} s")),
            m.steady_state_error,
            m.final_velocity,
            m.iae,
            m.steps
        );
    }
    println!("  wrote {}/trace.csv and summary.json", out_dir.display());
}
