//! A stable fingerprint of a port list, for two sides to agree they mean the same ports.

use crate::model::{Port, PortKind};

/// 64-bit FNV-1a over each port's name, kind and length, in order. FNV-1a is fixed by its
/// published constants, so the value is the same on every host, build and Rust version (which
/// `std::hash` does not promise). Units and start values are not part of it: they do not
/// change the layout of the values on the wire.
pub fn fingerprint(ports: &[Port]) -> u64 {
    const OFFSET_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut hash = OFFSET_BASIS;
    let mut eat = |bytes: &[u8]| {
        for &byte in bytes {
            hash ^= u64::from(byte);
            hash = hash.wrapping_mul(PRIME);
        }
    };
    for port in ports {
        eat(&(port.name.len() as u64).to_le_bytes());
        eat(port.name.as_bytes());
        eat(&[match port.kind {
            PortKind::Input => 1,
            PortKind::Output => 2,
            PortKind::Parameter => 3,
        }]);
        eat(&(port.ty.len() as u64).to_le_bytes());
        eat(&[u8::from(matches!(
            port.ty,
            crate::model::PortType::Array(_)
        ))]);
    }
    hash
}

/// The port list as the fingerprint sees it: `kind name` per port, `: [f64; N]` after an
/// array, in order, comma separated (`input command, output pressure: [f64; 3]`).
pub fn port_list(ports: &[Port]) -> String {
    ports
        .iter()
        .map(|port| match port.ty {
            crate::model::PortType::Scalar => format!("{} {}", port.kind.as_str(), port.name),
            array => format!("{} {}: {array}", port.kind.as_str(), port.name),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ports() -> Vec<Port> {
        vec![
            Port::input("command", None, 0.0),
            Port::state_output("velocity", Some("1")),
            Port::state_output("pressure", Some("Pa")).array(3),
        ]
    }

    #[test]
    fn fingerprint_is_fixed_by_names_kinds_and_lengths() {
        // The value is part of the handshake: it must never change for the same list.
        assert_eq!(fingerprint(&[]), 0xcbf2_9ce4_8422_2325);
        let base = fingerprint(&ports());
        let mut units = ports();
        units[1].unit = Some("m/s".into());
        units[0].start = vec![1.0];
        assert_eq!(
            fingerprint(&units),
            base,
            "units and start values do not count"
        );
        let mut renamed = ports();
        renamed[1].name = "velocitx".into();
        let mut longer = ports();
        longer[2] = longer[2].clone().array(4);
        let mut kind = ports();
        kind[0].kind = PortKind::Parameter;
        let mut reordered = ports();
        reordered.swap(0, 1);
        let mut scalar_vs_one = ports();
        scalar_vs_one[0] = scalar_vs_one[0].clone().array(1);
        for (what, other) in [
            ("a name", renamed),
            ("a length", longer),
            ("a kind", kind),
            ("the order", reordered),
            ("scalar against [f64; 1]", scalar_vs_one),
        ] {
            assert_ne!(
                fingerprint(&other),
                base,
                "{what} must change the fingerprint"
            );
        }
    }

    #[test]
    fn name_boundaries_count() {
        // "ab" + "c" and "a" + "bc" must differ: names are length-prefixed.
        let split =
            |a: &str, b: &str| fingerprint(&[Port::input(a, None, 0.0), Port::input(b, None, 0.0)]);
        assert_ne!(split("ab", "c"), split("a", "bc"));
    }
}
