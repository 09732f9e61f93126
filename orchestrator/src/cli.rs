//! Command line of the `orchestrator` binary. The binary only calls [`main`].

use crate::bus::{
    run_multi_process_keeping_figures, BusOptions, BusReport, Percentiles, WaitSettings,
    WaitStrategy,
};
use crate::inprocess::{run_in_process_recording, sampling_report};
use crate::progress::Progress;
use crate::rate_study::{rate_study, required_rate, REPRODUCTION_TOLERANCE};
use crate::record::{run_metadata, BusSettings, ScenarioSource};
use crate::scenario::{Pacing, Scenario, ScenarioError};
use crate::summary::Summary;
use crate::trace::TraceWriter;
use clap::{Parser, Subcommand};
use imp_recording::Recorder;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// The scenario run when `orchestrator run` gets no file: the slow (real) valve with the PI
/// controller of §5.4.2.2, 1 kHz realtime, 3 s. See scenarios/default.toml.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/default.toml");

/// Exit code for bad input (scenario or command line): nothing was started.
pub const EXIT_BAD_INPUT: u8 = 2;

#[derive(Parser, Debug)]
#[command(
    name = "orchestrator",
    version,
    about = "Runs IMP velocity-loop co-simulations: plant and controller as separate processes over iceoryx2, or in one process."
)]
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
    /// Find the bus rate a scenario needs to reproduce its continuous-time response: runs it
    /// in-process at base·2^i Hz and compares each velocity trace with a much faster run.
    Rates(RatesArgs),
    /// Latency benchmarks: transport floors, step costs, afap and realtime lock-step; prints the
    /// table (docs/performance.md) and writes it as JSON.
    Bench(crate::bench::BenchArgs),
    /// Plot runs: one run's time panels (and latency histogram), or several runs overlaid.
    Plot(crate::figure_commands::PlotArgs),
    /// Draw the steady-state pump maps (Figs. 6.7-6.16): model with Table 6.1 and with our fit,
    /// Appendix B measurements as markers.
    PumpMaps(crate::figure_commands::PumpMapsArgs),
    /// Run scenarios over a grid of one or two parameters; writes sweep.csv and the plot of
    /// overshoot, settling time and IAE against the first parameter.
    Sweep(crate::sweep::command::SweepArgs),
    /// Show a recording (run.mcap): channels, message counts, time range, ticks, summary figures.
    Inspect(crate::replay_command::InspectArgs),
    /// Feed a recording's states to a controller (or its commands to the plant) tick by tick and
    /// compare the answers with the recorded ones; exit 0 only when identical.
    Replay(crate::replay_command::ReplayArgs),
}

#[derive(clap::Args, Debug)]
pub struct RatesArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Slowest rate tried [Hz].
    #[arg(long, default_value_t = 1000.0)]
    pub base_hz: f64,
    /// Number of rates tried (each twice the previous).
    #[arg(long, default_value_t = 10)]
    pub count: u32,
    /// The reference run is this many octaves above the fastest rate tried.
    #[arg(long, default_value_t = 2)]
    pub reference_octaves: u32,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML). Default: the built-in scenarios/default.toml.
    pub scenario: Option<PathBuf>,
    /// Run the scenario recorded in this run.mcap (its text and overrides, from the metadata)
    /// instead of a scenario file.
    #[arg(long, value_name = "RUN.mcap", conflicts_with_all = ["scenario", "pacing", "rate_hz", "duration_s"])]
    pub rerun: Option<PathBuf>,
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
    /// Spawn no controller: wait for an external process that speaks docs/protocol.md
    /// (same as `[controller] kind = "external"`).
    #[arg(long)]
    pub external_controller: bool,
    /// How long to wait for an external controller to attach [s].
    #[arg(long, default_value_t = 60.0)]
    pub attach_timeout_s: f64,
    /// Services live under imp/<RUN_ID>/ [default: a fresh id, printed].
    #[arg(long)]
    pub run_id: Option<String>,
    /// Wait strategy of the participants: spin, spin-yield, sleep-spin, event
    /// [default: sleep-spin for realtime, spin-yield for afap].
    #[arg(long)]
    pub wait: Option<WaitStrategy>,
    /// How long before a deadline a sleeping strategy wakes up to spin [µs].
    #[arg(long, default_value_t = imp_bus::wait::DEFAULT_SPIN_MARGIN_US)]
    pub spin_margin_us: u64,
    /// Directory with the `plant` and `controller` binaries [default: next to this executable].
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Abort a multi-process run when no tick completes for this long [s]
    /// [default: max(0.1, 100·dt); docs/reliability.md].
    #[arg(long)]
    pub stall_timeout_s: Option<f64>,
    /// Do not write run.mcap (the recording of every bus sample; docs/recording.md).
    #[arg(long)]
    pub no_record: bool,
    /// After the run, write plot.png and plot.svg (and latency.png/.svg for multi-process runs)
    /// into the output directory, as `orchestrator plot` does.
    #[arg(long)]
    pub plot: bool,
    #[command(flatten)]
    pub realtime: crate::bench::RealtimeArgs,
}

impl RunArgs {
    fn bus_options(&self) -> BusOptions {
        BusOptions {
            run_id: self.run_id.clone(),
            wait: WaitSettings {
                strategy: self.wait,
                spin_margin_us: self.spin_margin_us,
            },
            external_controller: self.external_controller,
            attach_timeout: Duration::from_secs_f64(self.attach_timeout_s),
            bin_dir: self.bin_dir.clone(),
            stall_timeout: self.stall_timeout_s.map(Duration::from_secs_f64),
            plant_realtime: self.realtime.plant(),
            controller_realtime: self.realtime.controller(),
            latency_csv: None,
            plant_replay: None,
        }
    }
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
        Command::Rates(args) => rates(args),
        Command::Bench(args) => crate::bench::main(args),
        Command::Plot(args) => crate::figure_commands::plot(args),
        Command::PumpMaps(args) => crate::figure_commands::pump_maps(args),
        Command::Sweep(args) => crate::sweep::command::sweep(args),
        Command::Inspect(args) => crate::replay_command::inspect(args),
        Command::Replay(args) => crate::replay_command::replay(args),
    }
}

fn rates(args: RatesArgs) -> ExitCode {
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    match rate_study(&scenario, args.base_hz, args.count, args.reference_octaves) {
        Ok(points) => {
            println!(
                "{:>12}  {:>30}",
                "rate [Hz]", "max deviation / peak (v, P, A)"
            );
            for p in &points {
                println!("{:>12.0}  {:>30.3e}", p.rate_hz, p.relative_deviation);
            }
            match required_rate(&points, REPRODUCTION_TOLERANCE) {
                Some(rate) => {
                    println!("required rate (deviation ≤ {REPRODUCTION_TOLERANCE}): {rate:.0} Hz")
                }
                None => println!(
                    "no rate tried reproduces the response within {REPRODUCTION_TOLERANCE}"
                ),
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// A scenario with its name and command-line overrides applied, re-validated.
pub fn load_scenario(args: &RunArgs) -> Result<(String, Scenario), ScenarioError> {
    let source = scenario_source(args)?;
    Ok((source.name.clone(), checked_scenario(&source, args)?))
}

/// The scenario file's text and the command-line overrides, as the recording keeps them.
fn scenario_source(args: &RunArgs) -> Result<ScenarioSource, ScenarioError> {
    let (name, text, origin) = match &args.scenario {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
                path: path.display().to_string(),
                source,
            })?;
            let name = path
                .file_stem()
                .map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
            (name, text, path.display().to_string())
        }
        None => (
            "default".to_string(),
            DEFAULT_SCENARIO.to_string(),
            "scenarios/default.toml (built in)".to_string(),
        ),
    };
    let overrides = [
        args.pacing.map(|p| format!("bus.pacing={p}")),
        args.rate_hz.map(|r| format!("bus.rate_hz={r:?}")),
        args.duration_s.map(|d| format!("duration_s={d:?}")),
    ]
    .into_iter()
    .flatten()
    .map(|text| text.parse().expect("a KEY=VALUE override"))
    .collect();
    Ok(ScenarioSource {
        name,
        text,
        origin,
        overrides,
    })
}

/// The scenario recorded in `path`'s metadata, with its recorded overrides.
fn recorded_scenario(path: &Path) -> Result<(ScenarioSource, Scenario), String> {
    let recording = imp_recording::Recording::read(path).map_err(|e| e.to_string())?;
    let source = ScenarioSource::of_recording(&recording, &path.display().to_string())
        .map_err(|e| e.to_string())?;
    let scenario = source.scenario().map_err(|e| e.to_string())?;
    Ok((source, scenario))
}

/// The scenario with the command-line overrides applied to the parsed struct (so they are
/// reported as the flags they came from), re-validated.
fn checked_scenario(source: &ScenarioSource, args: &RunArgs) -> Result<Scenario, ScenarioError> {
    let mut scenario = Scenario::parse(&source.text, &source.origin)?;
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
    scenario.check(&source.origin)?;
    Ok(scenario)
}

fn run(args: RunArgs) -> ExitCode {
    let loaded = match &args.rerun {
        Some(recording) => recorded_scenario(recording),
        None => scenario_source(&args)
            .and_then(|source| checked_scenario(&source, &args).map(|scenario| (source, scenario)))
            .map_err(|e| e.to_string()),
    };
    let (source, scenario) = match loaded {
        Ok(loaded) => loaded,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    let name = source.name.clone();
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(&name));
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        eprintln!("error: cannot create {}: {e}", out_dir.display());
        return ExitCode::FAILURE;
    }
    let progress = Progress::new(format!("run {name}"), scenario.steps());
    let mut trace = match TraceWriter::create(&out_dir.join("trace.csv")) {
        Ok(t) => t.with_progress(progress.clone()),
        Err(e) => {
            eprintln!(
                "error: cannot write {}: {e}",
                out_dir.join("trace.csv").display()
            );
            return ExitCode::FAILURE;
        }
    };
    let bus_settings = (!args.in_process).then_some(BusSettings {
        wait: WaitSettings {
            strategy: args.wait,
            spin_margin_us: args.spin_margin_us,
        },
        external_controller: args.external_controller,
    });
    let recording_path = out_dir.join("run.mcap");
    let mut recorder = match args.no_record {
        true => None,
        false => match Recorder::create(
            &recording_path,
            &run_metadata(&source, &scenario, bus_settings),
        ) {
            Ok(recorder) => Some(recorder),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        },
    };
    let sampling = sampling_report(&scenario).ok();
    for warning in sampling.iter().flat_map(|r| &r.warnings) {
        eprintln!("warning: {warning}");
    }
    // A run ended by SIGINT/SIGTERM exits with 128 + the signal, as the shell would report it.
    let mut failure_code = ExitCode::FAILURE;
    let (mode, outcome, bus_report) = if args.in_process {
        (
            "in_process".to_string(),
            run_in_process_recording(&scenario, &mut trace, recorder.as_mut())
                .map_err(|e| e.to_string()),
            None,
        )
    } else {
        let options = BusOptions {
            latency_csv: Some(out_dir.join("latency.csv")),
            ..args.bus_options()
        };
        match run_multi_process_keeping_figures(&scenario, &options, &mut trace, recorder.as_mut())
        {
            Ok(report) => (scenario.bus.pacing.to_string(), Ok(()), Some(report)),
            Err(failure) => {
                if let Some(signal) = failure.error.termination_signal() {
                    failure_code = ExitCode::from(128 + signal as u8);
                }
                let figures = failure.figures.map(|report| *report);
                (
                    scenario.bus.pacing.to_string(),
                    Err(failure.error.to_string()),
                    figures,
                )
            }
        }
    };
    let flushed = trace.finish();
    progress.finish();
    let mut summary = match Summary::new(&name, &scenario, &mode, &mut trace) {
        Ok(summary) => summary,
        Err(e) => {
            eprintln!(
                "error: cannot read {} back for the summary: {e}",
                out_dir.join("trace.csv").display()
            );
            return ExitCode::FAILURE;
        }
    };
    summary.sampling = sampling;
    summary.bus = bus_report.as_ref().map(|r| {
        let mut value = serde_json::to_value(r).expect("bus report serialises");
        // `mode` is already a summary field.
        value.as_object_mut().map(|fields| fields.remove("mode"));
        value
    });
    let code = match (outcome, flushed) {
        (Ok(()), Ok(())) => ExitCode::SUCCESS,
        (Err(e), _) => {
            eprintln!("error: {e}");
            summary = summary.failed(e.to_string());
            failure_code
        }
        (Ok(()), Err(e)) => {
            eprintln!("error: writing trace: {e}");
            summary = summary.failed(format!("writing trace: {e}"));
            ExitCode::FAILURE
        }
    };
    let summary_path = out_dir.join("summary.json");
    if let Err(e) = summary.write(&summary_path) {
        eprintln!("error: cannot write summary: {e}");
        return ExitCode::FAILURE;
    }
    if let Some(recorder) = recorder {
        let summary_json = std::fs::read_to_string(&summary_path).ok();
        if let Err(e) = recorder.finish(summary_json.as_deref()) {
            eprintln!("error: {}: {e}", recording_path.display());
            return ExitCode::FAILURE;
        }
    }
    print_summary(&summary, &out_dir);
    if !args.no_record {
        println!("  wrote {}", recording_path.display());
    }
    if let Some(report) = &bus_report {
        print_bus_report(report);
        println!("  wrote {}", out_dir.join("latency.csv").display());
    }
    if args.plot {
        match crate::figure_commands::plot_run(&out_dir) {
            Ok(files) => files
                .iter()
                .for_each(|f| println!("  wrote {}", f.display())),
            Err(e) => {
                eprintln!("error: plot: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    code
}

fn print_bus_report(report: &BusReport) {
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "  bus: {} ticks, {:.0} ticks/s, wait {}, deadline misses {}",
        report.ticks, report.ticks_per_s, report.wait_strategy, report.deadline_misses
    );
    println!(
        "  {:<22}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}",
        "[µs]", "p50", "p90", "p99", "p99.9", "max", "mean"
    );
    let line = |name: &str, p: &Percentiles| {
        println!(
            "  {name:<22}{:>9.1}{:>9.1}{:>9.1}{:>9.1}{:>9.1}{:>9.1}",
            us(p.p50),
            us(p.p90),
            us(p.p99),
            us(p.p999),
            us(p.max),
            p.mean / 1e3
        )
    };
    line("loop latency", &report.latency_ns);
    if let Some(jitter) = &report.jitter_ns {
        line("tick-start jitter", jitter);
    }
    let cpu = &report.cpu_s;
    let show = |v: Option<f64>| v.map_or("n/a".to_string(), |s| format!("{s:.3} s"));
    println!(
        "  CPU: plant {}, controller {}, orchestrator {:.3} s",
        show(cpu.plant),
        show(cpu.controller),
        cpu.orchestrator
    );
    println!("  {}", report.table_line());
}

fn print_summary(summary: &Summary, out_dir: &Path) {
    println!(
        "scenario {} ({}, {}, {}), dt = {} s",
        summary.scenario, summary.mode, summary.fidelity, summary.controller, summary.dt_s
    );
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
