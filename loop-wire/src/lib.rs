//! The loop's own wire on the bus: two fixed seats, a plant that publishes its state at the
//! start of every tick and a controller that answers it with one command (docs/protocol.md,
//! sections 1-10). It is the fastest path for the loop of two participants, one hop each way
//! with no orchestrator in between; any other system of participants runs on the system wire
//! of `imp_bus::system`.
//!
//! * the sample layouts: [`StateSample`], [`CommandSample`], [`ControlSample`] (Start, Stop,
//!   heartbeat) and the frozen [`Hello`] with the [`LayoutFingerprint`] it is refused by;
//! * with the `runtime` feature, `services` (the run's services and their quality of service)
//!   and `participant` (a seat's side of a run: handshake, Start/Stop, heartbeat watchdog,
//!   per-tick send/receive) on the bus runtime of `imp-bus`;
//! * [`command_gate`]: the policy for bad commands (non-finite, out of range, wrong tick).

mod command;
pub mod command_gate;
mod control;
mod hello;
#[cfg(feature = "runtime")]
pub mod participant;
#[cfg(feature = "runtime")]
pub mod services;
mod state;

pub use command::CommandSample;
pub use command_gate::{BadCommandCounts, CommandGate, CommandRejected};
pub use control::{ControlKind, ControlSample, StartParams};
pub use hello::{Hello, LayoutFingerprint, Role};
#[cfg(feature = "runtime")]
pub use participant::{ControllerParticipant, JoinOptions, Participant, PlantParticipant};
pub use state::{StateSample, STATE_FLAG_FINAL};
