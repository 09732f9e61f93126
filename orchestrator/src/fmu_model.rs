//! A co-simulation FMU (FMI 2.0 or 3.0, through `imp-fmu-import`) as a participant of a system:
//! every variable the system can see is a port, and [`FmuModel`] steps it for the executor.
//!
//! Ports, from modelDescription.xml:
//! * causality `input` → input, `output` → output, `parameter` and `calculatedParameter` →
//!   parameter; `local`, `independent` and `structuralParameter` variables are not ports;
//! * Float64/Real variables are f64 scalars. Integer and Enumeration parameters are parameter
//!   ports too (the f64 holds the integer, set with the integer accessor); an Integer,
//!   Enumeration, Boolean, String or other input or output is refused, since the bus carries
//!   f64 only; Boolean, String and other parameters are no ports and keep the FMU's own start;
//! * unit: the variable's `unit`, or its declared type's; start value: the `start` attribute
//!   (0 where the FMU gives none; a calculatedParameter without one is NaN, as the FMU computes
//!   it only while initialising);
//! * direct feedthrough of an output: whether ModelStructure lists an input among its
//!   dependencies. An output ModelStructure omits, or lists without `dependencies`, counts as
//!   feedthrough: the standard reads that as "depends on everything".
//!
//! One tick k of the FMU at t_k = k h: [`Model::publish`] gets the outputs without feedthrough
//! (the state after the previous doStep, or after initialisation at k = 0); [`Model::step`] sets
//! the inputs, gets the outputs with feedthrough and calls doStep(t_k, h).

use std::path::{Path, PathBuf};

use imp_fmu_import::{Causality, Fmu, FmuError, Instance, Value, VariableType};
use imp_participants::fmu::StartValue;
use imp_system::{Location, Model, Participant, Port, PortKind, StepError};

/// Why an FMU cannot be a participant or could not start. Each names the participant.
#[derive(Debug, thiserror::Error)]
pub enum FmuModelError {
    #[error("{location}: participant `{participant}`: {source}")]
    Fmu {
        participant: String,
        location: Location,
        source: Box<FmuError>,
    },
    #[error("{location}: participant `{participant}`: variable `{variable}`: {reason}")]
    Variable {
        participant: String,
        variable: String,
        location: Location,
        reason: String,
    },
    #[error("participant `{participant}` while initialising: {source}")]
    Initialisation {
        participant: String,
        source: Box<FmuError>,
    },
}

impl FmuModelError {
    /// Whether the error is bad input of the run: the FMU or the way it is used is wrong, or a
    /// library its binary needs was not preloaded; not an FMU that failed while it started.
    pub fn is_bad_input(&self) -> bool {
        match self {
            FmuModelError::Initialisation { source, .. } => {
                matches!(**source, FmuError::Load { .. })
            }
            FmuModelError::Fmu { .. } | FmuModelError::Variable { .. } => true,
        }
    }
}

/// Which FMU variable a port is, and how it is set.
#[derive(Debug, Clone)]
struct PortVariable {
    /// Index into the model description's variables.
    variable: usize,
    /// Set before initialisation (parameters with causality `parameter`, and inputs).
    settable: bool,
}

/// An opened FMU and the participant it makes, before it runs: parameter and start values can
/// still be changed ([`FmuParticipant::set_start`]).
pub struct FmuParticipant {
    fmu: Fmu,
    participant: Participant,
    /// One per port, in port order.
    variables: Vec<PortVariable>,
}

impl FmuParticipant {
    /// Opens the FMU at `path` as participant `name` declared at `location` (see the module
    /// documentation for the ports).
    pub fn open(
        name: &str,
        path: &Path,
        location: Location,
    ) -> Result<FmuParticipant, FmuModelError> {
        let fmu = Fmu::open(path).map_err(|source| FmuModelError::Fmu {
            participant: name.to_string(),
            location: location.clone(),
            source: Box::new(source),
        })?;
        let description = fmu.model_description();
        let mut ports = Vec::new();
        let mut variables = Vec::new();
        for (index, variable) in description.variables.iter().enumerate() {
            let refuse = |reason: String| FmuModelError::Variable {
                participant: name.to_string(),
                variable: variable.name.clone(),
                location: location.clone(),
                reason,
            };
            let kind = match variable.causality {
                Causality::Input => PortKind::Input,
                Causality::Output => PortKind::Output,
                Causality::Parameter | Causality::CalculatedParameter => PortKind::Parameter,
                Causality::Local | Causality::Independent | Causality::StructuralParameter => {
                    continue
                }
            };
            let integral = matches!(
                variable.variable_type,
                VariableType::Integer | VariableType::Enumeration(_)
            );
            match (&variable.variable_type, kind) {
                (VariableType::Float64, _) => {}
                (_, PortKind::Parameter) if integral => {}
                (_, PortKind::Parameter) => continue,
                (other, _) => {
                    return Err(refuse(format!(
                        "an {} of type {other}: only Float64/Real inputs and outputs can be ports",
                        variable.causality
                    )))
                }
            }
            let calculated = variable.causality == Causality::CalculatedParameter;
            let start = match &variable.start {
                Some(text) => parse_start(text, integral).map_err(refuse)?,
                None if calculated => f64::NAN,
                None => 0.0,
            };
            let mut port = Port::scalar(&variable.name, kind, variable.unit.as_deref(), start);
            port.feedthrough = kind == PortKind::Output && description.direct_feedthrough(index);
            ports.push(port);
            variables.push(PortVariable {
                variable: index,
                settable: !calculated && kind != PortKind::Output,
            });
        }
        let participant = Participant {
            name: name.to_string(),
            kind: format!("fmu ({})", description.fmi_version),
            ports,
            location,
        };
        Ok(FmuParticipant {
            fmu,
            participant,
            variables,
        })
    }

    /// The participant with its ports (and the start values set so far).
    pub fn participant(&self) -> &Participant {
        &self.participant
    }

    /// The names of every variable of the FMU, ports or not.
    pub fn variable_names(&self) -> impl Iterator<Item = &str> {
        self.fmu
            .model_description()
            .variables
            .iter()
            .map(|v| v.name.as_str())
    }

    /// Sets the value a parameter or input starts with; the error says why `port` cannot take
    /// it (no such port, an output, a calculated parameter, a non-integer for an integer).
    pub fn set_start(&mut self, port: &str, value: f64) -> Result<(), String> {
        let Some(at) = self.participant.ports.iter().position(|p| p.name == port) else {
            return Err(match self.fmu.model_description().variable(port) {
                Some(v) => format!(
                    "`{port}` is a {} {} variable, which is no port and cannot be set",
                    v.causality, v.variable_type
                ),
                None => format!("`{port}` is no variable of the FMU"),
            });
        };
        let variable = &self.fmu.model_description().variables[self.variables[at].variable];
        if !self.variables[at].settable {
            return Err(format!(
                "`{port}` is an {}, which the FMU computes: it cannot be set",
                variable.causality
            ));
        }
        if variable.variable_type != VariableType::Float64 {
            parse_start(&value.to_string(), true)?;
        }
        self.participant.ports[at].start = vec![value];
        Ok(())
    }

    /// [`FmuParticipant::set_start`] of a scenario's value: a number, or an enumeration item by
    /// its name.
    pub fn set_start_value(&mut self, port: &str, value: &StartValue) -> Result<(), String> {
        let number = match value {
            StartValue::Float(x) => *x,
            StartValue::Integer(i) => *i as f64,
            StartValue::Item(item) => {
                let variable = self.fmu.model_description().variable(port);
                let Some(VariableType::Enumeration(items)) = variable.map(|v| &v.variable_type)
                else {
                    return Err(format!(
                        "`{port}` is no enumeration: give it a number, not {item:?}"
                    ));
                };
                let Some((_, number)) = items.iter().find(|(name, _)| name == item) else {
                    let names: Vec<&str> = items.iter().map(|(name, _)| name.as_str()).collect();
                    return Err(format!(
                        "`{port}` has no item `{item}` (items: {})",
                        names.join(", ")
                    ));
                };
                *number as f64
            }
        };
        self.set_start(port, number)
    }

    /// Instantiates the FMU, sets every parameter and input to its port's start value, and
    /// initialises it for a run of steps `step_size_s` long until `stop_time_s`. `preload`:
    /// libraries loaded first with RTLD_GLOBAL (see [`Fmu::instantiate`]).
    pub fn instantiate(
        self,
        step_size_s: f64,
        stop_time_s: f64,
        preload: &[PathBuf],
    ) -> Result<FmuModel, FmuModelError> {
        let FmuParticipant {
            fmu,
            participant,
            variables,
        } = self;
        let name = participant.name.clone();
        let failed = |source| FmuModelError::Initialisation {
            participant: name.clone(),
            source: Box::new(source),
        };
        let instance = Running::try_new(fmu, |fmu| {
            let mut instance = fmu.instantiate(&participant.name, preload)?;
            instance.enter_initialization(stop_time_s)?;
            for (port, at) in participant.ports.iter().zip(&variables) {
                if !at.settable {
                    continue;
                }
                let variable = &fmu.model_description().variables[at.variable];
                let value = match variable.variable_type {
                    VariableType::Float64 => Value::Float(port.start[0]),
                    // Checked integral by `parse_start` / `set_start`.
                    _ => Value::Integer(port.start[0] as i64),
                };
                instance.set(variable, value)?;
            }
            instance.exit_initialization()?;
            Ok(instance)
        })
        .map_err(failed)?;
        let reference = |kind: PortKind, feedthrough: bool| -> Vec<(u32, usize)> {
            let mut slot = 0;
            let mut selected = Vec::new();
            for (port, at) in participant.ports.iter().zip(&variables) {
                if port.kind != kind {
                    continue;
                }
                if port.feedthrough == feedthrough {
                    let variables = &instance.borrow_owner().model_description().variables;
                    selected.push((variables[at.variable].value_reference, slot));
                }
                slot += 1;
            }
            selected
        };
        let inputs = reference(PortKind::Input, false);
        let (published, fed_through) = (
            Selection::new(reference(PortKind::Output, false)),
            Selection::new(reference(PortKind::Output, true)),
        );
        Ok(FmuModel {
            instance,
            step_size_s,
            input_references: inputs.into_iter().map(|(vr, _)| vr).collect(),
            published,
            fed_through,
        })
    }
}

/// A start value as written in modelDescription.xml or bound by SSP; for an integer variable
/// it must be an integer an f64 holds exactly.
fn parse_start(text: &str, integral: bool) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|e| format!("start value {text:?}: {e}"))?;
    if integral && (value.fract() != 0.0 || value.abs() > 2f64.powi(53)) {
        return Err(format!("start value {text:?} is not an integer"));
    }
    Ok(value)
}

self_cell::self_cell!(
    /// The extracted FMU and its instance, which borrows it.
    struct Running {
        owner: Fmu,
        #[covariant]
        dependent: Instance,
    }
);

/// Some outputs of the FMU: their value references and their slots among its outputs, with a
/// buffer to get them into (so a tick allocates nothing).
struct Selection {
    references: Vec<u32>,
    slots: Vec<usize>,
    values: Vec<f64>,
}

impl Selection {
    fn new(pairs: Vec<(u32, usize)>) -> Selection {
        let (references, slots): (Vec<u32>, Vec<usize>) = pairs.into_iter().unzip();
        Selection {
            values: vec![0.0; references.len()],
            references,
            slots,
        }
    }

    fn get(&mut self, instance: &mut Instance, outputs: &mut [f64]) -> Result<(), FmuError> {
        if self.references.is_empty() {
            return Ok(());
        }
        instance.get_float64(&self.references, &mut self.values)?;
        for (&slot, &value) in self.slots.iter().zip(&self.values) {
            outputs[slot] = value;
        }
        Ok(())
    }
}

/// An initialised FMU that the executor steps. Dropping it terminates and frees the instance,
/// then removes the extracted files.
pub struct FmuModel {
    instance: Running,
    step_size_s: f64,
    input_references: Vec<u32>,
    published: Selection,
    fed_through: Selection,
}

impl Model for FmuModel {
    fn publish(&mut self, _tick: u64, outputs: &mut [f64]) -> Result<(), StepError> {
        let published = &mut self.published;
        self.instance
            .with_dependent_mut(|_, instance| published.get(instance, outputs))?;
        Ok(())
    }

    fn step(&mut self, tick: u64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        let FmuModel {
            instance,
            step_size_s,
            input_references,
            fed_through,
            ..
        } = self;
        let t_s = tick as f64 * *step_size_s;
        instance.with_dependent_mut(|_, instance| {
            if !input_references.is_empty() {
                instance.set_float64(input_references, inputs)?;
            }
            fed_through.get(instance, outputs)?;
            instance.do_step(t_s, *step_size_s)
        })?;
        Ok(())
    }
}
