//! Participant-side runtime of the co-simulation bus, for any participants: shared by the
//! participant binaries, the SDKs and the orchestrator's multi-process runners. It knows
//! ports and values, never what they mean.
//!
//! * [`names`]: one iceoryx2 service per channel under `imp/<run-id>/`, so runs never collide.
//! * [`services`]: how a service is created (with its quality of service) and opened.
//! * [`join`]: waiting for a run to appear and asking until the orchestrator's verdict.
//! * [`system`]: the services of a system of participants and one participant's side of it
//!   (join with its port list, answer every inputs sample with its outputs).
//! * [`wait`]: how a participant waits (spin, spin-yield, sleep-then-spin, iceoryx2 events).
//! * [`clock`]: CLOCK_MONOTONIC timestamps, comparable across processes.
//! * [`realtime`]: optional SCHED_FIFO, mlockall and CPU affinity (reported when refused).
//! * [`orchestrator_watch`]: how a participant notices that the orchestrator is gone.
//! * [`signals`]: SIGINT/SIGTERM as a polled flag, so they end a run through its shutdown path.
//! * [`cleanup`]: removes what dead processes left in shared memory.
//!
//! The wire protocol itself is specified in `docs/protocol.md`; the loop's two-seat wire is
//! built on this runtime in `imp-loop-wire`.

pub mod cleanup;
pub mod clock;
mod error;
pub mod join;
pub mod names;
pub mod orchestrator_watch;
pub mod realtime;
pub mod services;
pub mod signals;
pub mod system;
pub mod wait;

pub use error::BusError;
pub use names::{Channel, RunId, SeatDirection};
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
