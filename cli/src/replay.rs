//! `orchestrator inspect` and `orchestrator replay`: a recording's contents, and a controller
//! (or plant) regression test against it (docs/recording.md).

use std::path::{Path, PathBuf};

use std::time::Duration;

use imp_recording::{Recorder, Recording, Topic};
use imp_replay::{compare_commands, replay_controller, replay_plant, Comparison};
use imp_schemas::CommandSample;

use imp_orchestrator::cosim::{run_multi_process_keeping_figures, BusOptions};
use imp_orchestrator::inprocess::build_loop;
use imp_orchestrator::record::{run_metadata, BusSettings, RecordedScenario};
use imp_orchestrator::scenario::Scenario;
use imp_orchestrator::trace::TraceWriter;

use crate::error::CliError;

#[derive(clap::Args, Debug)]
pub struct InspectArgs {
    /// The recording (run.mcap).
    pub recording: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The recording (run.mcap).
    pub recording: PathBuf,
    /// Replay against this scenario's controller instead of the recorded one (built for the
    /// recorded plant and bus step).
    #[arg(long, conflicts_with = "plant")]
    pub controller: Option<PathBuf>,
    /// Feed the recorded commands into the recorded scenario's plant and compare its states.
    #[arg(long)]
    pub plant: bool,
    /// Replay over the bus to an external controller process, attached exactly as to a live run
    /// (docs/protocol.md): a plant publishes the recorded states, the controller answers.
    #[arg(long, conflicts_with_all = ["plant", "controller"])]
    pub external_controller: bool,
    /// Services live under imp/<RUN_ID>/ (with --external-controller) [default: a fresh id, printed].
    #[arg(long)]
    pub run_id: Option<String>,
    /// How long to wait for the external controller to attach [s].
    #[arg(long, default_value_t = 60.0)]
    pub attach_timeout_s: f64,
    /// Exit 0 when every value is within this absolute tolerance (default: only when identical).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Directory for diff.csv [default: `replay/` beside the recording].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A complete recording and its scenario, or the message for exit code 2.
fn open(
    path: &Path,
    allow_truncated: bool,
) -> Result<(Recording, RecordedScenario, Scenario), String> {
    let recording = Recording::read(path).map_err(|e| e.to_string())?;
    let recording = match allow_truncated {
        true => recording,
        false => recording
            .require_complete(path)
            .map_err(|e| e.to_string())?,
    };
    let source = RecordedScenario::of_recording(&recording, &path.display().to_string())
        .map_err(|e| e.to_string())?;
    let scenario = source.scenario().map_err(|e| e.to_string())?;
    Ok((recording, source, scenario))
}

pub fn inspect(args: InspectArgs) -> Result<(), CliError> {
    let (recording, _, _) = open(&args.recording, true).map_err(CliError::BadInput)?;
    let m = &recording.metadata;
    println!(
        "{}: {} run of scenario {} (program {}, schema v{})",
        args.recording.display(),
        m.mode.as_str(),
        m.scenario_name,
        m.program_version,
        m.schema_version
    );
    println!(
        "  machine: {}, {} cores, kernel {}",
        m.machine.cpu_model, m.machine.cores, m.machine.kernel
    );
    println!("  log_time: {}", m.mode.time_base());
    let bus: Vec<String> = m.bus.iter().map(|(k, v)| format!("{k}={v}")).collect();
    println!("  bus: {}", bus.join(" "));
    if !m.scenario_overrides.is_empty() {
        println!("  overrides: {}", m.scenario_overrides.join(" "));
    }
    println!(
        "  {:<14}{:>10}{:>22}{:>22}{:>12}",
        "channel", "messages", "first log_time [ns]", "last log_time [ns]", "span [s]"
    );
    for topic in Topic::ALL {
        let stats = recording.channels.get(&topic).copied().unwrap_or_default();
        let (first, last) = (stats.first_log_time_ns, stats.last_log_time_ns);
        let show = |t: Option<u64>| t.map_or("-".to_string(), |t| t.to_string());
        let span = match (first, last) {
            (Some(a), Some(b)) => format!("{:.6}", (b - a) as f64 * 1e-9),
            _ => "-".into(),
        };
        println!(
            "  {:<14}{:>10}{:>22}{:>22}{:>12}",
            topic.name(),
            stats.messages,
            show(first),
            show(last),
            span
        );
    }
    let ticks = recording
        .states
        .iter()
        .filter(|s| !s.sample.is_final())
        .count();
    let final_seen = recording.states.iter().any(|s| s.sample.is_final());
    println!(
        "  ticks: {ticks}{}",
        if final_seen { " + final state" } else { "" }
    );
    if let Some(summary) = &recording.summary_json {
        print_summary_figures(summary);
    }
    match &recording.truncation {
        None => Ok(()),
        Some(reason) => Err(CliError::BadInput(format!(
            "{}: truncated: {reason}",
            args.recording.display()
        ))),
    }
}

/// The summary.json figures a reader looks for first.
fn print_summary_figures(summary_json: &str) {
    let Ok(summary) = serde_json::from_str::<serde_json::Value>(summary_json) else {
        println!("  summary: (not JSON)");
        return;
    };
    let keys = [
        "status",
        "reason",
        "last_completed_tick",
        "overshoot_pct",
        "settling_time_s",
        "steady_state_error",
        "iae",
        "ticks_per_s",
        "deadline_misses",
    ];
    let figures: Vec<String> = keys
        .iter()
        .filter_map(|key| {
            summary
                .get(key)
                .filter(|v| !v.is_null())
                .map(|v| format!("{key}={v}"))
        })
        .collect();
    println!("  summary: {}", figures.join(" "));
    if let Some(p50) = summary.pointer("/latency_ns/p50") {
        let p999 = summary
            .pointer("/latency_ns/p999")
            .cloned()
            .unwrap_or_default();
        println!("  loop latency [ns]: p50 {p50}, p99.9 {p999}");
    }
}

pub fn replay(args: ReplayArgs) -> Result<(), CliError> {
    let (recording, source, mut scenario) =
        open(&args.recording, false).map_err(CliError::BadInput)?;
    if args.external_controller {
        return replay_on_the_bus(&args, &recording, &source, &scenario);
    }
    let mut against = "the recorded controller".to_string();
    if let Some(path) = &args.controller {
        scenario.controller = Scenario::load(path)
            .map_err(CliError::bad_input)?
            .controller;
        against = format!("the controller of {}", path.display());
    }
    let (mut plant, mut controller) = build_loop(&scenario).map_err(CliError::bad_input)?;
    let outcome = match args.plant {
        true => {
            against = "the recorded plant".into();
            replay_plant(&recording, &mut plant)
        }
        false => replay_controller(&recording, controller.as_mut()),
    };
    let comparison =
        outcome.map_err(|e| CliError::BadInput(format!("{}: {e}", args.recording.display())))?;
    report(&args, &against, &comparison)
}

/// The recorded states published by a replaying plant on the bus, answered by an external
/// controller; its commands (from the replay's own recording) compared with the recorded ones.
fn replay_on_the_bus(
    args: &ReplayArgs,
    recording: &Recording,
    source: &RecordedScenario,
    scenario: &Scenario,
) -> Result<(), CliError> {
    let out = out_dir(args);
    let options = BusOptions {
        run_id: args.run_id.clone(),
        external_controller: true,
        attach_timeout: Duration::from_secs_f64(args.attach_timeout_s),
        plant_replay: Some(args.recording.clone()),
        ..BusOptions::default()
    };
    let settings = BusSettings {
        wait: options.wait,
        external_controller: true,
    };
    let replay_recording = out.join("run.mcap");
    let outcome = std::fs::create_dir_all(&out)
        .map_err(|e| format!("cannot create {}: {e}", out.display()))
        .and_then(|()| {
            let mut trace =
                TraceWriter::create(&out.join("trace.csv")).map_err(|e| e.to_string())?;
            let metadata = run_metadata(source, scenario, Some(settings));
            let mut recorder =
                Recorder::create(&replay_recording, &metadata).map_err(|e| e.to_string())?;
            let run = run_multi_process_keeping_figures(
                scenario,
                &options,
                &mut trace,
                Some(&mut recorder),
            );
            trace.finish().map_err(|e| e.to_string())?;
            recorder.finish(None).map_err(|e| e.to_string())?;
            run.map_err(|failure| failure.error.to_string())?;
            Recording::read(&replay_recording).map_err(|e| e.to_string())
        });
    let replayed = outcome.map_err(|e| CliError::Failed(format!("replay over the bus: {e}")))?;
    let commands: Vec<CommandSample> = replayed.commands.iter().map(|c| c.sample).collect();
    let comparison = compare_commands(recording, &commands).map_err(CliError::failed)?;
    report(args, "the external controller", &comparison)
}

fn out_dir(args: &ReplayArgs) -> PathBuf {
    args.out.clone().unwrap_or_else(|| {
        args.recording
            .parent()
            .unwrap_or(Path::new("."))
            .join("replay")
    })
}

/// Prints the verdict and writes diff.csv; an error (exit code 1) unless identical (or within
/// `--tolerance`).
fn report(args: &ReplayArgs, against: &str, comparison: &Comparison) -> Result<(), CliError> {
    let out = out_dir(args);
    let csv = out.join("diff.csv");
    std::fs::create_dir_all(&out)
        .and_then(|()| comparison.write_csv(&csv))
        .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", csv.display())))?;
    println!(
        "replay of {} against {against}: {}",
        args.recording.display(),
        comparison.verdict()
    );
    println!("  wrote {}", csv.display());
    let pass = match args.tolerance {
        None => comparison.identical(),
        Some(tolerance) => {
            let within = comparison.within(tolerance);
            println!(
                "  max |Δ| {:e} {} tolerance {tolerance:e}",
                comparison.max_abs_delta(),
                if within { "within" } else { "exceeds" }
            );
            within
        }
    };
    match pass {
        true => Ok(()),
        false => Err(CliError::Failed(format!(
            "the replay differs from {} (see {})",
            args.recording.display(),
            csv.display()
        ))),
    }
}
