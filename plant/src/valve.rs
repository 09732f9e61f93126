//! Inlet-metering valve, eqs 5.24-5.27 and Table 5.2, in nondimensional command units:
//! ẍ + 2ζω_n ẋ + ω_n² x = ω_n² g u(t − t_d), Â_v = clamp(x, 0, 1).
//!
//! Two limits act, where the rig has them: the valve driver accepts inputs in its voltage range
//! (the command range; §4.2 drives the valve with 0-5 V), and the area saturates at [0, A_max]
//! (§6.5.1). A command above the static inverse 1/g is legal: the lag and dead time filter it
//! and the area clamp acts on the valve output.

use serde::{Deserialize, Serialize};

use crate::config::{check, PlantConfigError};

/// Static gain of eq 5.27, g = k_v k_s V_r / A_r = 3.75e-6 · 0.72 · 3.7 / 8.125e-6 (Tables 5.1,
/// 5.2): command 1 (= V_r) opens the valve to g·A_r.
pub const DISSERTATION_VALVE_GAIN: f64 = 3.75e-6 * 0.72 * 3.7 / (6.5e-6 / 0.8);

/// V_r of eq 5.27 and Table 5.1: the valve command is V̂_in = V_in/V_r.
pub const REFERENCE_INPUT_VOLTAGE_V: f64 = 3.7;

/// Named valve set-ups.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValvePreset {
    /// No dynamics, gain 1: the command is the area (the §5.4.1 designs).
    #[default]
    None,
    /// The test-rig valve: ω_n = 85 rad/s, ζ = 0.8, t_d = 15 ms (Tables 5.1, 5.2).
    Slow,
    /// The "extremely fast" valve of §5.4.2.2: ω_n = 8500 rad/s, ζ = 0.8, t_d = τ/100.
    Fast,
    /// All four parameters given explicitly.
    Custom,
}

/// `[valve]` table: a preset, any of whose fields may be overridden.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValveConfig {
    pub preset: ValvePreset,
    pub natural_frequency_rad_s: Option<f64>,
    pub damping_ratio: Option<f64>,
    pub dead_time_s: Option<f64>,
    /// g: area per unit command.
    pub static_gain: Option<f64>,
    /// [V_min, V_max] [V] the valve driver accepts; commands are clamped to it divided by V_r.
    /// Absent: no clamp (the dissertation's simulations have none). Only for valves with a
    /// driver (not `none`, whose command is the area).
    pub driver_range_v: Option<[f64; 2]>,
}

/// Second-order lag of eq 5.24.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveLag {
    pub natural_frequency_rad_s: f64,
    pub damping_ratio: f64,
}

/// A resolved valve: what the plant integrates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Valve {
    /// `None`: the area follows the (delayed) command instantly.
    pub lag: Option<ValveLag>,
    pub dead_time_s: f64,
    pub static_gain: f64,
    /// Nondimensional command range [V̂_min, V̂_max] the driver accepts: (−∞, ∞) without a
    /// `driver_range_v`; `none`: [0, 1/g], the area saturation itself.
    pub command_range: (f64, f64),
}

impl ValveConfig {
    /// Applies the overrides to the preset; `time_constant_s` (τ) sets the fast valve's t_d.
    pub fn resolve(&self, time_constant_s: f64) -> Result<Valve, PlantConfigError> {
        let (lag, dead_time_s, static_gain) = match self.preset {
            ValvePreset::None => {
                if self.natural_frequency_rad_s.is_some() || self.damping_ratio.is_some() {
                    return Err(PlantConfigError::Inconsistent {
                        key: "valve.preset".into(),
                        reason: "preset `none` has no dynamics; use `custom` to give ω_n and ζ",
                    });
                }
                if self.driver_range_v.is_some() {
                    return Err(PlantConfigError::Inconsistent {
                        key: "valve.driver_range_v".into(),
                        reason: "preset `none` has no driver: its command is the area itself",
                    });
                }
                (None, 0.0, 1.0)
            }
            ValvePreset::Slow => (self.lag(85.0, 0.8), 0.015, DISSERTATION_VALVE_GAIN),
            ValvePreset::Fast => (
                self.lag(8500.0, 0.8),
                time_constant_s / 100.0,
                DISSERTATION_VALVE_GAIN,
            ),
            ValvePreset::Custom => {
                let (Some(w), Some(z), Some(_), Some(_)) = (
                    self.natural_frequency_rad_s,
                    self.damping_ratio,
                    self.dead_time_s,
                    self.static_gain,
                ) else {
                    return Err(PlantConfigError::Inconsistent {
                        key: "valve".into(),
                        reason: "preset `custom` needs natural_frequency_rad_s, damping_ratio, \
                                 dead_time_s and static_gain",
                    });
                };
                (self.lag(w, z), 0.0, 0.0)
            }
        };
        let static_gain = self.static_gain.unwrap_or(static_gain);
        let command_range = match (lag, self.driver_range_v) {
            (None, _) => (0.0, 1.0 / static_gain),
            (Some(_), None) => (f64::NEG_INFINITY, f64::INFINITY),
            (Some(_), Some([low, high])) => {
                check::finite("valve.driver_range_v", low)?;
                check::finite("valve.driver_range_v", high)?;
                if low >= high {
                    return Err(PlantConfigError::Inconsistent {
                        key: "valve.driver_range_v".into(),
                        reason: "the lower voltage must be below the upper one",
                    });
                }
                (
                    low / REFERENCE_INPUT_VOLTAGE_V,
                    high / REFERENCE_INPUT_VOLTAGE_V,
                )
            }
        };
        let valve = Valve {
            lag,
            dead_time_s: self.dead_time_s.unwrap_or(dead_time_s),
            static_gain,
            command_range,
        };
        valve.validate()?;
        Ok(valve)
    }

    fn lag(&self, natural_frequency_rad_s: f64, damping_ratio: f64) -> Option<ValveLag> {
        Some(ValveLag {
            natural_frequency_rad_s: self
                .natural_frequency_rad_s
                .unwrap_or(natural_frequency_rad_s),
            damping_ratio: self.damping_ratio.unwrap_or(damping_ratio),
        })
    }
}

impl Valve {
    fn validate(&self) -> Result<(), PlantConfigError> {
        if let Some(lag) = self.lag {
            check::positive("valve.natural_frequency_rad_s", lag.natural_frequency_rad_s)?;
            check::positive("valve.damping_ratio", lag.damping_ratio)?;
        }
        check::non_negative("valve.dead_time_s", self.dead_time_s)?;
        check::positive("valve.static_gain", self.static_gain)
    }

    /// Commands in [0, 1/g] span the area range [0, 1] (= [0, A_max]) in steady state: beyond
    /// them the area is saturated once the lag has settled.
    pub fn area_limit_command_range(&self) -> (f64, f64) {
        (0.0, 1.0 / self.static_gain)
    }

    /// Â_v from the spool state x (saturation acts on the area output only).
    pub fn area(position: f64) -> f64 {
        position.clamp(0.0, 1.0)
    }

    /// d/dt of (x, ẋ) [1/s] under the delayed command u (zero for the lag-free valve, whose
    /// x is set to g·u directly by the plant).
    pub fn derivative(&self, position: f64, rate: f64, command: f64) -> (f64, f64) {
        match self.lag {
            None => (0.0, 0.0),
            Some(ValveLag {
                natural_frequency_rad_s: w,
                damping_ratio: zeta,
            }) => (
                rate,
                w * w * (self.static_gain * command - position) - 2.0 * zeta * w * rate,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dissertation_gain_matches_eq_5_27() {
        assert!((DISSERTATION_VALVE_GAIN - 1.2295).abs() < 1e-4);
    }

    #[test]
    fn overrides_apply_to_the_preset() {
        let config = ValveConfig {
            preset: ValvePreset::Fast,
            damping_ratio: Some(0.5),
            ..ValveConfig::default()
        };
        let valve = config.resolve(0.0625).unwrap();
        assert_eq!(valve.lag.unwrap().damping_ratio, 0.5);
        assert_eq!(valve.lag.unwrap().natural_frequency_rad_s, 8500.0);
        assert!((valve.dead_time_s - 0.000625).abs() < 1e-15);
    }

    #[test]
    fn custom_needs_every_field_and_positive_damping() {
        let partial = ValveConfig {
            preset: ValvePreset::Custom,
            natural_frequency_rad_s: Some(100.0),
            ..ValveConfig::default()
        };
        assert!(partial.resolve(0.0625).is_err());
        let negative = ValveConfig {
            preset: ValvePreset::Slow,
            damping_ratio: Some(0.0),
            ..ValveConfig::default()
        };
        let err = negative.resolve(0.0625).unwrap_err().to_string();
        assert!(err.contains("valve.damping_ratio"), "{err}");
    }
}
