//! `KEY=VALUE` settings of a scenario, applied to its TOML tree rather than to the parsed
//! struct, so every key the scenario format knows can be set without a hand-written match per
//! key, and the result goes through the same deserialisation and validation as a file.

use crate::scenario::{Scenario, ScenarioError};
use std::fmt;
use std::str::FromStr;

/// One dotted key (`bus.transport_delay_s`, `controller.kp`) and the TOML value it gets.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub key: String,
    pub value: toml::Value,
}

/// Why settings could not be applied.
#[derive(Debug, thiserror::Error)]
pub enum OverrideError {
    #[error("`{0}`: expected KEY=VALUE (e.g. bus.transport_delay_s=0.002)")]
    Syntax(String),
    #[error("{origin}: cannot set `{key}`: {message}")]
    Key {
        origin: String,
        key: String,
        message: String,
    },
    /// A value out of range, reported without the line number of the regenerated text.
    #[error("{origin}: invalid `{key}`: {message}")]
    Invalid {
        origin: String,
        key: String,
        message: String,
    },
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

impl FromStr for Override {
    type Err = OverrideError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (key, value) = text
            .split_once('=')
            .filter(|(key, value)| !key.trim().is_empty() && !value.trim().is_empty())
            .ok_or_else(|| OverrideError::Syntax(text.to_string()))?;
        Ok(Override {
            key: key.trim().to_string(),
            value: parse_value(value.trim()),
        })
    }
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.key, self.value)
    }
}

/// A TOML literal (`3` integer, `0.5` float, `true`, `[1, 2]`); anything else is a string, so
/// `bus.pacing=afap` needs no quotes.
pub fn parse_value(text: &str) -> toml::Value {
    format!("value = {text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut table| table.remove("value"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

/// The scenario in `text` (named `origin` in errors) with `overrides` applied in order. Each
/// override is checked on its own, so an unknown key or a wrong type names the override at
/// fault; the result is then parsed and validated like a scenario file.
pub fn apply_overrides(
    text: &str,
    origin: &str,
    overrides: &[Override],
) -> Result<Scenario, OverrideError> {
    overridden(text, origin, overrides).map(|(scenario, _)| scenario)
}

/// [`apply_overrides`], and the scenario file it makes: for a run whose participants read the
/// scenario themselves.
pub fn overridden_text(
    text: &str,
    origin: &str,
    overrides: &[Override],
) -> Result<String, OverrideError> {
    overridden(text, origin, overrides).map(|(_, text)| text)
}

/// [`apply_overrides`] and [`overridden_text`] at once.
pub(crate) fn overridden(
    text: &str,
    origin: &str,
    overrides: &[Override],
) -> Result<(Scenario, String), OverrideError> {
    Scenario::parse(text, origin)?;
    let mut tree: toml::Table =
        text.parse()
            .map_err(|e: toml::de::Error| ScenarioError::Parse {
                path: origin.to_string(),
                message: e.message().to_string(),
            })?;
    for o in overrides {
        let key_error = |message: String| OverrideError::Key {
            origin: origin.to_string(),
            key: o.key.clone(),
            message,
        };
        set(&mut tree, &o.key, o.value.clone()).map_err(key_error)?;
        toml::Value::Table(tree.clone())
            .try_into::<Scenario>()
            .map_err(|e| key_error(e.message().to_string()))?;
    }
    let described = overrides
        .iter()
        .map(Override::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    let text = toml::to_string(&tree).expect("a TOML table serialises");
    let scenario =
        Scenario::parse(&text, &format!("{origin} with {described}")).map_err(|e| match e {
            ScenarioError::Invalid {
                path, key, message, ..
            } => OverrideError::Invalid {
                origin: path,
                key,
                message,
            },
            other => other.into(),
        })?;
    Ok((scenario, text))
}

/// Sets `dotted_key` in `tree`, creating the tables on the way. `NAME.KEY` where NAME is the
/// name of a `[[participant]]` table (and no top-level key of the scenario) sets KEY of that
/// participant; `NAME.parameters.VARIABLE` sets an `fmu` participant's start value, VARIABLE
/// taken whole (FMU variable names have dots of their own).
fn set(tree: &mut toml::Table, dotted_key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = dotted_key.split('.').collect();
    if parts.iter().any(|part| part.is_empty()) {
        return Err("empty key segment".into());
    }
    if let Some(participant) = participant_table(tree, parts[0]) {
        return match &parts[1..] {
            [] => Err(format!(
                "`{}` is a participant: set one of its keys",
                parts[0]
            )),
            ["parameters", variable @ ..] if !variable.is_empty() => {
                let name = variable.join(".");
                set_in(participant, &["parameters", &name], value)
            }
            keys => set_in(participant, keys, value),
        };
    }
    set_in(tree, &parts, value)
}

/// The `[[participant]]` table named `name`, unless the scenario has a top-level key `name`
/// (`controller.kp` is the `[controller]` law's, whatever the participants are called).
fn participant_table<'a>(tree: &'a mut toml::Table, name: &str) -> Option<&'a mut toml::Table> {
    if tree.contains_key(name) {
        return None;
    }
    tree.get_mut("participant")?
        .as_array_mut()?
        .iter_mut()
        .filter_map(toml::Value::as_table_mut)
        .find(|table| table.get("name").and_then(toml::Value::as_str) == Some(name))
}

/// Sets the key `parts` (tables, then the value's key) in `table`.
fn set_in(table: &mut toml::Table, parts: &[&str], value: toml::Value) -> Result<(), String> {
    let (last, tables) = parts.split_last().expect("split yields at least one part");
    let mut table = table;
    for (depth, part) in tables.iter().enumerate() {
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{}` is a value, not a table", parts[..=depth].join(".")))?;
    }
    table.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const PI: &str = "duration_s = 0.625\n[valve]\npreset = \"slow\"\n\
                      [controller]\nkind = \"pid\"\nkp = 0.12\nki = 0.8\n";

    fn overrides(texts: &[&str]) -> Vec<Override> {
        texts.iter().map(|t| t.parse().unwrap()).collect()
    }

    #[test]
    fn values_are_toml_literals_or_strings() {
        assert_eq!(parse_value("3"), toml::Value::Integer(3));
        assert_eq!(parse_value("0.5"), toml::Value::Float(0.5));
        assert_eq!(parse_value("afap"), toml::Value::String("afap".into()));
        assert!("no-equals-sign".parse::<Override>().is_err());
        assert!("key=".parse::<Override>().is_err());
    }

    #[test]
    fn overrides_set_existing_and_new_tables() {
        let scenario = apply_overrides(
            PI,
            "pi.toml",
            &overrides(&[
                "controller.kp=0.3",
                "bus.transport_delay_ticks=4",
                "bus.pacing=afap",
                "valve.dead_time_s=0.02",
            ]),
        )
        .unwrap();
        let toml::Value::Table(controller) = toml::Value::try_from(&scenario.controller).unwrap()
        else {
            panic!("controller serialises to a table")
        };
        assert_eq!(controller["kp"].as_float(), Some(0.3));
        assert_eq!(scenario.transport_delay_ticks(), 4);
        assert_eq!(scenario.bus.pacing, crate::scenario::Pacing::Afap);
        assert_eq!(scenario.valve.dead_time_s, Some(0.02));
    }

    #[test]
    fn an_unknown_key_is_named() {
        let error = apply_overrides(PI, "pi.toml", &overrides(&["controller.kpp=1"]))
            .unwrap_err()
            .to_string();
        assert!(error.contains("`controller.kpp`"), "{error}");
        assert!(error.contains("unknown field `kpp`"), "{error}");
        let error = apply_overrides(PI, "pi.toml", &overrides(&["bus.speed=1"]))
            .unwrap_err()
            .to_string();
        assert!(error.contains("`bus.speed`"), "{error}");
        let error = apply_overrides(PI, "pi.toml", &overrides(&["duration_s.x=1"]))
            .unwrap_err()
            .to_string();
        assert!(error.contains("`duration_s` is a value"), "{error}");
    }

    #[test]
    fn overridden_values_are_validated() {
        let error = apply_overrides(PI, "pi.toml", &overrides(&["bus.rate_hz=-1.0"]))
            .unwrap_err()
            .to_string();
        assert!(error.contains("bus.rate_hz"), "{error}");
        assert!(
            error.starts_with("pi.toml with bus.rate_hz=-1.0: invalid `bus.rate_hz`"),
            "{error}"
        );
    }

    #[test]
    fn a_participant_is_set_by_its_name() {
        let system = format!(
            "{PI}[[participant]]\nname = \"plant\"\nkind = \"imp-plant\"\n\
             [[participant]]\nname = \"sensor\"\nkind = \"sensor\"\ntime_constant_s = 0.002\n\
             [[participant]]\nname = \"controller\"\nkind = \"controller\"\n\
             [[connection]]\nfrom = \"plant.velocity\"\nto = [\"sensor.input\"]\n\
             [[connection]]\nfrom = \"sensor.output\"\nto = [\"controller.velocity\"]\n\
             [[connection]]\nfrom = \"plant.reference\"\nto = [\"controller.reference\"]\n\
             [[connection]]\nfrom = \"controller.command\"\nto = [\"plant.command\"]\n"
        );
        let text = overridden_text(
            &system,
            "sensor.toml",
            &overrides(&["sensor.time_constant_s=0.01", "controller.kp=0.3"]),
        )
        .unwrap();
        let tree: toml::Table = text.parse().unwrap();
        let sensor = &tree["participant"].as_array().unwrap()[1];
        assert_eq!(sensor["time_constant_s"].as_float(), Some(0.01));
        // `controller` is the scenario's [controller] law, not the participant of that name.
        assert_eq!(tree["controller"]["kp"].as_float(), Some(0.3));
        let error = apply_overrides(&system, "sensor.toml", &overrides(&["sensor.speed=1"]))
            .unwrap_err()
            .to_string();
        assert!(error.contains("`sensor.speed`"), "{error}");
    }
}
