//! The answer to a participant that asks to join: a frozen layout that never changes with
//! [`crate::SCHEMA_VERSION`], so a participant built against another schema is refused with a
//! message it can read.

use iceoryx2::prelude::ZeroCopySend;

use crate::text::{decode_text, encode_text};
use crate::SCHEMA_VERSION;

/// `b"IMPHELLO"` read as a little-endian `u64`; guards against stray publishers.
pub const HELLO_MAGIC: u64 = u64::from_le_bytes(*b"IMPHELLO");

/// Orchestrator -> participants on `imp/<run-id>/verdict` (the loop) or
/// `imp/<run-id>/system_verdict` (a system): accept or refuse one hello or join.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imp::Verdict")]
#[repr(C)]
pub struct Verdict {
    pub magic: u64,
    /// The nonce of the hello or join this verdict answers.
    pub nonce: u64,
    /// 1 = accepted, 0 = refused.
    pub accepted: u32,
    /// The orchestrator's [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Why (UTF-8, NUL padded); names both layouts on a version mismatch.
    pub message: [u8; 120],
}

impl Verdict {
    pub fn new(nonce: u64, accepted: bool, message: &str) -> Verdict {
        Verdict {
            magic: HELLO_MAGIC,
            nonce,
            accepted: accepted as u32,
            schema_version: SCHEMA_VERSION,
            message: encode_text(message),
        }
    }

    pub fn is_accepted(&self) -> bool {
        self.accepted == 1
    }

    pub fn message(&self) -> String {
        decode_text(&self.message)
    }
}
