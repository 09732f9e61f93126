//! The wire of a system of participants (docs/protocol.md, "Systems on the bus"): one join
//! message per participant, then per tick one inputs sample from the orchestrator and one
//! outputs sample back, each a [`SystemHeader`] followed by the f64 values of the participant's
//! ports (a slice sized from its port list).

use iceoryx2::prelude::ZeroCopySend;

use crate::text::{decode_text, encode_text};

/// `b"IMPSYSTM"` read as a little-endian `u64`; guards against stray publishers.
pub const SYSTEM_JOIN_MAGIC: u64 = u64::from_le_bytes(*b"IMPSYSTM");

/// Inputs sample: publish the outputs without feedthrough of tick `tick` only (the first
/// sample of a run); the values are not read.
pub const SYSTEM_FLAG_PUBLISH: u32 = 1;
/// Inputs sample: the last tick; step, answer, and do not publish the next tick.
pub const SYSTEM_FLAG_FINAL: u32 = 2;
/// Inputs sample: the run is over (completed or failed); exit without answering.
pub const SYSTEM_FLAG_STOP: u32 = 4;

/// Header of every inputs and outputs sample of a system run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("imp::SystemHeader")]
#[repr(C)]
pub struct SystemHeader {
    /// The tick k the values belong to.
    pub tick: u64,
    /// CLOCK_MONOTONIC [ns] just before `send`.
    pub sent_ns: u64,
    /// Outputs only: how long the participant took from receiving the inputs to sending the
    /// outputs [ns]; 0 in an inputs sample.
    pub step_ns: u64,
    /// Bit set of `SYSTEM_FLAG_*` (inputs samples); 0 in an outputs sample.
    pub flags: u32,
    pub reserved: u32,
}

impl SystemHeader {
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag != 0
    }
}

/// Participant -> orchestrator on `imp/<run-id>/system_join`: "I am participant `name` with
/// this port list".
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imp::SystemJoin")]
#[repr(C)]
pub struct SystemJoin {
    pub magic: u64,
    /// Chosen by the participant; the verdict echoes it.
    pub nonce: u64,
    /// The port-list fingerprint (64-bit FNV-1a of each port's name, kind and length).
    pub fingerprint: u64,
    pub pid: u32,
    /// Number of f64 values in an inputs sample.
    pub input_len: u32,
    /// Number of f64 values in an outputs sample.
    pub output_len: u32,
    pub reserved: u32,
    /// The participant's name in the system (UTF-8, NUL padded).
    pub name: [u8; 32],
    /// Its port list as text, `kind name` per port, comma separated (UTF-8, NUL padded,
    /// truncated), for the refusal message.
    pub ports: [u8; 960],
}

impl SystemJoin {
    pub fn new(
        name: &str,
        pid: u32,
        nonce: u64,
        fingerprint: u64,
        lens: (u32, u32),
        ports: &str,
    ) -> SystemJoin {
        SystemJoin {
            magic: SYSTEM_JOIN_MAGIC,
            nonce,
            fingerprint,
            pid,
            input_len: lens.0,
            output_len: lens.1,
            reserved: 0,
            name: encode_text(name),
            ports: encode_text(ports),
        }
    }

    pub fn name(&self) -> String {
        decode_text(&self.name)
    }

    pub fn ports(&self) -> String {
        decode_text(&self.ports)
    }
}
