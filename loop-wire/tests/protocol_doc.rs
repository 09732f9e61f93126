//! docs/protocol.md is the contract for foreign participants: its layout tables must match the
//! compiled structs of both wires (this crate's and imp-schemas') field by field (offset, size,
//! name, type), with no hidden padding.

use core::mem::{offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use imp_loop_wire::{CommandSample, ControlSample, Hello, StateSample};
use imp_schemas::{SystemHeader, SystemJoin, Verdict};

/// (offset, size, field, type) of one documented field.
type Field = (usize, usize, String, String);

/// The real layout of a struct, from `offset_of!` and the size of each field's type.
macro_rules! layout {
    ($t:ty { $($field:ident : $ty:ty),* $(,)? }) => {
        vec![$((offset_of!($t, $field), size_of::<$ty>(), stringify!($field).to_string(),
                stringify!($ty).replace(' ', ""))),*]
    };
}

fn protocol_doc() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/protocol.md");
    std::fs::read_to_string(path).expect("docs/protocol.md is readable")
}

/// The table under the heading "### `<type name>` (<size> bytes)…", and that size.
fn documented(doc: &str, type_name: &str) -> (usize, Vec<Field>) {
    let heading = format!("### `{type_name}` (");
    let start = doc
        .find(&heading)
        .unwrap_or_else(|| panic!("no section for {type_name}"));
    let section = &doc[start + heading.len()..];
    let size: usize = section
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .expect("size in bytes");
    let rows = section
        .lines()
        .skip_while(|line| !line.starts_with('|'))
        .take_while(|line| line.starts_with('|'))
        .skip(2) // header and separator
        .map(|line| {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            let unquote = |cell: &str| cell.trim_matches('`').replace(' ', "");
            (
                cells[1].parse().unwrap(),
                cells[2].parse().unwrap(),
                unquote(cells[3]),
                unquote(cells[4]),
            )
        })
        .collect();
    (size, rows)
}

fn check<T: ZeroCopySend>(real: Vec<Field>) {
    // SAFETY: `type_name` only returns the string given to #[type_name].
    let type_name = unsafe { <T as ZeroCopySend>::type_name() };
    let (size, rows) = documented(&protocol_doc(), type_name);
    assert_eq!(size, size_of::<T>(), "{type_name}: documented size");
    assert_eq!(
        rows, real,
        "{type_name}: documented table differs from the struct"
    );
    let covered: usize = real.iter().map(|field| field.1).sum();
    assert_eq!(covered, size_of::<T>(), "{type_name} has implicit padding");
}

#[test]
fn hello_matches_the_protocol_doc() {
    check::<Hello>(layout!(Hello {
        magic: u64,
        schema_version: u32,
        role: u32,
        pid: u32,
        state_size: u32,
        command_size: u32,
        control_size: u32,
        nonce: u64,
        name: [u8; 32],
    }));
}

#[test]
fn verdict_matches_the_protocol_doc() {
    check::<Verdict>(layout!(Verdict {
        magic: u64,
        nonce: u64,
        accepted: u32,
        schema_version: u32,
        message: [u8; 120],
    }));
}

#[test]
fn control_sample_matches_the_protocol_doc() {
    check::<ControlSample>(layout!(ControlSample {
        schema_version: u32,
        kind: u32,
        steps: u64,
        dt_s: f64,
        tau_s: f64,
        epoch_ns: u64,
        command_min: f64,
        command_max: f64,
        pacing: u32,
        transport_delay_ticks: u32,
        stop_reason: u32,
        reserved: u32,
        sent_ns: u64,
        area_limit_command_min: f64,
        area_limit_command_max: f64,
    }));
}

#[test]
fn state_sample_matches_the_protocol_doc() {
    check::<StateSample>(layout!(StateSample {
        schema_version: u32,
        flags: u32,
        tick: u64,
        t_s: f64,
        reference: f64,
        velocity: f64,
        pressure: f64,
        valve_area: f64,
        position: f64,
        disturbance: f64,
        shaft_torque_nm: f64,
        hydraulic_power_w: f64,
        pump_efficiency: f64,
        published_ns: u64,
        prev_command_received_ns: u64,
        prev_loop_latency_ns: u64,
    }));
}

#[test]
fn command_sample_matches_the_protocol_doc() {
    check::<CommandSample>(layout!(CommandSample {
        schema_version: u32,
        reserved: u32,
        tick: u64,
        command: f64,
        published_ns: u64,
    }));
}

#[test]
fn system_header_matches_the_protocol_doc() {
    check::<SystemHeader>(layout!(SystemHeader {
        tick: u64,
        sent_ns: u64,
        step_ns: u64,
        flags: u32,
        reserved: u32,
    }));
}

#[test]
fn system_join_matches_the_protocol_doc() {
    check::<SystemJoin>(layout!(SystemJoin {
        magic: u64,
        nonce: u64,
        fingerprint: u64,
        pid: u32,
        input_len: u32,
        output_len: u32,
        reserved: u32,
        name: [u8; 32],
        ports: [u8; 960],
    }));
}

#[test]
fn magic_is_documented() {
    assert!(protocol_doc()
        .contains(&format!("`{:#018X}`", imp_schemas::HELLO_MAGIC).replace("0X", "0x")));
    assert!(protocol_doc()
        .contains(&format!("`{:#018X}`", imp_schemas::SYSTEM_JOIN_MAGIC).replace("0X", "0x")));
}
