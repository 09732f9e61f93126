//! Scenario files (TOML): what to simulate and how to run it.
//!
//! ```toml
//! duration_s = 0.625            # run length [s]
//! anti_windup = false           # hold integrators while the command is outside [0, 1/g]
//! [plant]      # fidelity and model parameters (imp_plant), defaults = dissertation tables;
//!              # kind = "fmu": an FMU runs as the plant (docs/fmi.md)
//! [valve]      # preset = "none" | "slow" | "fast" | "custom"
//! [reference]  # kind = "step" | "ramp" | "sine" | "chirp" | "none"  (nondimensional v̂)
//! [disturbance]# same kinds (nondimensional F̂); default step 0.75 at 5 τ
//! [controller] # kind = "open_loop" | "p" | "pd" | "pid" | "hinf" | "tdof" | "lti" | "external" | "fmu"
//! [bus]        # rate_hz, pacing, transport_delay_ticks, transport_delay_s, master
//! [[participant]]  # name, kind = "imp-plant" | "valve" | "controller" | "sensor" (a system)
//! [[connection]]   # from = "participant.output", to = ["participant.input", ...]
//! ```
//!
//! Without `[[participant]]` tables a scenario is the loop of plant and controller; with them,
//! a system of its own (docs/systems.md, [`crate::system`]).
//!
//! Every table rejects unknown keys. Errors name the key and the line.

pub use crate::model_tables::{ControllerTable, PlantTable};
use crate::system::{ConnectionTable, ParticipantTable};
use imp_loop_wire::Role;
use imp_plant::{PlantConfig, Signal, ValveConfig};
pub use imp_schemas::Pacing;
use imp_system::Master;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Default run length: ten plant time constants (10 · 0.0625 s), the span of Figs. 6.17-6.27.
pub const DEFAULT_DURATION_S: f64 = 0.625;

/// A parsed, validated scenario.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Free text shown in summaries.
    #[serde(default)]
    pub description: String,
    /// Run length [s].
    #[serde(default = "default_duration_s")]
    pub duration_s: f64,
    /// Conditional-integration anti-windup where the valve area saturates (docs/controllers.md).
    /// Off unless asked for: the dissertation's controllers have none.
    #[serde(default)]
    pub anti_windup: bool,
    /// `[plant]`: fidelity, model parameters, integrator step, and an FMU to run in the
    /// plant's place. Its valve and signals are the scenario's own tables, merged in by
    /// [`Scenario::plant_config`].
    #[serde(default)]
    pub plant: PlantTable,
    #[serde(default)]
    pub valve: ValveConfig,
    #[serde(default = "Signal::default_reference")]
    pub reference: Signal,
    #[serde(default = "Signal::default_disturbance")]
    pub disturbance: Signal,
    #[serde(default)]
    pub controller: ControllerTable,
    #[serde(default)]
    pub bus: BusConfig,
    /// `[[participant]]`: the participants of a system scenario (none: the loop).
    #[serde(default, rename = "participant", skip_serializing_if = "Vec::is_empty")]
    pub participants: Vec<ParticipantTable>,
    /// `[[connection]]`: the connections of a system scenario.
    #[serde(default, rename = "connection", skip_serializing_if = "Vec::is_empty")]
    pub connections: Vec<ConnectionTable>,
}

fn default_duration_s() -> f64 {
    DEFAULT_DURATION_S
}

/// The `[bus]` table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// Communication rate [Hz]; one tick = one plant step + one controller step.
    pub rate_hz: f64,
    pub pacing: Pacing,
    /// Extra delay on the command path, in whole ticks.
    pub transport_delay_ticks: u64,
    /// Extra delay on the command path [s], rounded to the nearest whole tick; added to
    /// `transport_delay_ticks`.
    pub transport_delay_s: f64,
    /// The master algorithm of a system: Gauss-Seidel (default) or Jacobi.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub master: Option<Master>,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            pacing: Pacing::Realtime,
            transport_delay_ticks: 0,
            transport_delay_s: 0.0,
            master: None,
        }
    }
}

/// A scenario that cannot be run, with the key and line at fault when known.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    /// A value a command-line flag gave (`--duration-s`), checked as the scenario's own.
    #[error("invalid value for {flag}: {message}")]
    Flag { flag: String, message: String },
    #[error("{path}:{line}: invalid `{key}`: {message}", line = line.map_or("?".into(), |l| l.to_string()))]
    Invalid {
        path: String,
        key: String,
        line: Option<usize>,
        message: String,
    },
    /// A system whose participants or connections do not fit together (the error names the
    /// file and line).
    #[error("{0}")]
    System(Box<imp_system::SystemError>),
}

/// The scenario run when `orchestrator run` gets no file: the slow (real) valve with the PI
/// controller of §5.4.2.2, 1 kHz realtime, 3 s. See scenarios/default.toml.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/default.toml");

/// A scenario's text as read, with the name runs and sweeps give it and the origin errors cite.
/// The one way scenario files are read.
#[derive(Debug, Clone)]
pub struct ScenarioSource {
    /// The file stem (`pi` for scenarios/pi.toml), `default` for the built-in scenario.
    pub name: String,
    pub text: String,
    /// Where the text came from, as errors name it.
    pub origin: String,
}

impl ScenarioSource {
    /// Reads a scenario file (not yet parsed).
    pub fn read(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Ok(ScenarioSource {
            name: path
                .file_stem()
                .map_or("scenario".into(), |s| s.to_string_lossy().into_owned()),
            text,
            origin: path.display().to_string(),
        })
    }

    /// The file at `path`, or the built-in [`DEFAULT_SCENARIO`] when there is none.
    pub fn read_or_default(path: Option<&Path>) -> Result<Self, ScenarioError> {
        match path {
            Some(path) => Self::read(path),
            None => Ok(ScenarioSource {
                name: "default".into(),
                text: DEFAULT_SCENARIO.into(),
                origin: "scenarios/default.toml (built in)".into(),
            }),
        }
    }

    /// Parses and validates the text.
    pub fn parse(&self) -> Result<Scenario, ScenarioError> {
        Scenario::parse(&self.text, &self.origin)
    }

    /// As [`ScenarioSource::parse`] on a host where `remote` does not run: its FMU, if it is
    /// one, is on the other host and checked there (docs/cross-host.md).
    pub fn parse_without(&self, remote: Option<Role>) -> Result<Scenario, ScenarioError> {
        Scenario::parse_without(&self.text, &self.origin, remote)
    }
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        ScenarioSource::read(path)?.parse()
    }

    /// Parses and validates scenario text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        Scenario::parse_without(text, origin, None)
    }

    /// As [`Scenario::parse`], without opening the FMU of a participant `remote` that runs on
    /// another host.
    pub fn parse_without(
        text: &str,
        origin: &str,
        remote: Option<Role>,
    ) -> Result<Self, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| match table_culprit(text) {
            Some(key) => ScenarioError::Invalid {
                path: origin.to_string(),
                line: line_of_key(text, &key),
                key,
                message: e.message().to_string(),
            },
            None => ScenarioError::Parse {
                path: origin.to_string(),
                message: e.to_string().trim_end().to_string(),
            },
        })?;
        scenario
            .validate(remote)
            .map_err(|(key, message)| ScenarioError::Invalid {
                path: origin.to_string(),
                line: line_of_key(text, &key),
                key,
                message,
            })?;
        Ok(scenario)
    }

    /// Re-validates after programmatic changes (command-line overrides, sweeps).
    pub fn check(&self, origin: &str) -> Result<(), ScenarioError> {
        self.check_without(origin, None)
    }

    /// As [`Scenario::check`], without opening the FMU of a participant on another host.
    pub fn check_without(&self, origin: &str, remote: Option<Role>) -> Result<(), ScenarioError> {
        self.validate(remote)
            .map_err(|(key, message)| ScenarioError::Invalid {
                path: origin.to_string(),
                line: None,
                key,
                message,
            })
    }

    /// Physical and numerical sanity, as (dotted key, message); the FMU mapping of every
    /// participant but `remote`.
    fn validate(&self, remote: Option<Role>) -> Result<(), (String, String)> {
        let bus = &self.bus;
        if !(bus.rate_hz.is_finite() && bus.rate_hz > 0.0) {
            return Err((
                "bus.rate_hz".into(),
                format!("must be a positive rate in Hz, got {}", bus.rate_hz),
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err((
                "duration_s".into(),
                format!("must be a positive time in s, got {}", self.duration_s),
            ));
        }
        let ticks = self.duration_s * bus.rate_hz;
        if ticks >= u64::MAX as f64 {
            return Err((
                "duration_s".into(),
                format!(
                    "{} s at {} Hz is {ticks:e} ticks, more than the u64 tick counter holds",
                    self.duration_s, bus.rate_hz
                ),
            ));
        }
        if ticks.round() < 1.0 {
            return Err((
                "duration_s".into(),
                format!(
                    "{} s at {} Hz is less than one tick",
                    self.duration_s, bus.rate_hz
                ),
            ));
        }
        if !(bus.transport_delay_s.is_finite() && bus.transport_delay_s >= 0.0) {
            return Err((
                "bus.transport_delay_s".into(),
                format!("must be ≥ 0 s, got {}", bus.transport_delay_s),
            ));
        }
        self.plant_config()
            .validate()
            .map_err(|e| (e.key().to_string(), e.to_string()))?;
        self.validate_system()?;
        match &self.controller {
            ControllerTable::Law(law) => law.validate().map_err(|e| {
                let key = e
                    .key()
                    .map_or("controller".to_string(), |k| format!("controller.{k}"));
                (key, e.to_string())
            })?,
            ControllerTable::Fmu(_) if remote == Some(Role::Controller) => {}
            ControllerTable::Fmu(fmu) => {
                fmu.check(Role::Controller)
                    .map_err(|e| (e.key, e.message))?;
            }
        }
        if let Some(fmu) = &self.plant.fmu {
            if remote != Some(Role::Plant) {
                fmu.check(Role::Plant).map_err(|e| (e.key, e.message))?;
            }
            if self.transport_delay_ticks() != 0 {
                return Err((
                    "bus.transport_delay_ticks".into(),
                    "an FMU plant runs without transport delay (the delay line is the plant library's)".into(),
                ));
            }
        }
        Ok(())
    }

    /// Bus step [s].
    pub fn dt_s(&self) -> f64 {
        1.0 / self.bus.rate_hz
    }

    /// Number of ticks in the run (validated to fit a u64 and be ≥ 1).
    pub fn steps(&self) -> u64 {
        (self.duration_s * self.bus.rate_hz).round() as u64
    }

    /// Total transport delay on the command path, in ticks.
    pub fn transport_delay_ticks(&self) -> u64 {
        self.bus.transport_delay_ticks
            + (self.bus.transport_delay_s * self.bus.rate_hz).round() as u64
    }

    /// Everything the plant library needs.
    pub fn plant_config(&self) -> PlantConfig {
        PlantConfig {
            valve: self.valve,
            reference: self.reference.clone(),
            disturbance: self.disturbance.clone(),
            ..self.plant.model.clone()
        }
    }
}

/// The `<table>.<key>` at fault when `[plant]` or `[controller]` does not deserialise.
///
/// serde reads these tables into a buffer first (the controller is internally tagged, either
/// may be an FMU), so their errors point at the table header and a type error does not even
/// name the key. Only on that error path: an unknown key is the one the message names;
/// otherwise the culprit is the first key, searched depth first, whose removal makes the error
/// go away or become "missing field `key`".
fn table_culprit(text: &str) -> Option<String> {
    let doc: toml::Table = toml::from_str(text).ok()?;
    let checks: [(&str, DeserialiseError); 2] = [
        ("plant", |t| {
            PlantTable::deserialize(toml::Value::Table(t.clone())).err()
        }),
        ("controller", |t| {
            ControllerTable::deserialize(toml::Value::Table(t.clone())).err()
        }),
    ];
    checks.iter().find_map(|(name, fails)| {
        let table = doc.get(*name)?.as_table()?;
        let error = fails(table)?.to_string();
        if let Some(unknown) = error
            .split("unknown field `")
            .nth(1)
            .and_then(|rest| rest.split('`').next())
        {
            if let Some(path) = key_path(table, unknown) {
                return Some(format!("{name}.{path}"));
            }
        }
        culprit_below(table, table, &[], *fails).map(|path| format!("{name}.{path}"))
    })
}

/// The error deserialising a table gives, if any.
type DeserialiseError = fn(&toml::Table) -> Option<toml::de::Error>;

/// The dotted path of the first key named `key` in `table`, depth first.
fn key_path(table: &toml::Table, key: &str) -> Option<String> {
    if table.contains_key(key) {
        return Some(key.to_string());
    }
    table.iter().find_map(|(name, value)| {
        key_path(value.as_table()?, key).map(|below| format!("{name}.{below}"))
    })
}

/// The deepest key under `prefix` whose removal from `root` fixes the error (see
/// [`table_culprit`]).
fn culprit_below(
    root: &toml::Table,
    table: &toml::Table,
    prefix: &[&str],
    fails: DeserialiseError,
) -> Option<String> {
    table
        .iter()
        .filter(|(k, _)| *k != "kind")
        .find_map(|(key, value)| {
            let mut path = prefix.to_vec();
            path.push(key);
            let mut without = root.clone();
            remove_path(&mut without, &path);
            let fixed = match fails(&without) {
                None => true,
                Some(e) => e.to_string().contains(&format!("missing field `{key}`")),
            };
            if !fixed {
                return None;
            }
            let deeper = value
                .as_table()
                .and_then(|inner| culprit_below(root, inner, &path, fails));
            Some(deeper.unwrap_or_else(|| path.join(".")))
        })
}

fn remove_path(table: &mut toml::Table, path: &[&str]) {
    match path {
        [last] => {
            table.remove(*last);
        }
        [first, rest @ ..] => {
            if let Some(inner) = table.get_mut(*first).and_then(toml::Value::as_table_mut) {
                remove_path(inner, rest);
            }
        }
        [] => {}
    }
}

/// 1-based line of a dotted key (`valve.damping_ratio`) in TOML text, if it is written there.
pub(crate) fn line_of_key(text: &str, dotted_key: &str) -> Option<usize> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    let mut item = doc.as_item();
    for part in dotted_key.split('.') {
        // `participant.1.name`: the second `[[participant]]` table.
        item = match part.parse::<usize>() {
            Ok(index) => item.get(index)?,
            Err(_) => item.get(part)?,
        };
    }
    let span = item.span()?;
    Some(text[..span.start].matches('\n').count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_default_scenario() {
        let s = Scenario::parse("", "test").unwrap();
        assert_eq!(s.bus.rate_hz, 1000.0);
        assert_eq!(s.steps(), 625);
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let err = Scenario::parse(
            "duration_s = 1.0\n[bus]\nrate_hz = 1000.0\nspeed = 3\n",
            "t.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("speed"), "{err}");
        assert!(err.contains("line 4"), "{err}");
    }

    #[test]
    fn wrong_type_is_named_with_its_line() {
        let err = Scenario::parse("\nduration_s = \"long\"\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("duration_s"), "{err}");
        assert!(err.contains("line 2"), "{err}");
    }

    #[test]
    fn negative_rate_is_refused_with_key_and_line() {
        let err = Scenario::parse("[bus]\n\nrate_hz = -5.0\n", "t.toml").unwrap_err();
        match err {
            ScenarioError::Invalid { key, line, .. } => {
                assert_eq!(key, "bus.rate_hz");
                assert_eq!(line, Some(3));
            }
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn controller_type_errors_and_unknown_keys_name_the_key_and_line() {
        let text = "[controller]\nkind = \"pid\"\nki = 0.8\nkp = \"x\"\n";
        match Scenario::parse(text, "t.toml").unwrap_err() {
            ScenarioError::Invalid {
                key, line, message, ..
            } => {
                assert_eq!(key, "controller.kp");
                assert_eq!(line, Some(4));
                assert!(message.contains("invalid type"), "{message}");
            }
            other => panic!("unexpected {other}"),
        }
        let text = "[controller]\nkind = \"pid\"\nkp = 0.1\nkii = 0.8\n";
        match Scenario::parse(text, "t.toml").unwrap_err() {
            ScenarioError::Invalid { key, line, .. } => {
                assert_eq!(key, "controller.kii");
                assert_eq!(line, Some(4));
            }
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn plant_errors_name_the_nested_key_and_line() {
        let text = "[plant]\nfidelity = \"nonlinear\"\n\n[plant.nonlinear]\nbulk = 3.0\n";
        match Scenario::parse(text, "t.toml").unwrap_err() {
            ScenarioError::Invalid { key, line, .. } => {
                assert_eq!((key.as_str(), line), ("plant.nonlinear.bulk", Some(5)));
            }
            other => panic!("unexpected {other}"),
        }
        let text = "[plant]\nfidelity = 3\n";
        match Scenario::parse(text, "t.toml").unwrap_err() {
            ScenarioError::Invalid { key, line, .. } => {
                assert_eq!((key.as_str(), line), ("plant.fidelity", Some(2)));
            }
            other => panic!("unexpected {other}"),
        }
        let err = Scenario::parse("[plant]\nkind = \"python\"\n", "t.toml").unwrap_err();
        assert!(
            err.to_string().contains("the only kind is \"fmu\""),
            "{err}"
        );
    }

    #[test]
    fn fmu_tables_keep_their_keys_through_serialisation() {
        let table = "kind = \"fmu\"\npath = \"m.fmu\"\ninputs = { velocity = \"v\" }\n";
        let controller: ControllerTable = toml::from_str(table).unwrap();
        let ControllerTable::Fmu(fmu) = &controller else {
            panic!("{controller:?}")
        };
        assert_eq!(fmu.inputs["velocity"], "v");
        let text = toml::to_string(&controller).unwrap();
        assert_eq!(
            toml::from_str::<ControllerTable>(&text).unwrap(),
            controller
        );
        let plant: PlantTable = toml::from_str(&format!("fidelity = \"linear\"\n{table}")).unwrap();
        assert_eq!(plant.fmu.as_ref(), Some(fmu));
        let again: PlantTable = toml::from_str(&toml::to_string(&plant).unwrap()).unwrap();
        assert_eq!(again.fmu, plant.fmu);
        let extra = format!("{table}kp = 0.1\n");
        let err = toml::from_str::<ControllerTable>(&extra).unwrap_err();
        assert!(err.to_string().contains("unknown field `kp`"), "{err}");
    }

    #[test]
    fn tick_counter_overflow_is_refused() {
        let err = Scenario::parse("duration_s = 1e300\n", "t.toml").unwrap_err();
        assert!(err.to_string().contains("u64"), "{err}");
    }

    #[test]
    fn transport_delay_in_seconds_rounds_to_ticks() {
        let s = Scenario::parse(
            "[bus]\nrate_hz = 1000.0\ntransport_delay_s = 0.0026\ntransport_delay_ticks = 1\n",
            "t",
        )
        .unwrap();
        assert_eq!(s.transport_delay_ticks(), 4);
    }
}
