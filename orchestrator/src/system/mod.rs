//! A scenario as a system of participants (docs/systems.md).
//!
//! A scenario with `[[participant]]` tables names its participants and `[[connection]]`s
//! itself; every other scenario means today's loop of two, the plant and the controller,
//! connected `plant.reference`, `plant.velocity` → controller and `controller.command` →
//! plant. The IMP participants' ports are declared here, from the plant and controller
//! configurations; the system crate knows no IMP signal.

mod models;
mod on_bus;
mod participant;
mod replay;
mod run;
#[cfg(test)]
mod tests;

pub use on_bus::{
    run_system_on_bus, BusSchedule, RemoteSeat, SeatFigures, SeatLaunch, SystemBusFailure,
    SystemBusOptions, SystemBusReport,
};
pub use participant::{serve_participant, serve_ssp_participant, ParticipantError};
pub use replay::{
    recorded_scenario, replay_participant, replay_participant_on_bus, BusReplayError,
    SystemReplayError,
};
pub use run::{run_system, run_system_rows, run_ticks, SystemRunError, SystemTrace};

use crate::fmu_model::FmuParticipant;
use crate::scenario::{ControllerTable, Scenario, ScenarioError, ScenarioSource};
use imp_participants::fmu::StartValue;
use imp_plant::{Fidelity, PlantConfig, StandaloneValve, ValveConfig};
use imp_system::{Connection, Location, Participant, Plan, Port, PortKind, PortRef, System};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One `[[participant]]` table, tagged by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ParticipantTable {
    /// The IMP plant of the scenario's `[plant]`, `[reference]` and `[disturbance]` tables.
    ImpPlant {
        name: String,
        /// Where the `[valve]` table's valve is: in the plant (input `command`), or a
        /// participant of its own (input `valve_opening`, the plant runs with `preset = "none"`).
        #[serde(default)]
        valve: PlantValve,
    },
    /// The scenario's `[valve]` as a participant: input `command`, output `opening`.
    Valve { name: String },
    /// The scenario's `[controller]` law: inputs `reference`, `velocity`, output `command`.
    Controller { name: String },
    /// A sensor: first-order filter and quantisation, input `input`, output `output`.
    Sensor {
        name: String,
        /// Filter time constant T [s]; 0 passes the input through.
        time_constant_s: f64,
        /// Quantisation step (in the signal's unit); 0 does not quantise.
        #[serde(default)]
        resolution: f64,
        /// The filter's value before the first input.
        #[serde(default)]
        start: f64,
        /// The unit of the signal it measures, shown with its ports.
        #[serde(default)]
        unit: Option<String>,
        /// Measure this many signals at once (array ports of this length); without it, one
        /// (scalar ports).
        #[serde(default)]
        channels: Option<usize>,
    },
    /// A co-simulation FMU (FMI 2.0 or 3.0) with every variable a port, by the FMU's own names:
    /// its inputs, outputs and parameters (docs/systems.md).
    Fmu {
        name: String,
        /// The .fmu archive (a relative path is relative to the working directory).
        path: PathBuf,
        /// Shared libraries loaded with RTLD_GLOBAL before the FMU's binary: what the binary
        /// uses without linking it (libpython for a pythonfmu FMU).
        #[serde(default)]
        preload: Vec<PathBuf>,
        /// Start values of parameters and inputs, set before initialisation: a number, or an
        /// enumeration item by its name.
        #[serde(default)]
        parameters: BTreeMap<String, StartValue>,
    },
    /// A program of the user's (the SDKs of docs/sdk.md, or any client of docs/protocol.md)
    /// that declares these ports when it joins.
    External {
        name: String,
        /// The program and its arguments, started by the orchestrator for each run on the bus
        /// in its working directory, the run's settings in the environment (docs/sdk.md). A
        /// bare program name is looked for beside the orchestrator's binary, then on PATH.
        /// Without it the program is started by hand.
        #[serde(default)]
        command: Option<Vec<String>>,
        #[serde(default)]
        inputs: Vec<PortTable>,
        #[serde(default)]
        outputs: Vec<PortTable>,
    },
}

/// One port of an external participant: `{ name = "...", unit = "...", start = 0.0 }`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PortTable {
    pub name: String,
    #[serde(default)]
    pub unit: Option<String>,
    /// An input's value until its source sends one (for the whole run when unconnected); an
    /// output's value before the participant's first answer.
    #[serde(default)]
    pub start: f64,
    /// An array of this many f64 values; without it a scalar.
    #[serde(default)]
    pub len: Option<usize>,
    /// Outputs only: the value answers the same tick's inputs (direct feedthrough); without
    /// it the output is the participant's state at the start of the tick.
    #[serde(default)]
    pub feedthrough: bool,
}

impl PortTable {
    fn port(&self, kind: PortKind) -> Port {
        let port = Port {
            feedthrough: kind == PortKind::Output && self.feedthrough,
            ..Port::scalar(&self.name, kind, self.unit.as_deref(), self.start)
        };
        match self.len {
            Some(len) => port.array(len),
            None => port,
        }
    }
}

/// The FMU of an `fmu` participant `name`, opened and checked, its start values set; an error
/// is the table key at fault (`path`, `parameters.NAME`) and why.
pub(crate) fn open_fmu(
    name: &str,
    path: &Path,
    parameters: &BTreeMap<String, StartValue>,
    location: Location,
) -> Result<FmuParticipant, (String, String)> {
    let mut fmu =
        FmuParticipant::open(name, path, location).map_err(|e| ("path".into(), e.to_string()))?;
    for (parameter, value) in parameters {
        fmu.set_start_value(parameter, value)
            .map_err(|message| (format!("parameters.{parameter}"), message))?;
    }
    Ok(fmu)
}

/// The participant kind of a program started apart from the orchestrator.
pub const EXTERNAL_KIND: &str = "external";

impl ParticipantTable {
    pub fn name(&self) -> &str {
        match self {
            ParticipantTable::ImpPlant { name, .. }
            | ParticipantTable::Valve { name }
            | ParticipantTable::Controller { name }
            | ParticipantTable::Sensor { name, .. }
            | ParticipantTable::Fmu { name, .. }
            | ParticipantTable::External { name, .. } => name,
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            ParticipantTable::ImpPlant { .. } => "imp-plant",
            ParticipantTable::Valve { .. } => "valve",
            ParticipantTable::Controller { .. } => "controller",
            ParticipantTable::Sensor { .. } => "sensor",
            ParticipantTable::Fmu { .. } => "fmu",
            ParticipantTable::External { .. } => EXTERNAL_KIND,
        }
    }
}

/// Where an `imp-plant` participant's valve is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantValve {
    #[default]
    Inside,
    Separate,
}

/// One `[[connection]]` table: `from = "participant.output"`, `to = ["participant.input", ...]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionTable {
    pub from: String,
    pub to: Vec<String>,
}

/// The unit of a nondimensional value.
const NONDIMENSIONAL: &str = "1";

/// The plant's output channels (names as in [`imp_plant::PlantOutput::channels`], after `t_s`),
/// with their units for the linear and the nonlinear fidelity. The last three exist for the
/// nonlinear fidelity only.
const PLANT_OUTPUTS: [(&str, &str, &str); 9] = [
    ("reference", NONDIMENSIONAL, NONDIMENSIONAL),
    ("velocity", NONDIMENSIONAL, NONDIMENSIONAL),
    ("pressure", NONDIMENSIONAL, "Pa"),
    ("valve_area", NONDIMENSIONAL, "m2"),
    ("position", NONDIMENSIONAL, "m"),
    ("disturbance", NONDIMENSIONAL, "N"),
    ("shaft_torque_nm", "", "N.m"),
    ("hydraulic_power_w", "", "W"),
    ("pump_efficiency", "", NONDIMENSIONAL),
];

/// How many of [`PLANT_OUTPUTS`] a fidelity has.
fn plant_output_count(fidelity: Fidelity) -> usize {
    match fidelity {
        Fidelity::Linear => 6,
        Fidelity::Nonlinear => PLANT_OUTPUTS.len(),
    }
}

/// The plant input that takes the valve opening when the valve is a participant of its own.
const VALVE_OPENING_INPUT: &str = "valve_opening";

fn plant_ports(config: &PlantConfig, valve: PlantValve) -> Vec<Port> {
    let input = match valve {
        PlantValve::Inside => "command",
        PlantValve::Separate => VALVE_OPENING_INPUT,
    };
    let mut ports = vec![Port::input(input, Some(NONDIMENSIONAL), 0.0)];
    let nonlinear = config.fidelity == Fidelity::Nonlinear;
    ports.extend(
        PLANT_OUTPUTS[..plant_output_count(config.fidelity)]
            .iter()
            .map(|&(name, linear, nonlinear_unit)| {
                Port::state_output(name, Some(if nonlinear { nonlinear_unit } else { linear }))
            }),
    );
    ports.push(Port::parameter(
        "time_constant_s",
        Some("s"),
        config.time_constant_s(),
    ));
    ports
}

/// The inputs and output every control law has; its numeric settings as parameters `law.KEY`
/// (the `[controller]` keys; `law.command` is the open loop's constant command, not the output).
fn controller_ports(controller: &ControllerTable) -> Vec<Port> {
    let mut ports = vec![
        Port::input("reference", Some(NONDIMENSIONAL), 0.0),
        Port::input("velocity", Some(NONDIMENSIONAL), 0.0),
        Port::feedthrough_output("command", Some(NONDIMENSIONAL)),
    ];
    if let Some(law) = controller.law() {
        if let Ok(serde_json::Value::Object(settings)) = serde_json::to_value(law) {
            ports.extend(settings.iter().filter_map(|(key, value)| {
                Some(Port::parameter(
                    &format!("law.{key}"),
                    None,
                    value.as_f64()?,
                ))
            }));
        }
    }
    ports
}

fn valve_ports(config: &PlantConfig, bus_step_s: f64) -> Result<Vec<Port>, (String, String)> {
    let valve = config
        .valve
        .resolve(config.time_constant_s())
        .map_err(|e| (e.key().to_string(), e.to_string()))?;
    let feedthrough = StandaloneValve::new(config, bus_step_s)
        .map_err(|e| (e.key().to_string(), e.to_string()))?
        .has_feedthrough();
    let opening = match feedthrough {
        true => Port::feedthrough_output("opening", Some(NONDIMENSIONAL)),
        false => Port::state_output("opening", Some(NONDIMENSIONAL)),
    };
    let mut ports = vec![
        Port::input("command", Some(NONDIMENSIONAL), 0.0),
        opening,
        Port::parameter("dead_time_s", Some("s"), valve.dead_time_s),
        Port::parameter("static_gain", Some(NONDIMENSIONAL), valve.static_gain),
    ];
    if let Some(lag) = valve.lag {
        ports.push(Port::parameter(
            "natural_frequency_rad_s",
            Some("rad/s"),
            lag.natural_frequency_rad_s,
        ));
        ports.push(Port::parameter(
            "damping_ratio",
            Some(NONDIMENSIONAL),
            lag.damping_ratio,
        ));
    }
    Ok(ports)
}

fn sensor_ports(
    time_constant_s: f64,
    resolution: f64,
    start: f64,
    unit: Option<&str>,
    channels: Option<usize>,
) -> Vec<Port> {
    let sized = |port: Port| match channels {
        Some(len) => port.array(len),
        None => port,
    };
    vec![
        sized(Port::input("input", unit, start)),
        sized(Port::feedthrough_output("output", unit)),
        Port::parameter("time_constant_s", Some("s"), time_constant_s),
        Port::parameter("resolution", unit, resolution),
    ]
}

impl Scenario {
    /// Whether the scenario declares its participants (`[[participant]]`).
    pub fn is_system(&self) -> bool {
        !self.participants.is_empty()
    }

    /// The plant configuration an `imp-plant` participant runs: the scenario's, or with the
    /// valve separate the same plant without it (`preset = "none"`: its command is the
    /// opening), stepped with the RK4 step of the whole plant.
    pub fn plant_config_for(&self, valve: PlantValve) -> PlantConfig {
        let whole = self.plant_config();
        match valve {
            PlantValve::Inside => whole,
            PlantValve::Separate => {
                let step_s = imp_plant::Plant::new(&whole, self.dt_s())
                    .map(|plant| plant.internal_step_s())
                    .ok();
                PlantConfig {
                    valve: ValveConfig::default(),
                    max_internal_step_s: whole.max_internal_step_s.or(step_s),
                    ..whole
                }
            }
        }
    }

    /// Checks of a system scenario that need no port lists: the built-in participants only
    /// (no FMU or external controller in `[controller]`, no FMU plant), connections only with
    /// participants. As (dotted key, message).
    pub(crate) fn validate_system(&self) -> Result<(), (String, String)> {
        if self.participants.is_empty() {
            return match self.connections.is_empty() {
                true => Ok(()),
                false => Err((
                    "connection".into(),
                    "connections need [[participant]] tables: without them the scenario is the \
                     plant-controller loop, connected already"
                        .into(),
                )),
            };
        }
        for (i, table) in self.participants.iter().enumerate() {
            if let ParticipantTable::External {
                command: Some(command),
                ..
            } = table
            {
                if command.first().is_none_or(|program| program.is_empty()) {
                    return Err((
                        format!("participant.{i}.command"),
                        "names no program: give [\"program\", \"argument\", ...], or leave \
                         it out to start the program by hand"
                            .into(),
                    ));
                }
            }
            if let ParticipantTable::Sensor {
                time_constant_s,
                resolution,
                ..
            } = table
            {
                for (key, value) in [
                    ("time_constant_s", time_constant_s),
                    ("resolution", resolution),
                ] {
                    if !(value.is_finite() && *value >= 0.0) {
                        return Err((
                            format!("participant.{i}.{key}"),
                            format!("must be finite and ≥ 0, got {value}"),
                        ));
                    }
                }
            }
        }
        if self.plant.fmu.is_some() {
            return Err((
                "plant.kind".into(),
                "an FMU plant is not a participant kind of a system scenario \
                 (kinds: imp-plant, valve, controller, sensor, external)"
                    .into(),
            ));
        }
        match &self.controller {
            ControllerTable::Fmu(_) => Err((
                "controller.kind".into(),
                "an FMU controller is not a participant kind of a system scenario".into(),
            )),
            ControllerTable::Law(imp_controller::ControllerConfig::External(_)) => Err((
                "controller.kind".into(),
                "an external controller is not a participant kind of a system scenario: \
                 declare it as a [[participant]] of kind = \"external\" with its ports"
                    .into(),
            )),
            ControllerTable::Law(_) => Ok(()),
        }
    }
}

impl Scenario {
    /// The participant tables: the scenario's own, or for the loop its two, `plant` and
    /// `controller`.
    pub fn participant_tables(&self) -> std::borrow::Cow<'_, [ParticipantTable]> {
        match self.is_system() {
            true => std::borrow::Cow::Borrowed(&self.participants),
            false => std::borrow::Cow::Owned(vec![
                ParticipantTable::ImpPlant {
                    name: "plant".into(),
                    valve: PlantValve::Inside,
                },
                ParticipantTable::Controller {
                    name: "controller".into(),
                },
            ]),
        }
    }
}

impl Scenario {
    /// The scenario, when it is the loop of plant and controller: the commands that know only
    /// the loop (sweeps, rate studies, replays, benchmarks) refuse a system scenario
    /// here, before anything starts.
    pub fn loop_only(self, origin: &str) -> Result<Scenario, ScenarioError> {
        match self.is_system() {
            false => Ok(self),
            true => Err(ScenarioError::Invalid {
                path: origin.to_string(),
                key: "participant".into(),
                line: None,
                message: "this scenario declares its own participants ([[participant]]); \
                          such a system runs with `orchestrator run` only (on the bus, or \
                          with --in-process), and `orchestrator system` prints it"
                    .into(),
            }),
        }
    }
}

impl ScenarioSource {
    /// The system this scenario means (see the module documentation), unchecked: errors in
    /// its connections come from [`imp_system::System::plan`], naming the lines here.
    pub fn system(&self, scenario: &Scenario) -> Result<System, ScenarioError> {
        let invalid = |key: String, line: Option<usize>, message: String| ScenarioError::Invalid {
            path: self.origin.clone(),
            key,
            line,
            message,
        };
        let master = scenario.bus.master.unwrap_or_default();
        if !scenario.is_system() {
            return Ok(self.loop_system(scenario, master));
        }
        let mut participants = Vec::with_capacity(scenario.participants.len());
        for (i, table) in scenario.participants.iter().enumerate() {
            let location = Location::new(&self.origin, self.line_of_entry("participant", i));
            let mut kind = table.kind().to_string();
            let ports = match table {
                ParticipantTable::ImpPlant { valve, .. } => {
                    plant_ports(&scenario.plant_config_for(*valve), *valve)
                }
                ParticipantTable::Valve { .. } => {
                    valve_ports(&scenario.plant_config(), scenario.dt_s()).map_err(
                        |(key, message)| invalid(key.clone(), self.line_of_key(&key), message),
                    )?
                }
                ParticipantTable::Controller { .. } => controller_ports(&scenario.controller),
                ParticipantTable::Sensor {
                    time_constant_s,
                    resolution,
                    start,
                    unit,
                    channels,
                    ..
                } => sensor_ports(
                    *time_constant_s,
                    *resolution,
                    *start,
                    unit.as_deref(),
                    *channels,
                ),
                ParticipantTable::Fmu {
                    name,
                    path,
                    parameters,
                    ..
                } => {
                    let fmu = open_fmu(name, path, parameters, location.clone()).map_err(
                        |(key, message)| {
                            invalid(format!("participant.{i}.{key}"), location.line, message)
                        },
                    )?;
                    kind = fmu.participant().kind.clone();
                    fmu.participant().ports.clone()
                }
                ParticipantTable::External {
                    inputs, outputs, ..
                } => {
                    if let Some(port) = inputs.iter().find(|port| port.feedthrough) {
                        return Err(invalid(
                            format!("participant.{i}.inputs"),
                            location.line,
                            format!("input `{}`: only an output has feedthrough", port.name),
                        ));
                    }
                    let inputs = inputs.iter().map(|port| port.port(PortKind::Input));
                    inputs
                        .chain(outputs.iter().map(|port| port.port(PortKind::Output)))
                        .collect()
                }
            };
            participants.push(Participant {
                name: table.name().to_string(),
                kind,
                ports,
                location,
            });
        }
        let mut connections = Vec::with_capacity(scenario.connections.len());
        for (i, table) in scenario.connections.iter().enumerate() {
            let line = self.line_of_entry("connection", i);
            let port = |text: &str, key: &str| {
                PortRef::parse(text).ok_or_else(|| {
                    invalid(
                        format!("connection.{key}"),
                        line,
                        format!("`{text}` is not `participant.port`"),
                    )
                })
            };
            if table.to.is_empty() {
                return Err(invalid(
                    "connection.to".into(),
                    line,
                    format!("the connection from `{}` goes nowhere", table.from),
                ));
            }
            connections.push(Connection {
                from: port(&table.from, "from")?,
                to: table
                    .to
                    .iter()
                    .map(|to| port(to, "to"))
                    .collect::<Result<_, _>>()?,
                location: Location::new(&self.origin, line),
            });
        }
        Ok(System {
            participants,
            connections,
            master,
        })
    }

    /// The system and its plan, every error as bad input naming the file and line.
    pub fn planned_system(&self, scenario: &Scenario) -> Result<(System, Plan), ScenarioError> {
        let system = self.system(scenario)?;
        let plan = system.plan().map_err(ScenarioError::System)?;
        Ok((system, plan))
    }

    /// Today's loop: plant and controller as the `[plant]` and `[controller]` tables make them.
    fn loop_system(&self, scenario: &Scenario, master: imp_system::Master) -> System {
        let plant_kind = match scenario.plant.fmu {
            Some(_) => "fmu",
            None => "imp-plant",
        };
        let controller_kind = match &scenario.controller {
            ControllerTable::Fmu(_) => "fmu",
            ControllerTable::Law(imp_controller::ControllerConfig::External(_)) => EXTERNAL_KIND,
            ControllerTable::Law(_) => "controller",
        };
        let at = |table: &str| Location::new(&self.origin, self.line_of_key(table));
        let participants = vec![
            Participant {
                name: "plant".into(),
                kind: plant_kind.into(),
                ports: plant_ports(&scenario.plant_config(), PlantValve::Inside),
                location: at("plant"),
            },
            Participant {
                name: "controller".into(),
                kind: controller_kind.into(),
                ports: controller_ports(&scenario.controller),
                location: at("controller"),
            },
        ];
        let connection = |from: &str, to: &str| Connection {
            from: PortRef::parse(from).expect("participant.port"),
            to: vec![PortRef::parse(to).expect("participant.port")],
            location: Location::new(&self.origin, None),
        };
        System {
            participants,
            connections: vec![
                connection("plant.reference", "controller.reference"),
                connection("plant.velocity", "controller.velocity"),
                connection("controller.command", "plant.command"),
            ],
            master,
        }
    }

    /// 1-based line of the header of the `index`-th `[[name]]` table.
    fn line_of_entry(&self, name: &str, index: usize) -> Option<usize> {
        let doc = toml_edit::ImDocument::parse(self.text.as_str()).ok()?;
        let table = doc.get(name)?.as_array_of_tables()?.get(index)?;
        let span = table.span()?;
        Some(self.text[..span.start].matches('\n').count() + 1)
    }

    fn line_of_key(&self, dotted_key: &str) -> Option<usize> {
        crate::scenario::line_of_key(&self.text, dotted_key)
    }
}

/// The expanded system as `orchestrator system` prints it.
pub fn describe(system: &System, plan: &Plan) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(out, "participants:");
    for participant in &system.participants {
        let _ = writeln!(
            out,
            "  {} ({}, {}), port fingerprint {:016x}",
            participant.name,
            participant.kind,
            participant.location,
            imp_system::fingerprint(&participant.ports)
        );
        // Names longer than the usual column (an FMU's dotted parameters) widen it.
        let width = participant
            .ports
            .iter()
            .map(|p| p.name.chars().count())
            .max()
            .unwrap_or(0)
            .max(24);
        for port in &participant.ports {
            let unit = port.unit.as_deref().unwrap_or("-");
            let value = match port.kind {
                PortKind::Parameter => format!(" = {}", join(&port.start)),
                PortKind::Input => format!(", start {}", join(&port.start)),
                PortKind::Output if port.feedthrough => ", direct feedthrough".to_string(),
                PortKind::Output => String::new(),
            };
            let _ = writeln!(
                out,
                "    {:<9} {:<width$} {:<8} [{unit}]{value}",
                port.kind.as_str(),
                port.name,
                port.ty.to_string(),
            );
        }
    }
    let _ = writeln!(out, "connections:");
    for connection in &system.connections {
        let to: Vec<String> = connection.to.iter().map(ToString::to_string).collect();
        let _ = writeln!(out, "  {} -> {}", connection.from, to.join(", "));
    }
    for (p, participant) in system.participants.iter().enumerate() {
        for (i, port) in participant.ports.iter().enumerate() {
            if port.kind == PortKind::Input && plan.sources[p][i].is_none() {
                let _ = writeln!(
                    out,
                    "  (unconnected: {}.{} keeps its start value {})",
                    participant.name,
                    port.name,
                    join(&port.start)
                );
            }
        }
    }
    let order: Vec<&str> = plan
        .order
        .iter()
        .map(|&p| system.participants[p].name.as_str())
        .collect();
    let _ = writeln!(out, "master: {}", plan.master);
    let _ = match plan.master {
        imp_system::Master::GaussSeidel => writeln!(
            out,
            "step order: outputs without feedthrough first, then {}",
            order.join(", ")
        ),
        imp_system::Master::Jacobi => writeln!(
            out,
            "step order: {} (each reads the outputs of the previous tick)",
            order.join(", ")
        ),
    };
    out
}

fn join(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
