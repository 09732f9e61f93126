//! Wire types of the co-simulation bus that every run shares, whatever its participants.
//!
//! Every type is `#[repr(C)]`, fixed size, pointer-free and carries an explicit iceoryx2 type
//! name, so any language that can lay out a C struct (Python `ctypes`, C, Rust) can speak the
//! protocol. Byte offsets are documented in `docs/protocol.md`; a test
//! (`loop-wire/tests/protocol_doc.rs`) keeps the two in sync.
//!
//! * a system's seats ([`SystemJoin`], [`SystemHeader`] before each sample's f64 values): the
//!   port lists and values of any participants, agreed at the join;
//! * [`Verdict`], frozen forever: the answer to every participant that asks to join, the only
//!   type a participant built against another schema version can still read, so it is refused
//!   with a message that names both versions instead of an opaque type-mismatch error;
//! * [`Pacing`] and [`StopReason`].
//!
//! The loop of two fixed seats (plant and controller) has its own sample layouts, in
//! `imp-loop-wire`.

mod control;
mod system;
mod text;
mod verdict;

pub use control::{Pacing, StopReason};
pub use system::{
    SystemHeader, SystemJoin, SYSTEM_FLAG_FINAL, SYSTEM_FLAG_PUBLISH, SYSTEM_FLAG_STOP,
    SYSTEM_JOIN_MAGIC,
};
pub use text::{decode_text, encode_text};
pub use verdict::{Verdict, HELLO_MAGIC};

/// Version of the loop's per-run layouts (`imp-loop-wire`: its state, command and control
/// samples), which every [`Verdict`] reports. Bump it whenever one of them changes.
pub const SCHEMA_VERSION: u32 = 2;
