//! The FMU's variables, generated from the plant library's own configuration types: every
//! number in `PlantConfig`'s `linear` and `nonlinear` tables becomes a parameter named by its
//! scenario key, with its default as start value. The model description and the runtime both
//! read this one catalogue, so they cannot drift apart.

use std::sync::OnceLock;

use imp_plant::{Fidelity, PlantConfig, PlantOutput, Signal, ValveConfig, ValvePreset};
use serde_json::Value;

/// Where a variable's value lives.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// The independent variable `time` [s].
    Time,
    Input(Input),
    Output(Output),
    /// A Float64 parameter stored at `pointer` in the JSON form of `PlantConfig`.
    Float {
        pointer: String,
        unit: Option<&'static str>,
        start: f64,
    },
    /// An FMI 3.0 enumeration (accessed as Int64): the item index of a serde-named enum stored
    /// at `pointer` in the JSON form of `PlantConfig`.
    Enumeration {
        pointer: &'static str,
        type_name: &'static str,
        items: Vec<String>,
        start: usize,
    },
}

/// The inputs, held over each communication step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// Nondimensional valve command (the bus command).
    Command,
    /// F̂ = F/(P_dr A_A), added to the built-in disturbance step.
    LoadForceHat,
}

/// The outputs: one `PlantOutput` field each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    Velocity,
    Pressure,
    ValveArea,
    Position,
    Disturbance,
    ShaftTorque,
    HydraulicPower,
    PumpEfficiency,
}

impl Output {
    pub fn read(self, output: &PlantOutput) -> f64 {
        match self {
            Output::Velocity => output.velocity,
            Output::Pressure => output.pressure,
            Output::ValveArea => output.valve_area,
            Output::Position => output.position,
            Output::Disturbance => output.disturbance,
            Output::ShaftTorque => output.shaft_torque_nm,
            Output::HydraulicPower => output.hydraulic_power_w,
            Output::PumpEfficiency => output.pump_efficiency,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    /// The index of the variable in the catalogue.
    pub value_reference: u32,
    pub description: String,
    pub kind: Kind,
}

impl Variable {
    /// Parameters that may change between communication steps (Float64 parameters); the
    /// fidelity and the valve preset choose the model and are fixed after initialisation.
    pub fn is_tunable(&self) -> bool {
        matches!(self.kind, Kind::Float { .. })
    }

    /// The value the variable holds before anything is set (inputs and parameters).
    pub fn start(&self) -> Option<f64> {
        match &self.kind {
            Kind::Input(_) => Some(0.0),
            Kind::Float { start, .. } => Some(*start),
            Kind::Enumeration { start, .. } => Some(*start as f64),
            Kind::Time | Kind::Output(_) => None,
        }
    }
}

/// Why the catalogue could not be generated (a configuration field without a known unit).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("configuration field `{0}` has no unit suffix this FMU knows: add it to UNIT_SUFFIXES or DIMENSIONLESS")]
pub struct UnknownUnit(pub String);

/// Unit suffixes of the configuration's field names (longest first) and their FMI unit names
/// (declared in the model description's UnitDefinitions).
pub const UNIT_SUFFIXES: [(&str, &str); 13] = [
    ("_m3_per_pa_s", "m3/(Pa.s)"),
    ("_n_s_per_m", "N.s/m"),
    ("_kg_per_m3", "kg/m3"),
    ("_m3_per_rad", "m3/rad"),
    ("_m_per_s", "m/s"),
    ("_rad_s", "rad/s"),
    ("_rpm", "rpm"),
    ("_m3", "m3"),
    ("_m2", "m2"),
    ("_pa", "Pa"),
    ("_kg", "kg"),
    ("_nm", "N.m"),
    ("_s", "s"),
];

/// Field names (or prefixes/suffixes) that are dimensionless by construction.
fn dimensionless(field: &str) -> bool {
    field.ends_with("_hat")
        || field.starts_with("xi_")
        || matches!(
            field,
            "force_efficiency" | "discharge_coefficient" | "damping_ratio" | "static_gain"
        )
}

fn unit_of(field: &str) -> Result<Option<&'static str>, UnknownUnit> {
    if dimensionless(field) {
        return Ok(None);
    }
    UNIT_SUFFIXES
        .iter()
        .find(|(suffix, _)| field.ends_with(suffix))
        .map(|(_, unit)| Some(*unit))
        .ok_or_else(|| UnknownUnit(field.to_owned()))
}

/// The FMU's default configuration: the plant library's defaults, no reference (the FMU has
/// no reference output), and a disturbance step of amplitude 0 at t = 0 (the load comes in
/// through `load_force_hat`; the step is kept for scenarios that want the built-in one).
pub fn default_config() -> PlantConfig {
    PlantConfig {
        reference: Signal::None,
        disturbance: Signal::Step {
            amplitude: 0.0,
            start_s: Some(0.0),
        },
        ..PlantConfig::default()
    }
}

/// The scenario key of a JSON pointer into `PlantConfig` (`/linear/xi_1` → `plant.linear.xi_1`,
/// `/valve/damping_ratio` → `valve.damping_ratio`): the FMU uses the scenario's names.
fn scenario_key(pointer: &str) -> String {
    let dotted = pointer.trim_start_matches('/').replace('/', ".");
    if dotted.starts_with("valve.") || dotted.starts_with("disturbance.") {
        dotted
    } else {
        format!("plant.{dotted}")
    }
}

/// Every numeric leaf under `value`, as (JSON pointer, value), in key order.
fn numeric_leaves(prefix: &str, value: &Value, leaves: &mut Vec<(String, f64)>) {
    match value {
        Value::Object(map) => {
            for (key, child) in map {
                numeric_leaves(&format!("{prefix}/{key}"), child, leaves);
            }
        }
        Value::Number(number) => leaves.push((prefix.to_owned(), number.as_f64().unwrap_or(0.0))),
        _ => {}
    }
}

fn serde_name<T: serde::Serialize>(value: T) -> String {
    match serde_json::to_value(value) {
        Ok(Value::String(name)) => name,
        other => panic!("enum does not serialise to a string: {other:?}"),
    }
}

/// Exhaustive: a new fidelity fails to compile here until it is exposed.
fn fidelity_index(fidelity: Fidelity) -> usize {
    match fidelity {
        Fidelity::Linear => 0,
        Fidelity::Nonlinear => 1,
    }
}

const FIDELITIES: [Fidelity; 2] = [Fidelity::Linear, Fidelity::Nonlinear];

fn preset_index(preset: ValvePreset) -> usize {
    match preset {
        ValvePreset::None => 0,
        ValvePreset::Slow => 1,
        ValvePreset::Fast => 2,
        ValvePreset::Custom => 3,
    }
}

const PRESETS: [ValvePreset; 4] = [
    ValvePreset::None,
    ValvePreset::Slow,
    ValvePreset::Fast,
    ValvePreset::Custom,
];

/// The variables in value-reference order.
pub fn catalogue() -> &'static [Variable] {
    static CATALOGUE: OnceLock<Vec<Variable>> = OnceLock::new();
    CATALOGUE
        .get_or_init(|| build_catalogue().expect("the plant configuration maps onto FMU variables"))
}

/// The value reference of the variable called `name` (the unit tests name variables).
#[cfg(test)]
pub(crate) fn reference_of(name: &str) -> u32 {
    catalogue()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

pub fn variable(value_reference: u32) -> Option<&'static Variable> {
    catalogue().get(value_reference as usize)
}

/// Builds the catalogue; fails if a configuration field has no known unit.
pub fn build_catalogue() -> Result<Vec<Variable>, UnknownUnit> {
    let defaults = default_config();
    let json = serde_json::to_value(&defaults).expect("PlantConfig serialises");
    let mut kinds: Vec<(String, String, Kind)> = vec![
        ("time".into(), "simulation time [s]".into(), Kind::Time),
        (
            "command".into(),
            "valve command, nondimensional: the valve area Â_v = A_v/A_r without a valve \
             (preset none), the voltage V̂_in = V_in/3.7 V with one; held over each step"
                .into(),
            Kind::Input(Input::Command),
        ),
        (
            "load_force_hat".into(),
            "external load F̂ = F/(P_dr A_A) [-], added to the disturbance step; held over each step"
                .into(),
            Kind::Input(Input::LoadForceHat),
        ),
    ];
    let outputs = [
        (
            Output::Velocity,
            "velocity",
            "piston velocity v̂ = v/v_r [-]",
        ),
        (
            Output::Pressure,
            "pressure",
            "discharge pressure: P̂_d = P_d/P_dr [-] (linear), P_d [Pa] (nonlinear)",
        ),
        (
            Output::ValveArea,
            "valve_area",
            "valve area: Â_v [-] (linear), A_v [m2] (nonlinear)",
        ),
        (
            Output::Position,
            "position",
            "piston position: ŷ = y/(v_r τ) [-] (linear), y [m] (nonlinear)",
        ),
        (
            Output::Disturbance,
            "disturbance",
            "load on the piston: F̂ [-] (linear), F [N] (nonlinear)",
        ),
        (
            Output::ShaftTorque,
            "shaft_torque_nm",
            "pump shaft torque, eq. 3.31 [N.m] (nonlinear; NaN for linear)",
        ),
        (
            Output::HydraulicPower,
            "hydraulic_power_w",
            "hydraulic power P_d Q_d [W] (nonlinear; NaN for linear)",
        ),
        (
            Output::PumpEfficiency,
            "pump_efficiency",
            "overall pump efficiency, eq. 3.32 [-] (nonlinear; NaN for linear)",
        ),
    ];
    for (output, name, description) in outputs {
        kinds.push((name.into(), description.into(), Kind::Output(output)));
    }
    kinds.push((
        scenario_key("/fidelity"),
        "linear: nondimensional model of eqs. 5.9/5.11 (plant.linear.*); nonlinear: SI model \
         with eq. 5.3 and the chapter-3 pump (plant.nonlinear.*)"
            .into(),
        Kind::Enumeration {
            pointer: "/fidelity",
            type_name: "Fidelity",
            items: FIDELITIES.map(serde_name).to_vec(),
            start: fidelity_index(defaults.fidelity),
        },
    ));
    kinds.push((
        scenario_key("/valve/preset"),
        "none: command is the area; slow: test-rig valve of Tables 5.1/5.2; fast: §5.4.2.2; \
         custom: valve.natural_frequency_rad_s, valve.damping_ratio, valve.dead_time_s, \
         valve.static_gain (ignored by the other presets)"
            .into(),
        Kind::Enumeration {
            pointer: "/valve/preset",
            type_name: "ValvePreset",
            items: PRESETS.map(serde_name).to_vec(),
            start: preset_index(defaults.valve.preset),
        },
    ));

    let mut leaves = Vec::new();
    numeric_leaves("/linear", &json["linear"], &mut leaves);
    numeric_leaves("/nonlinear", &json["nonlinear"], &mut leaves);
    for (pointer, start) in leaves {
        let used_by = if pointer.starts_with("/linear") {
            "linear"
        } else {
            "nonlinear"
        };
        let unit = unit_of(pointer.rsplit('/').next().unwrap_or_default())?;
        kinds.push((
            scenario_key(&pointer),
            format!("used when plant.fidelity = {used_by} (docs/physics.md)"),
            Kind::Float {
                pointer,
                unit,
                start,
            },
        ));
    }

    // The Table 5.2 valve: the custom preset starts from the slow (test-rig) valve's values.
    let rig_valve = ValveConfig {
        preset: ValvePreset::Slow,
        ..ValveConfig::default()
    }
    .resolve(defaults.time_constant_s())
    .expect("the slow preset resolves");
    let rig_lag = rig_valve.lag.expect("the slow valve has dynamics");
    let valve_fields = [
        ("natural_frequency_rad_s", rig_lag.natural_frequency_rad_s),
        ("damping_ratio", rig_lag.damping_ratio),
        ("dead_time_s", rig_valve.dead_time_s),
        ("static_gain", rig_valve.static_gain),
    ];
    for (field, start) in valve_fields {
        let pointer = format!("/valve/{field}");
        kinds.push((
            scenario_key(&pointer),
            "valve.preset = custom only (start: the Table 5.2 test-rig valve)".into(),
            Kind::Float {
                pointer,
                unit: unit_of(field)?,
                start,
            },
        ));
    }
    let Signal::Step {
        amplitude,
        start_s: Some(step_start_s),
    } = defaults.disturbance
    else {
        unreachable!("default_config has a step disturbance")
    };
    kinds.push((
        scenario_key("/disturbance/amplitude"),
        "built-in disturbance step F̂ [-] (added to load_force_hat)".into(),
        Kind::Float {
            pointer: "/disturbance/amplitude".into(),
            unit: None,
            start: amplitude,
        },
    ));
    kinds.push((
        scenario_key("/disturbance/start_s"),
        "time the built-in disturbance step switches on [s]".into(),
        Kind::Float {
            pointer: "/disturbance/start_s".into(),
            unit: unit_of("start_s")?,
            start: step_start_s,
        },
    ));
    kinds.push((
        scenario_key("/max_internal_step_s"),
        "upper bound on the RK4 step [s]; 0: the plant's default 0.1/ω_max".into(),
        Kind::Float {
            pointer: "/max_internal_step_s".into(),
            unit: unit_of("max_internal_step_s")?,
            start: defaults.max_internal_step_s.unwrap_or(0.0),
        },
    ));

    Ok(kinds
        .into_iter()
        .enumerate()
        .map(|(index, (name, description, kind))| Variable {
            name,
            value_reference: index as u32,
            description,
            kind,
        })
        .collect())
}

/// The plant configuration for the given values (indexed by value reference; inputs, time and
/// outputs ignored). Errors name the variable.
pub fn config_from_values(values: &[f64]) -> Result<PlantConfig, String> {
    let mut json = serde_json::to_value(default_config()).expect("PlantConfig serialises");
    for variable in catalogue() {
        let value = values[variable.value_reference as usize];
        match &variable.kind {
            Kind::Float { pointer, .. } => {
                let number = serde_json::Number::from_f64(value)
                    .ok_or_else(|| format!("`{}` = {value}: must be finite", variable.name))?;
                *json
                    .pointer_mut(pointer)
                    .expect("catalogue pointers exist in PlantConfig") = Value::Number(number);
            }
            Kind::Enumeration { pointer, items, .. } => {
                let item = items.get(value as usize).ok_or_else(|| {
                    format!(
                        "`{}` = {value}: not one of 0..{}",
                        variable.name,
                        items.len()
                    )
                })?;
                *json
                    .pointer_mut(pointer)
                    .expect("catalogue pointers exist in PlantConfig") =
                    Value::String(item.clone());
            }
            Kind::Time | Kind::Input(_) | Kind::Output(_) => {}
        }
    }
    if json["max_internal_step_s"].as_f64() == Some(0.0) {
        json["max_internal_step_s"] = Value::Null;
    }
    if json["valve"]["preset"] != Value::String(serde_name(ValvePreset::Custom)) {
        for field in [
            "natural_frequency_rad_s",
            "damping_ratio",
            "dead_time_s",
            "static_gain",
        ] {
            json["valve"][field] = Value::Null;
        }
    }
    serde_json::from_value(json).map_err(|e| format!("building the plant configuration: {e}"))
}

/// The start values of every variable, indexed by value reference (0 where there is none).
pub fn start_values() -> Vec<f64> {
    catalogue()
        .iter()
        .map(|variable| variable.start().unwrap_or(0.0))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_configuration_number_is_a_parameter_with_a_unit_decision() {
        let variables = build_catalogue().unwrap();
        let mut leaves = Vec::new();
        let json = serde_json::to_value(PlantConfig::default()).unwrap();
        numeric_leaves("/linear", &json["linear"], &mut leaves);
        numeric_leaves("/nonlinear", &json["nonlinear"], &mut leaves);
        assert!(leaves.len() > 25, "{leaves:?}");
        for (pointer, _) in leaves {
            let key = scenario_key(&pointer);
            assert!(
                variables.iter().any(|v| v.name == key),
                "{key} is not exposed"
            );
        }
        let bulk = variables
            .iter()
            .find(|v| v.name == "plant.nonlinear.bulk_modulus_pa")
            .unwrap();
        assert!(matches!(bulk.kind, Kind::Float { unit: Some("Pa"), start, .. } if start == 2e9));
    }

    #[test]
    fn an_unknown_unit_is_refused() {
        assert_eq!(
            unit_of("speed_furlongs"),
            Err(UnknownUnit("speed_furlongs".into()))
        );
        assert_eq!(unit_of("mass_kg"), Ok(Some("kg")));
        assert_eq!(
            unit_of("laminar_leakage_m3_per_pa_s"),
            Ok(Some("m3/(Pa.s)"))
        );
    }

    #[test]
    fn start_values_give_the_default_configuration() {
        assert_eq!(
            config_from_values(&start_values()).unwrap(),
            default_config()
        );
    }

    #[test]
    fn each_parameter_reaches_the_configuration() {
        for variable in catalogue() {
            let mut values = start_values();
            let changed = match &variable.kind {
                Kind::Float { start, .. } => start * 1.5 + 0.25,
                Kind::Enumeration { items, start, .. } => ((start + 1) % items.len()) as f64,
                _ => continue,
            };
            values[variable.value_reference as usize] = changed;
            // The custom valve fields act only under the custom preset.
            if variable.name.starts_with("valve.") && variable.name != "valve.preset" {
                let preset = catalogue()
                    .iter()
                    .find(|v| v.name == "valve.preset")
                    .unwrap();
                values[preset.value_reference as usize] = preset_index(ValvePreset::Custom) as f64;
                let mut reference = start_values();
                reference[preset.value_reference as usize] =
                    preset_index(ValvePreset::Custom) as f64;
                assert_ne!(
                    config_from_values(&values).unwrap(),
                    config_from_values(&reference).unwrap(),
                    "{}",
                    variable.name
                );
                continue;
            }
            assert_ne!(
                config_from_values(&values).unwrap(),
                default_config(),
                "{} has no effect",
                variable.name
            );
        }
    }
}
