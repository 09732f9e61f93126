//! modelDescription.xml (FMI 3.0 co-simulation), written from the variable catalogue.

use std::fmt::Write;
use std::sync::OnceLock;

use crate::variables::{catalogue, Kind, Variable};

/// The FMU's model identifier: the shared library is binaries/<platform>/imp_plant.so.
pub const MODEL_IDENTIFIER: &str = "imp_plant";

/// The communication step the default experiment and the pre-step outputs use [s].
pub const DEFAULT_STEP_S: f64 = 0.001;

/// FMI unit names and their SI base-unit exponents (kg, m, s, rad) and factor.
const UNITS: [(&str, [i32; 4], f64); 16] = [
    ("s", [0, 0, 1, 0], 1.0),
    ("m", [0, 1, 0, 0], 1.0),
    ("m2", [0, 2, 0, 0], 1.0),
    ("m3", [0, 3, 0, 0], 1.0),
    ("kg", [1, 0, 0, 0], 1.0),
    ("N", [1, 1, -2, 0], 1.0),
    ("N.m", [1, 2, -2, 0], 1.0),
    ("W", [1, 2, -3, 0], 1.0),
    ("Pa", [1, -1, -2, 0], 1.0),
    ("N.s/m", [1, 0, -1, 0], 1.0),
    ("m3/(Pa.s)", [-1, 4, 1, 0], 1.0),
    ("m/s", [0, 1, -1, 0], 1.0),
    ("kg/m3", [1, -3, 0, 0], 1.0),
    ("rad/s", [0, 0, -1, 1], 1.0),
    ("rpm", [0, 0, -1, 1], std::f64::consts::PI / 30.0),
    ("m3/rad", [0, 3, 0, -1], 1.0),
];

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Shortest text that parses back to the same f64 (Rust's `Debug` form is a valid xs:double).
fn number(value: f64) -> String {
    format!("{value:?}")
}

fn model_variable(variable: &Variable) -> String {
    let common = format!(
        "name=\"{}\" valueReference=\"{}\" description=\"{}\"",
        escape(&variable.name),
        variable.value_reference,
        escape(&variable.description)
    );
    match &variable.kind {
        Kind::Time => format!(
            "<Float64 {common} causality=\"independent\" variability=\"continuous\" unit=\"s\"/>"
        ),
        Kind::Input(_) => format!(
            "<Float64 {common} causality=\"input\" variability=\"continuous\" start=\"0.0\"/>"
        ),
        Kind::Output(_) => {
            format!("<Float64 {common} causality=\"output\" variability=\"continuous\"/>")
        }
        Kind::Float { unit, start, .. } => format!(
            "<Float64 {common} causality=\"parameter\" variability=\"tunable\"{} start=\"{}\"/>",
            unit.map(|u| format!(" unit=\"{}\"", escape(u)))
                .unwrap_or_default(),
            number(*start)
        ),
        Kind::Enumeration {
            type_name, start, ..
        } => format!(
            "<Enumeration {common} declaredType=\"{type_name}\" causality=\"parameter\" \
             variability=\"fixed\" start=\"{start}\"/>"
        ),
    }
}

/// The `<ModelVariables>` element; its hash is the instantiation token.
fn model_variables() -> String {
    let mut xml = String::from("  <ModelVariables>\n");
    for variable in catalogue() {
        let _ = writeln!(xml, "    {}", model_variable(variable));
    }
    xml.push_str("  </ModelVariables>\n");
    xml
}

/// FNV-1a over the variable list: an importer's description and this binary must agree on
/// every value reference, so a rebuilt FMU with other variables gets another token.
pub fn instantiation_token() -> &'static str {
    static TOKEN: OnceLock<String> = OnceLock::new();
    TOKEN.get_or_init(|| {
        let hash = model_variables()
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
            });
        format!("{{imp-plant-{}-{hash:016x}}}", env!("CARGO_PKG_VERSION"))
    })
}

/// The complete modelDescription.xml.
pub fn model_description() -> String {
    let mut xml = String::new();
    let _ = writeln!(xml, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        xml,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{MODEL_IDENTIFIER}\" \
         instantiationToken=\"{}\" description=\"IMP velocity-loop plant: hydraulic cylinder fed \
         by an inlet-metered pump, with the inlet-metering valve and its exact dead time (linear \
         and nonlinear fidelity)\" generationTool=\"imp-fmu-export {}\" version=\"{}\">",
        instantiation_token(),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        xml,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" \
         canHandleVariableCommunicationStepSize=\"false\" canGetAndSetFMUState=\"true\" \
         canSerializeFMUState=\"true\" canReturnEarlyAfterIntermediateUpdate=\"false\" \
         hasEventMode=\"false\" providesIntermediateUpdate=\"false\"/>"
    );
    xml.push_str("  <UnitDefinitions>\n");
    for (name, [kg, m, s, rad], factor) in UNITS {
        let exponents = [("kg", kg), ("m", m), ("s", s), ("rad", rad)]
            .iter()
            .filter(|(_, e)| *e != 0)
            .map(|(base, e)| format!(" {base}=\"{e}\""))
            .collect::<String>();
        let factor = if factor == 1.0 {
            String::new()
        } else {
            format!(" factor=\"{}\"", number(factor))
        };
        let _ = writeln!(
            xml,
            "    <Unit name=\"{}\"><BaseUnit{exponents}{factor}/></Unit>",
            escape(name)
        );
    }
    xml.push_str("  </UnitDefinitions>\n  <TypeDefinitions>\n");
    for variable in catalogue() {
        if let Kind::Enumeration {
            type_name, items, ..
        } = &variable.kind
        {
            let _ = writeln!(xml, "    <EnumerationType name=\"{type_name}\">");
            for (index, item) in items.iter().enumerate() {
                let _ = writeln!(
                    xml,
                    "      <Item name=\"{}\" value=\"{index}\"/>",
                    escape(item)
                );
            }
            xml.push_str("    </EnumerationType>\n");
        }
    }
    xml.push_str("  </TypeDefinitions>\n");
    let _ = writeln!(
        xml,
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"1.0\" stepSize=\"{}\"/>",
        number(DEFAULT_STEP_S)
    );
    xml.push_str(&model_variables());
    xml.push_str("  <ModelStructure>\n");
    let outputs = catalogue()
        .iter()
        .filter(|v| matches!(v.kind, Kind::Output(_)));
    for element in ["Output", "InitialUnknown"] {
        for output in outputs.clone() {
            let _ = writeln!(
                xml,
                "    <{element} valueReference=\"{}\"/>",
                output.value_reference
            );
        }
    }
    xml.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    xml
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::UNIT_SUFFIXES;

    #[test]
    fn every_unit_a_variable_uses_is_defined() {
        for (_, unit) in UNIT_SUFFIXES {
            assert!(UNITS.iter().any(|(name, ..)| *name == unit), "{unit}");
        }
    }

    #[test]
    fn start_values_are_written_exactly() {
        let xml = model_description();
        assert!(xml.contains("name=\"plant.nonlinear.laminar_leakage_m3_per_pa_s\""));
        assert!(xml.contains("start=\"1.4e-12\""), "k1 = 0.14e-11 m3/(Pa s)");
        for value in [0.1 + 0.2, 6.5e-6 / 0.8, 2e9] {
            assert_eq!(number(value).parse::<f64>().unwrap(), value);
        }
    }
}
