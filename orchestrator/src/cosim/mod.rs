//! Multi-process runner: plant and controller run as separate processes and exchange one state
//! and one command sample per tick over iceoryx2 (docs/protocol.md). This module is their
//! supervisor and trace collector, never a hop in the per-tick path:
//!
//! 1. remove what crashed runs left behind ([`imp_bus::cleanup`]), create the run's services;
//! 2. spawn `plant` (and `controller`, unless it is external; `imp-link near` for a participant
//!    on another host, docs/cross-host.md) and admit them ([`admission`]);
//! 3. send Start with the schedule, then drain every state and command sample into the trace
//!    ([`collector`]) while watching the participants ([`processes`]) and sending heartbeats;
//! 4. send Stop, reap the children, remove what dead participants left in shared memory, report
//!    latency, jitter, CPU and bad commands ([`report`]).
//!
//! Faults and how each is detected: docs/reliability.md.
//!
//! [`run_multi_process`] is the entry point. Rows are pushed to the trace as ticks complete, so
//! a failed run keeps them; [`run_multi_process_keeping_figures`] also keeps the bus figures
//! ([`BusReport`]) of those ticks.

mod admission;
mod collector;
pub(crate) mod liveness;
pub(crate) mod processes;
mod report;
mod session;

use std::path::PathBuf;
use std::time::Duration;

pub use imp_bus::realtime::RealtimeSettings;
pub use imp_bus::{WaitSettings, WaitStrategy};
pub use imp_loop_wire::Role;
pub use processes::locate_binary;
pub use report::{BusReport, CpuSeconds, DeadTime, Percentiles};
pub use session::{participant_launch, Launch};

use crate::scenario::Scenario;
use crate::trace::TraceWriter;
use imp_recording::Recorder;
use imp_schemas::StopReason;

/// Settings of a multi-process run that are not part of the scenario.
#[derive(Debug, Clone)]
pub struct BusOptions {
    /// Services live under `imp/<run_id>/`; `None` = a fresh id (printed to stderr).
    pub run_id: Option<String>,
    /// Wait strategy of the spawned participants (`strategy: None` = default for the pacing).
    pub wait: WaitSettings,
    /// Attach an external controller instead of spawning one (also implied by
    /// `[controller] kind = "external"`).
    pub external_controller: bool,
    /// How long to wait for the external controller to say hello.
    pub attach_timeout: Duration,
    /// Directory holding the `plant` and `controller` binaries; `None` = next to this executable.
    pub bin_dir: Option<PathBuf>,
    /// Abort when no tick completes for this long; `None` = [`default_stall_timeout`].
    pub stall_timeout: Option<Duration>,
    /// Optional SCHED_FIFO / mlockall / CPU affinity of the spawned plant and controller
    /// (passed as participant flags; each participant reports a refusal on stderr).
    pub plant_realtime: RealtimeSettings,
    pub controller_realtime: RealtimeSettings,
    /// A realtime run whose settings name no priority runs its spawned participants under
    /// SCHED_FIFO [`imp_bus::realtime::DEFAULT_REALTIME_PRIORITY`] where the machine permits it
    /// (`false`: `--realtime-priority 0`).
    pub default_priority: bool,
    /// Stream per-tick loop latency and jitter to this file (`latency.csv`) while the run goes.
    pub latency_csv: Option<PathBuf>,
    /// One spawned participant replays its side of this recording instead of computing it
    /// (`orchestrator replay` over the bus).
    pub stand_in: Option<StandIn>,
    /// A participant on another host (docs/cross-host.md): spawn `imp-link near` in its place.
    pub remote: Option<RemoteParticipant>,
}

/// A spawned participant started with `--replay RUN.mcap`: the plant publishes the recorded
/// states (a controller replay), the controller answers with the recorded commands (a plant
/// replay). The other side cannot tell the difference from a live run.
#[derive(Debug, Clone)]
pub struct StandIn {
    pub role: Role,
    pub recording: PathBuf,
}

/// A participant on another host behind `imp-link far`: the run spawns `imp-link near` as its
/// stand-in (watched like any spawned participant) and waits up to the attach timeout for it.
#[derive(Debug, Clone)]
pub struct RemoteParticipant {
    pub role: Role,
    /// `imp-link near` flags that say where the link is and how it is protected: `--listen`,
    /// `--connect`, `--zenoh-config`, `--tls`, `--insecure-link`, `--cpu`.
    pub link_args: Vec<String>,
}

impl RemoteParticipant {
    /// What `summary.json` says of the link.
    pub fn security(&self) -> String {
        link_security(&self.link_args).into()
    }
}

/// How a link with these `imp-link near` flags is protected: plain TCP with
/// `--insecure-link`, mutual TLS otherwise (`imp-link near` refuses to start without its
/// material).
pub(crate) fn link_security(link_args: &[String]) -> &'static str {
    match link_args.iter().any(|arg| arg == "--insecure-link") {
        true => "insecure (--insecure-link): plain TCP, unencrypted and unauthenticated",
        false => "mutual TLS",
    }
}

/// The command line of one side of `imp-link` (`side`: `near` or `far`) for a participant on
/// another host: its seat (`--role controller`, `--participant sensor`), the run, the waits and
/// the link's flags.
pub(crate) fn link_side_args(
    side: &str,
    seat: [&str; 2],
    run_id: &str,
    wait: &WaitSettings,
    attach_timeout: Duration,
    link_args: &[String],
) -> Vec<String> {
    let mut args: Vec<String> = [side, seat[0], seat[1], "--run-id", run_id]
        .map(String::from)
        .to_vec();
    args.extend([
        "--wait".into(),
        wait.strategy.map_or("auto".into(), |s| s.to_string()),
        "--spin-margin-us".into(),
        wait.spin_margin.to_string(),
        "--attach-timeout-s".into(),
        attach_timeout.as_secs_f64().to_string(),
    ]);
    args.extend(link_args.iter().cloned());
    args
}

/// The per-tick watchdog's default: max(100 ms, 100 dt). A healthy tick takes µs (afap) or dt
/// (realtime), and a descheduled process on a loaded 2-core machine loses a few scheduler
/// periods (~10 ms each), so 100 ms never fires by accident but still ends a hung run within a
/// tenth of a second. Slow buses (dt > 1 ms) get 100 ticks of patience.
pub fn default_stall_timeout(dt_s: f64) -> Duration {
    Duration::from_millis(100).max(Duration::from_secs_f64(100.0 * dt_s))
}

impl Default for BusOptions {
    fn default() -> Self {
        BusOptions {
            run_id: None,
            wait: WaitSettings::default(),
            external_controller: false,
            attach_timeout: Duration::from_secs(60),
            bin_dir: None,
            stall_timeout: None,
            plant_realtime: RealtimeSettings::default(),
            controller_realtime: RealtimeSettings::default(),
            default_priority: true,
            latency_csv: None,
            stand_in: None,
            remote: None,
        }
    }
}

/// Why a multi-process run could not start or ended early.
#[derive(Debug, thiserror::Error)]
pub enum BusRunError {
    #[error("plant: {0}")]
    Plant(#[from] imp_plant::PlantConfigError),
    #[error("cannot start a participant: {0}")]
    Spawn(String),
    #[error("bus: {0}")]
    Bus(#[from] imp_bus::BusError),
    #[error("timed out: {0}")]
    Timeout(String),
    #[error("participant lost: {0}")]
    ParticipantLost(String),
    /// A participant completed no tick: `awaited` names it and what it owes, `verdict` what
    /// `/proc` says about it (docs/reliability.md).
    #[error(
        "no tick completed for {waited:.1?}: {awaited} (last completed tick: {}); {verdict}; \
         if it only needs more time, raise --stall-timeout-s (now {timeout:?})",
        last_completed_tick.map_or("none".into(), |tick| tick.to_string())
    )]
    Stalled {
        /// How long the run went without a tick.
        waited: Duration,
        timeout: Duration,
        awaited: String,
        verdict: String,
        last_completed_tick: Option<u64>,
    },
    #[error("interrupted by {}", imp_bus::signals::signal_name(*signal))]
    Interrupted { signal: i32 },
    #[error("protocol violation: {0}")]
    Protocol(String),
    #[error("bad command: {0}")]
    BadCommand(#[from] imp_loop_wire::CommandRejected),
    /// A connection of a system carried a NaN or an infinity.
    #[error("{0}")]
    NonFinite(imp_system::ExecutorError),
    #[error("output file: {0}")]
    Trace(#[from] std::io::Error),
    #[error("recording: {0}")]
    Recording(#[from] imp_recording::RecordingError),
    #[error("the scenario declares its own participants ([[participant]]): the plant-controller runner does not run it")]
    SystemScenario,
    /// A participant of a system declared other ports than the system has for it.
    #[error("{0}; nothing was run")]
    PortsMismatch(String),
    /// An external participant's command names no program that can be found.
    #[error("{0}; nothing was run")]
    Command(String),
    /// A participant exited with [`processes::BAD_INPUT_STATUS`] before it joined.
    #[error("{0}; nothing was run")]
    ParticipantRefusedInput(String),
}

impl BusRunError {
    /// What the participants are told when this error ends the run.
    fn stop_reason(&self) -> StopReason {
        match self {
            BusRunError::Interrupted { .. } => StopReason::Interrupted,
            BusRunError::ParticipantLost(_) => StopReason::ParticipantLost,
            BusRunError::Stalled { .. } | BusRunError::Timeout(_) => StopReason::Stalled,
            _ => StopReason::Error,
        }
    }

    /// The run was refused for its own settings (a run id that is malformed or in use):
    /// nothing started.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            BusRunError::SystemScenario
                | BusRunError::PortsMismatch(_)
                | BusRunError::Command(_)
                | BusRunError::ParticipantRefusedInput(_)
                | BusRunError::Bus(
                    imp_bus::BusError::RunIdInUse { .. } | imp_bus::BusError::InvalidRunId(_)
                )
        )
    }

    /// The signal that interrupted the run (SIGINT, SIGTERM), if that is what ended it.
    pub fn termination_signal(&self) -> Option<i32> {
        match self {
            BusRunError::Interrupted { signal } => Some(*signal),
            _ => None,
        }
    }
}

/// A run that ended early, with the bus figures of the ticks it completed (`None` when it
/// failed before Start).
#[derive(Debug)]
pub struct BusFailure {
    pub error: BusRunError,
    pub figures: Option<Box<BusReport>>,
    /// Start went out: the run was not refused at admission (run id in use, nobody attached).
    pub started: bool,
}

/// Runs `scenario` with plant and controller as separate processes; see the module docs.
pub fn run_multi_process(
    scenario: &Scenario,
    options: &BusOptions,
    trace: &mut TraceWriter,
) -> Result<BusReport, BusRunError> {
    run_multi_process_keeping_figures(scenario, options, trace, None)
        .map_err(|failure| failure.error)
}

/// [`run_multi_process`], keeping the figures of a failed run for its `summary.json`, and
/// recording every sample that crosses the bus into `recorder`.
pub fn run_multi_process_keeping_figures(
    scenario: &Scenario,
    options: &BusOptions,
    trace: &mut TraceWriter,
    recorder: Option<&mut Recorder>,
) -> Result<BusReport, BusFailure> {
    if scenario.is_system() {
        return Err(BusFailure {
            error: BusRunError::SystemScenario,
            figures: None,
            started: false,
        });
    }
    session::run(scenario, options, trace, recorder)
}
