//! modelDescription.xml, FMI 2.0 and 3.0: the co-simulation interface and the scalar variables
//! (name, value reference, causality, type). Unknown elements and attributes are ignored, so
//! any valid model description is read; what a run does not use is not checked here.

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
        let variables = match root.children().find(|n| n.has_tag_name("ModelVariables")) {
            Some(list) => list
                .children()
                .filter(roxmltree::Node::is_element)
                .map(|node| variable(node, fmi_version, &enumerations))
                .collect::<Result<Vec<_>, _>>()?,
            None => Vec::new(),
        };
        Ok(ModelDescription {
            fmi_version,
            model_name: required(root, "modelName")?.to_string(),
            instantiation_token: required(root, token_attribute)?.to_string(),
            co_simulation_identifier,
            variables,
        })
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }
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
    Ok(Variable {
        name,
        value_reference,
        causality,
        variable_type,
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
}
