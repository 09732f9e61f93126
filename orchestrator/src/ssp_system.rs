//! An SSP file (`.ssp` archive or bare `SystemStructure.ssd`, read by `imp-ssp`) as a system of
//! FMU participants ([`crate::fmu_model`]) that the executor runs (docs/ssp.md, "Running an SSP
//! system").
//!
//! * each component is an FMU participant of the same name; each of its SSD connectors must
//!   be a port of that FMU of the same kind;
//! * each connection becomes an `imp-system` connection from the providing output to the
//!   receiving input (connections from one output are merged into one with several inputs);
//! * each parameter binding becomes the start value of that FMU variable, set before
//!   initialisation; a binding naming no variable is refused;
//! * the bus step is the step-size annotation (libcosim's or OMSimulator's), the stop time
//!   DefaultExperiment's `stopTime` unless [`SspOptions::stop_time_s`] overrides it;
//! * the master is Jacobi, as in libcosim and FMPy's SSP runner; a caller may change
//!   `system.master`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use imp_ssp::{ConnectorKind, SspError, SspSystem, Value};
use imp_system::{Connection, Location, Master, Model, PortKind, PortRef, System};

use crate::fmu_model::{FmuModelError, FmuParticipant};

/// Why an SSP file cannot run. Each message names the file and, where there is one, the line
/// and element.
#[derive(Debug, thiserror::Error)]
pub enum SspSystemError {
    #[error(transparent)]
    Ssp(#[from] SspError),
    #[error(transparent)]
    Fmu(#[from] FmuModelError),
    #[error("{file}: {reason}")]
    Unsupported { file: String, reason: String },
    #[error("{file}:{line}: <{element}>: {reason}")]
    Element {
        file: String,
        line: u32,
        element: &'static str,
        reason: String,
    },
    #[error("{origin}: parameter `{component}.{name}`: {reason}")]
    Parameter {
        origin: String,
        component: String,
        name: String,
        reason: String,
    },
    #[error("{file}: there is no component `{name}` (components: {known})")]
    NoComponent {
        file: String,
        name: String,
        known: String,
    },
    #[error("{file}: cannot create a folder to extract the FMUs into: {source}")]
    ExtractFolder {
        file: String,
        source: std::io::Error,
    },
}

/// What a run may set that the SSP file does not say.
#[derive(Debug, Clone, Default)]
pub struct SspOptions {
    /// Overrides DefaultExperiment's `stopTime` [s].
    pub stop_time_s: Option<f64>,
    /// Libraries loaded with RTLD_GLOBAL before the FMUs (e.g. libpython for pythonfmu FMUs).
    pub preload: Vec<PathBuf>,
}

/// An SSP file read and every FMU opened and checked against it, not yet instantiated: its
/// system can be printed, and its master changed, before [`CheckedSsp::instantiate`] starts
/// the FMUs. `participants[i]` is `system.participants[i]`.
pub struct CheckedSsp {
    /// The SSD's `name` (of `ssd:SystemStructureDescription`).
    pub name: String,
    pub system: System,
    /// The bus step [s].
    pub step_size_s: f64,
    /// [s]
    pub stop_time_s: f64,
    participants: Vec<FmuParticipant>,
}

/// An SSP file ready to run: `models[i]` steps `system.participants[i]`.
pub struct SspRun {
    pub system: System,
    pub models: Vec<Box<dyn Model>>,
    /// The bus step [s].
    pub step_size_s: f64,
    /// [s]
    pub stop_time_s: f64,
}

impl std::fmt::Debug for SspRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SspRun")
            .field("system", &self.system)
            .field("step_size_s", &self.step_size_s)
            .field("stop_time_s", &self.stop_time_s)
            .finish_non_exhaustive()
    }
}

/// How many ticks a run of steps `step_size_s` to `stop_time_s` takes: the stop time in whole
/// steps.
fn ticks(stop_time_s: f64, step_size_s: f64) -> u64 {
    (stop_time_s / step_size_s).round() as u64
}

impl SspRun {
    /// How many ticks the run takes: the stop time in whole steps.
    pub fn ticks(&self) -> u64 {
        ticks(self.stop_time_s, self.step_size_s)
    }
}

/// Whether `path` names an SSP system rather than a scenario: a folder (holding a
/// `SystemStructure.ssd`), a file named `*.ssp` or `*.ssd`, or a zip archive. Only a regular
/// file is sniffed for the zip signature: reading a pipe (`/dev/stdin`) would take its first
/// bytes from the scenario text.
pub fn is_ssp_path(path: &Path) -> bool {
    let named = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp") || e.eq_ignore_ascii_case("ssd"));
    let zipped = || {
        if !path.metadata().is_ok_and(|m| m.is_file()) {
            return false;
        }
        let mut signature = [0u8; 4];
        std::fs::File::open(path)
            .and_then(|mut file| std::io::Read::read_exact(&mut file, &mut signature))
            .is_ok_and(|()| signature == *b"PK\x03\x04")
    };
    path.is_dir() || named || zipped()
}

/// Reads the SSP file at `path` and opens and checks every FMU against it, with the bound
/// parameter values as start values (see the module documentation); nothing is instantiated.
pub fn check_ssp(path: &Path, options: &SspOptions) -> Result<CheckedSsp, SspSystemError> {
    check(path, options, None)
}

/// As [`check_ssp`] for the process of component `name` alone: only its FMU is opened, and
/// the system holds it alone, without connections (the master has checked the whole file).
pub fn check_ssp_component(
    path: &Path,
    options: &SspOptions,
    name: &str,
) -> Result<CheckedSsp, SspSystemError> {
    check(path, options, Some(name))
}

fn check(
    path: &Path,
    options: &SspOptions,
    only: Option<&str>,
) -> Result<CheckedSsp, SspSystemError> {
    let shown = path.display().to_string();
    let extract = tempfile::Builder::new()
        .prefix("imp-ssp-")
        .tempdir()
        .map_err(|source| SspSystemError::ExtractFolder {
            file: shown.clone(),
            source,
        })?;
    let ssp = imp_ssp::read(path, extract.path())?;
    let (step_size_s, stop_time_s) = timing(&ssp, options)?;
    if let Some(name) = only.filter(|name| ssp.components.iter().all(|c| c.name != *name)) {
        let known: Vec<&str> = ssp.components.iter().map(|c| c.name.as_str()).collect();
        return Err(SspSystemError::NoComponent {
            file: shown,
            name: name.to_string(),
            known: known.join(", "),
        });
    }
    let mut participants = Vec::with_capacity(ssp.components.len());
    let chosen = ssp
        .components
        .iter()
        .filter(|c| only.is_none_or(|name| c.name == name));
    for component in chosen {
        let location = Location::new(&ssp.ssd_file, Some(component.line as usize));
        let mut fmu = FmuParticipant::open(&component.name, &component.fmu_path, location)?;
        check_connectors(&ssp, component, &fmu)?;
        ssp.check_parameter_names(&component.name, fmu.variable_names())?;
        for binding in ssp.parameters_of(&component.name) {
            let refuse = |reason: String| SspSystemError::Parameter {
                origin: binding.origin.clone(),
                component: component.name.clone(),
                name: binding.name.clone(),
                reason,
            };
            let value = match &binding.value {
                Value::Real(x) => *x,
                Value::Integer(i) => *i as f64,
                other => return Err(refuse(format!("{other:?} values cannot be set"))),
            };
            fmu.set_start(&binding.name, value).map_err(refuse)?;
        }
        participants.push(fmu);
    }
    let connections = match only {
        None => connections(&ssp)?,
        Some(_) => Vec::new(),
    };
    let system = System {
        participants: participants
            .iter()
            .map(|p| p.participant().clone())
            .collect(),
        connections,
        master: Master::Jacobi,
    };
    Ok(CheckedSsp {
        name: ssp.description_name,
        system,
        step_size_s,
        stop_time_s,
        participants,
    })
}

impl CheckedSsp {
    /// How many ticks the run takes: the stop time in whole steps.
    pub fn ticks(&self) -> u64 {
        ticks(self.stop_time_s, self.step_size_s)
    }

    /// Instantiates and initialises every FMU with its start values, for a run with
    /// `system.master`. `preload`: libraries loaded first with RTLD_GLOBAL (e.g. libpython for
    /// pythonfmu FMUs).
    pub fn instantiate(self, preload: &[PathBuf]) -> Result<SspRun, FmuModelError> {
        let CheckedSsp {
            system,
            step_size_s,
            stop_time_s,
            participants,
            ..
        } = self;
        let models = participants
            .into_iter()
            .map(|p| {
                let model = p.instantiate(step_size_s, stop_time_s, preload)?;
                Ok(Box::new(model) as Box<dyn Model>)
            })
            .collect::<Result<Vec<_>, FmuModelError>>()?;
        Ok(SspRun {
            system,
            models,
            step_size_s,
            stop_time_s,
        })
    }

    /// Instantiates and initialises the FMU of component `name` alone (one participant's
    /// process of a run on the bus; its ports are `system.participant(name)`'s); `None` when
    /// the system has no such component.
    pub fn instantiate_one(
        self,
        name: &str,
        preload: &[PathBuf],
    ) -> Option<Result<Box<dyn Model>, FmuModelError>> {
        let (step_size_s, stop_time_s) = (self.step_size_s, self.stop_time_s);
        let fmu = self
            .participants
            .into_iter()
            .find(|p| p.participant().name == name)?;
        Some(
            fmu.instantiate(step_size_s, stop_time_s, preload)
                .map(|model| Box::new(model) as Box<dyn Model>),
        )
    }
}

/// Reads the SSP file at `path`, opens and checks every FMU against it, and instantiates and
/// initialises them with the bound parameter values (see the module documentation).
pub fn system_from_ssp(path: &Path, options: &SspOptions) -> Result<SspRun, SspSystemError> {
    Ok(check_ssp(path, options)?.instantiate(&options.preload)?)
}

/// (bus step, stop time) [s].
fn timing(ssp: &SspSystem, options: &SspOptions) -> Result<(f64, f64), SspSystemError> {
    let unsupported = |reason: String| SspSystemError::Unsupported {
        file: ssp.ssd_file.clone(),
        reason,
    };
    let experiment = &ssp.experiment;
    if let Some(start) = experiment.start_time_s.filter(|&t| t != 0.0) {
        return Err(unsupported(format!(
            "DefaultExperiment startTime is {start} s; runs here start at 0"
        )));
    }
    let Some(step) = &experiment.step_size else {
        return Err(unsupported(
            "no step size: give DefaultExperiment an annotation of type \
             com.opensimulationplatform with osp:FixedStepAlgorithm baseStepSize, or the \
             system an org.openmodelica annotation with oms:FixedStepMaster stepSize"
                .into(),
        ));
    };
    let Some(stop_time_s) = options.stop_time_s.or(experiment.stop_time_s) else {
        return Err(unsupported(
            "no stop time: DefaultExperiment has no stopTime and none was given".into(),
        ));
    };
    Ok((step.step_size_s, stop_time_s))
}

/// The kind of port an SSD connector of that kind must be.
fn port_kind(kind: ConnectorKind) -> Option<PortKind> {
    match kind {
        ConnectorKind::Input => Some(PortKind::Input),
        ConnectorKind::Output => Some(PortKind::Output),
        ConnectorKind::Parameter | ConnectorKind::CalculatedParameter => Some(PortKind::Parameter),
        _ => None,
    }
}

/// Every connector of `component` is a port of its FMU, of the same kind and a number type.
fn check_connectors(
    ssp: &SspSystem,
    component: &imp_ssp::Component,
    fmu: &FmuParticipant,
) -> Result<(), SspSystemError> {
    let participant = fmu.participant();
    for connector in &component.connectors {
        let refuse = |reason: String| SspSystemError::Element {
            file: ssp.ssd_file.clone(),
            line: connector.line,
            element: "Connector",
            reason: format!(
                "component {:?}, connector {:?}: {reason}",
                component.name, connector.name
            ),
        };
        let Some(port) = participant.port(&connector.name) else {
            let known: Vec<&str> = participant.ports.iter().map(|p| p.name.as_str()).collect();
            return Err(refuse(format!(
                "the FMU has no such port (its ports: {})",
                known.join(", ")
            )));
        };
        if port_kind(connector.kind) != Some(port.kind) {
            return Err(refuse(format!(
                "declared {}, but the FMU's variable is an {}",
                connector.kind.as_str(),
                port.kind.as_str()
            )));
        }
        if let Some(ty) = &connector.value_type {
            let name = ty.element_name();
            let number = matches!(name, "Real" | "Float64")
                || (port.kind == PortKind::Parameter && matches!(name, "Integer" | "Int64"))
                || (port.kind == PortKind::Parameter && name == "Enumeration");
            if !number {
                return Err(refuse(format!(
                    "declared {name}; the bus carries Real/Float64 values (and integer parameters)"
                )));
            }
        }
    }
    Ok(())
}

/// The SSP connections as `imp-system` connections, one per providing output.
fn connections(ssp: &SspSystem) -> Result<Vec<Connection>, SspSystemError> {
    let mut merged: Vec<Connection> = Vec::new();
    let mut by_source: HashMap<PortRef, usize> = HashMap::new();
    for connection in &ssp.connections {
        let refuse = |reason: String| SspSystemError::Element {
            file: ssp.ssd_file.clone(),
            line: connection.line,
            element: "Connection",
            reason,
        };
        if connection.linear_transformation.is_some() {
            return Err(refuse(
                "a linear transformation on a connection is not supported by the runner".into(),
            ));
        }
        let port = |endpoint: &imp_ssp::Endpoint| match &endpoint.element {
            Some(element) => Ok(PortRef::new(element, &endpoint.connector)),
            None => Err(refuse(format!(
                "{endpoint}: connections to the system's own connectors are not supported by \
                 the runner"
            ))),
        };
        let (from, to) = (port(&connection.from)?, port(&connection.to)?);
        match by_source.get(&from) {
            Some(&at) => merged[at].to.push(to),
            None => {
                by_source.insert(from.clone(), merged.len());
                merged.push(Connection {
                    from,
                    to: vec![to],
                    location: Location::new(&ssp.ssd_file, Some(connection.line as usize)),
                });
            }
        }
    }
    Ok(merged)
}
