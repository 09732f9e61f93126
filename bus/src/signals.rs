//! SIGINT and SIGTERM as a flag that every wait loop polls, so a signal ends a run through the
//! normal shutdown path (Stop sent, trace flushed, ports dropped) instead of killing the process
//! in the middle of it.
//!
//! There is one handler per process, installed with signal-hook. Our iceoryx2 nodes are created
//! with `SignalHandlingMode::Disabled` ([`create_node`]), because iceoryx2's own handler would
//! replace signal-hook's and only says "termination requested", not which signal (the
//! orchestrator's exit code, 128 + signal, needs it).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use iceoryx2::prelude::*;
use signal_hook::consts::{SIGINT, SIGTERM};

use crate::BusError;

/// The number of the first termination signal received; 0 = none yet.
fn received() -> &'static Arc<AtomicUsize> {
    static RECEIVED: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    RECEIVED.get_or_init(|| {
        let flag = Arc::new(AtomicUsize::new(0));
        for signal in [SIGINT, SIGTERM] {
            // Only fails for signals signal-hook forbids (SIGKILL, SIGSTOP, ...); these two are fine.
            signal_hook::flag::register_usize(signal, flag.clone(), signal as usize)
                .expect("SIGINT and SIGTERM can be handled");
        }
        flag
    })
}

/// Installs the handlers (once per process; later calls do nothing). From then on SIGINT and
/// SIGTERM no longer end the process by themselves: [`termination_signal`] must be polled.
pub fn install() {
    received();
}

/// SIGINT or SIGTERM, if one has arrived since [`install`].
pub fn termination_signal() -> Option<i32> {
    match received().load(Ordering::SeqCst) {
        0 => None,
        signal => Some(signal as i32),
    }
}

/// `SIGINT`, `SIGTERM` or the number.
pub fn signal_name(signal: i32) -> String {
    match signal {
        SIGINT => "SIGINT".into(),
        SIGTERM => "SIGTERM".into(),
        other => format!("signal {other}"),
    }
}

/// An iceoryx2 node named `name` that leaves signals to this module (see the module docs);
/// installs the handlers.
pub fn create_node(name: &str) -> Result<Node<ipc::Service>, BusError> {
    install();
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| BusError::iceoryx("node name", e))?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| BusError::iceoryx("create node", e))
}
