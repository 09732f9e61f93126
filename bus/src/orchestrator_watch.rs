//! Is the orchestrator still there? A participant watches for two signs, whichever comes first:
//!
//! * its iceoryx2 node is dead: the process is gone (SIGKILL, crash). iceoryx2 sees that through
//!   the node's monitoring token, which the kernel releases with the process. Asking costs
//!   ~0.2 ms (iceoryx2 lists every node on the machine), so [`OrchestratorWatch::check_alive`] is
//!   only called while nothing is time critical: before Start, after the last tick, and once an
//!   input is [`LIVENESS_CHECK_PERIOD`] overdue (without an orchestrator a run stops soon: the
//!   participants it spawned die with it);
//! * no control sample for [`ORCHESTRATOR_SILENCE_LIMIT`] although heartbeats come every
//!   [`crate::HEARTBEAT_PERIOD`]: the process exists but is hung (e.g. SIGSTOP).
//!
//! Spawned participants have a third, faster sign: the orchestrator sets their parent-death
//! signal to SIGTERM (see `orchestrator/src/cosim/processes.rs`), which [`crate::signals`] reports.

use core::time::Duration;

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeState;
use iceoryx2::prelude::*;
use iceoryx2::service::dynamic_config::publish_subscribe::PublisherDetails;

use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::{BusError, ORCHESTRATOR_SILENCE_LIMIT};

/// How often a waiting participant asks iceoryx2 whether the orchestrator's node is still
/// alive, and how long an input must be overdue before it asks.
pub const LIVENESS_CHECK_PERIOD: Duration = Duration::from_millis(20);

pub struct OrchestratorWatch {
    /// The node of the watched service's only publisher, the orchestrator.
    node_id: Option<UniqueNodeId>,
    last_heard_ns: u64,
    next_liveness_check_ns: u64,
}

impl OrchestratorWatch {
    /// Watches the only publisher of `service`: `control`, or `verdict` during the handshake.
    pub fn new<T: core::fmt::Debug + IceoryxSend + ?Sized, H: core::fmt::Debug + ZeroCopySend>(
        service: &PubSubFactory<ipc::Service, T, H>,
        now_ns: u64,
    ) -> OrchestratorWatch {
        OrchestratorWatch {
            node_id: only_publisher(service),
            last_heard_ns: now_ns,
            next_liveness_check_ns: now_ns,
        }
    }

    /// Looks for the publisher again while none was found: it may appear after the participant
    /// opened the service, and without it a dead orchestrator would go unnoticed.
    pub fn find_publisher<
        T: core::fmt::Debug + IceoryxSend + ?Sized,
        H: core::fmt::Debug + ZeroCopySend,
    >(
        &mut self,
        service: &PubSubFactory<ipc::Service, T, H>,
    ) {
        if self.node_id.is_none() {
            self.node_id = only_publisher(service);
        }
    }

    /// A control sample arrived.
    pub fn heard(&mut self, now_ns: u64) {
        self.last_heard_ns = now_ns;
    }

    /// `Err(OrchestratorLost)` once the orchestrator has been silent for too long (cheap).
    pub fn check_silence(&self, now_ns: u64) -> Result<(), BusError> {
        let silent_ns = now_ns.saturating_sub(self.last_heard_ns);
        if silent_ns > ORCHESTRATOR_SILENCE_LIMIT.as_nanos() as u64 {
            return Err(BusError::OrchestratorLost(format!(
                "no message from the orchestrator for {} ms",
                silent_ns / 1_000_000
            )));
        }
        Ok(())
    }

    /// `Err(OrchestratorLost)` once iceoryx2 reports the orchestrator's node dead; asks at most
    /// every [`LIVENESS_CHECK_PERIOD`] (costly, see the module docs).
    pub fn check_alive(&mut self, now_ns: u64) -> Result<(), BusError> {
        if now_ns < self.next_liveness_check_ns {
            return Ok(());
        }
        self.next_liveness_check_ns = now_ns + LIVENESS_CHECK_PERIOD.as_nanos() as u64;
        let Some(node_id) = self.node_id else {
            return Ok(());
        };
        match Node::<ipc::Service>::state_of(Config::global_config(), node_id) {
            // Gone from the list: dead and already cleaned up by someone else.
            Ok(Some(NodeState::Dead(_))) | Ok(None) => Err(BusError::OrchestratorLost(
                "the orchestrator's iceoryx2 node is dead".into(),
            )),
            // Alive, or not readable right now: the heartbeat watchdog still covers it.
            Ok(Some(_)) | Err(_) => Ok(()),
        }
    }
}

/// The node of `service`'s first publisher, if it has one yet.
fn only_publisher<
    T: core::fmt::Debug + IceoryxSend + ?Sized,
    H: core::fmt::Debug + ZeroCopySend,
>(
    service: &PubSubFactory<ipc::Service, T, H>,
) -> Option<UniqueNodeId> {
    let mut node_id = None;
    service
        .dynamic_config()
        .list_publishers(|publisher: &PublisherDetails| {
            node_id = Some(publisher.node_id);
            CallbackProgression::Stop
        });
    node_id
}
