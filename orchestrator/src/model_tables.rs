//! The scenario's `[plant]` and `[controller]` tables: our plant and control laws, or with
//! `kind = "fmu"` a co-simulation FMU in their place (docs/fmi.md, "Import").

use std::ops::{Deref, DerefMut};

use imp_controller::ControllerConfig;
use imp_participants::fmu::FmuConfig;
use imp_plant::PlantConfig;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The keys of an FMU table besides `kind`.
const FMU_KEYS: [&str; 5] = ["path", "preload", "inputs", "outputs", "parameters"];

/// `[plant]`: the plant library's configuration, and with `kind = "fmu"` the FMU that runs as
/// the plant. The configuration stays the nominal model of the run either way: the Start
/// message's time constant and command ranges, the sampling check and the summary come from it.
#[derive(Debug, Clone, Default)]
pub struct PlantTable {
    pub model: PlantConfig,
    pub fmu: Option<FmuConfig>,
}

impl Deref for PlantTable {
    type Target = PlantConfig;
    fn deref(&self) -> &PlantConfig {
        &self.model
    }
}

impl DerefMut for PlantTable {
    fn deref_mut(&mut self) -> &mut PlantConfig {
        &mut self.model
    }
}

/// Splits `kind = "fmu"` and the FMU keys off `table`; `None` without a `kind`.
fn split_fmu(table: &mut toml::Table, name: &str) -> Result<Option<FmuConfig>, String> {
    match table.remove("kind") {
        None => Ok(None),
        Some(toml::Value::String(kind)) if kind == "fmu" => {
            let fmu: toml::Table = FMU_KEYS
                .iter()
                .filter_map(|key| table.remove(*key).map(|value| (key.to_string(), value)))
                .collect();
            FmuConfig::deserialize(toml::Value::Table(fmu))
                .map(Some)
                .map_err(|e| e.to_string())
        }
        Some(other) => Err(format!(
            "unknown {name} kind {other}: the only kind is \"fmu\" (without `kind`, the {name} is ours)"
        )),
    }
}

impl<'de> Deserialize<'de> for PlantTable {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let mut table = toml::Table::deserialize(deserializer)?;
        let fmu = split_fmu(&mut table, "plant").map_err(D::Error::custom)?;
        let model = PlantConfig::deserialize(toml::Value::Table(table))
            .map_err(|e| D::Error::custom(e.to_string()))?;
        Ok(PlantTable { model, fmu })
    }
}

/// The FMU keys with their `kind`, as they are written in the scenario.
#[derive(Serialize)]
struct FmuKeys<'a> {
    kind: &'static str,
    #[serde(flatten)]
    fmu: &'a FmuConfig,
}

impl Serialize for PlantTable {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Flat<'a> {
            #[serde(flatten)]
            fmu: Option<FmuKeys<'a>>,
            #[serde(flatten)]
            model: &'a PlantConfig,
        }
        Flat {
            fmu: self.fmu.as_ref().map(|fmu| FmuKeys { kind: "fmu", fmu }),
            model: &self.model,
        }
        .serialize(serializer)
    }
}

/// `[controller]`: one of our control laws, or an FMU.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerTable {
    Law(ControllerConfig),
    Fmu(FmuConfig),
}

impl Default for ControllerTable {
    fn default() -> Self {
        ControllerTable::Law(ControllerConfig::default())
    }
}

impl From<ControllerConfig> for ControllerTable {
    fn from(law: ControllerConfig) -> Self {
        ControllerTable::Law(law)
    }
}

impl ControllerTable {
    /// The `kind` tag.
    pub fn kind(&self) -> &'static str {
        match self {
            ControllerTable::Law(law) => law.kind(),
            ControllerTable::Fmu(_) => "fmu",
        }
    }

    /// Our control law, `None` for an FMU.
    pub fn law(&self) -> Option<&ControllerConfig> {
        match self {
            ControllerTable::Law(law) => Some(law),
            ControllerTable::Fmu(_) => None,
        }
    }
}

impl<'de> Deserialize<'de> for ControllerTable {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let table = toml::Table::deserialize(deserializer)?;
        if table.get("kind").and_then(toml::Value::as_str) == Some("fmu") {
            let mut table = table;
            let fmu = split_fmu(&mut table, "controller").map_err(D::Error::custom)?;
            if let Some(key) = table.keys().next() {
                return Err(D::Error::custom(format!(
                    "unknown field `{key}`, expected one of `kind`, {}",
                    FMU_KEYS.map(|k| format!("`{k}`")).join(", ")
                )));
            }
            return Ok(ControllerTable::Fmu(fmu.expect("kind is fmu")));
        }
        ControllerConfig::deserialize(toml::Value::Table(table))
            .map(ControllerTable::Law)
            .map_err(|e| D::Error::custom(e.to_string()))
    }
}

impl Serialize for ControllerTable {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            ControllerTable::Law(law) => law.serialize(serializer),
            ControllerTable::Fmu(fmu) => FmuKeys { kind: "fmu", fmu }.serialize(serializer),
        }
    }
}
