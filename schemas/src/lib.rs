//! Wire types of the co-simulation bus.
//!
//! Every type is `#[repr(C)]`, fixed size, pointer-free and carries an explicit iceoryx2 type
//! name, so any language that can lay out a C struct (Python `ctypes`, C, Rust) can speak the
//! protocol. Byte offsets are documented in `docs/protocol.md`; a test keeps the two in sync.
//!
//! [`Hello`] and [`Verdict`] are frozen forever: they are the only types a participant built
//! against another schema version can still exchange, so the orchestrator can refuse it with a
//! message that names both versions instead of an opaque type-mismatch error.

mod command;
mod control;
mod hello;
mod state;
mod system;
mod text;

pub use command::CommandSample;
pub use control::{ControlKind, ControlSample, Pacing, StartParams, StopReason};
pub use hello::{Hello, LayoutFingerprint, Role, Verdict, HELLO_MAGIC};
pub use state::{StateSample, STATE_FLAG_FINAL};
pub use system::{
    SystemHeader, SystemJoin, SYSTEM_FLAG_FINAL, SYSTEM_FLAG_PUBLISH, SYSTEM_FLAG_STOP,
    SYSTEM_JOIN_MAGIC,
};
pub use text::{decode_text, encode_text};

/// Version of the per-run layouts ([`StateSample`], [`CommandSample`], [`ControlSample`]).
/// Bump it whenever one of them changes.
pub const SCHEMA_VERSION: u32 = 2;
