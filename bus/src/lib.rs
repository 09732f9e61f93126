//! Participant-side runtime of the co-simulation bus, shared by the participant binaries
//! (`imp-participants`) and the orchestrator's multi-process runner.
//!
//! * [`names`]: one iceoryx2 service per channel under `imp/<run-id>/`, so runs never collide.
//! * [`services`]: the quality-of-service of every channel, in one place for creator and opener.
//! * [`participant`]: connect handshake, Start/Stop, heartbeat watchdog, per-tick send/receive.
//! * [`system`]: the services of a system of participants and one participant's side of it
//!   (join with its port list, answer every inputs sample with its outputs).
//! * [`wait`]: how a participant waits (spin, spin-yield, sleep-then-spin, iceoryx2 events).
//! * [`clock`]: CLOCK_MONOTONIC timestamps, comparable across processes.
//! * [`realtime`]: optional SCHED_FIFO, mlockall and CPU affinity (reported when refused).
//! * [`command_gate`]: the policy for bad commands (non-finite, out of range, wrong tick).
//! * [`orchestrator_watch`]: how a participant notices that the orchestrator is gone.
//! * [`signals`]: SIGINT/SIGTERM as a polled flag, so they end a run through its shutdown path.
//! * [`cleanup`]: removes what dead processes left in shared memory.
//!
//! The wire protocol itself is specified in `docs/protocol.md`.

pub mod cleanup;
pub mod clock;
pub mod command_gate;
mod error;
pub mod names;
pub mod orchestrator_watch;
pub mod participant;
pub mod realtime;
pub mod services;
pub mod signals;
pub mod system;
pub mod wait;

pub use command_gate::{BadCommandCounts, CommandGate, CommandRejected};
pub use error::BusError;
pub use names::{Channel, RunId, SeatDirection};
pub use participant::{ControllerParticipant, JoinOptions, Participant, PlantParticipant};
pub use wait::{SpinMargin, WaitSettings, WaitStrategy, DEFAULT_SPIN_MARGIN_US};

/// The orchestrator sends a control message (at least a heartbeat) this often.
pub const HEARTBEAT_PERIOD: core::time::Duration = core::time::Duration::from_millis(100);

/// A participant that hears nothing from the orchestrator for this long stops on its own.
pub const ORCHESTRATOR_SILENCE_LIMIT: core::time::Duration = core::time::Duration::from_secs(2);

/// iceoryx2 warns about every missing config file; keep its log to errors unless the user asks
/// for more with `IOX2_LOG_LEVEL`.
pub fn init_iceoryx_logging() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}
