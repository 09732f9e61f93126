//! Protobuf forms of the bus samples and the schema that describes them.
//!
//! Each message mirrors one wire type of `imp-schemas` field for field, with the same names.
//! Every field is proto2 `required`, so it is always encoded: proto3 would omit a `double`
//! equal to 0.0 and so turn -0.0 into +0.0 on the way back. A `double` is the 8 bytes of the
//! f64 (wire type fixed64), so every bit, NaN payloads included, survives the round trip.
//!
//! One macro declares each message once; it derives the `prost` encoding, the descriptor that
//! goes into the recording and, for messages that mirror a wire struct field for field, the
//! conversions both ways, so none of them can disagree.

use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

/// Protobuf package of every recorded message.
pub const PACKAGE: &str = "imp";
/// File name of the schema inside the descriptor set.
pub const PROTO_FILE: &str = "imp/recording.proto";

fn proto_type(name: &str) -> Type {
    match name {
        "double" => Type::Double,
        "uint32" => Type::Uint32,
        "uint64" => Type::Uint64,
        "bytes" => Type::Bytes,
        other => unreachable!("proto type `{other}` is not used by the recording"),
    }
}

/// `From` both ways between a message and the wire struct it mirrors (nothing without one).
macro_rules! mirror {
    (; $name:ident; $($field:ident),*) => {};
    ($wire:path; $name:ident; $($field:ident),*) => {
        impl From<&$wire> for $name {
            fn from(wire: &$wire) -> Self {
                $name { $( $field: wire.$field, )* }
            }
        }

        impl From<&$name> for $wire {
            fn from(message: &$name) -> Self {
                $wire { $( $field: message.$field, )* }
            }
        }
    };
}

macro_rules! proto_messages {
    ($(
        $(#[$meta:meta])*
        message $name:ident $(mirrors $wire:path)? {
            $( $field:ident : $rust:ty = $proto:ident $tag:literal, )*
        }
    )*) => {
        $(
            $(#[$meta])*
            #[derive(Clone, PartialEq, ::prost::Message)]
            pub struct $name {
                $( #[prost($proto, required, tag = $tag)] pub $field: $rust, )*
            }

            mirror!($($wire)?; $name; $($field),*);
        )*

        /// The descriptors of every message above, in declaration order.
        fn message_descriptors() -> Vec<DescriptorProto> {
            vec![$(
                DescriptorProto {
                    name: Some(stringify!($name).to_string()),
                    field: vec![$(
                        FieldDescriptorProto {
                            name: Some(stringify!($field).to_string()),
                            json_name: Some(stringify!($field).to_string()),
                            number: Some($tag.parse().expect("numeric tag")),
                            label: Some(Label::Required as i32),
                            r#type: Some(proto_type(stringify!($proto)) as i32),
                            ..Default::default()
                        },
                    )*],
                    ..Default::default()
                },
            )*]
        }
    };
}

proto_messages! {
    /// `imp::StateSample`: plant -> controller, once per tick plus the final sample.
    message StateSample mirrors imp_loop_wire::StateSample {
        schema_version: u32 = uint32 "1",
        flags: u32 = uint32 "2",
        tick: u64 = uint64 "3",
        t_s: f64 = double "4",
        reference: f64 = double "5",
        velocity: f64 = double "6",
        pressure: f64 = double "7",
        valve_area: f64 = double "8",
        position: f64 = double "9",
        disturbance: f64 = double "10",
        shaft_torque_nm: f64 = double "11",
        hydraulic_power_w: f64 = double "12",
        pump_efficiency: f64 = double "13",
        published_ns: u64 = uint64 "14",
        prev_command_received_ns: u64 = uint64 "15",
        prev_loop_latency_ns: u64 = uint64 "16",
    }

    /// `imp::CommandSample`: controller -> plant, one per non-final state.
    message CommandSample mirrors imp_loop_wire::CommandSample {
        schema_version: u32 = uint32 "1",
        reserved: u32 = uint32 "2",
        tick: u64 = uint64 "3",
        command: f64 = double "4",
        published_ns: u64 = uint64 "5",
    }

    /// `imp::ControlSample`: orchestrator -> participants (Start, Stop, Heartbeat).
    message ControlSample mirrors imp_loop_wire::ControlSample {
        schema_version: u32 = uint32 "1",
        kind: u32 = uint32 "2",
        steps: u64 = uint64 "3",
        dt_s: f64 = double "4",
        tau_s: f64 = double "5",
        epoch_ns: u64 = uint64 "6",
        command_min: f64 = double "7",
        command_max: f64 = double "8",
        pacing: u32 = uint32 "9",
        transport_delay_ticks: u32 = uint32 "10",
        stop_reason: u32 = uint32 "11",
        reserved: u32 = uint32 "12",
        sent_ns: u64 = uint64 "13",
        area_limit_command_min: f64 = double "14",
        area_limit_command_max: f64 = double "15",
    }

    /// `imp::Hello`: participant -> orchestrator, asking to join.
    message Hello {
        magic: u64 = uint64 "1",
        schema_version: u32 = uint32 "2",
        role: u32 = uint32 "3",
        pid: u32 = uint32 "4",
        state_size: u32 = uint32 "5",
        command_size: u32 = uint32 "6",
        control_size: u32 = uint32 "7",
        nonce: u64 = uint64 "8",
        name: Vec<u8> = bytes "9",
    }

    /// `imp::Verdict`: orchestrator -> participants, the answer to one hello.
    message Verdict {
        magic: u64 = uint64 "1",
        nonce: u64 = uint64 "2",
        accepted: u32 = uint32 "3",
        schema_version: u32 = uint32 "4",
        message: Vec<u8> = bytes "5",
    }
}

/// The serialized `FileDescriptorSet` embedded as the schema of every channel.
pub fn file_descriptor_set() -> Vec<u8> {
    let file = FileDescriptorProto {
        name: Some(PROTO_FILE.to_string()),
        package: Some(PACKAGE.to_string()),
        message_type: message_descriptors(),
        syntax: Some("proto2".to_string()),
        ..Default::default()
    };
    prost::Message::encode_to_vec(&FileDescriptorSet { file: vec![file] })
}

impl From<&imp_loop_wire::Hello> for Hello {
    fn from(h: &imp_loop_wire::Hello) -> Self {
        Hello {
            magic: h.magic,
            schema_version: h.schema_version,
            role: h.role,
            pid: h.pid,
            state_size: h.state_size,
            command_size: h.command_size,
            control_size: h.control_size,
            nonce: h.nonce,
            name: h.name.to_vec(),
        }
    }
}

impl From<&imp_schemas::Verdict> for Verdict {
    fn from(v: &imp_schemas::Verdict) -> Self {
        Verdict {
            magic: v.magic,
            nonce: v.nonce,
            accepted: v.accepted,
            schema_version: v.schema_version,
            message: v.message.to_vec(),
        }
    }
}
