//! modelDescription.xml (FMI 2.0 or 3.0 co-simulation), written from the one variable
//! catalogue: the two versions differ in element names only, never in variables, units or
//! start values.

use std::fmt::Write;
use std::sync::OnceLock;

use crate::variables::{catalogue, Kind, Variable};

/// The FMI version of an FMU this crate writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl FmiVersion {
    /// The folder of the binary in the archive (binaries/<folder>/imp_plant.so).
    pub fn platform_folder(self) -> &'static str {
        match self {
            FmiVersion::V2 => "linux64",
            FmiVersion::V3 => "x86_64-linux",
        }
    }
}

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

fn model_variable(version: FmiVersion, variable: &Variable) -> String {
    let common = format!(
        "name=\"{}\" valueReference=\"{}\" description=\"{}\"",
        escape(&variable.name),
        variable.value_reference,
        escape(&variable.description)
    );
    // (causality and variability, the type element, its attributes)
    let (role, type_element, attributes) = match &variable.kind {
        Kind::Time => (
            "causality=\"independent\" variability=\"continuous\"",
            "Float64",
            " unit=\"s\"".to_owned(),
        ),
        Kind::Input(_) => (
            "causality=\"input\" variability=\"continuous\"",
            "Float64",
            " start=\"0.0\"".to_owned(),
        ),
        Kind::Output(_) => (
            "causality=\"output\" variability=\"continuous\"",
            "Float64",
            String::new(),
        ),
        Kind::Float { unit, start, .. } => (
            "causality=\"parameter\" variability=\"tunable\"",
            "Float64",
            format!(
                "{} start=\"{}\"",
                unit.map(|u| format!(" unit=\"{}\"", escape(u)))
                    .unwrap_or_default(),
                number(*start)
            ),
        ),
        Kind::Enumeration {
            type_name, start, ..
        } => (
            "causality=\"parameter\" variability=\"fixed\"",
            "Enumeration",
            format!(" declaredType=\"{type_name}\" start=\"{start}\""),
        ),
    };
    match version {
        FmiVersion::V3 => format!("<{type_element} {common} {role}{attributes}/>"),
        FmiVersion::V2 => {
            let type_element = if type_element == "Float64" {
                "Real"
            } else {
                type_element
            };
            format!(
                "<ScalarVariable {common} {role}><{type_element}{attributes}/></ScalarVariable>"
            )
        }
    }
}

/// The `<ModelVariables>` element; the hash of its FMI 3.0 form is the instantiation token.
fn model_variables(version: FmiVersion) -> String {
    let mut xml = String::from("  <ModelVariables>\n");
    for variable in catalogue() {
        let _ = writeln!(xml, "    {}", model_variable(version, variable));
    }
    xml.push_str("  </ModelVariables>\n");
    xml
}

/// FNV-1a over the variable list: an importer's description and this binary must agree on
/// every value reference, so a rebuilt FMU with other variables gets another token. Both FMI
/// versions use it (FMI 2.0 as the GUID): one binary serves both, and so does a saved state.
pub fn instantiation_token() -> &'static str {
    static TOKEN: OnceLock<String> = OnceLock::new();
    TOKEN.get_or_init(|| {
        let hash = model_variables(FmiVersion::V3)
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
            });
        format!("{{imp-plant-{}-{hash:016x}}}", env!("CARGO_PKG_VERSION"))
    })
}

/// The complete modelDescription.xml of the given FMI version.
pub fn model_description(version: FmiVersion) -> String {
    let mut xml = String::new();
    let _ = writeln!(xml, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let (fmi_version, token_attribute) = match version {
        FmiVersion::V2 => ("2.0", "guid"),
        FmiVersion::V3 => ("3.0", "instantiationToken"),
    };
    let _ = writeln!(
        xml,
        "<fmiModelDescription fmiVersion=\"{fmi_version}\" modelName=\"{MODEL_IDENTIFIER}\" \
         {token_attribute}=\"{}\" description=\"IMP velocity-loop plant: hydraulic cylinder fed \
         by an inlet-metered pump, with the inlet-metering valve and its exact dead time (linear \
         and nonlinear fidelity)\" generationTool=\"imp-fmu-export {}\" version=\"{}\">",
        instantiation_token(),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let capabilities = match version {
        FmiVersion::V2 => {
            "canHandleVariableCommunicationStepSize=\"false\" canGetAndSetFMUstate=\"true\" \
             canSerializeFMUstate=\"true\" canNotUseMemoryManagementFunctions=\"true\""
        }
        FmiVersion::V3 => {
            "canHandleVariableCommunicationStepSize=\"false\" canGetAndSetFMUState=\"true\" \
             canSerializeFMUState=\"true\" canReturnEarlyAfterIntermediateUpdate=\"false\" \
             hasEventMode=\"false\" providesIntermediateUpdate=\"false\""
        }
    };
    let _ = writeln!(
        xml,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" {capabilities}/>"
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
    let (open, close) = match version {
        FmiVersion::V2 => (
            "<SimpleType name=\"{}\"><Enumeration>",
            "</Enumeration></SimpleType>",
        ),
        FmiVersion::V3 => ("<EnumerationType name=\"{}\">", "</EnumerationType>"),
    };
    for variable in catalogue() {
        if let Kind::Enumeration {
            type_name, items, ..
        } = &variable.kind
        {
            let _ = writeln!(xml, "    {}", open.replace("{}", type_name));
            for (index, item) in items.iter().enumerate() {
                let _ = writeln!(
                    xml,
                    "      <Item name=\"{}\" value=\"{index}\"/>",
                    escape(item)
                );
            }
            let _ = writeln!(xml, "    {close}");
        }
    }
    xml.push_str("  </TypeDefinitions>\n");
    let _ = writeln!(
        xml,
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"1.0\" stepSize=\"{}\"/>",
        number(DEFAULT_STEP_S)
    );
    xml.push_str(&model_variables(version));
    xml.push_str("  <ModelStructure>\n");
    let outputs = catalogue()
        .iter()
        .filter(|v| matches!(v.kind, Kind::Output(_)));
    // Every output is the plant's state after the last step: none depends on an input of the
    // same instant (no direct feedthrough), which `dependencies=""` says. Without the attribute
    // an importer must assume it depends on every input. The initial unknowns keep the
    // default: before the first step they depend on the parameters.
    match version {
        // FMI 2.0 names a variable by its 1-based position in ModelVariables; the value
        // reference is the 0-based position.
        FmiVersion::V2 => {
            for (element, dependencies) in
                [("Outputs", " dependencies=\"\""), ("InitialUnknowns", "")]
            {
                let _ = writeln!(xml, "    <{element}>");
                for output in outputs.clone() {
                    let _ = writeln!(
                        xml,
                        "      <Unknown index=\"{}\"{dependencies}/>",
                        output.value_reference + 1
                    );
                }
                let _ = writeln!(xml, "    </{element}>");
            }
        }
        FmiVersion::V3 => {
            for (element, dependencies) in
                [("Output", " dependencies=\"\""), ("InitialUnknown", "")]
            {
                for output in outputs.clone() {
                    let _ = writeln!(
                        xml,
                        "    <{element} valueReference=\"{}\"{dependencies}/>",
                        output.value_reference
                    );
                }
            }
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

    /// The `key="value"` pairs of an XML fragment, sorted.
    fn attributes(xml: &str) -> Vec<String> {
        let mut pairs: Vec<String> = xml
            .split('"')
            .collect::<Vec<_>>()
            .chunks(2)
            .filter(|pair| pair.len() == 2)
            .map(|pair| {
                let key = pair[0].rsplit([' ', '<']).next().unwrap_or_default();
                format!("{key}\"{}\"", pair[1])
            })
            .collect();
        pairs.sort();
        pairs
    }

    #[test]
    fn both_versions_declare_every_variable_alike() {
        for variable in catalogue() {
            let v2 = model_variable(FmiVersion::V2, variable);
            let v3 = model_variable(FmiVersion::V3, variable);
            assert!(v2.starts_with("<ScalarVariable "), "{v2}");
            assert!(!v3.contains("ScalarVariable"), "{v3}");
            assert_eq!(attributes(&v2), attributes(&v3), "{}", variable.name);
        }
        let v2 = model_description(FmiVersion::V2);
        let outputs = catalogue()
            .iter()
            .filter(|v| matches!(v.kind, Kind::Output(_)));
        for output in outputs {
            // The 1-based index of FMI 2.0's ModelStructure names the same variable.
            let index = format!("<Unknown index=\"{}\"", output.value_reference + 1);
            assert_eq!(v2.matches(&index).count(), 2, "{index}");
            let no_feedthrough = format!("{index} dependencies=\"\"/>");
            assert_eq!(v2.matches(&no_feedthrough).count(), 1, "{no_feedthrough}");
            let nth = v2
                .lines()
                .filter(|line| line.trim_start().starts_with("<ScalarVariable "))
                .nth(output.value_reference as usize)
                .unwrap();
            assert!(nth.contains(&format!("name=\"{}\"", output.name)), "{nth}");
        }
    }

    #[test]
    fn start_values_are_written_exactly() {
        for version in [FmiVersion::V2, FmiVersion::V3] {
            let xml = model_description(version);
            assert!(xml.contains("name=\"plant.nonlinear.laminar_leakage_m3_per_pa_s\""));
            assert!(xml.contains("start=\"1.4e-12\""), "k1 = 0.14e-11 m3/(Pa s)");
        }
        for value in [0.1 + 0.2, 6.5e-6 / 0.8, 2e9] {
            assert_eq!(number(value).parse::<f64>().unwrap(), value);
        }
    }
}
