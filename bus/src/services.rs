//! How the services of a run are created and opened.
//!
//! The orchestrator creates every service (so it alone decides the QoS); participants open them
//! without requirements. Sample streams are lossless: no safe overflow, and publishers block
//! (bounded, see [`publisher_blocking_on_full_buffer`]) instead of dropping when a buffer is full.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::{BusError, RunId};

pub type PubSub<T> = publish_subscribe::PortFactory<ipc::Service, T, ()>;
pub type EventService = event::PortFactory<ipc::Service>;

/// Whether to create a service (orchestrator) or open an existing one (participants).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Create,
    Open,
}

/// The quality of service a publish-subscribe service is created with.
pub struct PubSubQos {
    pub publishers: usize,
    pub subscribers: usize,
    pub buffer: usize,
    /// `true` = newest sample evicts the oldest when a buffer is full (control traffic only).
    pub safe_overflow: bool,
}

/// Creates (with `qos`) or opens the publish-subscribe service `imp/<run-id>/<channel>`.
pub fn pubsub<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    run: &RunId,
    channel: &str,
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

/// Creates or opens the event service `imp/<run-id>/<channel>` (one notifier, two listeners).
pub fn events(
    node: &Node<ipc::Service>,
    run: &RunId,
    channel: &str,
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
pub fn run_id_in_use(run: &RunId, name: &ServiceName) -> BusError {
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
