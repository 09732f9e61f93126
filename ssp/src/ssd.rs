//! `SystemStructure.ssd`: the system, its components and connectors, its connections.

use std::collections::HashMap;
use std::path::Path;

use roxmltree::Node;

use crate::package::Package;
use crate::ssv::{self, BindingScope};
use crate::xml::{self, annotations, child, children, descendant, XmlFile, SSC, SSD};
use crate::{
    Component, Connection, Connector, ConnectorKind, Endpoint, Experiment, LinearTransformation,
    SspError, SspSystem, SspVersion, StepSize, StepSizeAnnotation, ValueType,
};

/// The only component type that can run here: an FMU.
const FMU_MIME_TYPE: &str = "application/x-fmu-sharedlibrary";

pub(crate) fn read_ssd(
    package: &mut Package,
    text: &str,
    shown: &str,
    extract_dir: &Path,
) -> Result<SspSystem, SspError> {
    let file = XmlFile {
        shown,
        format: "SSD",
    };
    let document = roxmltree::Document::parse(text).map_err(|source| SspError::Xml {
        file: shown.to_string(),
        source,
    })?;
    let (root, version) = file.root(&document, SSD, "SystemStructureDescription")?;
    let description_name = file.required(root, "name")?.to_string();
    let system =
        child(root, SSD, "System").ok_or_else(|| file.schema(root, "no <ssd:System> element"))?;
    let reader = Reader { file, version };

    let mut experiment = match child(root, SSD, "DefaultExperiment") {
        Some(node) => reader.default_experiment(node)?,
        None => Experiment::default(),
    };
    if experiment.step_size.is_none() {
        experiment.step_size = reader.openmodelica_step_size(system)?;
    }

    let name = file.required(system, "name")?.to_string();
    let connectors = reader.connectors(system, &format!("system {name:?}"))?;
    let mut components: Vec<Component> = Vec::new();
    if let Some(elements) = child(system, SSD, "Elements") {
        for element in elements.children().filter(Node::is_element) {
            let tag = element.tag_name();
            match (tag.namespace(), tag.name()) {
                (Some(SSD), "Component") => {
                    let component = reader.component(element, package, extract_dir)?;
                    if let Some(first) = components.iter().find(|c| c.name == component.name) {
                        return Err(SspError::DuplicateElement {
                            at: file.at(element),
                            name: component.name,
                            first_line: first.line,
                        });
                    }
                    components.push(component);
                }
                (Some(SSD), "System") => {
                    return Err(file.unsupported(element, "a nested <ssd:System>"))
                }
                (Some(SSD), "SignalDictionaryReference") => {
                    return Err(file.unsupported(element, "a signal dictionary reference"))
                }
                (_, other) => {
                    return Err(file.schema(element, format!("<{other}> is not an element")))
                }
            }
        }
    }
    let mut sys = SspSystem {
        ssd_file: shown.to_string(),
        version,
        description_name,
        name,
        experiment,
        connectors,
        components,
        connections: Vec::new(),
        parameters: Vec::new(),
    };
    if let Some(connections) = child(system, SSD, "Connections") {
        sys.connections = reader.connections(connections, &sys)?;
    }

    // Component bindings first, the system's last: SSP gives the higher level precedence.
    let mut bindings = Vec::new();
    if let Some(elements) = child(system, SSD, "Elements") {
        for (element, component) in children(elements, SSD, "Component").zip(&sys.components) {
            let scope = BindingScope::Component(&component.name);
            bindings.extend(ssv::bindings(file, element, scope, package)?);
        }
    }
    bindings.extend(ssv::bindings(
        file,
        system,
        BindingScope::System(&sys),
        package,
    )?);
    sys.parameters = ssv::flatten(bindings);
    Ok(sys)
}

struct Reader<'a> {
    file: XmlFile<'a>,
    version: SspVersion,
}

impl Reader<'_> {
    fn default_experiment(&self, node: Node) -> Result<Experiment, SspError> {
        let mut step_size = None;
        for annotation in annotations(node, "com.opensimulationplatform") {
            if let Some(algorithm) = descendant(annotation, "FixedStepAlgorithm") {
                let value = self.file.required(algorithm, "baseStepSize")?;
                step_size = Some(StepSize {
                    step_size_s: self.positive(algorithm, "baseStepSize", value)?,
                    annotation: StepSizeAnnotation::OpenSimulationPlatform,
                });
            }
        }
        Ok(Experiment {
            start_time_s: self.file.double(node, "startTime")?,
            stop_time_s: self.file.double(node, "stopTime")?,
            step_size,
        })
    }

    fn openmodelica_step_size(&self, system: Node) -> Result<Option<StepSize>, SspError> {
        for annotation in annotations(system, "org.openmodelica") {
            if let Some(master) = descendant(annotation, "FixedStepMaster") {
                let value = self.file.required(master, "stepSize")?;
                return Ok(Some(StepSize {
                    step_size_s: self.positive(master, "stepSize", value)?,
                    annotation: StepSizeAnnotation::OpenModelica,
                }));
            }
        }
        Ok(None)
    }

    fn positive(&self, node: Node, name: &str, text: &str) -> Result<f64, SspError> {
        xml::parse_double(text)
            .filter(|v| v.is_finite() && *v > 0.0)
            .ok_or_else(|| {
                self.file
                    .schema(node, format!("{name}={text:?} is not a positive step size"))
            })
    }

    fn component(
        &self,
        node: Node,
        package: &mut Package,
        extract_dir: &Path,
    ) -> Result<Component, SspError> {
        let file = self.file;
        let name = file.required(node, "name")?.to_string();
        let mime_type = node.attribute("type").unwrap_or(FMU_MIME_TYPE).to_string();
        let implementation = node
            .attribute("implementation")
            .unwrap_or("any")
            .to_string();
        let implementations: &[&str] = match self.version {
            SspVersion::V1_0 => &["any", "ModelExchange", "CoSimulation"],
            SspVersion::V2_0 => &["any", "ModelExchange", "CoSimulation", "ScheduledExecution"],
        };
        if !implementations.contains(&implementation.as_str()) {
            return Err(file.schema(
                node,
                format!("implementation={implementation:?} is not one of {implementations:?}"),
            ));
        }
        // SSP 1.0 requires a source; SSP 2.0 allows a component without one (a design stub).
        let source = match (node.attribute("source"), self.version) {
            (Some(source), _) => source.to_string(),
            (None, SspVersion::V1_0) => {
                return Err(file.schema(node, "missing required attribute \"source\""))
            }
            (None, SspVersion::V2_0) => {
                return Err(SspError::NoSource {
                    at: file.at(node),
                    component: name,
                })
            }
        };
        if mime_type != FMU_MIME_TYPE {
            return Err(file.unsupported(
                node,
                format!("component {name:?} of type {mime_type:?} (only FMUs, {FMU_MIME_TYPE:?})"),
            ));
        }
        let resource = package
            .resolve(&source)
            .map_err(|reason| file.unsupported(node, reason))?;
        let fmu_path =
            package
                .fmu(&resource, extract_dir)?
                .ok_or_else(|| SspError::FmuMissing {
                    at: file.at(node),
                    component: name.clone(),
                    source_uri: source.clone(),
                    looked_for: package.shown(&resource),
                })?;
        let mut step_size_hint_s = None;
        for annotation in annotations(node, "com.opensimulationplatform") {
            if let Some(hint) = descendant(annotation, "StepSizeHint") {
                let value = file.required(hint, "value")?;
                step_size_hint_s = Some(self.positive(hint, "value", value)?);
            }
        }
        Ok(Component {
            connectors: self.connectors(node, &format!("component {name:?}"))?,
            name,
            mime_type,
            source,
            fmu_path,
            implementation,
            step_size_hint_s,
            line: xml::line(node),
        })
    }

    fn connectors(&self, owner_node: Node, owner: &str) -> Result<Vec<Connector>, SspError> {
        let mut connectors: Vec<Connector> = Vec::new();
        let Some(list) = child(owner_node, SSD, "Connectors") else {
            return Ok(connectors);
        };
        for node in children(list, SSD, "Connector") {
            let connector = self.connector(node)?;
            if let Some(first) = connectors.iter().find(|c| c.name == connector.name) {
                return Err(SspError::DuplicateConnector {
                    at: self.file.at(node),
                    owner: owner.to_string(),
                    name: connector.name,
                    first_line: first.line,
                });
            }
            connectors.push(connector);
        }
        Ok(connectors)
    }

    fn connector(&self, node: Node) -> Result<Connector, SspError> {
        let file = self.file;
        let name = file.required(node, "name")?.to_string();
        let kind_text = file.required(node, "kind")?;
        let kind = parse_kind(kind_text).ok_or_else(|| {
            file.schema(node, format!("kind={kind_text:?} is not a connector kind"))
        })?;
        let ssp2_kind = matches!(
            kind,
            ConnectorKind::StructuralParameter
                | ConnectorKind::Constant
                | ConnectorKind::Local
                | ConnectorKind::Unspecified
        );
        if ssp2_kind && self.version == SspVersion::V1_0 {
            return Err(file.schema(
                node,
                format!("kind={kind_text:?} is SSP 2.0; this file is version 1.0"),
            ));
        }
        if let Some(dimension) = child(node, SSC, "Dimension") {
            return Err(file.unsupported(dimension, format!("an array connector ({name:?})")));
        }
        // Dimensions aside, the only ssc: child a connector may have is its type.
        let type_node = node
            .children()
            .find(|c| c.is_element() && c.tag_name().namespace() == Some(SSC));
        let (value_type, unit) = match type_node {
            Some(type_node) => {
                let value_type = self.value_type(type_node)?;
                (
                    Some(value_type),
                    type_node.attribute("unit").map(str::to_string),
                )
            }
            None => (None, None),
        };
        Ok(Connector {
            name,
            kind,
            value_type,
            unit,
            line: xml::line(node),
        })
    }

    fn value_type(&self, node: Node) -> Result<ValueType, SspError> {
        let element = node.tag_name().name();
        let value_type = match element {
            "Real" => ValueType::Real,
            "Float64" => ValueType::Float64,
            "Float32" => ValueType::Float32,
            "Integer" => ValueType::Integer,
            "Int8" => ValueType::Int8,
            "UInt8" => ValueType::UInt8,
            "Int16" => ValueType::Int16,
            "UInt16" => ValueType::UInt16,
            "Int32" => ValueType::Int32,
            "UInt32" => ValueType::UInt32,
            "Int64" => ValueType::Int64,
            "UInt64" => ValueType::UInt64,
            "Boolean" => ValueType::Boolean,
            "String" => ValueType::String,
            "Enumeration" => ValueType::Enumeration(self.file.required(node, "name")?.to_string()),
            "Binary" => ValueType::Binary,
            "Clock" => ValueType::Clock,
            other => {
                return Err(self
                    .file
                    .schema(node, format!("<ssc:{other}> is not a connector type")))
            }
        };
        if value_type.is_ssp2_only() && self.version == SspVersion::V1_0 {
            return Err(self.file.schema(
                node,
                format!("type {element} is SSP 2.0; this file is version 1.0"),
            ));
        }
        Ok(value_type)
    }

    fn connections(&self, list: Node, system: &SspSystem) -> Result<Vec<Connection>, SspError> {
        let file = self.file;
        let mut connections = Vec::new();
        // Each receiving connector and the connection that feeds it.
        let mut sources: HashMap<Endpoint, (Endpoint, u32)> = HashMap::new();
        for node in children(list, SSD, "Connection") {
            if node.has_attribute("startIndices") || node.has_attribute("endIndices") {
                return Err(file.unsupported(
                    node,
                    "a connection of array elements (startIndices, endIndices)",
                ));
            }
            let start = self.endpoint(node, "start", system)?;
            let end = self.endpoint(node, "end", system)?;
            let (from, to) = orient(start, end).map_err(|reason| SspError::Direction {
                at: file.at(node),
                reason,
            })?;
            let line = xml::line(node);
            if let Some((first, first_line)) = sources.get(&to.endpoint) {
                return Err(SspError::InputWithTwoSources {
                    at: file.at(node),
                    input: to.endpoint.to_string(),
                    first: first.to_string(),
                    second: from.endpoint.to_string(),
                    first_line: *first_line,
                });
            }
            sources.insert(to.endpoint.clone(), (from.endpoint.clone(), line));
            connections.push(Connection {
                from: from.endpoint,
                to: to.endpoint,
                linear_transformation: self.transformation(node)?,
                line,
            });
        }
        Ok(connections)
    }

    /// The `start…` or `end…` connector of a connection, looked up in the system.
    fn endpoint(&self, node: Node, side: &str, system: &SspSystem) -> Result<Side, SspError> {
        let file = self.file;
        let connector = file
            .required(node, &format!("{side}Connector"))?
            .to_string();
        // OMSimulator writes an empty element name for a system connector.
        let element = node
            .attribute(format!("{side}Element").as_str())
            .filter(|e| !e.is_empty());
        let (owner, connectors, is_system) = match element {
            None => (
                format!("system {:?}", system.name),
                &system.connectors,
                true,
            ),
            Some(element) => {
                let component =
                    system
                        .component(element)
                        .ok_or_else(|| SspError::UnknownElement {
                            at: file.at(node),
                            element: element.to_string(),
                            system: system.name.clone(),
                        })?;
                (
                    format!("component {element:?}"),
                    &component.connectors,
                    false,
                )
            }
        };
        let kind = connectors
            .iter()
            .find(|c| c.name == connector)
            .map(|c| c.kind)
            .ok_or_else(|| SspError::UnknownConnector {
                at: file.at(node),
                owner,
                connector: connector.clone(),
                known: if connectors.is_empty() {
                    "none declared".to_string()
                } else {
                    connectors
                        .iter()
                        .map(|c| c.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            })?;
        Ok(Side {
            endpoint: Endpoint {
                element: element.map(str::to_string),
                connector,
            },
            kind,
            role: role(is_system, kind),
        })
    }

    fn transformation(&self, node: Node) -> Result<Option<LinearTransformation>, SspError> {
        let Some(transformation) = node
            .children()
            .find(|c| c.is_element() && c.tag_name().namespace() == Some(SSC))
        else {
            return Ok(None);
        };
        match transformation.tag_name().name() {
            "LinearTransformation" => Ok(Some(LinearTransformation {
                factor: self.file.double(transformation, "factor")?.unwrap_or(1.0),
                offset: self.file.double(transformation, "offset")?.unwrap_or(0.0),
            })),
            other => Err(self
                .file
                .unsupported(transformation, format!("a connection with <ssc:{other}>"))),
        }
    }
}

fn parse_kind(text: &str) -> Option<ConnectorKind> {
    ConnectorKind::ALL
        .into_iter()
        .find(|kind| kind.as_str() == text)
}

/// Which way a value flows through a connector, seen from inside the system.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Provides,
    Receives,
    Either,
}

/// A component's outputs provide and its inputs receive; the system's own connectors are seen
/// from inside, so a system input provides and a system output receives.
fn role(is_system: bool, kind: ConnectorKind) -> Role {
    use ConnectorKind::*;
    match (is_system, kind) {
        (_, Inout | Unspecified) => Role::Either,
        (false, Output | CalculatedParameter | Local | Constant) => Role::Provides,
        (false, Input | Parameter | StructuralParameter) => Role::Receives,
        (true, Input | Parameter | StructuralParameter | Constant) => Role::Provides,
        (true, Output | CalculatedParameter | Local) => Role::Receives,
    }
}

struct Side {
    endpoint: Endpoint,
    kind: ConnectorKind,
    role: Role,
}

/// (from, to): SSP's start and end do not say which way data flows; the connector kinds do.
fn orient(start: Side, end: Side) -> Result<(Side, Side), String> {
    use Role::*;
    match (start.role, end.role) {
        (Receives, Provides | Either) | (Either, Provides) => Ok((end, start)),
        (Provides, Provides) | (Receives, Receives) => {
            let verb = if start.role == Provides {
                "provide"
            } else {
                "receive"
            };
            Err(format!(
                "connects {} ({}) and {} ({}): both {verb} a value",
                start.endpoint,
                start.kind.as_str(),
                end.endpoint,
                end.kind.as_str()
            ))
        }
        _ => Ok((start, end)),
    }
}
