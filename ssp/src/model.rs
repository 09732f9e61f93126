//! The neutral description of an SSP system: what the file says, resolved and checked, with no
//! FMU opened and no XML left in it.

use std::path::PathBuf;

/// The SSD format version, from the root's `version` attribute. SSP 2.0 keeps the SSP 1.0 XML
/// namespaces; only this attribute tells the two apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SspVersion {
    V1_0,
    V2_0,
}

/// A system read from an SSD: its top-level `ssd:System` with every component, connection and
/// parameter value flattened out of it.
#[derive(Debug, Clone, PartialEq)]
pub struct SspSystem {
    /// Where the SSD came from, as shown in messages (`system.ssp:SystemStructure.ssd`).
    pub ssd_file: String,
    pub version: SspVersion,
    /// The `name` of `ssd:SystemStructureDescription`.
    pub description_name: String,
    /// The `name` of its `ssd:System`.
    pub name: String,
    pub experiment: Experiment,
    /// The system's own connectors (its boundary), in file order.
    pub connectors: Vec<Connector>,
    /// In file order.
    pub components: Vec<Component>,
    /// Each oriented from the connector that provides the value to the one that receives it.
    pub connections: Vec<Connection>,
    /// Every parameter binding of the system and its components, flattened: one entry per
    /// (element, parameter), the binding that takes precedence in SSP's rules winning.
    pub parameters: Vec<ParameterValue>,
}

/// `ssd:DefaultExperiment` and the common step-size annotations.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Experiment {
    pub start_time_s: Option<f64>,
    pub stop_time_s: Option<f64>,
    /// The communication step the file asks for, if any annotation gives one.
    pub step_size: Option<StepSize>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StepSize {
    pub step_size_s: f64,
    pub annotation: StepSizeAnnotation,
}

/// Which tool's annotation gave the step size. SSP itself has no step-size attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepSizeAnnotation {
    /// libcosim: `ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type="com.opensimulationplatform"]/osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize`.
    OpenSimulationPlatform,
    /// OMSimulator: `ssd:System/ssd:Annotations/ssc:Annotation[@type="org.openmodelica"]//oms:FixedStepMaster/@stepSize`.
    OpenModelica,
}

/// One `ssd:Component` whose source is an FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    pub name: String,
    /// The MIME type (`type` attribute, default `application/x-fmu-sharedlibrary`).
    pub mime_type: String,
    /// The `source` URI as written, relative to the SSD.
    pub source: String,
    /// The FMU on disk: extracted into the caller's directory for a `.ssp`, beside the SSD for
    /// a bare `SystemStructure.ssd`.
    pub fmu_path: PathBuf,
    /// `implementation` (`any`, `CoSimulation`, `ModelExchange`, `ScheduledExecution`).
    pub implementation: String,
    pub connectors: Vec<Connector>,
    /// libcosim's per-component `osp:StepSizeHint/@value`, if given.
    pub step_size_hint_s: Option<f64>,
    pub line: u32,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    pub name: String,
    pub kind: ConnectorKind,
    /// The declared type; SSP makes it optional (the FMU's variable then says).
    pub value_type: Option<ValueType>,
    /// The declared unit (`unit` of a Real/Float type), if any.
    pub unit: Option<String>,
    pub line: u32,
}

/// The `kind` of an `ssd:Connector`. `structuralParameter`, `constant`, `local` and
/// `unspecified` are SSP 2.0 only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnectorKind {
    Input,
    Output,
    Parameter,
    CalculatedParameter,
    StructuralParameter,
    Constant,
    Local,
    Inout,
    Unspecified,
}

impl ConnectorKind {
    pub const ALL: [ConnectorKind; 9] = [
        Self::Input,
        Self::Output,
        Self::Parameter,
        Self::CalculatedParameter,
        Self::StructuralParameter,
        Self::Constant,
        Self::Local,
        Self::Inout,
        Self::Unspecified,
    ];

    /// The attribute value, as SSP spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Input => "input",
            Self::Output => "output",
            Self::Parameter => "parameter",
            Self::CalculatedParameter => "calculatedParameter",
            Self::StructuralParameter => "structuralParameter",
            Self::Constant => "constant",
            Self::Local => "local",
            Self::Inout => "inout",
            Self::Unspecified => "unspecified",
        }
    }
}

/// The type element of a connector (`ssc:` group GTypeChoice). SSP 1.0 has Real, Integer,
/// Boolean, String, Enumeration, Binary; SSP 2.0 adds the sized FMI 3.0 types and Clock.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ValueType {
    Real,
    Float64,
    Float32,
    Integer,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
    String,
    /// The `name` of the `ssc:Enumeration` definition it uses.
    Enumeration(String),
    Binary,
    Clock,
}

impl ValueType {
    /// The XML element name of this type.
    pub fn element_name(&self) -> &'static str {
        match self {
            Self::Real => "Real",
            Self::Float64 => "Float64",
            Self::Float32 => "Float32",
            Self::Integer => "Integer",
            Self::Int8 => "Int8",
            Self::UInt8 => "UInt8",
            Self::Int16 => "Int16",
            Self::UInt16 => "UInt16",
            Self::Int32 => "Int32",
            Self::UInt32 => "UInt32",
            Self::Int64 => "Int64",
            Self::UInt64 => "UInt64",
            Self::Boolean => "Boolean",
            Self::String => "String",
            Self::Enumeration(_) => "Enumeration",
            Self::Binary => "Binary",
            Self::Clock => "Clock",
        }
    }

    /// Types only SSP 2.0 has.
    pub(crate) fn is_ssp2_only(&self) -> bool {
        !matches!(
            self,
            Self::Real
                | Self::Integer
                | Self::Boolean
                | Self::String
                | Self::Enumeration(_)
                | Self::Binary
        )
    }
}

/// One connector of a connection: `element` is `None` for a connector of the system itself.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Endpoint {
    pub element: Option<String>,
    pub connector: String,
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.element {
            Some(element) => write!(f, "{element}.{}", self.connector),
            None => write!(f, "{} (system connector)", self.connector),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// The connector that provides the value (output, calculatedParameter, a system input...).
    pub from: Endpoint,
    /// The connector that receives it (input, parameter, a system output...).
    pub to: Endpoint,
    /// `ssc:LinearTransformation` on the connection: `to = factor * from + offset`.
    pub linear_transformation: Option<LinearTransformation>,
    pub line: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearTransformation {
    pub factor: f64,
    pub offset: f64,
}

/// One parameter value after binding, prefix and mapping: `element` is `None` for a connector
/// of the system itself, else a component's name; `name` is then that component's variable.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterValue {
    pub element: Option<String>,
    pub name: String,
    pub value: Value,
    pub unit: Option<String>,
    /// The `ssv:Parameter` the value came from (`file:line`).
    pub origin: String,
}

/// A parameter value (`ssv:` TParameter). The sized SSP 2.0 types fold into the three number
/// kinds; the value's declared type is the FMU variable's business.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
    /// The item name.
    Enumeration(String),
    /// Hex digits as written.
    Binary(String),
}
