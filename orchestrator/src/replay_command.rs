//! `orchestrator inspect` and `orchestrator replay`: a recording's contents, and a controller
//! (or plant) regression test against it (docs/recording.md).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use imp_recording::{Recording, Topic};
use imp_replay::{replay_controller, replay_plant, Comparison};

use crate::cli::EXIT_BAD_INPUT;
use crate::inprocess::build_loop;
use crate::record::ScenarioSource;
use crate::scenario::Scenario;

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
    /// Exit 0 when every value is within this absolute tolerance (default: only when identical).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Directory for diff.csv [default: `replay/` beside the recording].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A complete recording and its scenario, or the message for exit code 2.
fn open(path: &Path, allow_truncated: bool) -> Result<(Recording, Scenario), String> {
    let recording = Recording::read(path).map_err(|e| e.to_string())?;
    let recording = match allow_truncated {
        true => recording,
        false => recording
            .require_complete(path)
            .map_err(|e| e.to_string())?,
    };
    let scenario = ScenarioSource::of_recording(&recording, &path.display().to_string())
        .and_then(|source| source.scenario())
        .map_err(|e| e.to_string())?;
    Ok((recording, scenario))
}

pub fn inspect(args: InspectArgs) -> ExitCode {
    let (recording, _) = match open(&args.recording, true) {
        Ok(opened) => opened,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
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
        None => ExitCode::SUCCESS,
        Some(reason) => {
            eprintln!("error: {}: truncated: {reason}", args.recording.display());
            ExitCode::from(EXIT_BAD_INPUT)
        }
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

pub fn replay(args: ReplayArgs) -> ExitCode {
    let bad_input = |e: String| {
        eprintln!("error: {e}");
        ExitCode::from(EXIT_BAD_INPUT)
    };
    let (recording, mut scenario) = match open(&args.recording, false) {
        Ok(opened) => opened,
        Err(e) => return bad_input(e),
    };
    let mut against = "the recorded controller".to_string();
    if let Some(path) = &args.controller {
        match Scenario::load(path) {
            Ok(other) => scenario.controller = other.controller,
            Err(e) => return bad_input(e.to_string()),
        }
        against = format!("the controller of {}", path.display());
    }
    let (mut plant, mut controller) = match build_loop(&scenario) {
        Ok(built) => built,
        Err(e) => return bad_input(e.to_string()),
    };
    let outcome = match args.plant {
        true => {
            against = "the recorded plant".into();
            replay_plant(&recording, &mut plant)
        }
        false => replay_controller(&recording, controller.as_mut()),
    };
    let comparison = match outcome {
        Ok(comparison) => comparison,
        Err(e) => return bad_input(format!("{}: {e}", args.recording.display())),
    };
    report(&args, &against, &comparison)
}

/// Prints the verdict, writes diff.csv, and gives the exit code: 0 identical (or within
/// `--tolerance`), 1 otherwise.
fn report(args: &ReplayArgs, against: &str, comparison: &Comparison) -> ExitCode {
    let out = args.out.clone().unwrap_or_else(|| {
        args.recording
            .parent()
            .unwrap_or(Path::new("."))
            .join("replay")
    });
    let csv = out.join("diff.csv");
    if let Err(e) = std::fs::create_dir_all(&out).and_then(|()| comparison.write_csv(&csv)) {
        eprintln!("error: cannot write {}: {e}", csv.display());
        return ExitCode::FAILURE;
    }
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
        true => ExitCode::SUCCESS,
        false => ExitCode::FAILURE,
    }
}
