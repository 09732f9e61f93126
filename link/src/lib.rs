//! One run of the co-simulation bus across two hosts, over zenoh (docs/cross-host.md).
//!
//! * [`near`]: beside the orchestrator, the stand-in that joins the run for the participant on
//!   the other host (its own pid and ports).
//! * [`far`]: on the other host, creates the run's services with the bus's exact QoS, admits
//!   the real, unchanged participant and watches it there.
//! * [`system`]: both sides for one participant of a system run.
//! * [`session`]: the zenoh session between the two: express puts, polled, alive messages.
//! * [`tls`]: the TLS material: checked at start, made for a lab (`imp-link make-certs`).
//! * [`wire`]: what crosses it: the bus payloads byte for byte, tagged.
//! * [`floor`]: the raw zenoh round trip the link is measured against.

mod error;
pub mod far;
pub mod floor;
mod local;
pub mod near;
pub mod session;
pub mod system;
pub mod tls;
pub mod wire;

pub use error::LinkError;
pub use session::{LinkSettings, Security, DEFAULT_SILENCE_LIMIT, INSECURE_NOTE};
