//! The loop's connect handshake: the frozen [`Hello`] layout, which never changes with
//! [`SCHEMA_VERSION`], and the layout fingerprint it carries.

use iceoryx2::prelude::ZeroCopySend;
use imp_schemas::{decode_text, encode_text, HELLO_MAGIC, SCHEMA_VERSION};

use crate::{CommandSample, ControlSample, StateSample};

/// Which side of the loop a participant plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Role {
    Plant = 1,
    Controller = 2,
}

impl Role {
    pub fn from_wire(value: u32) -> Option<Role> {
        match value {
            1 => Some(Role::Plant),
            2 => Some(Role::Controller),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }
}

/// The schema a participant was built against: version plus the size of every per-run payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayoutFingerprint {
    pub schema_version: u32,
    pub state_size: u32,
    pub command_size: u32,
    pub control_size: u32,
}

impl LayoutFingerprint {
    /// The layout this crate was compiled with.
    pub fn current() -> LayoutFingerprint {
        LayoutFingerprint {
            schema_version: SCHEMA_VERSION,
            state_size: size_of::<StateSample>() as u32,
            command_size: size_of::<CommandSample>() as u32,
            control_size: size_of::<ControlSample>() as u32,
        }
    }
}

impl core::fmt::Display for LayoutFingerprint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "schema v{} (state/command/control {}/{}/{} B)",
            self.schema_version, self.state_size, self.command_size, self.control_size
        )
    }
}

/// Participant -> orchestrator on `imp/<run-id>/hello`: "I want to join as `role`".
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imp::Hello")]
#[repr(C)]
pub struct Hello {
    pub magic: u64,
    pub schema_version: u32,
    pub role: u32,
    pub pid: u32,
    pub state_size: u32,
    pub command_size: u32,
    pub control_size: u32,
    /// Chosen by the participant; the [`imp_schemas::Verdict`] echoes it so replies reach the right asker.
    pub nonce: u64,
    /// Free-form participant name (UTF-8, NUL padded) for logs and refusal messages.
    pub name: [u8; 32],
}

impl Hello {
    pub fn new(role: Role, pid: u32, nonce: u64, name: &str) -> Hello {
        let layout = LayoutFingerprint::current();
        Hello {
            magic: HELLO_MAGIC,
            schema_version: layout.schema_version,
            role: role as u32,
            pid,
            state_size: layout.state_size,
            command_size: layout.command_size,
            control_size: layout.control_size,
            nonce,
            name: encode_text(name),
        }
    }

    pub fn layout(&self) -> LayoutFingerprint {
        LayoutFingerprint {
            schema_version: self.schema_version,
            state_size: self.state_size,
            command_size: self.command_size,
            control_size: self.control_size,
        }
    }

    pub fn name(&self) -> String {
        decode_text(&self.name)
    }
}
