//! modelDescription.xml, FMI 2.0 and 3.0: the co-simulation interface, the scalar variables
//! (name, value reference, causality, type, unit, start value) and which outputs depend on what
//! (ModelStructure). Unknown elements and attributes are ignored, so any valid model description
//! is read; what a run does not use is not checked here.

use std::fmt;

/// Which standard the FMU implements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl fmt::Display for FmiVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FmiVersion::V2 => "FMI 2.0",
            FmiVersion::V3 => "FMI 3.0",
        })
    }
}

/// A variable's causality attribute (default `local`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    StructuralParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    fn parse(text: &str) -> Option<Causality> {
        Some(match text {
            "parameter" => Causality::Parameter,
            "calculatedParameter" => Causality::CalculatedParameter,
            "structuralParameter" => Causality::StructuralParameter,
            "input" => Causality::Input,
            "output" => Causality::Output,
            "local" => Causality::Local,
            "independent" => Causality::Independent,
            _ => return None,
        })
    }
}

impl fmt::Display for Causality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::StructuralParameter => "structuralParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        })
    }
}

/// A variable's type, as far as the importer sets and gets it.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableType {
    /// FMI 2.0 `Real`, FMI 3.0 `Float64`.
    Float64,
    /// FMI 2.0 `Integer` (32 bit), FMI 3.0 `Int64`.
    Integer,
    /// With its items (name, value) from the type definition.
    Enumeration(Vec<(String, i64)>),
    /// Any other type (Boolean, String, Float32, Int8, Binary, Clock, ...), by element name.
    Other(String),
}

impl fmt::Display for VariableType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VariableType::Float64 => f.write_str("Float64/Real"),
            VariableType::Integer => f.write_str("Int64/Integer"),
            VariableType::Enumeration(_) => f.write_str("Enumeration"),
            VariableType::Other(name) => f.write_str(name),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub variable_type: VariableType,
    /// The `unit` attribute, or that of the variable's declared type.
    pub unit: Option<String>,
    /// The `start` attribute as written (FMI 3.0 arrays are not read, so one value).
    pub start: Option<String>,
}

/// What one output depends on, from ModelStructure (FMI 2.0 `Outputs/Unknown`, FMI 3.0
/// `Output`).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputDependencies {
    /// The output, as an index into [`ModelDescription::variables`].
    pub output: usize,
    /// The variables it depends on (indices into [`ModelDescription::variables`]); `None`
    /// when the `dependencies` attribute is absent, which the standard reads as "depends on
    /// everything".
    pub on: Option<Vec<usize>>,
}

/// What the importer needs from modelDescription.xml.
#[derive(Debug, Clone)]
pub struct ModelDescription {
    pub fmi_version: FmiVersion,
    pub model_name: String,
    /// FMI 2.0 `guid`, FMI 3.0 `instantiationToken`.
    pub instantiation_token: String,
    /// The co-simulation interface's `modelIdentifier`: the binary's file stem. `None` when the
    /// FMU has no co-simulation interface.
    pub co_simulation_identifier: Option<String>,
    pub variables: Vec<Variable>,
    /// The outputs ModelStructure lists, in its order.
    pub output_dependencies: Vec<OutputDependencies>,
}

impl ModelDescription {
    /// Parses the text of modelDescription.xml; the error says what is wrong.
    pub fn parse(xml: &str) -> Result<ModelDescription, String> {
        let document = roxmltree::Document::parse(xml).map_err(|e| e.to_string())?;
        let root = document.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(format!(
                "root element is <{}>, not <fmiModelDescription>",
                root.tag_name().name()
            ));
        }
        let version_text = required(root, "fmiVersion")?;
        let fmi_version = if version_text.starts_with("2.") {
            FmiVersion::V2
        } else if version_text.starts_with("3.") {
            FmiVersion::V3
        } else {
            return Err(format!(
                "fmiVersion {version_text:?} is neither 2.x nor 3.x"
            ));
        };
        let token_attribute = match fmi_version {
            FmiVersion::V2 => "guid",
            FmiVersion::V3 => "instantiationToken",
        };
        let co_simulation_identifier = root
            .children()
            .find(|n| n.has_tag_name("CoSimulation"))
            .map(|n| required(n, "modelIdentifier").map(str::to_string))
            .transpose()?;
        let enumerations = enumeration_types(root, fmi_version)?;
        let units = declared_units(root, fmi_version);
        let variables = match root.children().find(|n| n.has_tag_name("ModelVariables")) {
            Some(list) => list
                .children()
                .filter(roxmltree::Node::is_element)
                .map(|node| variable(node, fmi_version, &enumerations, &units))
                .collect::<Result<Vec<_>, _>>()?,
            None => Vec::new(),
        };
        let output_dependencies = output_dependencies(root, fmi_version, &variables)?;
        Ok(ModelDescription {
            fmi_version,
            model_name: required(root, "modelName")?.to_string(),
            instantiation_token: required(root, token_attribute)?.to_string(),
            co_simulation_identifier,
            variables,
            output_dependencies,
        })
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// Whether output `variables[output]` may depend on an input of the same instant (direct
    /// feedthrough): true when it depends on an input, and also when ModelStructure does not
    /// list it or lists it without a `dependencies` attribute (the standard's "depends on
    /// everything", so the safe reading).
    pub fn direct_feedthrough(&self, output: usize) -> bool {
        match self.output_dependencies.iter().find(|d| d.output == output) {
            Some(OutputDependencies { on: Some(on), .. }) => on
                .iter()
                .any(|&i| self.variables[i].causality == Causality::Input),
            _ => true,
        }
    }
}

/// Unit of every declared type that names one: FMI 2.0 `<SimpleType name><Real unit>`, FMI 3.0
/// `<Float64Type name unit>`.
fn declared_units(root: roxmltree::Node, version: FmiVersion) -> Vec<(String, String)> {
    let Some(definitions) = root.children().find(|n| n.has_tag_name("TypeDefinitions")) else {
        return Vec::new();
    };
    definitions
        .children()
        .filter(roxmltree::Node::is_element)
        .filter_map(|definition| {
            let typed = match version {
                FmiVersion::V2 => definition.children().find(|n| n.has_tag_name("Real"))?,
                FmiVersion::V3 => definition,
            };
            Some((
                definition.attribute("name")?.to_string(),
                typed.attribute("unit")?.to_string(),
            ))
        })
        .collect()
}

/// ModelStructure's outputs. FMI 2.0 names variables by their 1-based index in
/// ModelVariables, FMI 3.0 by value reference.
fn output_dependencies(
    root: roxmltree::Node,
    version: FmiVersion,
    variables: &[Variable],
) -> Result<Vec<OutputDependencies>, String> {
    let Some(structure) = root.children().find(|n| n.has_tag_name("ModelStructure")) else {
        return Ok(Vec::new());
    };
    let line = |node: roxmltree::Node| node.document().text_pos_at(node.range().start).row;
    let resolve = |node: roxmltree::Node, text: &str| -> Result<usize, String> {
        let number = text.parse::<u64>().ok();
        let found = match version {
            FmiVersion::V2 => number
                .and_then(|n| usize::try_from(n).ok())
                .filter(|&n| (1..=variables.len()).contains(&n))
                .map(|n| n - 1),
            FmiVersion::V3 => number.and_then(|vr| {
                variables
                    .iter()
                    .position(|v| u64::from(v.value_reference) == vr)
            }),
        };
        found.ok_or_else(|| {
            format!(
                "<{}> (line {}) in ModelStructure names {text:?}, which is no variable",
                node.tag_name().name(),
                line(node)
            )
        })
    };
    let entries: Vec<roxmltree::Node> = match version {
        FmiVersion::V2 => structure
            .children()
            .filter(|n| n.has_tag_name("Outputs"))
            .flat_map(|outputs| outputs.children().filter(|n| n.has_tag_name("Unknown")))
            .collect(),
        FmiVersion::V3 => structure
            .children()
            .filter(|n| n.has_tag_name("Output"))
            .collect(),
    };
    let key = match version {
        FmiVersion::V2 => "index",
        FmiVersion::V3 => "valueReference",
    };
    entries
        .into_iter()
        .map(|node| {
            let output = resolve(node, required(node, key)?)?;
            let on = node
                .attribute("dependencies")
                .map(|list| {
                    list.split_whitespace()
                        .map(|text| resolve(node, text))
                        .collect::<Result<Vec<_>, _>>()
                })
                .transpose()?;
            Ok(OutputDependencies { output, on })
        })
        .collect()
}

fn required<'a>(node: roxmltree::Node<'a, '_>, attribute: &str) -> Result<&'a str, String> {
    node.attribute(attribute).ok_or_else(|| {
        format!(
            "<{}> (line {}) has no `{attribute}` attribute",
            node.tag_name().name(),
            node.document().text_pos_at(node.range().start).row
        )
    })
}

type EnumerationTypes = Vec<(String, Vec<(String, i64)>)>;

/// The enumeration type definitions: FMI 2.0 `<SimpleType><Enumeration>`, FMI 3.0
/// `<EnumerationType>`, each with its `<Item name value>`s.
fn enumeration_types(
    root: roxmltree::Node,
    version: FmiVersion,
) -> Result<EnumerationTypes, String> {
    let Some(definitions) = root.children().find(|n| n.has_tag_name("TypeDefinitions")) else {
        return Ok(Vec::new());
    };
    let mut types = Vec::new();
    for definition in definitions.children().filter(roxmltree::Node::is_element) {
        let items_node = match version {
            FmiVersion::V2 => definition
                .children()
                .find(|n| n.has_tag_name("Enumeration")),
            FmiVersion::V3 => Some(definition).filter(|n| n.has_tag_name("EnumerationType")),
        };
        let Some(items_node) = items_node else {
            continue;
        };
        let items = items_node
            .children()
            .filter(|n| n.has_tag_name("Item"))
            .map(|item| {
                let value = required(item, "value")?;
                let value = value
                    .parse::<i64>()
                    .map_err(|e| format!("enumeration item value {value:?}: {e}"))?;
                Ok((required(item, "name")?.to_string(), value))
            })
            .collect::<Result<Vec<_>, String>>()?;
        types.push((required(definition, "name")?.to_string(), items));
    }
    Ok(types)
}

fn variable(
    node: roxmltree::Node,
    version: FmiVersion,
    enumerations: &EnumerationTypes,
    units: &[(String, String)],
) -> Result<Variable, String> {
    let name = required(node, "name")?.to_string();
    let value_reference = required(node, "valueReference")?;
    let value_reference = value_reference
        .parse::<u32>()
        .map_err(|e| format!("variable `{name}`: valueReference {value_reference:?}: {e}"))?;
    let causality = match node.attribute("causality") {
        None => Causality::Local,
        Some(text) => Causality::parse(text)
            .ok_or_else(|| format!("variable `{name}`: unknown causality {text:?}"))?,
    };
    // FMI 2.0 wraps the type in a child of <ScalarVariable>; FMI 3.0 names the element by it.
    let type_node = match version {
        FmiVersion::V2 => node
            .children()
            .find(roxmltree::Node::is_element)
            .ok_or_else(|| format!("variable `{name}` has no type element"))?,
        FmiVersion::V3 => node,
    };
    let variable_type = match (version, type_node.tag_name().name()) {
        (FmiVersion::V2, "Real") | (FmiVersion::V3, "Float64") => VariableType::Float64,
        (FmiVersion::V2, "Integer") | (FmiVersion::V3, "Int64") => VariableType::Integer,
        (_, "Enumeration") => {
            let declared = required(type_node, "declaredType")?;
            let items = enumerations
                .iter()
                .find(|(type_name, _)| type_name == declared)
                .map(|(_, items)| items.clone())
                .ok_or_else(|| {
                    format!("variable `{name}`: enumeration type `{declared}` is not defined")
                })?;
            VariableType::Enumeration(items)
        }
        (_, other) => VariableType::Other(other.to_string()),
    };
    let unit = type_node.attribute("unit").map(str::to_string).or_else(|| {
        let declared = type_node.attribute("declaredType")?;
        units
            .iter()
            .find(|(type_name, _)| type_name == declared)
            .map(|(_, unit)| unit.clone())
    });
    Ok(Variable {
        name,
        value_reference,
        causality,
        variable_type,
        unit,
        start: type_node.attribute("start").map(str::to_string),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const FMI2: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Pi" guid="{abc}">
  <CoSimulation modelIdentifier="Pi"/>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="kp" valueReference="0" causality="parameter" variability="tunable"><Real start="0.1"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="1" causality="parameter"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="2"><Boolean/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn reads_fmi2_variables_types_and_enumerations() {
        let md = ModelDescription::parse(FMI2).unwrap();
        assert_eq!(md.fmi_version, FmiVersion::V2);
        assert_eq!(md.instantiation_token, "{abc}");
        assert_eq!(md.co_simulation_identifier.as_deref(), Some("Pi"));
        let kp = md.variable("kp").unwrap();
        assert_eq!(
            (kp.value_reference, kp.causality, &kp.variable_type),
            (0, Causality::Parameter, &VariableType::Float64)
        );
        assert_eq!(
            md.variable("mode").unwrap().variable_type,
            VariableType::Enumeration(vec![("a".into(), 1), ("b".into(), 2)])
        );
        let flag = md.variable("flag").unwrap();
        assert_eq!(flag.causality, Causality::Local);
        assert_eq!(flag.variable_type, VariableType::Other("Boolean".into()));
    }

    #[test]
    fn missing_attributes_and_other_versions_are_named() {
        let no_token = FMI2.replace(r#" guid="{abc}""#, "");
        assert!(ModelDescription::parse(&no_token)
            .unwrap_err()
            .contains("`guid`"));
        let v1 = FMI2.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="1.0""#);
        assert!(ModelDescription::parse(&v1).unwrap_err().contains("1.0"));
        let me_only = FMI2.replace("<CoSimulation", "<ModelExchange");
        assert_eq!(
            ModelDescription::parse(&me_only)
                .unwrap()
                .co_simulation_identifier,
            None
        );
        assert!(ModelDescription::parse("not xml").is_err());
    }

    const STRUCTURE2: &str = r#"<fmiModelDescription fmiVersion="2.0" modelName="P" guid="g">
  <CoSimulation modelIdentifier="P"/>
  <UnitDefinitions><Unit name="m/s"/></UnitDefinitions>
  <TypeDefinitions><SimpleType name="Speed"><Real unit="m/s"/></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="7" causality="input"><Real start="0.5" unit="N"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="8" causality="output"><Real declaredType="Speed"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="9" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="z" valueReference="10" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="w" valueReference="11" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs>
    <Unknown index="2" dependencies=""/><Unknown index="3" dependencies="1 2"/><Unknown index="4"/>
  </Outputs></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_units_start_values_and_fmi2_output_dependencies() {
        let md = ModelDescription::parse(STRUCTURE2).unwrap();
        let u = md.variable("u").unwrap();
        assert_eq!(
            (u.unit.as_deref(), u.start.as_deref()),
            (Some("N"), Some("0.5"))
        );
        assert_eq!(md.variable("x").unwrap().unit.as_deref(), Some("m/s"));
        assert_eq!(md.variable("y").unwrap().unit, None);
        assert_eq!(
            md.output_dependencies,
            vec![
                OutputDependencies {
                    output: 1,
                    on: Some(vec![])
                },
                OutputDependencies {
                    output: 2,
                    on: Some(vec![0, 1])
                },
                OutputDependencies {
                    output: 3,
                    on: None
                },
            ]
        );
        // x: no dependencies; y: on input u; z: no attribute; w: not listed.
        let feedthrough: Vec<bool> = (1..5).map(|i| md.direct_feedthrough(i)).collect();
        assert_eq!(feedthrough, [false, true, true, true]);
        let bad = STRUCTURE2.replace(r#"dependencies="1 2""#, r#"dependencies="1 9""#);
        let message = ModelDescription::parse(&bad).unwrap_err();
        assert!(
            message.contains("<Unknown> (line 13) in ModelStructure names \"9\""),
            "{message}"
        );
    }

    #[test]
    fn reads_fmi3_output_dependencies_by_value_reference_and_declared_units() {
        let md = ModelDescription::parse(
            r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
  <CoSimulation modelIdentifier="m"/>
  <TypeDefinitions><Float64Type name="Pressure" unit="Pa"/></TypeDefinitions>
  <ModelVariables>
    <Float64 name="p" valueReference="4" causality="output" declaredType="Pressure"/>
    <Float64 name="u" valueReference="2" causality="input" start="1.5"/>
    <Float64 name="q" valueReference="3" causality="output"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="4" dependencies=""/><Output valueReference="3" dependencies="2"/></ModelStructure>
</fmiModelDescription>"#,
        )
        .unwrap();
        assert_eq!(md.variables[0].unit.as_deref(), Some("Pa"));
        assert_eq!(md.variables[1].start.as_deref(), Some("1.5"));
        assert_eq!(
            (md.direct_feedthrough(0), md.direct_feedthrough(2)),
            (false, true)
        );
    }
}
