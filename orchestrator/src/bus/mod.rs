//! Multi-process runner: plant and controller run as separate processes and exchange one state
//! and one command sample per tick over iceoryx2 (docs/protocol.md). This module is their
//! supervisor and trace collector, never a hop in the per-tick path:
//!
//! 1. remove what crashed runs left behind ([`cleanup`]), create the run's services;
//! 2. spawn `plant` (and `controller`, unless it is external) and admit them ([`admission`]);
//! 3. send Start with the schedule, then drain every state and command sample into the trace
//!    ([`collector`]) while watching the participants ([`processes`]) and sending heartbeats;
//! 4. send Stop, reap the children, report latency, jitter and CPU ([`report`]).
//!
//! Entry point (wired into `orchestrator run` by the CLI):
//!
//! ```ignore
//! pub fn run_multi_process(scenario: &Scenario, options: &BusOptions, trace: &mut TraceWriter)
//!     -> Result<BusReport, BusRunError>
//! ```
//! `BusReport` is `Serialize` (flatten it into `Summary::bus`); `BusReport::table_line()` is the
//! end-of-run line. Rows are pushed to `trace` as ticks complete, so a failed run keeps them.

mod admission;
mod cleanup;
mod collector;
mod processes;
mod report;
mod session;

use std::path::PathBuf;
use std::time::Duration;

pub use imp_bus::{WaitSettings, WaitStrategy};
pub use report::{BusReport, CpuSeconds, DeadTime, Percentiles, TickTimings};

use crate::scenario::Scenario;
use crate::trace::TraceWriter;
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
    /// Abort when no tick completes for this long.
    pub stall_timeout: Duration,
}

impl Default for BusOptions {
    fn default() -> Self {
        BusOptions {
            run_id: None,
            wait: WaitSettings::default(),
            external_controller: false,
            attach_timeout: Duration::from_secs(60),
            bin_dir: None,
            stall_timeout: Duration::from_secs(5),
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
    #[error("no tick completed for {0:?} (last complete tick: {1:?})")]
    Stalled(Duration, Option<u64>),
    #[error("interrupted by signal")]
    Interrupted,
    #[error("protocol violation: {0}")]
    Protocol(String),
    #[error("controller returned a non-finite command {command} at tick {tick}")]
    NonFiniteCommand { tick: u64, command: f64 },
    #[error("writing the trace: {0}")]
    Trace(#[from] std::io::Error),
}

impl BusRunError {
    /// What the participants are told when this error ends the run.
    fn stop_reason(&self) -> StopReason {
        match self {
            BusRunError::Interrupted => StopReason::Interrupted,
            BusRunError::ParticipantLost(_) => StopReason::ParticipantLost,
            BusRunError::Stalled(..) | BusRunError::Timeout(_) => StopReason::Stalled,
            _ => StopReason::Error,
        }
    }
}

/// Runs `scenario` with plant and controller as separate processes; see the module docs.
pub fn run_multi_process(
    scenario: &Scenario,
    options: &BusOptions,
    trace: &mut TraceWriter,
) -> Result<BusReport, BusRunError> {
    session::run(scenario, options, trace)
}
