//! `orchestrator inspect` and `orchestrator replay`: a recording's contents, and a controller
//! (or plant) regression test against it (docs/recording.md).

use std::path::{Path, PathBuf};

use std::time::Duration;

use imp_loop_wire::{CommandSample, Role, StateSample};
use imp_recording::{Recorder, Recording, SystemRecording, Topic};
use imp_replay::{compare_commands, compare_states, replay_controller, Comparison};
use imp_schemas::Pacing;

use imp_orchestrator::cosim::{run_multi_process_keeping_figures, BusOptions, StandIn};
use imp_orchestrator::inprocess::build_loop;
use imp_orchestrator::record::{run_metadata, BusSettings, RecordedScenario};
use imp_orchestrator::scenario::{Scenario, ScenarioSource};
use imp_orchestrator::system::{
    recorded_scenario, replay_participant, replay_participant_on_bus, BusReplayError,
    ParticipantTable, SeatLaunch, SystemBusOptions, SystemTrace,
};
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
    /// Feed the recorded commands to a plant process over the bus (a stand-in controller sends
    /// them) and compare its states: the recorded scenario's plant, or with `--plant=OTHER.toml`
    /// that scenario's [plant] and [valve] tables.
    #[arg(long, value_name = "SCENARIO.toml", num_args = 0..=1, require_equals = true)]
    pub plant: Option<Option<PathBuf>>,
    /// Replay over the bus to an external controller process, attached exactly as to a live run
    /// (docs/protocol.md): a plant publishes the recorded states, the controller answers.
    #[arg(long, conflicts_with_all = ["plant", "controller"])]
    pub external_controller: bool,
    /// A system's recording: replay this participant, every other one giving its recorded
    /// outputs (docs/recording.md, "Replaying a participant of a system").
    #[arg(long, value_name = "NAME", conflicts_with_all = ["plant", "controller", "external_controller"])]
    pub participant: Option<String>,
    /// With --participant: build it from this system scenario instead of the recorded one (a
    /// participant of the same name and ports).
    #[arg(long, value_name = "SCENARIO.toml", requires = "participant")]
    pub from: Option<PathBuf>,
    /// Services of the replay on the bus live under imp/<RUN_ID>/ [default: a fresh id, printed].
    #[arg(long)]
    pub run_id: Option<String>,
    /// How long to wait for the external controller to attach [s].
    #[arg(long, default_value_t = 60.0)]
    pub attach_timeout_s: f64,
    /// Exit 0 when every value is within this absolute tolerance (default: only when identical).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Directory for diff.csv, and for the trace.csv and run.mcap of a replay over the bus
    /// (--plant, --external-controller) [default: `replay/` beside the recording].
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
    if let Some(recording) = SystemRecording::read(&args.recording).map_err(CliError::bad_input)? {
        return inspect_system(&args.recording, &recording);
    }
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
    if let Some(recording) = SystemRecording::read(&args.recording).map_err(CliError::bad_input)? {
        return replay_system(&args, &recording);
    }
    let (recording, source, mut scenario) =
        open(&args.recording, false).map_err(CliError::BadInput)?;
    if args.participant.is_some() {
        return Err(CliError::bad_input(format!(
            "{}: --participant replays a participant of a system's recording; this is a \
             recording of the loop (--plant, --controller, --external-controller)",
            args.recording.display()
        )));
    }
    if args.external_controller {
        return replay_controller_on_the_bus(&args, &recording, &source, &scenario);
    }
    if let Some(other) = &args.plant {
        return replay_plant_on_the_bus(&args, other.as_deref(), &recording, &source, scenario);
    }
    let mut against = "the recorded controller".to_string();
    if let Some(path) = &args.controller {
        scenario.controller = Scenario::load(path)
            .and_then(|s| s.loop_only(&path.display().to_string()))
            .map_err(CliError::bad_input)?
            .controller;
        against = format!("the controller of {}", path.display());
    }
    let (_, mut controller) = build_loop(&scenario).map_err(CliError::bad_input)?;
    let comparison = replay_controller(&recording, controller.as_mut())
        .map_err(|e| CliError::BadInput(format!("{}: {e}", args.recording.display())))?;
    report(&args, &against, &comparison, &[])
}

/// `orchestrator inspect` of a system's recording: where it came from, its participants with
/// their outputs, and its rows.
fn inspect_system(path: &Path, recording: &SystemRecording) -> Result<(), CliError> {
    let get = |key: &str| recording.metadata.get(key).map_or("-", String::as_str);
    println!(
        "{}: {} run of the system {} (master {}, dt {} s, program {})",
        path.display(),
        get("mode"),
        get("source"),
        get("master"),
        get("dt_s"),
        get("imp_version")
    );
    println!("  log_time: {}", get("time_base"));
    for participant in &recording.participants {
        let outputs: Vec<String> = participant
            .outputs
            .iter()
            .map(|port| match (port.array, &port.unit) {
                (true, _) => format!("{}[{}]", port.name, port.len),
                (false, Some(unit)) => format!("{} [{unit}]", port.name),
                (false, None) => port.name.clone(),
            })
            .collect();
        println!("  /system/{:<16} {}", participant.name, outputs.join(", "));
    }
    let ticks = match (recording.rows.first(), recording.rows.last()) {
        (Some(first), Some(last)) => format!(
            "{} rows, ticks {}..={}, t {} s to {} s",
            recording.rows.len(),
            first.tick,
            last.tick,
            first.t_s,
            last.t_s
        ),
        _ => "no rows".to_string(),
    };
    println!("  {ticks}");
    match &recording.summary_json {
        Some(_) => println!("  summary: present (the run's summary.json)"),
        None => println!("  summary: absent (the run did not end cleanly)"),
    }
    Ok(())
}

/// A participant of a system's recording replayed in this process against the others'
/// recorded outputs: replay/trace.csv and diff.csv.
fn replay_system(args: &ReplayArgs, recording: &SystemRecording) -> Result<(), CliError> {
    let shown = args.recording.display().to_string();
    let Some(name) = &args.participant else {
        let names: Vec<&str> = recording
            .participants
            .iter()
            .map(|p| p.name.as_str())
            .collect();
        return Err(CliError::bad_input(format!(
            "{shown}: a system's recording: name the participant to replay with --participant \
             ({})",
            names.join(", ")
        )));
    };
    let (source, scenario) = recorded_scenario(recording, &shown).map_err(CliError::bad_input)?;
    let live = match &args.from {
        None => (source.clone(), scenario.clone()),
        Some(path) => {
            let other = ScenarioSource::read(path).map_err(CliError::bad_input)?;
            let parsed = other.parse().map_err(CliError::bad_input)?;
            (other, parsed)
        }
    };
    let (system, _) = source
        .planned_system(&scenario)
        .map_err(CliError::bad_input)?;
    let out = out_dir(args);
    std::fs::create_dir_all(&out)
        .map_err(|e| CliError::Failed(format!("cannot create {}: {e}", out.display())))?;
    let trace_path = out.join("trace.csv");
    let mut trace = SystemTrace::create(&trace_path, &system)
        .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", trace_path.display())))?;
    let refused = |message: String| {
        drop(std::fs::remove_file(&trace_path));
        drop(std::fs::remove_dir(&out));
        CliError::BadInput(message)
    };
    // A program of the user's runs on the bus, every other participant given by the master.
    let external = live
        .1
        .participant_tables()
        .iter()
        .find_map(|table| match table {
            ParticipantTable::External {
                name: n, command, ..
            } if n == name => Some(command.clone()),
            _ => None,
        });
    let comparison = match external {
        None => {
            let compared = replay_participant(
                recording,
                (&source, &scenario),
                name,
                (&live.0, &live.1),
                &mut trace,
            )
            .map_err(|e| refused(e.to_string()))?;
            trace.finish().map_err(|e| {
                CliError::Failed(format!("cannot write {}: {e}", trace_path.display()))
            })?;
            compared
        }
        Some(command) => {
            let options = SystemBusOptions {
                run_id: args.run_id.clone(),
                attach_timeout: Duration::from_secs_f64(args.attach_timeout_s),
                ..SystemBusOptions::default()
            };
            replay_participant_on_bus(
                recording,
                (&source, &scenario),
                name,
                SeatLaunch::External(command),
                &options,
                &mut trace,
            )
            .map_err(|e| match e {
                BusReplayError::BadInput(message) => refused(message),
                BusReplayError::Failed(message) => CliError::Failed(message),
            })?
        }
    };
    let against = match &args.from {
        None => format!("participant `{name}` as recorded"),
        Some(path) => format!("participant `{name}` of {}", path.display()),
    };
    report(args, &against, &comparison, &["trace.csv"])
}

/// The files a replay over the bus writes into its output directory besides diff.csv.
const BUS_REPLAY_FILES: [&str; 2] = ["trace.csv", "run.mcap"];

/// The recorded states published by a replaying plant on the bus, answered by an external
/// controller; its commands (from the replay's own recording) compared with the recorded ones.
fn replay_controller_on_the_bus(
    args: &ReplayArgs,
    recording: &Recording,
    source: &RecordedScenario,
    scenario: &Scenario,
) -> Result<(), CliError> {
    let options = BusOptions {
        external_controller: true,
        attach_timeout: Duration::from_secs_f64(args.attach_timeout_s),
        ..replay_options(args, Role::Plant)
    };
    let replayed = run_on_the_bus(args, source, scenario, &options)?;
    let commands: Vec<CommandSample> = replayed.commands.iter().map(|c| c.sample).collect();
    let comparison = compare_commands(recording, &commands).map_err(CliError::failed)?;
    report(
        args,
        "the external controller",
        &comparison,
        &BUS_REPLAY_FILES,
    )
}

/// The recorded commands sent by a replaying controller on the bus to a plant process (the
/// recorded plant, or `other`'s [plant] and [valve]); its states (from the replay's own
/// recording) compared with the recorded ones. The replay runs afap: pacing changes no value.
fn replay_plant_on_the_bus(
    args: &ReplayArgs,
    other: Option<&Path>,
    recording: &Recording,
    source: &RecordedScenario,
    mut scenario: Scenario,
) -> Result<(), CliError> {
    let mut against = "the recorded plant".to_string();
    if let Some(path) = other {
        let other = Scenario::load(path)
            .and_then(|s| s.loop_only(&path.display().to_string()))
            .map_err(CliError::bad_input)?;
        scenario.plant = other.plant;
        scenario.valve = other.valve;
        against = format!("the plant of {}", path.display());
    }
    scenario.bus.pacing = Pacing::Afap;
    let options = replay_options(args, Role::Controller);
    let replayed = run_on_the_bus(args, source, &scenario, &options)?;
    let states: Vec<StateSample> = replayed.states.iter().map(|s| s.sample).collect();
    let comparison = compare_states(recording, &states).map_err(CliError::failed)?;
    report(args, &against, &comparison, &BUS_REPLAY_FILES)
}

/// A bus run in which the spawned `stand_in` replays its side of the recording.
fn replay_options(args: &ReplayArgs, stand_in: Role) -> BusOptions {
    BusOptions {
        run_id: args.run_id.clone(),
        stand_in: Some(StandIn {
            role: stand_in,
            recording: args.recording.clone(),
        }),
        ..BusOptions::default()
    }
}

/// Runs `scenario` on the bus with `options`, writing the replay's own trace.csv and run.mcap
/// to the output directory; returns that recording.
fn run_on_the_bus(
    args: &ReplayArgs,
    source: &RecordedScenario,
    scenario: &Scenario,
    options: &BusOptions,
) -> Result<Recording, CliError> {
    let out = out_dir(args);
    let settings = BusSettings {
        wait: options.wait,
        external_controller: options.external_controller,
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
                options,
                &mut trace,
                Some(&mut recorder),
            );
            trace.finish().map_err(|e| e.to_string())?;
            recorder.finish(None).map_err(|e| e.to_string())?;
            run.map_err(|failure| failure.error.to_string())?;
            Recording::read(&replay_recording).map_err(|e| e.to_string())
        });
    outcome.map_err(|e| CliError::Failed(format!("replay over the bus: {e}")))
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
/// `--tolerance`). `also_written`: the other files the replay wrote into its directory.
fn report(
    args: &ReplayArgs,
    against: &str,
    comparison: &Comparison,
    also_written: &[&str],
) -> Result<(), CliError> {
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
    for name in also_written {
        println!("  wrote {}", out.join(name).display());
    }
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
