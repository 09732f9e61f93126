//! Validation of a [`System`] and the plan it steps by: where every input reads from, and in
//! which order the participants step within a tick.

use crate::model::{Location, Master, PortKind, PortRef, PortType, System};
use std::collections::HashMap;
use std::fmt::Write as _;

/// A system that cannot run, naming the participant, port and declaration at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SystemError {
    #[error("{second}: participant `{name}` is declared twice (first at {first})")]
    DuplicateParticipant {
        name: String,
        first: Location,
        second: Location,
    },
    #[error("{location}: participant `{participant}` declares port `{port}` twice")]
    DuplicatePort {
        participant: String,
        port: String,
        location: Location,
    },
    #[error("{location}: port `{participant}.{port}` is an empty array")]
    EmptyArray {
        participant: String,
        port: String,
        location: Location,
    },
    #[error(
        "{location}: port `{participant}.{port}` holds {expected} value(s) but has {got} start value(s)"
    )]
    StartLength {
        participant: String,
        port: String,
        expected: usize,
        got: usize,
        location: Location,
    },
    #[error("{location}: connection names `{port}`, but there is no participant `{}` (participants: {known})", port.participant)]
    MissingParticipant {
        port: PortRef,
        known: String,
        location: Location,
    },
    #[error("{location}: connection names `{port}`, but `{}` has no such port ({}: {known})", port.participant, port.participant)]
    MissingPort {
        port: PortRef,
        known: String,
        location: Location,
    },
    #[error("{location}: a connection starts at an output; `{port}` is an {}", kind.as_str())]
    NotAnOutput {
        port: PortRef,
        kind: PortKind,
        location: Location,
    },
    #[error("{location}: a connection ends at an input; `{port}` is an {}", kind.as_str())]
    NotAnInput {
        port: PortRef,
        kind: PortKind,
        location: Location,
    },
    #[error("{location}: type mismatch: `{from}` is {from_type}, `{to}` is {to_type}")]
    TypeMismatch {
        from: PortRef,
        from_type: PortType,
        to: PortRef,
        to_type: PortType,
        location: Location,
    },
    #[error("{location}: array-length mismatch: `{from}` is {from_type}, `{to}` is {to_type}")]
    LengthMismatch {
        from: PortRef,
        from_type: PortType,
        to: PortRef,
        to_type: PortType,
        location: Location,
    },
    #[error(
        "{second_location}: input `{input}` has two sources: `{second}` here and `{first}` at {first_location}"
    )]
    TwoSources {
        input: PortRef,
        first: PortRef,
        first_location: Location,
        second: PortRef,
        second_location: Location,
    },
    #[error(
        "{location}: algebraic loop (every output on it has direct feedthrough, so no participant \
         can go first): {cycle}; break it with a participant whose output has no feedthrough, \
         or step with master = \"jacobi\""
    )]
    AlgebraicLoop { cycle: String, location: Location },
}

/// Where one input reads its value from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Source {
    /// Index of the source participant in [`System::participants`].
    pub participant: usize,
    /// Index of the output in that participant's `ports`.
    pub port: usize,
}

/// A validated system, ready to step.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub master: Master,
    /// Participant indices in the order they step within a tick (Gauss-Seidel: every
    /// participant after the sources of its inputs that have feedthrough; Jacobi: declaration
    /// order, which does not matter there).
    pub order: Vec<usize>,
    /// `sources[p][i]`: the source of port `i` of participant `p` (inputs only; `None` for an
    /// unconnected input, which keeps its start value, and for every other port).
    pub sources: Vec<Vec<Option<Source>>>,
}

impl System {
    /// Checks the system and derives its plan. The first error found is returned, in the
    /// order: participants and their ports, then connections, then the step order. (Boxed: an
    /// error names several ports and places, and is rare.)
    pub fn plan(&self) -> Result<Plan, Box<SystemError>> {
        let index = self.check_participants()?;
        let mut sources: Vec<Vec<Option<Source>>> = self
            .participants
            .iter()
            .map(|p| vec![None; p.ports.len()])
            .collect();
        // Where each input's source was declared, for the two-sources message.
        let mut declared_at: HashMap<(usize, usize), (PortRef, &Location)> = HashMap::new();
        for connection in &self.connections {
            let location = &connection.location;
            let from = self.resolve(&index, &connection.from, location)?;
            let from_port = &self.participants[from.participant].ports[from.port];
            if from_port.kind != PortKind::Output {
                return Err(Box::new(SystemError::NotAnOutput {
                    port: connection.from.clone(),
                    kind: from_port.kind,
                    location: location.clone(),
                }));
            }
            for to_ref in &connection.to {
                let to = self.resolve(&index, to_ref, location)?;
                let to_port = &self.participants[to.participant].ports[to.port];
                if to_port.kind != PortKind::Input {
                    return Err(Box::new(SystemError::NotAnInput {
                        port: to_ref.clone(),
                        kind: to_port.kind,
                        location: location.clone(),
                    }));
                }
                check_types(&connection.from, from_port.ty, to_ref, to_port.ty, location)?;
                if let Some((first, first_location)) = declared_at.get(&(to.participant, to.port)) {
                    return Err(Box::new(SystemError::TwoSources {
                        input: to_ref.clone(),
                        first: first.clone(),
                        first_location: (*first_location).clone(),
                        second: connection.from.clone(),
                        second_location: location.clone(),
                    }));
                }
                declared_at.insert(
                    (to.participant, to.port),
                    (connection.from.clone(), location),
                );
                sources[to.participant][to.port] = Some(from);
            }
        }
        let order = match self.master {
            Master::GaussSeidel => self.feedthrough_order(&sources)?,
            Master::Jacobi => (0..self.participants.len()).collect(),
        };
        Ok(Plan {
            master: self.master,
            order,
            sources,
        })
    }

    /// Unique participant names and port names, consistent start values; name → index.
    fn check_participants(&self) -> Result<HashMap<&str, usize>, Box<SystemError>> {
        let mut index: HashMap<&str, usize> = HashMap::new();
        for (i, participant) in self.participants.iter().enumerate() {
            if let Some(&first) = index.get(participant.name.as_str()) {
                return Err(Box::new(SystemError::DuplicateParticipant {
                    name: participant.name.clone(),
                    first: self.participants[first].location.clone(),
                    second: participant.location.clone(),
                }));
            }
            index.insert(&participant.name, i);
            for (j, port) in participant.ports.iter().enumerate() {
                let at = || participant.location.clone();
                if participant.ports[..j].iter().any(|p| p.name == port.name) {
                    return Err(Box::new(SystemError::DuplicatePort {
                        participant: participant.name.clone(),
                        port: port.name.clone(),
                        location: at(),
                    }));
                }
                if port.ty.is_empty() {
                    return Err(Box::new(SystemError::EmptyArray {
                        participant: participant.name.clone(),
                        port: port.name.clone(),
                        location: at(),
                    }));
                }
                if port.start.len() != port.ty.len() {
                    return Err(Box::new(SystemError::StartLength {
                        participant: participant.name.clone(),
                        port: port.name.clone(),
                        expected: port.ty.len(),
                        got: port.start.len(),
                        location: at(),
                    }));
                }
            }
        }
        Ok(index)
    }

    fn resolve(
        &self,
        index: &HashMap<&str, usize>,
        port: &PortRef,
        location: &Location,
    ) -> Result<Source, Box<SystemError>> {
        let Some(&participant) = index.get(port.participant.as_str()) else {
            return Err(Box::new(SystemError::MissingParticipant {
                port: port.clone(),
                known: self
                    .participants
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                location: location.clone(),
            }));
        };
        let ports = &self.participants[participant].ports;
        match ports.iter().position(|p| p.name == port.port) {
            Some(i) => Ok(Source {
                participant,
                port: i,
            }),
            None => Err(Box::new(SystemError::MissingPort {
                port: port.clone(),
                known: crate::port_list(ports),
                location: location.clone(),
            })),
        }
    }

    /// Gauss-Seidel order: participant B steps after A when an output of A with direct
    /// feedthrough feeds B (B needs the value A computes in this tick). Outputs without
    /// feedthrough are known at the start of the tick and impose no order. Among participants
    /// free to go, the one declared first goes first, so the order is stable.
    fn feedthrough_order(
        &self,
        sources: &[Vec<Option<Source>>],
    ) -> Result<Vec<usize>, Box<SystemError>> {
        let n = self.participants.len();
        // after[a]: (b, input port of b) that must wait for a.
        let mut waits_for = vec![0usize; n];
        let mut after: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (b, inputs) in sources.iter().enumerate() {
            for source in inputs.iter().flatten() {
                if self.participants[source.participant].ports[source.port].feedthrough {
                    after[source.participant].push(b);
                    waits_for[b] += 1;
                }
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut done = vec![false; n];
        while order.len() < n {
            let Some(next) = (0..n).find(|&p| !done[p] && waits_for[p] == 0) else {
                return Err(self.algebraic_loop(sources, &done));
            };
            done[next] = true;
            order.push(next);
            for &b in &after[next] {
                waits_for[b] -= 1;
            }
        }
        Ok(order)
    }

    /// The error for a feedthrough cycle among the participants not yet ordered: walks back
    /// from one of them along feedthrough sources until a participant repeats.
    fn algebraic_loop(&self, sources: &[Vec<Option<Source>>], done: &[bool]) -> Box<SystemError> {
        // For a stuck participant, one (input port, source) pair with feedthrough from another
        // stuck participant: one exists, or it would not be stuck.
        let feedthrough_source = |b: usize| {
            sources[b].iter().enumerate().find_map(|(port, source)| {
                let source = (*source)?;
                let output = &self.participants[source.participant].ports[source.port];
                (output.feedthrough && !done[source.participant]).then_some((port, source))
            })
        };
        let start = (0..done.len())
            .find(|&p| !done[p])
            .expect("a stuck participant");
        let mut path = vec![start];
        let mut links = Vec::new();
        let mut current = start;
        loop {
            let (port, source) = feedthrough_source(current).expect("stuck means waiting");
            links.push((source, current, port));
            current = source.participant;
            if let Some(at) = path.iter().position(|&p| p == current) {
                // The cycle is links[at..], walked backwards; print it forwards.
                let mut cycle = String::new();
                for (i, (source, to, port)) in links[at..].iter().rev().enumerate() {
                    let from = &self.participants[source.participant];
                    let to = &self.participants[*to];
                    if i > 0 {
                        cycle.push_str(", ");
                    }
                    let _ = write!(
                        cycle,
                        "{}.{} -> {}.{}",
                        from.name, from.ports[source.port].name, to.name, to.ports[*port].name
                    );
                }
                return Box::new(SystemError::AlgebraicLoop {
                    cycle,
                    location: self.participants[current].location.clone(),
                });
            }
            path.push(current);
        }
    }
}

fn check_types(
    from: &PortRef,
    from_type: PortType,
    to: &PortRef,
    to_type: PortType,
    location: &Location,
) -> Result<(), Box<SystemError>> {
    let mismatch = |length| {
        let (from, to, location) = (from.clone(), to.clone(), location.clone());
        Err(Box::new(match length {
            true => SystemError::LengthMismatch {
                from,
                from_type,
                to,
                to_type,
                location,
            },
            false => SystemError::TypeMismatch {
                from,
                from_type,
                to,
                to_type,
                location,
            },
        }))
    };
    match (from_type, to_type) {
        (PortType::Scalar, PortType::Scalar) => Ok(()),
        (PortType::Array(a), PortType::Array(b)) if a == b => Ok(()),
        (PortType::Array(_), PortType::Array(_)) => mismatch(true),
        _ => mismatch(false),
    }
}
