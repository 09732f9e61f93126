//! The iceoryx2 services of one run and their quality of service.
//!
//! The orchestrator creates every service (so it alone decides the QoS); participants open them
//! without requirements. State and command are lossless: no safe overflow, and publishers block
//! (bounded, see [`publisher_blocking_on_full_buffer`]) instead of dropping when a buffer is full.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use imp_schemas::{CommandSample, ControlSample, Hello, StateSample, Verdict};

use crate::{BusError, Channel, RunId};

pub type PubSub<T> = publish_subscribe::PortFactory<ipc::Service, T, ()>;
pub type EventService = event::PortFactory<ipc::Service>;

/// Depth of the orchestrator's state and command buffers: at 1 ms between drains this absorbs
/// ~4 MHz of ticks before the plant is held back (it never loses a sample).
pub const TRACE_BUFFER_SAMPLES: usize = 4096;

/// Depth of a participant's input buffer: lock-step keeps at most two samples in flight (the
/// last tick's and the final state).
pub const LOOP_BUFFER_SAMPLES: usize = 4;

/// At most this many participants may say hello to one run (refused ones included).
pub const MAX_HELLO_SENDERS: usize = 8;

/// Whether to create a service (orchestrator) or open an existing one (participants).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Create,
    Open,
}

pub(crate) struct PubSubQos {
    pub(crate) publishers: usize,
    pub(crate) subscribers: usize,
    pub(crate) buffer: usize,
    /// `true` = newest sample evicts the oldest when a buffer is full (control traffic only).
    pub(crate) safe_overflow: bool,
}

const HELLO_QOS: PubSubQos = PubSubQos {
    publishers: MAX_HELLO_SENDERS,
    subscribers: 1,
    buffer: 16,
    safe_overflow: true,
};
const VERDICT_QOS: PubSubQos = PubSubQos {
    publishers: 1,
    subscribers: MAX_HELLO_SENDERS,
    buffer: 4,
    safe_overflow: true,
};
const CONTROL_QOS: PubSubQos = PubSubQos {
    publishers: 1,
    subscribers: 2,
    buffer: 16,
    safe_overflow: true,
};
/// Plant or controller publishes; the other participant and the trace collector subscribe.
const LOOP_QOS: PubSubQos = PubSubQos {
    publishers: 1,
    subscribers: 2,
    buffer: TRACE_BUFFER_SAMPLES,
    safe_overflow: false,
};

pub(crate) fn pubsub<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    run: &RunId,
    channel: Channel,
    access: Access,
    qos: &PubSubQos,
) -> Result<PubSub<T>, BusError> {
    let name = run.service_name(channel)?;
    let builder = node.service_builder(&name).publish_subscribe::<T>();
    let context = || format!("{access:?} service {}", run.service_name_text(channel));
    match access {
        Access::Open => builder.open().map_err(|e| BusError::iceoryx(context(), e)),
        Access::Create => builder
            .max_publishers(qos.publishers)
            .max_subscribers(qos.subscribers)
            .subscriber_max_buffer_size(qos.buffer)
            .history_size(0)
            .enable_safe_overflow(qos.safe_overflow)
            .create()
            .map_err(|e| match e {
                PublishSubscribeCreateError::AlreadyExists => run_id_in_use(run, &name),
                e => BusError::iceoryx(context(), e),
            }),
    }
}

fn events(
    node: &Node<ipc::Service>,
    run: &RunId,
    channel: Channel,
    access: Access,
) -> Result<EventService, BusError> {
    let name = run.service_name(channel)?;
    let builder = node.service_builder(&name).event();
    let context = || {
        format!(
            "{access:?} event service {}",
            run.service_name_text(channel)
        )
    };
    match access {
        Access::Open => builder.open().map_err(|e| BusError::iceoryx(context(), e)),
        Access::Create => builder
            .max_notifiers(1)
            .max_listeners(2)
            .create()
            .map_err(|e| BusError::iceoryx(context(), e)),
    }
}

/// Another run created `name` (the first service of a run): names the processes attached to it.
pub(crate) fn run_id_in_use(run: &RunId, name: &ServiceName) -> BusError {
    let details = ipc::Service::details(
        name,
        Config::global_config(),
        MessagingPattern::PublishSubscribe,
    );
    let pids = details
        .ok()
        .flatten()
        .and_then(|details| details.dynamic_details)
        .map_or_else(Vec::new, |dynamic| {
            dynamic
                .nodes
                .iter()
                .filter(|node| matches!(node, NodeState::Alive(_)))
                .filter_map(|node| node.node_id().pid::<ipc::Service>().ok())
                .map(|pid| pid.value() as u32)
                .collect()
        });
    BusError::RunIdInUse {
        run_id: run.to_string(),
        pids,
    }
}

/// The two frozen-layout services used before a participant is admitted.
pub struct HandshakeServices {
    pub hello: PubSub<Hello>,
    pub verdict: PubSub<Verdict>,
}

impl HandshakeServices {
    pub fn new(node: &Node<ipc::Service>, run: &RunId, access: Access) -> Result<Self, BusError> {
        Ok(HandshakeServices {
            hello: pubsub(node, run, Channel::Hello, access, &HELLO_QOS)?,
            verdict: pubsub(node, run, Channel::Verdict, access, &VERDICT_QOS)?,
        })
    }
}

/// The services of the running loop.
pub struct LoopServices {
    pub control: PubSub<ControlSample>,
    pub state: PubSub<StateSample>,
    pub command: PubSub<CommandSample>,
    pub state_ready: EventService,
    pub command_ready: EventService,
}

impl LoopServices {
    pub fn new(node: &Node<ipc::Service>, run: &RunId, access: Access) -> Result<Self, BusError> {
        Ok(LoopServices {
            control: pubsub(node, run, Channel::Control, access, &CONTROL_QOS)?,
            state: pubsub(node, run, Channel::State, access, &LOOP_QOS)?,
            command: pubsub(node, run, Channel::Command, access, &LOOP_QOS)?,
            state_ready: events(node, run, Channel::StateReady, access)?,
            command_ready: events(node, run, Channel::CommandReady, access)?,
        })
    }
}

/// The ports of whoever creates a run's services and admits its participants (the orchestrator,
/// or the far side of a cross-host link): hellos in, verdicts and control messages out.
pub struct AdmissionPorts {
    pub hellos: Subscriber<ipc::Service, Hello, ()>,
    pub verdicts: Publisher<ipc::Service, Verdict, ()>,
    pub control: Publisher<ipc::Service, ControlSample, ()>,
    next_heartbeat_ns: u64,
}

impl AdmissionPorts {
    pub fn new(handshake: &HandshakeServices, services: &LoopServices) -> Result<Self, BusError> {
        Ok(AdmissionPorts {
            hellos: handshake
                .hello
                .subscriber_builder()
                .create()
                .map_err(|e| BusError::iceoryx("hello subscriber", e))?,
            verdicts: handshake
                .verdict
                .publisher_builder()
                .create()
                .map_err(|e| BusError::iceoryx("verdict publisher", e))?,
            control: services
                .control
                .publisher_builder()
                .create()
                .map_err(|e| BusError::iceoryx("control publisher", e))?,
            next_heartbeat_ns: 0,
        })
    }

    /// Sends a heartbeat when one is due: twice per [`crate::HEARTBEAT_PERIOD`], so a late
    /// poll never lets the participants' watchdog see a full period of silence.
    /// Returns the heartbeat when one was sent, for callers that record what they send.
    pub fn heartbeat_if_due(&mut self, now_ns: u64) -> Result<Option<ControlSample>, BusError> {
        if now_ns < self.next_heartbeat_ns {
            return Ok(None);
        }
        let heartbeat = ControlSample::heartbeat(now_ns);
        self.control
            .send_copy(heartbeat)
            .map_err(|e| BusError::iceoryx("send heartbeat", e))?;
        self.next_heartbeat_ns = now_ns + crate::HEARTBEAT_PERIOD.as_nanos() as u64 / 2;
        Ok(Some(heartbeat))
    }
}

/// A lossless publisher: when a subscriber's buffer is full it waits for it to drain, but gives
/// up after `give_up_after` (or at once after SIGINT/SIGTERM) so a vanished reader cannot block
/// the sender forever.
pub fn publisher_blocking_on_full_buffer<T: Debug + ZeroCopySend>(
    service: &PubSub<T>,
    give_up_after: Duration,
) -> Result<Publisher<ipc::Service, T, ()>, BusError> {
    service
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(move |info| {
            if info.elapsed_time < give_up_after && crate::signals::termination_signal().is_none() {
                BackpressureAction::Retry
            } else {
                BackpressureAction::DiscardDataAndFail
            }
        })
        .create()
        .map_err(|e| BusError::iceoryx(format!("publisher on {}", service.name()), e))
}
