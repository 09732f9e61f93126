//! Controller -> plant (and trace collector): the answer to one state sample.

use iceoryx2::prelude::ZeroCopySend;

/// Command `tick`, computed from state sample `tick`, held by the plant over one bus step.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("imp::CommandSample")]
#[repr(C)]
pub struct CommandSample {
    pub schema_version: u32,
    pub reserved: u32,
    pub tick: u64,
    /// Nondimensional valve command.
    pub command: f64,
    /// CLOCK_MONOTONIC [ns] just before `send`.
    pub published_ns: u64,
}

impl CommandSample {
    /// The command for `tick` in this build's schema, stamped with `published_ns`.
    pub fn new(tick: u64, command: f64, published_ns: u64) -> CommandSample {
        CommandSample {
            schema_version: imp_schemas::SCHEMA_VERSION,
            reserved: 0,
            tick,
            command,
            published_ns,
        }
    }
}
