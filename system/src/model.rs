//! What a system is made of: participants with named, typed ports, and the connections between
//! them. Plain data; [`crate::plan`] checks it and derives how it steps.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The value a port carries: one f64, or a fixed number of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PortType {
    Scalar,
    /// An f64 array of this many elements (≥ 1).
    Array(usize),
}

impl PortType {
    /// How many f64 values the port holds.
    pub fn len(self) -> usize {
        match self {
            PortType::Scalar => 1,
            PortType::Array(len) => len,
        }
    }

    /// Whether the port holds no values (an array of length 0, which validation refuses).
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }
}

impl fmt::Display for PortType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PortType::Scalar => f.write_str("f64"),
            PortType::Array(len) => write!(f, "[f64; {len}]"),
        }
    }
}

/// Where a port's values go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PortKind {
    Input,
    Output,
    Parameter,
}

impl PortKind {
    pub fn as_str(self) -> &'static str {
        match self {
            PortKind::Input => "input",
            PortKind::Output => "output",
            PortKind::Parameter => "parameter",
        }
    }
}

/// One named port of a participant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Port {
    pub name: String,
    pub kind: PortKind,
    pub ty: PortType,
    /// Unit symbol where known (`"Pa"`, `"m2"`, `"1"` for a nondimensional value).
    pub unit: Option<String>,
    /// The value before anything is received (an unconnected input keeps it for the whole
    /// run); `ty.len()` values.
    pub start: Vec<f64>,
    /// Outputs only: whether this output depends on the same tick's inputs (direct
    /// feedthrough). Such an output is known only once its participant has read its inputs;
    /// an output without feedthrough is a function of the state at the start of the tick.
    pub feedthrough: bool,
}

impl Port {
    /// A scalar port starting at `start`.
    pub fn scalar(name: &str, kind: PortKind, unit: Option<&str>, start: f64) -> Port {
        Port {
            name: name.to_string(),
            kind,
            ty: PortType::Scalar,
            unit: unit.map(str::to_string),
            start: vec![start],
            feedthrough: false,
        }
    }

    pub fn input(name: &str, unit: Option<&str>, start: f64) -> Port {
        Port::scalar(name, PortKind::Input, unit, start)
    }

    /// An output that is a function of the state at the start of the tick.
    pub fn state_output(name: &str, unit: Option<&str>) -> Port {
        Port::scalar(name, PortKind::Output, unit, 0.0)
    }

    /// An output computed from the same tick's inputs.
    pub fn feedthrough_output(name: &str, unit: Option<&str>) -> Port {
        Port {
            feedthrough: true,
            ..Port::scalar(name, PortKind::Output, unit, 0.0)
        }
    }

    pub fn parameter(name: &str, unit: Option<&str>, value: f64) -> Port {
        Port::scalar(name, PortKind::Parameter, unit, value)
    }

    /// The same port as an array of `len` values, each starting at its scalar start value.
    pub fn array(self, len: usize) -> Port {
        let start = self.start.first().copied().unwrap_or(0.0);
        Port {
            ty: PortType::Array(len),
            start: vec![start; len],
            ..self
        }
    }
}

/// Where a participant or connection was declared, as errors name it.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Location {
    /// The file (or other origin) it came from.
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
}

impl Location {
    pub fn new(file: &str, line: Option<usize>) -> Location {
        Location {
            file: file.to_string(),
            line,
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}", self.file),
            None => f.write_str(&self.file),
        }
    }
}

/// A member of the system: a name, what it is, and its ports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Participant {
    pub name: String,
    /// What runs it (`"imp-plant"`, `"sensor"`, ...): shown, not interpreted here.
    pub kind: String,
    pub ports: Vec<Port>,
    pub location: Location,
}

impl Participant {
    pub fn port(&self, name: &str) -> Option<&Port> {
        self.ports.iter().find(|p| p.name == name)
    }

    /// Ports of one kind, in declaration order.
    pub fn ports_of(&self, kind: PortKind) -> impl Iterator<Item = &Port> {
        self.ports.iter().filter(move |p| p.kind == kind)
    }
}

/// `participant.port`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct PortRef {
    pub participant: String,
    pub port: String,
}

impl PortRef {
    pub fn new(participant: &str, port: &str) -> PortRef {
        PortRef {
            participant: participant.to_string(),
            port: port.to_string(),
        }
    }

    /// Parses `participant.port` (the port name may itself contain dots).
    pub fn parse(text: &str) -> Option<PortRef> {
        let (participant, port) = text.split_once('.')?;
        (!participant.is_empty() && !port.is_empty()).then(|| PortRef::new(participant, port))
    }
}

impl fmt::Display for PortRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.participant, self.port)
    }
}

/// One output feeding one or more inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connection {
    pub from: PortRef,
    pub to: Vec<PortRef>,
    pub location: Location,
}

/// How the participants of a tick see each other's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Master {
    /// In an order derived from direct feedthrough: an input reads the output of the same
    /// tick.
    #[default]
    GaussSeidel,
    /// Every input reads the outputs as they stood at the end of the previous tick.
    Jacobi,
}

impl Master {
    pub fn as_str(self) -> &'static str {
        match self {
            Master::GaussSeidel => "gauss-seidel",
            Master::Jacobi => "jacobi",
        }
    }
}

impl fmt::Display for Master {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A set of participants, their connections, and the master algorithm that steps them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct System {
    pub participants: Vec<Participant>,
    pub connections: Vec<Connection>,
    pub master: Master,
}

impl System {
    pub fn participant(&self, name: &str) -> Option<&Participant> {
        self.participants.iter().find(|p| p.name == name)
    }

    /// Every participant's name, comma-separated: for messages that name the ones there are.
    pub fn participant_names(&self) -> String {
        let names: Vec<&str> = self.participants.iter().map(|p| p.name.as_str()).collect();
        names.join(", ")
    }
}

impl System {
    /// The name of every output value, `participant.port` (`participant.port[i]` for an
    /// array element), in the order of [`crate::executor::Executor::outputs`].
    pub fn signal_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        for participant in &self.participants {
            for port in participant.ports_of(PortKind::Output) {
                match port.ty {
                    PortType::Scalar => names.push(format!("{}.{}", participant.name, port.name)),
                    PortType::Array(len) => names.extend(
                        (0..len).map(|i| format!("{}.{}[{i}]", participant.name, port.name)),
                    ),
                }
            }
        }
        names
    }
}
