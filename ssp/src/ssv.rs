//! Parameter bindings: `ssv:ParameterSet`s inline or in `.ssv` files, `ssm:ParameterMapping`s
//! inline or in `.ssm` files, the binding's prefix, and SSP's precedence rules.

use std::collections::HashMap;

use roxmltree::Node;

use crate::package::Package;
use crate::xml::{self, child, children, XmlFile, SSC, SSD, SSM, SSV};
use crate::{LinearTransformation, ParameterValue, SspError, SspSystem, SspVersion, Value};

const PARAMETER_SET_TYPE: &str = "application/x-ssp-parameter-set";
const PARAMETER_MAPPING_TYPE: &str = "application/x-ssp-parameter-mapping";

/// What a binding's names are relative to: a component's variables, or the system's
/// hierarchical names (`Component.variable`, or a system connector).
#[derive(Clone, Copy)]
pub(crate) enum BindingScope<'a> {
    Component(&'a str),
    System(&'a SspSystem),
}

/// One `ssv:Parameter` after prefix and mapping, before scope resolution.
struct Named {
    name: String,
    value: Value,
    unit: Option<String>,
    origin: Box<crate::Location>,
}

struct MappingEntry {
    source: String,
    target: String,
    linear_transformation: Option<LinearTransformation>,
}

/// Every value bound on `owner` (a component or the system), in binding order.
pub(crate) fn bindings(
    file: XmlFile,
    owner: Node,
    scope: BindingScope,
    package: &mut Package,
) -> Result<Vec<ParameterValue>, SspError> {
    let mut values = Vec::new();
    let Some(list) = child(owner, SSD, "ParameterBindings") else {
        return Ok(values);
    };
    for binding in children(list, SSD, "ParameterBinding") {
        readable(file, binding, PARAMETER_SET_TYPE, "parameter binding")?;
        let prefix = binding.attribute("prefix").unwrap_or("");
        let mapping = match child(binding, SSD, "ParameterMapping") {
            Some(node) => mapping(file, node, package)?,
            None => Vec::new(),
        };
        let named = match (
            binding.attribute("source"),
            child(binding, SSD, "ParameterValues"),
        ) {
            (Some(_), Some(inline)) => {
                return Err(file.schema(
                    inline,
                    "a binding with a source has no inline <ParameterValues>",
                ))
            }
            (Some(source), None) => {
                let (shown, text) = resource(file, binding, source, package)?;
                let ssv = XmlFile {
                    shown: &shown,
                    format: "SSV",
                };
                let document = parse(&shown, &text)?;
                let (set, version) = ssv.root(&document, SSV, "ParameterSet")?;
                parameter_set(ssv, set, version, prefix, &mapping)?
            }
            (None, Some(inline)) => {
                let set = child(inline, SSV, "ParameterSet")
                    .ok_or_else(|| file.schema(inline, "no <ssv:ParameterSet> in it"))?;
                let version = file.version(set)?;
                parameter_set(file, set, version, prefix, &mapping)?
            }
            (None, None) => Vec::new(),
        };
        for parameter in named {
            values.push(place(parameter, scope)?);
        }
    }
    Ok(values)
}

/// One value per (element, name), the later binding winning: SSP's rule for bindings at one
/// level, and (the system's bindings coming last) for a higher level over a lower one.
pub(crate) fn flatten(values: Vec<ParameterValue>) -> Vec<ParameterValue> {
    let mut index: HashMap<(Option<String>, String), usize> = HashMap::new();
    let mut flat: Vec<ParameterValue> = Vec::new();
    for value in values {
        match index.get(&(value.element.clone(), value.name.clone())) {
            Some(&i) => flat[i] = value,
            None => {
                index.insert((value.element.clone(), value.name.clone()), flat.len());
                flat.push(value);
            }
        }
    }
    flat
}

/// Gives a system-scope name its element: a system connector, else the longest component name
/// followed by a dot.
fn place(parameter: Named, scope: BindingScope) -> Result<ParameterValue, SspError> {
    let (element, name) = match scope {
        BindingScope::Component(component) => (Some(component.to_string()), parameter.name),
        BindingScope::System(system) => {
            if system.connectors.iter().any(|c| c.name == parameter.name) {
                (None, parameter.name)
            } else {
                let owner = system
                    .components
                    .iter()
                    .filter(|c| {
                        parameter.name.len() > c.name.len() + 1
                            && parameter.name.starts_with(&c.name)
                            && parameter.name.as_bytes()[c.name.len()] == b'.'
                    })
                    .max_by_key(|c| c.name.len())
                    .ok_or_else(|| SspError::ParameterNamesNothing {
                        at: parameter.origin.clone(),
                        name: parameter.name.clone(),
                        system: system.name.clone(),
                    })?;
                let name = parameter.name[owner.name.len() + 1..].to_string();
                (Some(owner.name.clone()), name)
            }
        }
    };
    Ok(ParameterValue {
        element,
        name,
        value: parameter.value,
        unit: parameter.unit,
        origin: format!("{}:{}", parameter.origin.file, parameter.origin.line),
    })
}

/// Refuses a binding or mapping of another MIME type than the standard's, or one whose source
/// lies inside the component (`sourceBase="component"`).
fn readable(file: XmlFile, node: Node, mime_type: &str, what: &str) -> Result<(), SspError> {
    let given = node.attribute("type").unwrap_or(mime_type);
    if given != mime_type {
        return Err(file.unsupported(node, format!("a {what} of type {given:?}")));
    }
    if node.attribute("sourceBase") == Some("component") {
        return Err(file.unsupported(
            node,
            format!("a {what} with sourceBase=\"component\" (a source inside the FMU)"),
        ));
    }
    Ok(())
}

fn parse<'input>(shown: &str, text: &'input str) -> Result<roxmltree::Document<'input>, SspError> {
    roxmltree::Document::parse(text).map_err(|source| SspError::Xml {
        file: shown.to_string(),
        source,
    })
}

/// A referenced `.ssv` or `.ssm`: its name in messages and its text.
fn resource(
    file: XmlFile,
    node: Node,
    source: &str,
    package: &mut Package,
) -> Result<(String, String), SspError> {
    let path = package
        .resolve(source)
        .map_err(|reason| file.unsupported(node, reason))?;
    let shown = package.shown(&path);
    let text = package
        .read_text(&path)?
        .ok_or_else(|| SspError::ResourceMissing {
            at: file.at(node),
            source_uri: source.to_string(),
            looked_for: shown.clone(),
        })?;
    Ok((shown, text))
}

fn mapping(
    file: XmlFile,
    node: Node,
    package: &mut Package,
) -> Result<Vec<MappingEntry>, SspError> {
    readable(file, node, PARAMETER_MAPPING_TYPE, "parameter mapping")?;
    match node.attribute("source") {
        Some(source) => {
            let (shown, text) = resource(file, node, source, package)?;
            let ssm = XmlFile {
                shown: &shown,
                format: "SSM",
            };
            let document = parse(&shown, &text)?;
            let (root, _) = ssm.root(&document, SSM, "ParameterMapping")?;
            mapping_entries(ssm, root)
        }
        None => {
            let inline = child(node, SSM, "ParameterMapping").ok_or_else(|| {
                file.schema(
                    node,
                    "neither a source nor an inline <ssm:ParameterMapping>",
                )
            })?;
            file.version(inline)?;
            mapping_entries(file, inline)
        }
    }
}

fn mapping_entries(file: XmlFile, mapping: Node) -> Result<Vec<MappingEntry>, SspError> {
    children(mapping, SSM, "MappingEntry")
        .map(|entry| {
            let transformation = entry
                .children()
                .find(|c| c.is_element() && c.tag_name().namespace() == Some(SSC));
            let linear_transformation = match transformation {
                None => None,
                Some(t) if t.tag_name().name() == "LinearTransformation" => {
                    Some(LinearTransformation {
                        factor: file.double(t, "factor")?.unwrap_or(1.0),
                        offset: file.double(t, "offset")?.unwrap_or(0.0),
                    })
                }
                Some(t) => {
                    return Err(file
                        .unsupported(t, format!("a mapping with <ssc:{}>", t.tag_name().name())))
                }
            };
            Ok(MappingEntry {
                source: file.required(entry, "source")?.to_string(),
                target: file.required(entry, "target")?.to_string(),
                linear_transformation,
            })
        })
        .collect()
}

fn parameter_set(
    file: XmlFile,
    set: Node,
    version: SspVersion,
    prefix: &str,
    mapping: &[MappingEntry],
) -> Result<Vec<Named>, SspError> {
    file.required(set, "name")?;
    let Some(parameters) = child(set, SSV, "Parameters") else {
        return Err(file.schema(set, "no <ssv:Parameters> element"));
    };
    children(parameters, SSV, "Parameter")
        .map(|parameter| {
            let name = format!("{prefix}{}", file.required(parameter, "name")?);
            let (mut value, unit) = value(file, parameter, version)?;
            let origin = file.at(parameter);
            let Some(entry) = mapping.iter().find(|e| e.source == name) else {
                return Ok(Named {
                    name,
                    value,
                    unit,
                    origin,
                });
            };
            if let Some(t) = entry.linear_transformation {
                match &mut value {
                    Value::Real(v) => *v = t.factor * *v + t.offset,
                    _ => {
                        return Err(
                            file.schema(parameter, "a linear transformation maps only Real values")
                        )
                    }
                }
            }
            Ok(Named {
                name: entry.target.clone(),
                value,
                unit,
                origin,
            })
        })
        .collect()
}

/// The parameter's single type element and its value.
fn value(
    file: XmlFile,
    parameter: Node,
    version: SspVersion,
) -> Result<(Value, Option<String>), SspError> {
    let node = parameter
        .children()
        .find(|c| c.is_element() && c.tag_name().namespace() == Some(SSV))
        .ok_or_else(|| file.schema(parameter, "no value element (Real, Integer, Boolean, ...)"))?;
    let element = node.tag_name().name();
    let ssp1_types = [
        "Real",
        "Integer",
        "Boolean",
        "String",
        "Enumeration",
        "Binary",
    ];
    if version == SspVersion::V1_0 && !ssp1_types.contains(&element) {
        return Err(file.schema(
            node,
            format!("type {element} is SSP 2.0 (or unknown); this file is version 1.0"),
        ));
    }
    let text = match node.attribute("value") {
        Some(text) => text,
        None if child(node, SSV, "Value").is_some() => {
            return Err(file.unsupported(node, "an array parameter value"))
        }
        None => return Err(file.schema(node, "missing required attribute \"value\"")),
    };
    let bad = |what: &str| file.schema(node, format!("value={text:?} is not {what}"));
    // SSP 2.0 numbers are lists (array values, row-major); only scalars are read.
    let scalar = || {
        let mut items = text.split_whitespace();
        match (items.next(), items.next()) {
            (Some(item), None) => Ok(item),
            (Some(_), Some(_)) => Err(file.unsupported(node, "an array parameter value")),
            (None, _) => Err(bad("a value")),
        }
    };
    let value = match element {
        "Real" | "Float64" | "Float32" => {
            Value::Real(xml::parse_double(scalar()?).ok_or_else(|| bad("a number"))?)
        }
        "Integer" | "Int8" | "UInt8" | "Int16" | "UInt16" | "Int32" | "UInt32" | "Int64"
        | "UInt64" => Value::Integer(
            scalar()?
                .parse()
                .map_err(|_| bad("a 64-bit signed integer"))?,
        ),
        "Boolean" => Value::Boolean(match text.trim() {
            "true" | "1" => true,
            "false" | "0" => false,
            _ => return Err(bad("a boolean")),
        }),
        "String" => Value::String(text.to_string()),
        "Enumeration" => Value::Enumeration(text.to_string()),
        "Binary" => Value::Binary(text.to_string()),
        other => return Err(file.schema(node, format!("<ssv:{other}> is not a parameter type"))),
    };
    Ok((value, node.attribute("unit").map(str::to_string)))
}
