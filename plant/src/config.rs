//! Plant configuration as read from a scenario file, with dissertation defaults and validation.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::pump::{rpm_to_rad_s, FlowCoefficients, ReferenceConditions, TorqueCoefficients};
use crate::signal::Signal;
use crate::valve::ValveConfig;

/// A physically meaningless configuration value, named by its scenario key.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlantConfigError {
    #[error("`{key}` = {value}: {requirement}")]
    OutOfRange {
        key: String,
        value: f64,
        requirement: &'static str,
    },
    #[error("`{key}`: {reason}")]
    Inconsistent { key: String, reason: &'static str },
}

impl PlantConfigError {
    /// The scenario key of the offending value (e.g. `plant.nonlinear.bulk_modulus_pa`).
    pub fn key(&self) -> &str {
        match self {
            PlantConfigError::OutOfRange { key, .. }
            | PlantConfigError::Inconsistent { key, .. } => key,
        }
    }
}

/// Range checks shared by every config type.
pub(crate) mod check {
    use super::PlantConfigError;

    fn out_of_range(key: &str, value: f64, requirement: &'static str) -> PlantConfigError {
        PlantConfigError::OutOfRange {
            key: key.to_owned(),
            value,
            requirement,
        }
    }

    pub fn finite(key: &str, value: f64) -> Result<(), PlantConfigError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(out_of_range(key, value, "must be finite"))
        }
    }

    pub fn positive(key: &str, value: f64) -> Result<(), PlantConfigError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(out_of_range(key, value, "must be positive and finite"))
        }
    }

    pub fn non_negative(key: &str, value: f64) -> Result<(), PlantConfigError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(out_of_range(key, value, "must be non-negative and finite"))
        }
    }

    /// Efficiency-like factors: (0, 1].
    pub fn fraction(key: &str, value: f64) -> Result<(), PlantConfigError> {
        if value > 0.0 && value <= 1.0 {
            Ok(())
        } else {
            Err(out_of_range(key, value, "must lie in (0, 1]"))
        }
    }
}

/// Which plant model integrates the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fidelity {
    /// Nondimensional linear model, eqs 5.9 and 5.11.
    #[default]
    Linear,
    /// SI model with the full volume (eq 5.3) and the chapter-3 pump flow.
    Nonlinear,
}

impl std::fmt::Display for Fidelity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Fidelity::Linear => "linear",
            Fidelity::Nonlinear => "nonlinear",
        })
    }
}

/// Nondimensional groups of eqs 5.9/5.11 (defaults: Table 5.1; η_a = 1, see docs/physics.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearParams {
    /// τ = V_o/(β k1) [s]: maps seconds to nondimensional time t̂ = t/τ.
    pub time_constant_s: f64,
    /// ξ1: valve-area gain of the pressure equation.
    pub xi_1: f64,
    /// ξ2: piston-velocity gain of the pressure equation.
    pub xi_2: f64,
    /// m̂ = m v_r/(P_dr A_A τ).
    pub mass_hat: f64,
    /// b̂ = b v_r/(P_dr A_A).
    pub damping_hat: f64,
    /// η_a: actuator force efficiency.
    pub force_efficiency: f64,
    /// P̂_i = P_i/P_ir.
    pub inlet_pressure_hat: f64,
}

impl Default for LinearParams {
    fn default() -> Self {
        LinearParams {
            time_constant_s: 0.0625,
            xi_1: 10.0,
            xi_2: 10.0,
            mass_hat: 0.09,
            damping_hat: 0.2,
            force_efficiency: 1.0,
            inlet_pressure_hat: 1.0,
        }
    }
}

impl LinearParams {
    /// Open-loop (no valve) state matrix of §5.3 for x = [P̂_d, v̂], per unit t̂.
    pub fn open_loop_matrix(&self) -> [[f64; 2]; 2] {
        [
            [-1.0, -self.xi_2],
            [
                self.force_efficiency / self.mass_hat,
                -self.damping_hat / self.mass_hat,
            ],
        ]
    }

    /// Largest eigenvalue magnitude of `open_loop_matrix` [1/t̂] (closed form for 2×2).
    pub fn fastest_open_loop_rate(&self) -> f64 {
        let [[a, b], [c, d]] = self.open_loop_matrix();
        let half_trace = 0.5 * (a + d);
        let determinant = a * d - b * c;
        let discriminant = half_trace * half_trace - determinant;
        if discriminant < 0.0 {
            determinant.sqrt()
        } else {
            half_trace.abs() + discriminant.sqrt()
        }
    }

    /// Steady velocity per unit valve area, η_a ξ1 √P̂_i/(b̂ + η_a ξ2) (DC gain of eq 5.14).
    pub fn dc_gain(&self) -> f64 {
        self.force_efficiency * self.xi_1 * self.inlet_pressure_hat.sqrt()
            / (self.damping_hat + self.force_efficiency * self.xi_2)
    }

    fn validate(&self) -> Result<(), PlantConfigError> {
        check::positive("plant.linear.time_constant_s", self.time_constant_s)?;
        check::positive("plant.linear.xi_1", self.xi_1)?;
        check::positive("plant.linear.xi_2", self.xi_2)?;
        check::positive("plant.linear.mass_hat", self.mass_hat)?;
        check::non_negative("plant.linear.damping_hat", self.damping_hat)?;
        check::fraction("plant.linear.force_efficiency", self.force_efficiency)?;
        check::non_negative("plant.linear.inlet_pressure_hat", self.inlet_pressure_hat)
    }
}

/// SI parameters of the nonlinear model (defaults: Tables 5.1 and 6.1, §3.2.3, and the
/// decided values documented in docs/physics.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NonlinearParams {
    /// A_A [m²].
    pub piston_area_m2: f64,
    /// m [kg].
    pub mass_kg: f64,
    /// b [N·s/m].
    pub damping_n_s_per_m: f64,
    /// η_a [-].
    pub force_efficiency: f64,
    /// β [Pa].
    pub bulk_modulus_pa: f64,
    /// V_o [m³]: discharge volume at y = 0 (decided: τ β k1).
    pub initial_volume_m3: f64,
    /// k1 [m³/(Pa·s)]: lumped laminar leakage of pump and cylinder (Table 5.1).
    pub laminar_leakage_m3_per_pa_s: f64,
    /// k̂0 (Table 6.1); k0 = k̂0/P_dr.
    pub compression_k0_hat: f64,
    /// k̂2 (Table 6.1); k2 = k̂2 V_d ω_r/√P_dr.
    pub turbulent_leakage_k2_hat: f64,
    /// P_i [Pa]: charge pressure.
    pub inlet_pressure_pa: f64,
    /// P_ir [Pa].
    pub reference_inlet_pressure_pa: f64,
    /// P_dr [Pa].
    pub reference_discharge_pressure_pa: f64,
    /// v_r [m/s].
    pub reference_velocity_m_per_s: f64,
    /// A_r = A_max [m²]: valve area at command area Â_v = 1.
    pub max_valve_area_m2: f64,
    /// C_d [-].
    pub discharge_coefficient: f64,
    /// ρ [kg/m³].
    pub fluid_density_kg_per_m3: f64,
    /// ω [rpm]: pump shaft speed.
    pub pump_speed_rpm: f64,
    /// ω_r [rpm].
    pub reference_pump_speed_rpm: f64,
    /// V_d [m³/rad].
    pub displacement_m3_per_rad: f64,
    /// Shaft-torque coefficients of eq 3.31.
    pub torque: TorqueCoefficients,
}

impl Default for NonlinearParams {
    fn default() -> Self {
        let reference = ReferenceConditions::default();
        NonlinearParams {
            piston_area_m2: 3.5e-4,
            mass_kg: 50.0,
            damping_n_s_per_m: 1750.0,
            force_efficiency: 1.0,
            bulk_modulus_pa: 2e9,
            initial_volume_m3: 1.75e-4,
            laminar_leakage_m3_per_pa_s: 0.14e-11,
            compression_k0_hat: FlowCoefficients::default().k0_hat,
            turbulent_leakage_k2_hat: FlowCoefficients::default().k2_hat,
            inlet_pressure_pa: reference.inlet_pressure_pa,
            reference_inlet_pressure_pa: reference.inlet_pressure_pa,
            reference_discharge_pressure_pa: reference.discharge_pressure_pa,
            reference_velocity_m_per_s: 1.0,
            max_valve_area_m2: 6.5e-6 / 0.8,
            discharge_coefficient: reference.discharge_coefficient,
            fluid_density_kg_per_m3: reference.fluid_density_kg_per_m3,
            pump_speed_rpm: reference.speed_rpm,
            reference_pump_speed_rpm: reference.speed_rpm,
            displacement_m3_per_rad: reference.displacement_m3_per_rad,
            torque: TorqueCoefficients::default(),
        }
    }
}

impl NonlinearParams {
    /// τ = V_o/(β k1) [s] (§5.2).
    pub fn time_constant_s(&self) -> f64 {
        self.initial_volume_m3 / (self.bulk_modulus_pa * self.laminar_leakage_m3_per_pa_s)
    }

    /// Scales of the chapter-3 pump model for these parameters.
    pub fn pump_reference(&self) -> ReferenceConditions {
        ReferenceConditions {
            discharge_pressure_pa: self.reference_discharge_pressure_pa,
            inlet_pressure_pa: self.reference_inlet_pressure_pa,
            speed_rpm: self.reference_pump_speed_rpm,
            displacement_m3_per_rad: self.displacement_m3_per_rad,
            discharge_coefficient: self.discharge_coefficient,
            fluid_density_kg_per_m3: self.fluid_density_kg_per_m3,
        }
    }

    /// Flow coefficients of eq 3.29 in pump scaling; the lumped k1 becomes
    /// k̂1 = k1 P_dr/(V_d ω_r) (= 0.1 for the defaults, i.e. Q_max/(10 P_max) of §5.2).
    pub fn flow_coefficients(&self) -> FlowCoefficients {
        FlowCoefficients {
            k0_hat: self.compression_k0_hat,
            k1_hat: self.laminar_leakage_m3_per_pa_s * self.reference_discharge_pressure_pa
                / self.pump_reference().flow_scale_m3_s(),
            k2_hat: self.turbulent_leakage_k2_hat,
        }
    }

    /// ω [rad/s].
    pub fn pump_speed_rad_s(&self) -> f64 {
        rpm_to_rad_s(self.pump_speed_rpm)
    }

    /// Force scale P_dr A_A [N]: F = F̂ P_dr A_A (eq 5.12).
    pub fn force_scale_n(&self) -> f64 {
        self.reference_discharge_pressure_pa * self.piston_area_m2
    }

    /// The groups of eqs 5.9, 5.11, 5.12 computed from the SI values.
    pub fn nondimensional_groups(&self) -> LinearParams {
        let tau = self.time_constant_s();
        let orifice_flow_at_reference = self.discharge_coefficient
            * self.max_valve_area_m2
            * (2.0 * self.reference_inlet_pressure_pa / self.fluid_density_kg_per_m3).sqrt();
        LinearParams {
            time_constant_s: tau,
            xi_1: orifice_flow_at_reference
                / (self.reference_discharge_pressure_pa * self.laminar_leakage_m3_per_pa_s),
            xi_2: tau
                * self.bulk_modulus_pa
                * self.reference_velocity_m_per_s
                * self.piston_area_m2
                / (self.initial_volume_m3 * self.reference_discharge_pressure_pa),
            mass_hat: self.mass_kg * self.reference_velocity_m_per_s / (self.force_scale_n() * tau),
            damping_hat: self.damping_n_s_per_m * self.reference_velocity_m_per_s
                / self.force_scale_n(),
            force_efficiency: self.force_efficiency,
            inlet_pressure_hat: self.inlet_pressure_pa / self.reference_inlet_pressure_pa,
        }
    }

    fn validate(&self) -> Result<(), PlantConfigError> {
        let positives = [
            ("piston_area_m2", self.piston_area_m2),
            ("mass_kg", self.mass_kg),
            ("bulk_modulus_pa", self.bulk_modulus_pa),
            ("initial_volume_m3", self.initial_volume_m3),
            (
                "laminar_leakage_m3_per_pa_s",
                self.laminar_leakage_m3_per_pa_s,
            ),
            (
                "reference_inlet_pressure_pa",
                self.reference_inlet_pressure_pa,
            ),
            (
                "reference_discharge_pressure_pa",
                self.reference_discharge_pressure_pa,
            ),
            (
                "reference_velocity_m_per_s",
                self.reference_velocity_m_per_s,
            ),
            ("max_valve_area_m2", self.max_valve_area_m2),
            ("discharge_coefficient", self.discharge_coefficient),
            ("fluid_density_kg_per_m3", self.fluid_density_kg_per_m3),
            ("pump_speed_rpm", self.pump_speed_rpm),
            ("reference_pump_speed_rpm", self.reference_pump_speed_rpm),
            ("displacement_m3_per_rad", self.displacement_m3_per_rad),
        ];
        let non_negatives = [
            ("damping_n_s_per_m", self.damping_n_s_per_m),
            ("compression_k0_hat", self.compression_k0_hat),
            ("turbulent_leakage_k2_hat", self.turbulent_leakage_k2_hat),
            ("inlet_pressure_pa", self.inlet_pressure_pa),
            ("torque.psi_hat", self.torque.psi_hat),
            ("torque.c_hat", self.torque.c_hat),
            (
                "torque.starting_torque_hat",
                self.torque.starting_torque_hat,
            ),
        ];
        for (name, value) in positives {
            check::positive(&format!("plant.nonlinear.{name}"), value)?;
        }
        for (name, value) in non_negatives {
            check::non_negative(&format!("plant.nonlinear.{name}"), value)?;
        }
        check::fraction("plant.nonlinear.force_efficiency", self.force_efficiency)
    }
}

/// Everything the plant needs.
///
/// The orchestrator deserialises a scenario's `[plant]` table into this type (keys `fidelity`,
/// `linear`, `nonlinear`, `max_internal_step_s`) and then assigns `valve`, `reference` and
/// `disturbance` from the scenario's own `[valve]`, `[reference]`, `[disturbance]` tables (each
/// a separately deserialisable type). All fields default to the dissertation set-up, and the
/// whole struct round-trips through serde (e.g. as JSON to the plant process).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    pub fidelity: Fidelity,
    pub linear: LinearParams,
    pub nonlinear: NonlinearParams,
    /// Upper bound on the RK4 step [s]; default 0.1/ω_max (see `Plant::internal_step_s`).
    pub max_internal_step_s: Option<f64>,
    pub valve: ValveConfig,
    pub reference: Signal,
    pub disturbance: Signal,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            fidelity: Fidelity::default(),
            linear: LinearParams::default(),
            nonlinear: NonlinearParams::default(),
            max_internal_step_s: None,
            valve: ValveConfig::default(),
            reference: Signal::default_reference(),
            disturbance: Signal::default_disturbance(),
        }
    }
}

impl PlantConfig {
    /// The nondimensional groups of the selected fidelity (derived from SI for `nonlinear`).
    pub fn groups(&self) -> LinearParams {
        match self.fidelity {
            Fidelity::Linear => self.linear,
            Fidelity::Nonlinear => self.nonlinear.nondimensional_groups(),
        }
    }

    /// τ [s] of the selected fidelity.
    pub fn time_constant_s(&self) -> f64 {
        self.groups().time_constant_s
    }

    /// Checks every value the selected fidelity uses, plus the valve and both signals.
    pub fn validate(&self) -> Result<(), PlantConfigError> {
        match self.fidelity {
            Fidelity::Linear => self.linear.validate()?,
            Fidelity::Nonlinear => self.nonlinear.validate()?,
        }
        if let Some(step) = self.max_internal_step_s {
            check::positive("plant.max_internal_step_s", step)?;
        }
        self.valve.resolve(self.time_constant_s())?;
        self.reference.validate("reference")?;
        self.disturbance.validate("disturbance")
    }
}
