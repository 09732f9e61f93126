//! The iceoryx2 services of one run of the loop and their quality of service. State and
//! command are lossless: no safe overflow, and publishers block (bounded, see
//! [`publisher_blocking_on_full_buffer`]) instead of dropping when a buffer is full.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
#[cfg(doc)]
use imp_bus::services::publisher_blocking_on_full_buffer;
use imp_bus::services::{events, pubsub, Access, EventService, PubSub, PubSubQos};
use imp_bus::{BusError, RunId};
use imp_schemas::Verdict;

use crate::{CommandSample, ControlSample, Hello, StateSample};

/// One service of a run of the loop, `imp/<run-id>/<channel>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LoopChannel {
    /// Participants -> orchestrator: `Hello` (frozen layout).
    Hello,
    /// Orchestrator -> participants: `Verdict` (frozen layout).
    Verdict,
    /// Orchestrator -> participants: `ControlSample` (start, stop, heartbeat).
    Control,
    /// Plant -> controller, orchestrator: `StateSample`.
    State,
    /// Controller -> plant, orchestrator: `CommandSample`.
    Command,
    /// Event: "a state sample was published" (for participants that block instead of poll).
    StateReady,
    /// Event: "a command sample was published".
    CommandReady,
}

impl LoopChannel {
    fn as_str(self) -> &'static str {
        match self {
            LoopChannel::Hello => "hello",
            LoopChannel::Verdict => "verdict",
            LoopChannel::Control => "control",
            LoopChannel::State => "state",
            LoopChannel::Command => "command",
            LoopChannel::StateReady => "state_ready",
            LoopChannel::CommandReady => "command_ready",
        }
    }
}

/// Depth of the orchestrator's state and command buffers: at 1 ms between drains this absorbs
/// ~4 MHz of ticks before the plant is held back (it never loses a sample).
pub const TRACE_BUFFER_SAMPLES: usize = 4096;

/// Depth of a participant's input buffer: lock-step keeps at most two samples in flight (the
/// last tick's and the final state).
pub const LOOP_BUFFER_SAMPLES: usize = 4;

/// At most this many participants may say hello to one run (refused ones included).
pub const MAX_HELLO_SENDERS: usize = 8;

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

/// The two frozen-layout services used before a participant is admitted.
pub struct HandshakeServices {
    pub hello: PubSub<Hello>,
    pub verdict: PubSub<Verdict>,
}

impl HandshakeServices {
    pub fn new(node: &Node<ipc::Service>, run: &RunId, access: Access) -> Result<Self, BusError> {
        Ok(HandshakeServices {
            hello: pubsub(node, run, LoopChannel::Hello.as_str(), access, &HELLO_QOS)?,
            verdict: pubsub(
                node,
                run,
                LoopChannel::Verdict.as_str(),
                access,
                &VERDICT_QOS,
            )?,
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
            control: pubsub(
                node,
                run,
                LoopChannel::Control.as_str(),
                access,
                &CONTROL_QOS,
            )?,
            state: pubsub(node, run, LoopChannel::State.as_str(), access, &LOOP_QOS)?,
            command: pubsub(node, run, LoopChannel::Command.as_str(), access, &LOOP_QOS)?,
            state_ready: events(node, run, LoopChannel::StateReady.as_str(), access)?,
            command_ready: events(node, run, LoopChannel::CommandReady.as_str(), access)?,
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

    /// Sends a heartbeat when one is due: twice per [`imp_bus::HEARTBEAT_PERIOD`], so a late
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
        self.next_heartbeat_ns = now_ns + imp_bus::HEARTBEAT_PERIOD.as_nanos() as u64 / 2;
        Ok(Some(heartbeat))
    }
}
