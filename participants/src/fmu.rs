//! A co-simulation FMU as the plant or the controller (docs/fmi.md, "Import"): the scenario's
//! `[plant]` / `[controller]` table with `kind = "fmu"`, its check against the FMU, and the
//! per-tick loop both runners share (the `fmu-participant` binary on the bus, the orchestrator
//! in process).
//!
//! Each tick k the plant FMU is read (outputs at t_k), gets command k and steps [t_k, t_k + dt);
//! the controller FMU gets r_k and v̂_k, steps [t_k, t_k + dt) and its `command` output is
//! command k (the FMU computes it in doStep).

use std::collections::BTreeMap;
use std::path::PathBuf;

use imp_fmu_import::{Causality, Fmu, FmuError, Instance, Value, Variable, VariableType};
use imp_loop_wire::Role;
use imp_plant::{PlantOutput, Signal};
use serde::{Deserialize, Serialize};

/// The FMU keys of a `[plant]` or `[controller]` table with `kind = "fmu"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuConfig {
    /// The .fmu archive (a relative path is relative to the working directory).
    pub path: PathBuf,
    /// Shared libraries loaded with RTLD_GLOBAL before the FMU's binary: what the binary uses
    /// without linking it (libpython for a pythonfmu FMU).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub preload: Vec<PathBuf>,
    /// Bus signal → FMU input variable.
    #[serde(default)]
    pub inputs: BTreeMap<String, String>,
    /// Bus signal → FMU output variable.
    #[serde(default)]
    pub outputs: BTreeMap<String, String>,
    /// FMU parameter → start value, set during initialisation.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub parameters: BTreeMap<String, StartValue>,
}

/// A parameter's start value: a number, or an enumeration item by name. JSON (the
/// participants' `--config`) has no infinity, so there a non-finite float travels as the
/// string `inf`, `-inf` or `NaN`.
#[derive(Debug, Clone, PartialEq)]
pub enum StartValue {
    Integer(i64),
    Float(f64),
    Item(String),
}

impl Serialize for StartValue {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            StartValue::Integer(i) => serializer.serialize_i64(*i),
            StartValue::Float(x) if x.is_finite() => serializer.serialize_f64(*x),
            StartValue::Float(x) => serializer.serialize_str(&x.to_string()),
            StartValue::Item(item) => serializer.serialize_str(item),
        }
    }
}

impl<'de> Deserialize<'de> for StartValue {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        /// A number, or a text: an enumeration item, or a non-finite float by its name.
        #[derive(Deserialize)]
        #[serde(untagged, expecting = "a number or an enumeration item's name")]
        enum Written {
            Integer(i64),
            Float(f64),
            Text(String),
        }
        Ok(match Written::deserialize(deserializer)? {
            Written::Integer(i) => StartValue::Integer(i),
            Written::Float(x) => StartValue::Float(x),
            Written::Text(text) => match text.parse::<f64>() {
                Ok(x) if !x.is_finite() => StartValue::Float(x),
                _ => StartValue::Item(text),
            },
        })
    }
}

/// The bus signals a role maps: (name, required).
struct Signals {
    inputs: &'static [(&'static str, bool)],
    outputs: &'static [(&'static str, bool)],
}

/// The plant's outputs, in [`PlantOutput`] field order after `t_s` and `reference` (which the
/// bus computes: t_k = k·dt, r_k from the scenario's `[reference]`).
pub const PLANT_OUTPUTS: [&str; 8] = [
    "velocity",
    "pressure",
    "valve_area",
    "position",
    "disturbance",
    "shaft_torque_nm",
    "hydraulic_power_w",
    "pump_efficiency",
];

fn signals(role: Role) -> Signals {
    match role {
        Role::Plant => Signals {
            inputs: &[("command", true)],
            outputs: &[
                ("velocity", true),
                ("pressure", false),
                ("valve_area", false),
                ("position", false),
                ("disturbance", false),
                ("shaft_torque_nm", false),
                ("hydraulic_power_w", false),
                ("pump_efficiency", false),
            ],
        },
        Role::Controller => Signals {
            inputs: &[("reference", false), ("velocity", true)],
            outputs: &[("command", true)],
        },
    }
}

/// A mismatch between the scenario's FMU table and the FMU: the dotted scenario key at fault
/// (`plant.inputs.command`) and the message.
#[derive(Debug)]
pub struct MappingError {
    pub key: String,
    pub message: String,
}

impl FmuConfig {
    /// Opens the FMU and checks the mapping against it: every required signal is mapped, every
    /// mapped variable exists with the causality its direction needs and is a Float64/Real, and
    /// every parameter exists and takes its value. Errors name the key under the role's table.
    pub fn check(&self, role: Role) -> Result<MappedFmu, MappingError> {
        let table = role.as_str();
        let fmu = Fmu::open(&self.path).map_err(|e| MappingError {
            key: format!("{table}.path"),
            message: e.to_string(),
        })?;
        let spec = signals(role);
        for (direction, mapped, allowed, causality) in [
            ("inputs", &self.inputs, spec.inputs, Causality::Input),
            ("outputs", &self.outputs, spec.outputs, Causality::Output),
        ] {
            let error = |signal: &str, message: String| MappingError {
                key: format!("{table}.{direction}.{signal}"),
                message,
            };
            if let Some((signal, _)) = allowed
                .iter()
                .find(|(s, required)| *required && !mapped.contains_key(*s))
            {
                return Err(error(
                    signal,
                    format!("required: the FMU variable that is the {table}'s {signal}"),
                ));
            }
            for (signal, variable) in mapped {
                if !allowed.iter().any(|(s, _)| s == signal) {
                    let known: Vec<&str> = allowed.iter().map(|(s, _)| *s).collect();
                    return Err(error(
                        signal,
                        format!(
                            "the {table} has no {direction} signal `{signal}` (it has: {})",
                            known.join(", ")
                        ),
                    ));
                }
                let found = fmu
                    .variable(variable, &[causality])
                    .map_err(|e| error(signal, e.to_string()))?;
                if found.variable_type != VariableType::Float64 {
                    return Err(error(
                        signal,
                        format!(
                            "FMU {}: `{variable}` is of type {}, bus signals are Float64/Real",
                            fmu.name(),
                            found.variable_type
                        ),
                    ));
                }
            }
        }
        let parameters = self
            .parameters
            .iter()
            .map(|(name, start)| {
                parameter_value(&fmu, name, start).map_err(|message| MappingError {
                    key: format!("{table}.parameters.{name}"),
                    message,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(MappedFmu {
            fmu,
            config: self.clone(),
            parameters,
        })
    }
}

/// An opened FMU whose mapping passed [`FmuConfig::check`], with its parameter values resolved.
pub struct MappedFmu {
    pub fmu: Fmu,
    config: FmuConfig,
    parameters: Vec<(Variable, Value)>,
}

/// The parameter `name` and the value to set it to, checked against the FMU.
fn parameter_value(fmu: &Fmu, name: &str, start: &StartValue) -> Result<(Variable, Value), String> {
    let variable = fmu
        .variable(
            name,
            &[Causality::Parameter, Causality::StructuralParameter],
        )
        .map_err(|e| e.to_string())?;
    let wrong = |what: &str| {
        format!(
            "FMU {}: `{name}` is of type {}, {what}",
            fmu.name(),
            variable.variable_type
        )
    };
    let value = match (&variable.variable_type, start) {
        (VariableType::Float64, StartValue::Float(x)) => Ok(Value::Float(*x)),
        (VariableType::Float64, StartValue::Integer(i)) => Ok(Value::Float(*i as f64)),
        (VariableType::Integer | VariableType::Enumeration(_), StartValue::Integer(i)) => {
            Ok(Value::Integer(*i))
        }
        (VariableType::Enumeration(items), StartValue::Item(item)) => items
            .iter()
            .find(|(n, _)| n == item)
            .map(|(_, value)| Value::Integer(*value))
            .ok_or_else(|| {
                let names: Vec<&str> = items.iter().map(|(n, _)| n.as_str()).collect();
                format!(
                    "FMU {}: `{name}` has no item `{item}` (items: {})",
                    fmu.name(),
                    names.join(", ")
                )
            }),
        (VariableType::Other(_), _) => Err(wrong("which a scenario cannot set")),
        _ => Err(wrong("the value does not fit it")),
    }?;
    Ok((variable.clone(), value))
}

/// An FMI call that failed during a run, with the tick it failed at (`None`: at start).
#[derive(Debug, thiserror::Error)]
#[error("{}{error}", tick.map_or("at start: ".to_string(), |k| format!("at tick {k}: ")))]
pub struct FmuRunError {
    pub tick: Option<u64>,
    pub error: FmuError,
}

fn at(tick: Option<u64>) -> impl Fn(FmuError) -> FmuRunError {
    move |error| FmuRunError { tick, error }
}

impl MappedFmu {
    /// Loads the binary and instantiates the model (before Start: a slow instantiation, such
    /// as an embedded interpreter starting, does not delay the first tick).
    pub fn instantiate(&self, role: Role) -> Result<Instance<'_>, FmuRunError> {
        self.fmu
            .instantiate(role.as_str(), &self.config.preload)
            .map_err(at(None))
    }

    /// Initialises `instance` with the parameters, for a run that stops at `stop_time_s`.
    fn initialise(&self, instance: &mut Instance, stop_time_s: f64) -> Result<(), FmuRunError> {
        let start = at(None);
        instance.enter_initialization(stop_time_s).map_err(&start)?;
        for (variable, value) in &self.parameters {
            instance.set(variable, *value).map_err(&start)?;
        }
        instance.exit_initialization().map_err(&start)
    }

    /// The value reference of the variable the mapping gives `signal` in `direction`.
    fn reference_of(&self, outputs: bool, signal: &str) -> Option<u32> {
        let mapping = if outputs {
            &self.config.outputs
        } else {
            &self.config.inputs
        };
        let name = mapping.get(signal)?;
        self.fmu
            .model_description()
            .variable(name)
            .map(|v| v.value_reference)
    }
}

/// A plant FMU stepping one bus tick per doStep.
pub struct FmuPlant<'f> {
    instance: Instance<'f>,
    command: [u32; 1],
    /// Value references of the mapped outputs, and where each goes in [`PLANT_OUTPUTS`].
    outputs: Vec<u32>,
    slots: Vec<usize>,
    values: Vec<f64>,
    reference: Signal,
    dt_s: f64,
    tick: u64,
}

impl<'f> FmuPlant<'f> {
    /// `reference`: the scenario's `[reference]` (r_k goes out with the plant's state, as the
    /// native plant does).
    /// Initialises `instance` (from [`MappedFmu::instantiate`] of `fmu`) for `steps` ticks of
    /// `dt_s`.
    pub fn new(
        fmu: &'f MappedFmu,
        mut instance: Instance<'f>,
        reference: &Signal,
        dt_s: f64,
        steps: u64,
    ) -> Result<FmuPlant<'f>, FmuRunError> {
        fmu.initialise(&mut instance, steps as f64 * dt_s)?;
        let (slots, outputs): (Vec<usize>, Vec<u32>) = PLANT_OUTPUTS
            .iter()
            .enumerate()
            .filter_map(|(slot, signal)| fmu.reference_of(true, signal).map(|vr| (slot, vr)))
            .unzip();
        Ok(FmuPlant {
            command: [fmu
                .reference_of(false, "command")
                .expect("checked: the command input is mapped")],
            values: vec![0.0; outputs.len()],
            outputs,
            slots,
            instance,
            reference: reference.with_default_start(0.0),
            dt_s,
            tick: 0,
        })
    }

    fn t_s(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }

    /// Outputs at the current tick; unmapped ones are NaN.
    pub fn output(&mut self) -> Result<PlantOutput, FmuRunError> {
        self.instance
            .get_float64(&self.outputs, &mut self.values)
            .map_err(at(Some(self.tick)))?;
        let mut channels = [f64::NAN; PLANT_OUTPUTS.len()];
        for (slot, value) in self.slots.iter().zip(&self.values) {
            channels[*slot] = *value;
        }
        let t_s = self.t_s();
        let [velocity, pressure, valve_area, position, disturbance, shaft_torque_nm, hydraulic_power_w, pump_efficiency] =
            channels;
        Ok(PlantOutput {
            tick: self.tick,
            t_s,
            reference: self.reference.value_at(t_s),
            velocity,
            pressure,
            valve_area,
            position,
            disturbance,
            shaft_torque_nm,
            hydraulic_power_w,
            pump_efficiency,
        })
    }

    /// Applies `command` over [t_k, t_k + dt) and advances to tick k + 1.
    pub fn step(&mut self, command: f64) -> Result<(), FmuRunError> {
        let tick = Some(self.tick);
        self.instance
            .set_float64(&self.command, &[command])
            .map_err(at(tick))?;
        self.instance
            .do_step(self.t_s(), self.dt_s)
            .map_err(at(tick))?;
        self.tick += 1;
        Ok(())
    }

    /// Ends the simulation (fmi2Terminate / fmi3Terminate).
    pub fn terminate(&mut self) -> Result<(), FmuRunError> {
        self.instance.terminate().map_err(at(Some(self.tick)))
    }
}

/// A controller FMU computing command k in the doStep from t_k.
pub struct FmuController<'f> {
    instance: Instance<'f>,
    /// Value references of (reference, velocity) as mapped, and which of the two they are.
    inputs: Vec<u32>,
    feeds_reference: bool,
    command: [u32; 1],
    dt_s: f64,
}

impl<'f> FmuController<'f> {
    /// As [`FmuPlant::new`].
    pub fn new(
        fmu: &'f MappedFmu,
        mut instance: Instance<'f>,
        dt_s: f64,
        steps: u64,
    ) -> Result<FmuController<'f>, FmuRunError> {
        fmu.initialise(&mut instance, steps as f64 * dt_s)?;
        let reference = fmu.reference_of(false, "reference");
        let velocity = fmu
            .reference_of(false, "velocity")
            .expect("checked: the velocity input is mapped");
        Ok(FmuController {
            instance,
            inputs: reference.into_iter().chain([velocity]).collect(),
            feeds_reference: reference.is_some(),
            command: [fmu
                .reference_of(true, "command")
                .expect("checked: the command output is mapped")],
            dt_s,
        })
    }

    /// Command k from r_k and v̂_k.
    pub fn step(&mut self, tick: u64, reference: f64, velocity: f64) -> Result<f64, FmuRunError> {
        let fail = at(Some(tick));
        let both = [reference, velocity];
        let values = if self.feeds_reference {
            &both[..]
        } else {
            &both[1..]
        };
        self.instance
            .set_float64(&self.inputs, values)
            .map_err(&fail)?;
        self.instance
            .do_step(tick as f64 * self.dt_s, self.dt_s)
            .map_err(&fail)?;
        let mut command = [0.0];
        self.instance
            .get_float64(&self.command, &mut command)
            .map_err(&fail)?;
        Ok(command[0])
    }

    pub fn terminate(&mut self, tick: u64) -> Result<(), FmuRunError> {
        self.instance.terminate().map_err(at(Some(tick)))
    }
}

#[cfg(test)]
mod tests {
    use super::StartValue;

    #[test]
    fn start_values_cross_json_unchanged_non_finite_floats_included() {
        for value in [
            StartValue::Integer(-3),
            StartValue::Float(0.125),
            StartValue::Float(f64::INFINITY),
            StartValue::Float(f64::NEG_INFINITY),
            StartValue::Item("slow".into()),
        ] {
            let json = serde_json::to_string(&value).unwrap();
            let back: StartValue = serde_json::from_str(&json).unwrap();
            assert_eq!(back, value, "{json}");
        }
        let nan = serde_json::to_string(&StartValue::Float(f64::NAN)).unwrap();
        assert!(matches!(
            serde_json::from_str(&nan).unwrap(),
            StartValue::Float(x) if x.is_nan()
        ));
        let error = serde_json::from_str::<StartValue>("[1]").unwrap_err();
        assert!(
            error
                .to_string()
                .contains("a number or an enumeration item's name"),
            "{error}"
        );
    }
}
