//! What crosses the link: one tag byte, then the bus payload's own bytes (docs/protocol.md,
//! section 3: `#[repr(C)]`, little-endian, no implicit padding), so a sample arrives on the
//! other host exactly as it was published.

use imp_loop_wire::{CommandSample, ControlSample, Hello, StateSample};
use imp_schemas::{SystemHeader, SystemJoin, Verdict};

/// One message between the two link processes.
#[derive(Debug, Clone)]
pub enum LinkMessage {
    /// Far → near: the real participant's hello.
    Hello(Hello),
    /// Near → far: the orchestrator's answer to it.
    Verdict(Verdict),
    /// Far → near: the real participant is admitted and all its ports exist.
    Ready,
    /// Near → far: Start or Stop from the orchestrator.
    Control(ControlSample),
    State(StateSample),
    Command(CommandSample),
    /// Either way: nothing else to say; proves the other side and the network are alive.
    /// `sent_ns`: the sender's CLOCK_MONOTONIC, for the clock offset between the hosts.
    Alive {
        sent_ns: u64,
    },
    /// Far → near: the real participant is gone or failed (why); near → far: the run is over
    /// for the near side (why).
    Lost(String),
    /// Far → near, after Stop: the real participant has exited (how).
    Finished(String),
    /// To a session that is not the one this side is bound to: why it is not admitted.
    Refused(String),
    /// Far → near, before the participant joined: the far side or the participant it started
    /// refused its own input (exit status 2 there); nothing ran.
    BadInput(String),
    /// Near → far, until the far participant's join arrives: the environment of the system
    /// seat it stands in for (`KEY=VALUE` lines, `SeatEnvironment`'s variables).
    Seat(String),
    /// Far → near: the far participant's join of a system run.
    Join(Box<SystemJoin>),
    /// Near → far: one inputs sample of a system seat (a Stop among them).
    Inputs(SystemHeader, Vec<f64>),
    /// Far → near: the far participant's answer.
    Outputs(SystemHeader, Vec<f64>),
}

/// The bus payloads, copied byte for byte.
///
/// # Safety
/// Implementors are `#[repr(C)]` plain data without padding (checked for every type by
/// `schemas/tests/protocol_doc.rs`) whose fields accept every bit pattern (integers, floats,
/// byte arrays).
unsafe trait PlainBytes: Copy {
    fn to_bytes(&self) -> &[u8] {
        // SAFETY: plain data without padding (trait contract): every byte is initialised.
        unsafe {
            core::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>())
        }
    }

    fn from_bytes(bytes: &[u8]) -> Option<Self> {
        // SAFETY: the length is checked, and every bit pattern is valid (trait contract).
        (bytes.len() == size_of::<Self>())
            .then(|| unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) })
    }
}

// SAFETY: see the trait; the seven structs are the frozen or versioned wire layouts of
// docs/protocol.md.
unsafe impl PlainBytes for Hello {}
unsafe impl PlainBytes for Verdict {}
unsafe impl PlainBytes for ControlSample {}
unsafe impl PlainBytes for StateSample {}
unsafe impl PlainBytes for CommandSample {}
unsafe impl PlainBytes for SystemJoin {}
unsafe impl PlainBytes for SystemHeader {}
unsafe impl PlainBytes for u64 {}

const HELLO: u8 = 1;
const VERDICT: u8 = 2;
const READY: u8 = 3;
const CONTROL: u8 = 4;
const STATE: u8 = 5;
const COMMAND: u8 = 6;
const ALIVE: u8 = 7;
const LOST: u8 = 8;
const FINISHED: u8 = 9;
const REFUSED: u8 = 10;
const SEAT: u8 = 11;
const JOIN: u8 = 12;
const INPUTS: u8 = 13;
const OUTPUTS: u8 = 14;
const BAD_INPUT: u8 = 15;

/// A system sample: its header, then its values as little-endian f64.
fn values_bytes(tag: u8, header: &SystemHeader, values: &[f64]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(1 + size_of::<SystemHeader>() + 8 * values.len());
    bytes.push(tag);
    bytes.extend_from_slice(header.to_bytes());
    for value in values {
        bytes.extend_from_slice(&value.to_le_bytes());
    }
    bytes
}

fn values_from(body: &[u8]) -> Option<(SystemHeader, Vec<f64>)> {
    let (header, values) = body.split_at_checked(size_of::<SystemHeader>())?;
    if values.len() % 8 != 0 {
        return None;
    }
    let values = values
        .chunks_exact(8)
        .map(|chunk| f64::from_le_bytes(chunk.try_into().expect("8 bytes")))
        .collect();
    Some((SystemHeader::from_bytes(header)?, values))
}

impl LinkMessage {
    pub fn encode(&self) -> Vec<u8> {
        let (tag, body): (u8, &[u8]) = match self {
            LinkMessage::Inputs(header, values) => return values_bytes(INPUTS, header, values),
            LinkMessage::Outputs(header, values) => return values_bytes(OUTPUTS, header, values),
            LinkMessage::Seat(environment) => (SEAT, environment.as_bytes()),
            LinkMessage::Join(join) => (JOIN, join.to_bytes()),
            LinkMessage::Hello(hello) => (HELLO, hello.to_bytes()),
            LinkMessage::Verdict(verdict) => (VERDICT, verdict.to_bytes()),
            LinkMessage::Ready => (READY, &[]),
            LinkMessage::Control(control) => (CONTROL, control.to_bytes()),
            LinkMessage::State(state) => (STATE, state.to_bytes()),
            LinkMessage::Command(command) => (COMMAND, command.to_bytes()),
            LinkMessage::Alive { sent_ns } => (ALIVE, sent_ns.to_bytes()),
            LinkMessage::Lost(why) => (LOST, why.as_bytes()),
            LinkMessage::Finished(how) => (FINISHED, how.as_bytes()),
            LinkMessage::Refused(why) => (REFUSED, why.as_bytes()),
            LinkMessage::BadInput(why) => (BAD_INPUT, why.as_bytes()),
        };
        let mut bytes = Vec::with_capacity(1 + body.len());
        bytes.push(tag);
        bytes.extend_from_slice(body);
        bytes
    }

    /// `None` for anything that is not a message of this link (unknown tag, wrong length).
    pub fn decode(bytes: &[u8]) -> Option<LinkMessage> {
        let (&tag, body) = bytes.split_first()?;
        let text = || String::from_utf8_lossy(body).into_owned();
        Some(match tag {
            HELLO => LinkMessage::Hello(Hello::from_bytes(body)?),
            VERDICT => LinkMessage::Verdict(Verdict::from_bytes(body)?),
            READY if body.is_empty() => LinkMessage::Ready,
            CONTROL => LinkMessage::Control(ControlSample::from_bytes(body)?),
            STATE => LinkMessage::State(StateSample::from_bytes(body)?),
            COMMAND => LinkMessage::Command(CommandSample::from_bytes(body)?),
            ALIVE => LinkMessage::Alive {
                sent_ns: u64::from_bytes(body)?,
            },
            LOST => LinkMessage::Lost(text()),
            FINISHED => LinkMessage::Finished(text()),
            REFUSED => LinkMessage::Refused(text()),
            BAD_INPUT => LinkMessage::BadInput(text()),
            SEAT => LinkMessage::Seat(text()),
            JOIN => LinkMessage::Join(Box::new(SystemJoin::from_bytes(body)?)),
            INPUTS => {
                let (header, values) = values_from(body)?;
                LinkMessage::Inputs(header, values)
            }
            OUTPUTS => {
                let (header, values) = values_from(body)?;
                LinkMessage::Outputs(header, values)
            }
            _ => return None,
        })
    }
}

/// A per-tick sample (state or command) as the link relays it.
pub trait LoopSample: Copy + core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static {
    const NAME: &'static str;
    /// A state opens each tick: the side that receives states from the link waits on the link
    /// first.
    const OPENS_A_TICK: bool;
    fn into_message(self) -> LinkMessage;
    fn from_message(message: &LinkMessage) -> Option<Self>;
    fn tick(&self) -> u64;
    /// The plant's final state (not part of the trace, never answered).
    fn is_final(&self) -> bool;
    /// After command k has passed, state k + 1 is the next sample due.
    fn next_state_tick(&self) -> Option<u64>;
    /// The same sample with its CLOCK_MONOTONIC timestamps moved onto the other host's clock
    /// (`+ offset_ns`); zero timestamps mean "none" and stay zero.
    fn shifted(self, offset_ns: i64) -> Self;
}

fn shift(timestamp_ns: u64, offset_ns: i64) -> u64 {
    match timestamp_ns {
        0 => 0,
        t => t.wrapping_add_signed(offset_ns),
    }
}

impl LoopSample for StateSample {
    const NAME: &'static str = "state";
    const OPENS_A_TICK: bool = true;
    fn into_message(self) -> LinkMessage {
        LinkMessage::State(self)
    }
    fn from_message(message: &LinkMessage) -> Option<Self> {
        match message {
            LinkMessage::State(state) => Some(*state),
            _ => None,
        }
    }
    fn tick(&self) -> u64 {
        self.tick
    }
    fn is_final(&self) -> bool {
        StateSample::is_final(self)
    }
    fn next_state_tick(&self) -> Option<u64> {
        None
    }
    fn shifted(self, offset_ns: i64) -> Self {
        StateSample {
            published_ns: shift(self.published_ns, offset_ns),
            prev_command_received_ns: shift(self.prev_command_received_ns, offset_ns),
            ..self
        }
    }
}

impl LoopSample for CommandSample {
    const NAME: &'static str = "command";
    const OPENS_A_TICK: bool = false;
    fn into_message(self) -> LinkMessage {
        LinkMessage::Command(self)
    }
    fn from_message(message: &LinkMessage) -> Option<Self> {
        match message {
            LinkMessage::Command(command) => Some(*command),
            _ => None,
        }
    }
    fn tick(&self) -> u64 {
        self.tick
    }
    fn is_final(&self) -> bool {
        false
    }
    fn next_state_tick(&self) -> Option<u64> {
        Some(self.tick + 1)
    }
    fn shifted(self, offset_ns: i64) -> Self {
        CommandSample {
            published_ns: shift(self.published_ns, offset_ns),
            ..self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use imp_loop_wire::Role;
    use imp_schemas::StopReason;

    fn state(tick: u64) -> StateSample {
        StateSample {
            schema_version: imp_schemas::SCHEMA_VERSION,
            flags: 0,
            tick,
            t_s: tick as f64 * 1e-3,
            reference: 1.0,
            velocity: 0.25,
            pressure: 2.5e7,
            valve_area: 1e-5,
            position: 0.01,
            disturbance: -3.0,
            shaft_torque_nm: f64::NAN,
            hydraulic_power_w: 123.0,
            pump_efficiency: 0.8,
            published_ns: 11,
            prev_command_received_ns: 12,
            prev_loop_latency_ns: 13,
        }
    }

    /// Decoding then encoding again gives the same bytes: nothing is lost, NaN payloads included.
    fn round_trips(message: LinkMessage) {
        let bytes = message.encode();
        let back =
            LinkMessage::decode(&bytes).unwrap_or_else(|| panic!("{message:?} did not decode"));
        assert_eq!(back.encode(), bytes, "{message:?}");
    }

    #[test]
    fn every_message_survives_the_round_trip() {
        let messages = [
            LinkMessage::Hello(Hello::new(Role::Controller, 42, 7, "controller")),
            LinkMessage::Verdict(Verdict::new(7, true, "welcome")),
            LinkMessage::Ready,
            LinkMessage::Control(ControlSample::stop(StopReason::Stalled, 5)),
            LinkMessage::State(state(3)),
            LinkMessage::Command(CommandSample {
                schema_version: 1,
                reserved: 0,
                tick: 9,
                command: -0.5,
                published_ns: 99,
            }),
            LinkMessage::Alive { sent_ns: 5 },
            LinkMessage::Lost("controller (pid 3) exited".into()),
            LinkMessage::Finished("exit status: 0".into()),
            LinkMessage::Refused("one far side per run".into()),
            LinkMessage::BadInput("far side: sdk-pi (pid 4) exited (exit status: 2)".into()),
            LinkMessage::Seat("IMP_STEP_S=0.001\nIMP_PACING=afap".into()),
            LinkMessage::Join(Box::new(SystemJoin::new(
                "sensor",
                42,
                7,
                0xfeed,
                (1, 1),
                "input measured, output filtered",
            ))),
            LinkMessage::Inputs(
                SystemHeader {
                    tick: 3,
                    flags: imp_schemas::SYSTEM_FLAG_FINAL,
                    ..SystemHeader::default()
                },
                vec![0.25, f64::NAN, -0.0],
            ),
            LinkMessage::Outputs(SystemHeader::default(), Vec::new()),
        ];
        for message in messages {
            round_trips(message);
        }
    }

    #[test]
    fn a_state_arrives_with_its_fields() {
        let bytes = LinkMessage::State(state(3)).encode();
        assert_eq!(bytes.len(), 1 + size_of::<StateSample>());
        let Some(LinkMessage::State(back)) = LinkMessage::decode(&bytes) else {
            panic!("state did not decode");
        };
        assert_eq!((back.tick, back.velocity, back.published_ns), (3, 0.25, 11));
        assert!(back.shaft_torque_nm.is_nan());
    }

    #[test]
    fn shifting_moves_timestamps_onto_the_other_clock_and_keeps_none() {
        let mut first = state(0);
        first.prev_command_received_ns = 0; // tick 0: no previous command
        let moved = first.shifted(-5);
        assert_eq!((moved.published_ns, moved.prev_command_received_ns), (6, 0));
        assert_eq!(
            moved.prev_loop_latency_ns, 13,
            "a latency is a difference, never shifted"
        );
        assert_eq!(moved.shifted(5).published_ns, first.published_ns);
        let command = CommandSample {
            schema_version: 1,
            reserved: 0,
            tick: 4,
            command: 0.1,
            published_ns: 100,
        };
        assert_eq!(command.shifted(1_000).published_ns, 1_100);
        assert_eq!(command.next_state_tick(), Some(5));
        assert_eq!(state(4).next_state_tick(), None);
    }

    #[test]
    fn system_values_arrive_bit_for_bit() {
        let values = vec![1e-300, -2.5, f64::from_bits(0x7ff8_0000_dead_beef)];
        let header = SystemHeader {
            tick: 9,
            step_ns: 1234,
            ..SystemHeader::default()
        };
        let bytes = LinkMessage::Outputs(header, values.clone()).encode();
        assert_eq!(
            bytes.len(),
            1 + size_of::<SystemHeader>() + 8 * values.len()
        );
        let Some(LinkMessage::Outputs(back, back_values)) = LinkMessage::decode(&bytes) else {
            panic!("outputs did not decode");
        };
        assert_eq!(back, header);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back_values), bits(&values));
    }

    #[test]
    fn rejects_foreign_or_truncated_bytes() {
        let mut truncated = LinkMessage::State(state(1)).encode();
        truncated.pop();
        for bytes in [
            &[][..],
            &[0xff, 1, 2],
            &truncated,
            &[READY, 0],
            &[ALIVE, 1, 2],
            &[INPUTS, 1, 2],
            &values_bytes(OUTPUTS, &SystemHeader::default(), &[1.0])[..30],
        ] {
            assert!(LinkMessage::decode(bytes).is_none(), "{bytes:?}");
        }
    }
}
