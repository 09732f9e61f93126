//! `orchestrator run`: one scenario, in one process or as separate processes over the bus.

use crate::error::CliError;
use crate::system::{apply_master, MasterArg};
use imp_orchestrator::cosim::{
    run_multi_process_keeping_figures, BusOptions, BusReport, Percentiles, RemoteParticipant, Role,
    WaitSettings, WaitStrategy,
};
use imp_orchestrator::disk::{free_bytes, human_bytes, OutputEstimate, LARGE_OUTPUT_BYTES};
use imp_orchestrator::inprocess::{run_in_process_recording, sampling_report};
use imp_orchestrator::progress::Progress;
use imp_orchestrator::record::{run_metadata, system_metadata, BusSettings, RecordedScenario};
use imp_orchestrator::row_file::TraceEvery;
use imp_orchestrator::run_dir::{Claim, RunDir, RunDirError, LOCK_FILE};
use imp_orchestrator::scenario::{Pacing, Scenario, ScenarioError, ScenarioSource};
use imp_orchestrator::ssp_system::is_ssp_path;
use imp_orchestrator::summary::Summary;
use imp_orchestrator::system::{
    run_system, run_system_on_bus, BusSchedule, RemoteSeat, SystemBusOptions, SystemBusReport,
    SystemTrace, EXTERNAL_KIND,
};
use imp_orchestrator::trace::TraceWriter;
use imp_participants::args::LaunchArgs;
use imp_recording::{Recorder, Recording, RecordingSize, RunMetadata};
use imp_system::{Plan, System};
use std::collections::BTreeMap;
use std::num::NonZeroU64;
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML), or an SSP system: a .ssp archive, a SystemStructure.ssd or a
    /// folder holding one (docs/ssp.md). Default: the built-in scenarios/default.toml.
    pub scenario: Option<PathBuf>,
    /// Run the scenario recorded in this run.mcap (its text and overrides, from the metadata)
    /// instead of a scenario file.
    #[arg(long, value_name = "RUN.mcap", conflicts_with_all = ["scenario", "pacing", "rate_hz", "duration_s"])]
    pub rerun: Option<PathBuf>,
    /// Output directory [default: runs/<scenario name>]. It holds this run's files only:
    /// trace.csv, summary.json, run.mcap (unless --no-record), latency.csv (multi-process runs),
    /// plot.png/.svg and latency.png/.svg (with --plot), and run.lock while the run goes (a
    /// second run into it is refused). Files an earlier run wrote there and this one does not
    /// are removed, and named; other files are left alone.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run plant and controller (or a system's participants) in this process instead of as
    /// separate processes.
    #[arg(long)]
    pub in_process: bool,
    /// System scenarios: spawn no process for this participant, wait up to --attach-timeout-s
    /// for one started by hand (`orchestrator participant --scenario F --name NAME --run-id
    /// ID`, with this run's --run-id).
    #[arg(long, value_name = "NAME")]
    pub attach: Option<String>,
    /// Override the scenario's pacing (realtime: tick k at k·dt of wall clock; afap: as fast as possible).
    #[arg(long, value_enum)]
    pub pacing: Option<Pacing>,
    /// Override the scenario's bus rate [Hz].
    #[arg(long, allow_negative_numbers = true, value_parser = positive_number)]
    pub rate_hz: Option<f64>,
    /// Override the scenario's duration, or an SSP system's stop time [s].
    #[arg(long, allow_negative_numbers = true, value_parser = positive_number)]
    pub duration_s: Option<f64>,
    /// The master algorithm of a system, instead of the scenario's `[bus] master` or an SSP
    /// system's jacobi (docs/systems.md).
    #[arg(long, value_enum)]
    pub master: Option<MasterArg>,
    /// A shared library to load (RTLD_GLOBAL) before the FMUs of an SSP system, for FMU
    /// binaries that use symbols they do not link, such as pythonfmu's libpython (repeatable;
    /// a scenario's FMU names its own in `preload = [...]`).
    #[arg(long, value_name = "LIB")]
    pub preload: Vec<PathBuf>,
    /// Spawn no controller: wait for an external process that speaks docs/protocol.md
    /// (same as `[controller] kind = "external"`).
    #[arg(long)]
    pub external_controller: bool,
    /// How long to wait for an external controller (or an --attach participant) to attach [s].
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true, value_parser = positive_number)]
    pub attach_timeout_s: f64,
    /// Services live under imp/<RUN_ID>/ [default: a fresh id, printed].
    #[arg(long)]
    pub run_id: Option<String>,
    /// Wait strategy of the participants: spin, spin-yield, sleep-spin, event
    /// [default: sleep-spin for realtime, spin-yield for afap].
    #[arg(long)]
    pub wait: Option<WaitStrategy>,
    /// How long before a deadline a sleeping strategy wakes up to spin: whole µs, or `auto`
    /// (each participant keeps it at the 99th percentile of its own wake-up overshoot, at most
    /// a quarter of the bus step).
    #[arg(long, default_value_t = imp_bus::SpinMargin::default())]
    pub spin_margin_us: imp_bus::SpinMargin,
    /// Abort a multi-process run when no tick completes for this long [s]
    /// [default: max(0.1, 100·dt); docs/reliability.md].
    #[arg(long, allow_negative_numbers = true, value_parser = positive_number)]
    pub stall_timeout_s: Option<f64>,
    /// Keep every N-th tick in trace.csv and latency.csv (tick 0, N, 2N, … and the last
    /// completed tick); summary.json and the latency figures still cover every tick.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub trace_every: u64,
    /// Do not write run.mcap (the recording of every bus sample; docs/recording.md).
    #[arg(long)]
    pub no_record: bool,
    /// After the run, write plot.png and plot.svg (and latency.png/.svg for multi-process runs)
    /// into the output directory, as `orchestrator plot` does: the IMP loop's panels, or for a
    /// system every signal over time.
    #[arg(long)]
    pub plot: bool,
    /// Run this participant on another host behind `imp-link far` (docs/cross-host.md):
    /// spawn `imp-link near` in its place, which waits up to --attach-timeout-s for it. The
    /// loop's `controller` or `plant`, or any participant of a system by its name.
    #[arg(
        long,
        value_name = "PARTICIPANT",
        conflicts_with = "external_controller"
    )]
    pub remote: Option<String>,
    /// zenoh endpoint the link listens on, e.g. tcp/192.0.2.10:7447 (with --remote; repeatable).
    #[arg(long, requires = "remote")]
    pub link_listen: Vec<String>,
    /// zenoh endpoint the link connects to (with --remote; repeatable).
    #[arg(long, requires = "remote")]
    pub link_connect: Vec<String>,
    /// zenoh config file (JSON5) of the link, e.g. link/zenoh/host-a.json5 (with --remote).
    #[arg(long, requires = "remote")]
    pub link_config: Option<PathBuf>,
    /// Pin `imp-link near`, zenoh's threads included, to this CPU (with --remote; keep it off
    /// the local participant's CPU, docs/cross-host.md).
    #[arg(long, requires = "remote")]
    pub link_cpu: Option<usize>,
    /// This host's TLS material for the link: a directory with ca.pem, cert.pem and key.pem
    /// (`imp-link make-certs`), with tls/ endpoints (with --remote; or name the files in
    /// --link-config).
    #[arg(long, value_name = "DIR", requires = "remote")]
    pub link_tls: Option<PathBuf>,
    /// Plain TCP for the link (tcp/ endpoints): unencrypted and unauthenticated, anyone who
    /// reaches the endpoint can join it (with --remote; docs/cross-host.md, "Security").
    #[arg(long, requires = "remote", conflicts_with = "link_tls")]
    pub insecure_link: bool,
    #[command(flatten)]
    pub launch: LaunchArgs,
}

/// A finite number > 0 (clap names the flag in its error). Negative numbers reach this check
/// instead of clap's advice to write `-- -1`.
pub fn positive_number(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() && value > 0.0 => Ok(value),
        Ok(value) => Err(format!("must be a positive number, got {value}")),
        Err(e) => Err(e.to_string()),
    }
}

impl RunArgs {
    /// `--remote` of a run of the loop: its role, if it names one.
    fn remote_role(&self) -> Option<Role> {
        match self.remote.as_deref()? {
            "controller" => Some(Role::Controller),
            "plant" => Some(Role::Plant),
            _ => None,
        }
    }

    fn remote(&self) -> Option<RemoteParticipant> {
        Some(RemoteParticipant {
            role: self.remote_role()?,
            link_args: self.link_args(),
        })
    }

    /// The `imp-link near` flags of `--remote`: where the link is and how it is protected.
    fn link_args(&self) -> Vec<String> {
        let flag = |name: &str, values: &[String]| -> Vec<String> {
            values
                .iter()
                .flat_map(|value| [name.to_string(), value.clone()])
                .collect()
        };
        let config: Vec<String> = self
            .link_config
            .iter()
            .map(|path| path.display().to_string())
            .collect();
        let tls: Vec<String> = self
            .link_tls
            .iter()
            .map(|path| path.display().to_string())
            .collect();
        let cpu: Vec<String> = self.link_cpu.iter().map(usize::to_string).collect();
        let insecure: Vec<String> = self
            .insecure_link
            .then(|| "--insecure-link".to_string())
            .into_iter()
            .collect();
        [
            flag("--listen", &self.link_listen),
            flag("--connect", &self.link_connect),
            flag("--zenoh-config", &config),
            flag("--tls", &tls),
            flag("--cpu", &cpu),
            insecure,
        ]
        .concat()
    }
}

impl RunArgs {
    /// The wait flags a participant process of this run gets.
    pub(crate) fn wait_flags(&self) -> Vec<String> {
        let mut flags = Vec::new();
        if let Some(wait) = self.wait {
            flags.extend(["--wait".to_string(), wait.to_string()]);
        }
        flags.extend([
            "--spin-margin-us".to_string(),
            self.spin_margin_us.to_string(),
        ]);
        flags
    }

    fn trace_every(&self) -> TraceEvery {
        TraceEvery(NonZeroU64::new(self.trace_every).expect("clap refuses 0"))
    }

    fn bus_options(&self) -> BusOptions {
        BusOptions {
            run_id: self.run_id.clone(),
            wait: WaitSettings {
                strategy: self.wait,
                spin_margin: self.spin_margin_us,
            },
            external_controller: self.external_controller,
            attach_timeout: Duration::from_secs_f64(self.attach_timeout_s),
            bin_dir: self.launch.bin_dir.clone(),
            stall_timeout: self.stall_timeout_s.map(Duration::from_secs_f64),
            plant_realtime: self.launch.plant(),
            controller_realtime: self.launch.controller(),
            default_priority: self.launch.default_priority(),
            latency_csv: None,
            stand_in: None,
            remote: self.remote(),
        }
    }
}

/// The scenario file (or the one recorded in `--rerun`) with the command-line overrides, as
/// the recording keeps it, and the scenario they make.
fn load_scenario(args: &RunArgs) -> Result<(RecordedScenario, Scenario), CliError> {
    if let Some(path) = &args.rerun {
        let recording = Recording::read(path).map_err(CliError::bad_input)?;
        let recorded = RecordedScenario::of_recording(&recording, &path.display().to_string())
            .map_err(CliError::bad_input)?;
        let scenario = recorded.scenario().map_err(CliError::bad_input)?;
        return Ok((recorded, scenario));
    }
    let source =
        ScenarioSource::read_or_default(args.scenario.as_deref()).map_err(CliError::bad_input)?;
    let remote = args.remote_role();
    let scenario =
        with_overrides(&source, &args.overrides(), remote).map_err(CliError::bad_input)?;
    let overrides = [
        args.pacing.map(|p| format!("bus.pacing={p}")),
        args.rate_hz.map(|r| format!("bus.rate_hz={r:?}")),
        args.duration_s.map(|d| format!("duration_s={d:?}")),
    ]
    .into_iter()
    .flatten()
    .map(|text| text.parse().expect("a KEY=VALUE override"))
    .collect();
    Ok((RecordedScenario { source, overrides }, scenario))
}

/// The command-line settings that override a scenario's own.
#[derive(Debug, Clone, Copy, Default)]
pub struct Overrides {
    pub pacing: Option<Pacing>,
    pub rate_hz: Option<f64>,
    pub duration_s: Option<f64>,
}

impl Overrides {
    /// The same settings as flags, for a process that reads the scenario itself.
    pub fn as_flags(&self) -> Vec<String> {
        [
            self.pacing.map(|p| ["--pacing".to_string(), p.to_string()]),
            self.rate_hz
                .map(|r| ["--rate-hz".to_string(), format!("{r:?}")]),
            self.duration_s
                .map(|d| ["--duration-s".to_string(), format!("{d:?}")]),
        ]
        .into_iter()
        .flatten()
        .flatten()
        .collect()
    }
}

impl RunArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            pacing: self.pacing,
            rate_hz: self.rate_hz,
            duration_s: self.duration_s,
        }
    }
}

/// The scenario with the command-line overrides applied to the parsed struct (so errors name
/// the flags), re-validated. A `remote` participant's FMU is on its own host, and checked there.
pub fn with_overrides(
    source: &ScenarioSource,
    overrides: &Overrides,
    remote: Option<Role>,
) -> Result<Scenario, ScenarioError> {
    let mut scenario = source.parse_without(remote)?;
    if let Some(pacing) = overrides.pacing {
        scenario.bus.pacing = pacing;
    }
    if let Some(rate_hz) = overrides.rate_hz {
        scenario.bus.rate_hz = rate_hz;
    }
    if let Some(duration_s) = overrides.duration_s {
        scenario.duration_s = duration_s;
    }
    // Overrides go through the same checks as the file's own values; an error about a value
    // a flag set names the flag, not the file.
    scenario
        .check_without(&source.origin, remote)
        .map_err(|error| match &error {
            ScenarioError::Invalid { key, message, .. } => match flag_setting(overrides, key) {
                Some(flag) => ScenarioError::Flag {
                    flag: flag.to_string(),
                    message: message.clone(),
                },
                None => error,
            },
            _ => error,
        })?;
    Ok(scenario)
}

/// The command-line flag that set the scenario key `key`, if one did.
fn flag_setting(args: &Overrides, key: &str) -> Option<&'static str> {
    match key {
        "duration_s" if args.duration_s.is_some() => Some("--duration-s"),
        "bus.rate_hz" if args.rate_hz.is_some() => Some("--rate-hz"),
        _ => None,
    }
}

pub fn run(args: RunArgs) -> Result<(), CliError> {
    if let Some(path) = args.scenario.as_deref().filter(|p| is_ssp_path(p)) {
        return crate::ssp::run_ssp(&args, path);
    }
    if !args.preload.is_empty() {
        return Err(CliError::bad_input(
            "--preload is for the FMUs of an SSP system; a scenario's FMU names the libraries \
             to preload in its table (`preload = [...]`, docs/fmi.md)",
        ));
    }
    let (recorded, mut scenario) = load_scenario(&args)?;
    apply_master(&mut scenario, args.master, &recorded.source.origin)?;
    if scenario.is_system() {
        return run_system_scenario(&args, &recorded.source, &scenario);
    }
    if args.attach.is_some() {
        return Err(CliError::bad_input(format!(
            "{}: --attach names a participant of a system scenario ([[participant]]); the \
             loop's external controller attaches with --external-controller",
            recorded.source.origin
        )));
    }
    if let Some(name) = args
        .remote
        .as_deref()
        .filter(|_| args.remote_role().is_none())
    {
        return Err(CliError::bad_input(format!(
            "{}: --remote {name}: a run of the loop has the participants controller and plant",
            recorded.source.origin
        )));
    }
    if let Some(remote) = args.remote() {
        check_link(&remote.link_args, args.launch.bin_dir.as_deref())?;
    }
    if args.insecure_link {
        eprintln!(
            "warning: the link to the other host is plain TCP (--insecure-link): unencrypted \
             and unauthenticated; anyone who reaches its endpoint can read and inject this \
             run's states and commands"
        );
    }
    let name = recorded.source.name.clone();
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(&name));
    let bus_settings = (!args.in_process).then_some(BusSettings {
        wait: WaitSettings {
            strategy: args.wait,
            spin_margin: args.spin_margin_us,
        },
        external_controller: args.external_controller,
    });
    let metadata = (!args.no_record).then(|| run_metadata(&recorded, &scenario, bus_settings));
    check_output_fits(&scenario, &args, metadata.as_ref(), &out_dir)
        .map_err(CliError::bad_input)?;
    let mut run_dir = claim_run_dir(&out_dir)?;
    let progress = Progress::new(format!("run {name}"), scenario.steps());
    let trace_path = out_dir.join("trace.csv");
    let mut trace = TraceWriter::create(&trace_path)
        .map_err(|e| CliError::failed(format!("cannot write {}: {e}", trace_path.display())))?
        .every(args.trace_every())
        .with_progress(progress.clone());
    let recording_path = out_dir.join("run.mcap");
    let mut recorder = match &metadata {
        None => None,
        Some(metadata) => {
            Some(Recorder::create(&recording_path, metadata).map_err(CliError::failed)?)
        }
    };
    let sampling = sampling_report(&scenario).ok();
    for warning in sampling.iter().flat_map(|r| &r.warnings) {
        eprintln!("warning: {warning}");
    }
    // A run ended by SIGINT/SIGTERM exits with 128 + the signal, as the shell would report it.
    let mut signal = None;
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
            Err(failure) if !failure.started => {
                // Refused before the first tick: the directory is left as it was.
                drop((trace, recorder));
                if let Err(e) = run_dir.restore_earlier_run() {
                    eprintln!("error: {e}");
                }
                return Err(match failure.error.termination_signal() {
                    Some(signal) => CliError::Signal {
                        signal,
                        message: failure.error.to_string(),
                    },
                    None if failure.error.is_bad_input() => CliError::bad_input(failure.error),
                    None => CliError::failed(failure.error),
                });
            }
            Err(failure) => {
                signal = failure.error.termination_signal();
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
    let mut summary = Summary::new(&name, &scenario, &mode, &trace);
    summary.sampling = sampling;
    if let Some(joined) = bus_report
        .as_ref()
        .and_then(|r| r.external_controller.as_ref())
    {
        summary.controller = Some(format!("external {joined}"));
    }
    summary.bus = bus_report.as_ref().map(|r| {
        let mut value = serde_json::to_value(r).expect("bus report serialises");
        // `mode` is already a summary field.
        value.as_object_mut().map(|fields| fields.remove("mode"));
        value
    });
    let result = match (outcome, flushed) {
        (Ok(()), Ok(())) => Ok(()),
        (Err(message), _) => {
            summary = summary.failed(message.clone());
            Err(match signal {
                Some(signal) => CliError::Signal { signal, message },
                None => CliError::Failed(message),
            })
        }
        (Ok(()), Err(e)) => {
            let message = e.to_string();
            summary = summary.failed(message.clone());
            Err(CliError::Failed(message))
        }
    };
    let summary_path = out_dir.join("summary.json");
    if let Err(e) = summary.write(&summary_path) {
        // A run that failed (e.g. on the full disk that also stops the summary) reports its
        // own reason and exit code; the summary's failure is one more line.
        eprintln!("error: cannot write summary: {e}");
        return result.and(Err(CliError::failed("summary.json not written")));
    }
    if let Some(recorder) = recorder {
        let summary_json = std::fs::read_to_string(&summary_path).ok();
        if let Err(e) = recorder.finish(summary_json.as_deref()) {
            // A run that failed already (perhaps on this very recording) keeps its own reason
            // and exit code.
            match &result {
                Ok(()) => return Err(CliError::failed(e.to_string())),
                Err(_) => eprintln!("error: {e}"),
            }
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
        write_plots(&out_dir).map_err(CliError::Failed)?;
    }
    report_removed(
        &out_dir,
        run_dir.remove_earlier_run().map_err(CliError::failed)?,
    );
    result
}

/// One line naming the files of an earlier run that this run removed from `out_dir`.
fn report_removed(out_dir: &Path, removed: Vec<&str>) {
    if !removed.is_empty() {
        println!(
            "  removed {} of an earlier run in {} (this run does not write them)",
            removed.join(", "),
            out_dir.display()
        );
    }
}

/// A scenario with its own participants: every participant its own process over the bus
/// (or all in this process with --in-process); trace.csv with a column per signal and
/// summary.json. What the loop's runs have beyond that is refused as bad input.
fn run_system_scenario(
    args: &RunArgs,
    source: &ScenarioSource,
    scenario: &Scenario,
) -> Result<(), CliError> {
    let refuse = |what: &str| {
        CliError::bad_input(format!(
            "{}: this scenario declares its own participants ([[participant]]): {what}",
            source.origin
        ))
    };
    if args.trace_every != 1 || args.external_controller {
        return Err(refuse(
            "its run writes trace.csv and summary.json (and plots with --plot), without \
             --trace-every or --external-controller",
        ));
    }
    if !(args.launch.plant().is_empty() && args.launch.controller().is_empty()) {
        return Err(refuse(
            "its participants run without --realtime-priority, --lock-memory, --plant-cpu \
             or --controller-cpu",
        ));
    }
    if args.in_process && (args.attach.is_some() || args.remote.is_some()) {
        return Err(refuse(
            "--attach and --remote need a run on the bus (without --in-process)",
        ));
    }
    let (system, plan) = source
        .planned_system(scenario)
        .map_err(CliError::bad_input)?;
    let external: Vec<&str> = system
        .participants
        .iter()
        .filter(|p| p.kind == EXTERNAL_KIND)
        .map(|p| p.name.as_str())
        .collect();
    if args.in_process && !external.is_empty() {
        return Err(refuse(&format!(
            "{} external: an external participant is a program of its own and runs on the \
             bus only (without --in-process)",
            external.join(", ")
        )));
    }
    if let Some(name) = &args.attach {
        if system.participant(name).is_none() {
            return Err(refuse(&format!(
                "--attach {name}: there is no such participant ({})",
                system.participant_names()
            )));
        }
    }
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(&source.name));
    let run_dir = claim_run_dir(&out_dir)?;
    let mode = match args.in_process {
        true => "in_process".to_string(),
        false => scenario.bus.pacing.to_string(),
    };
    let record = (!args.no_record).then(|| {
        system_metadata(
            &source.origin,
            Some(&source.text),
            &plan,
            scenario.dt_s(),
            &mode,
        )
    });
    write_system_run(
        &out_dir,
        run_dir,
        (&system, &plan),
        (args.plot, record),
        |mode, last_tick| Summary::of_system(&source.name, scenario, mode, last_tick),
        |trace| {
            if args.in_process {
                return Ok(SystemRunOutcome::in_process(
                    run_system(scenario, &system, &plan, trace).map_err(|e| e.to_string()),
                ));
            }
            on_bus(
                args,
                &BusSchedule::of_scenario(scenario),
                participant_args(args, source),
                (&system, &plan),
                trace,
            )
        },
    )
}

/// A system on the bus, one process per participant, each started with `participant_args`
/// after its name and run id. A run refused before its first tick is the error (bad input or
/// failure); a run that started is an outcome.
pub(crate) fn on_bus(
    args: &RunArgs,
    schedule: &BusSchedule,
    participant_args: Vec<String>,
    (system, plan): (&System, &Plan),
    trace: &mut SystemTrace,
) -> Result<SystemRunOutcome, CliError> {
    let remote = match &args.remote {
        None => None,
        Some(name) => {
            if system.participant(name).is_none() {
                return Err(CliError::bad_input(format!(
                    "--remote {name}: there is no such participant ({})",
                    system.participant_names()
                )));
            }
            if args.attach.as_deref() == Some(name.as_str()) {
                return Err(CliError::bad_input(format!(
                    "--remote {name} and --attach {name}: a participant is on another host or \
                     started by hand here, not both"
                )));
            }
            let link_args = args.link_args();
            check_link(&link_args, args.launch.bin_dir.as_deref())?;
            Some(RemoteSeat {
                name: name.clone(),
                link_args,
            })
        }
    };
    let options = SystemBusOptions {
        remote,
        run_id: args.run_id.clone(),
        wait: WaitSettings {
            strategy: args.wait,
            spin_margin: args.spin_margin_us,
        },
        bin_dir: args.launch.bin_dir.clone(),
        stall_timeout: args.stall_timeout_s.map(Duration::from_secs_f64),
        attach: args.attach.clone(),
        attach_timeout: Duration::from_secs_f64(args.attach_timeout_s),
        participant_args,
    };
    let mode = schedule.pacing.to_string();
    match run_system_on_bus(schedule, system, plan, &options, trace) {
        Ok(report) => Ok(SystemRunOutcome {
            mode,
            result: Ok(()),
            signal: None,
            report: Some(report),
        }),
        Err(failure) if !failure.started => Err(match failure.error.termination_signal() {
            Some(signal) => CliError::Signal {
                signal,
                message: failure.error.to_string(),
            },
            None if failure.error.is_bad_input() => CliError::bad_input(failure.error),
            None => CliError::failed(failure.error),
        }),
        Err(failure) => Ok(SystemRunOutcome {
            mode,
            signal: failure.error.termination_signal(),
            result: Err(failure.error.to_string()),
            report: failure.figures.map(|report| *report),
        }),
    }
}

/// How the rows of a system run were made: in which mode, how it ended, the signal that ended
/// it (SIGINT, SIGTERM) and the bus figures of a run on the bus.
pub(crate) struct SystemRunOutcome {
    pub mode: String,
    pub result: Result<(), String>,
    pub signal: Option<i32>,
    pub report: Option<SystemBusReport>,
}

impl SystemRunOutcome {
    pub(crate) fn in_process(result: Result<(), String>) -> Self {
        SystemRunOutcome {
            mode: "in_process".to_string(),
            result,
            signal: None,
            report: None,
        }
    }
}

/// A system run into the claimed `out_dir`: `step` writes its rows into trace.csv (a column
/// per output value), then summary.json says how it ended (`summary` of the mode and the last
/// tick done), and one line what ran; with `plot`, plot.png and plot.svg of every signal. A run
/// refused before its first tick (`step`'s error) leaves the directory as it was; a failure
/// after it is exit 1 and the rows done stay.
pub(crate) fn write_system_run(
    out_dir: &Path,
    mut run_dir: RunDir,
    (system, plan): (&System, &Plan),
    (plot, record): (bool, Option<BTreeMap<String, String>>),
    summary: impl FnOnce(&str, Option<u64>) -> Summary,
    step: impl FnOnce(&mut SystemTrace) -> Result<SystemRunOutcome, CliError>,
) -> Result<(), CliError> {
    let trace_path = out_dir.join("trace.csv");
    let mut trace = SystemTrace::create(&trace_path, system)
        .map_err(|e| CliError::failed(format!("cannot write {}: {e}", trace_path.display())))?;
    if let Some(metadata) = record {
        trace
            .record(&out_dir.join("run.mcap"), system, metadata)
            .map_err(CliError::failed)?;
    }
    let outcome = match step(&mut trace) {
        Ok(outcome) => outcome,
        Err(refused) => {
            drop(trace);
            if let Err(e) = run_dir.restore_earlier_run() {
                eprintln!("error: {e}");
            }
            return Err(refused);
        }
    };
    let flushed = trace.finish().map_err(|e| e.to_string());
    let mut summary = summary(&outcome.mode, trace.last_tick());
    summary.bus = outcome
        .report
        .as_ref()
        .map(|r| serde_json::to_value(r).expect("bus report serialises"));
    let result = outcome.result.and(flushed);
    if let Err(message) = &result {
        summary = summary.failed(message.clone());
    }
    summary
        .write(&out_dir.join("summary.json"))
        .map_err(|e| CliError::failed(format!("cannot write summary: {e}")))?;
    let recorded = trace.records();
    let summary_json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    trace
        .finish_recording(&summary_json)
        .map_err(CliError::failed)?;
    println!(
        "system {} ({}, {}, {} participants), dt = {} s, {} ticks",
        summary.scenario,
        outcome.mode,
        plan.master,
        system.participants.len(),
        summary.dt_s,
        trace.last_tick().map_or(0, |t| t + 1)
    );
    if let Some(report) = &outcome.report {
        print_system_bus_report(report);
    }
    println!(
        "  wrote {}/trace.csv, summary.json{}",
        out_dir.display(),
        if recorded { " and run.mcap" } else { "" }
    );
    if plot {
        match (write_plots(out_dir), &result) {
            (Err(message), Ok(())) => return Err(CliError::Failed(message)),
            // The run's own failure is the error; the plot's (no rows, say) only a line.
            (Err(message), Err(_)) => eprintln!("error: {message}"),
            (Ok(()), _) => {}
        }
    }
    report_removed(
        out_dir,
        run_dir.remove_earlier_run().map_err(CliError::failed)?,
    );
    result.map_err(|message| match outcome.signal {
        Some(signal) => CliError::Signal { signal, message },
        None => CliError::Failed(message),
    })
}

/// The figures of the run in `out_dir` (`orchestrator plot`), each file named on stdout; the
/// error is a failure's message.
fn write_plots(out_dir: &Path) -> Result<(), String> {
    let files = crate::figures::plot_run(out_dir).map_err(|e| format!("plot: {e}"))?;
    files
        .iter()
        .for_each(|f| println!("  wrote {}", f.display()));
    Ok(())
}

/// What each `orchestrator participant` of a system scenario's run gets after its name and run
/// id: the scenario, this run's overrides and wait settings.
fn participant_args(args: &RunArgs, source: &ScenarioSource) -> Vec<String> {
    let mut flags = vec!["--scenario".to_string(), source.origin.clone()];
    flags.extend(args.overrides().as_flags());
    flags.extend(args.wait_flags());
    flags
}

/// One line for the run, one per participant: round trip and step [µs], CPU.
fn print_system_bus_report(report: &SystemBusReport) {
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "  bus: {} ticks, {:.0} ticks/s from the first tick to the last, wait {}, late ticks {}, \
         orchestrator CPU {:.3} s",
        report.ticks,
        report.ticks_per_s,
        report.wait_strategy,
        report.late_ticks,
        report.orchestrator_cpu_s
    );
    println!(
        "  {:<20}{:>8}{:>18}{:>10}{:>12}{:>10}{:>10}",
        "participant", "pid", "round trip p50", "p99", "step p50", "p99", "CPU"
    );
    for seat in &report.participants {
        println!(
            "  {:<20}{:>8}{:>15.1} µs{:>7.1} µs{:>9.1} µs{:>7.1} µs{:>8}",
            seat.name,
            seat.pid,
            us(seat.round_trip_ns.p50),
            us(seat.round_trip_ns.p99),
            us(seat.step_ns.p50),
            us(seat.step_ns.p99),
            seat.cpu_s
                .map_or("n/a".to_string(), |s| format!("{s:.3} s"))
        );
    }
    if let Some(remote) = &report.remote {
        println!("  link: {remote}");
    }
}

/// Locks `out_dir` for this run (exit 2 naming the run that holds it) and sets the files of an
/// earlier run aside.
pub(crate) fn claim_run_dir(out_dir: &Path) -> Result<RunDir, CliError> {
    let (mut run_dir, claim) = RunDir::claim(out_dir).map_err(|e| match e {
        RunDirError::Busy { .. } => CliError::bad_input(e),
        RunDirError::Io { .. } => CliError::failed(e),
    })?;
    if let Claim::TakenOver { holder } = claim {
        eprintln!(
            "note: {} was left by {}, which is no longer running; this run takes the directory over",
            out_dir.join(LOCK_FILE).display(),
            holder.map_or("a run".to_string(), |h| format!("pid {}", h.pid))
        );
    }
    run_dir.set_earlier_run_aside().map_err(CliError::failed)?;
    Ok(run_dir)
}

/// `imp-link check` with the flags the near side will get: bad TLS material or endpoints are
/// bad input of this run, refused before anything starts.
fn check_link(link_args: &[String], bin_dir: Option<&Path>) -> Result<(), CliError> {
    let binary =
        imp_orchestrator::cosim::locate_binary("imp-link", bin_dir).map_err(CliError::failed)?;
    let output = std::process::Command::new(&binary)
        .arg("check")
        .args(link_args)
        .output()
        .map_err(|e| CliError::failed(format!("cannot run {}: {e}", binary.display())))?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    let message = || {
        format!(
            "the link: {}",
            stderr.trim().trim_start_matches("imp-link: ")
        )
    };
    match output.status.code() {
        Some(0) => Ok(()),
        Some(2) => Err(CliError::BadInput(message())),
        _ => Err(CliError::Failed(message())),
    }
}

/// Refuses a run whose files cannot fit into the free space of `out_dir` (or of its nearest
/// existing parent, so nothing is created), naming both numbers; notes a large one. The
/// recording (`metadata`, `None` with --no-record) is sized by the recorder itself.
fn check_output_fits(
    scenario: &Scenario,
    args: &RunArgs,
    metadata: Option<&RunMetadata>,
    out_dir: &Path,
) -> Result<(), String> {
    let steps = scenario.steps();
    let recording = match metadata.map(RecordingSize::measure) {
        None => None,
        Some(Ok(size)) => Some(size),
        Some(Err(e)) => {
            eprintln!("warning: cannot size the recording, the estimate leaves it out: {e}");
            None
        }
    };
    let estimate = OutputEstimate::of_run(steps, args.trace_every(), !args.in_process, recording);
    let what = format!("{steps} ticks: {}", estimate.by_file());
    let existing = out_dir
        .ancestors()
        .find(|dir| dir.is_dir())
        .unwrap_or(Path::new("."));
    match free_bytes(existing) {
        Ok(free) if estimate.total_bytes() > free => Err(format!(
            "this run would write up to {} ({what}), but {} has {} free; check the rate \
             (--rate-hz, bus.rate_hz) and the duration (--duration-s, duration_s), or write \
             less (--trace-every N, --no-record)",
            human_bytes(estimate.total_bytes()),
            existing.display(),
            human_bytes(free)
        )),
        Ok(_) => {
            if estimate.total_bytes() > LARGE_OUTPUT_BYTES {
                eprintln!(
                    "note: this run writes up to {} ({what}); the progress bar shows its ETA",
                    human_bytes(estimate.total_bytes())
                );
            }
            Ok(())
        }
        Err(e) => {
            eprintln!(
                "warning: cannot read the free space of {}: {e}",
                existing.display()
            );
            Ok(())
        }
    }
}

fn print_bus_report(report: &BusReport) {
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "  bus: {} ticks, {:.0} ticks/s from the first tick to the last, wait {}, deadline misses {}",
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
    if let Some(security) = &report.link_security {
        println!("  link: {security}");
    }
}

fn print_summary(summary: &Summary, out_dir: &Path) {
    println!(
        "scenario {} ({}, {}, {}), dt = {} s",
        summary.scenario,
        summary.mode,
        summary.fidelity.as_deref().unwrap_or("-"),
        summary.controller.as_deref().unwrap_or("-"),
        summary.dt_s
    );
    if let Some(interruption) = &summary.interruption {
        println!("  {interruption}: the figures below cover the ticks before it");
    }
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
