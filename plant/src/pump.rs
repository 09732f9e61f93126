//! Steady-state inlet-metered pump model of chapter 3: flow (eq 3.29), torque (eq 3.31),
//! efficiency (eq 3.32), valve area vs voltage (eq 3.10) and the §3.2.3 scaling.

use serde::{Deserialize, Serialize};

/// Reference conditions of §3.2.3 plus the two fluid constants the dissertation never lists
/// (C_d, ρ; see docs/physics.md). They fix the scales of every hatted pump quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceConditions {
    /// P_dr = 25 MPa.
    pub discharge_pressure_pa: f64,
    /// P_ir = 2 MPa.
    pub inlet_pressure_pa: f64,
    /// ω_r = 2500 rpm.
    pub speed_rpm: f64,
    /// V_d = 1.3375e-6 m³/rad.
    pub displacement_m3_per_rad: f64,
    /// C_d (decided: 0.628).
    pub discharge_coefficient: f64,
    /// ρ (decided: 850 kg/m³).
    pub fluid_density_kg_per_m3: f64,
}

impl Default for ReferenceConditions {
    fn default() -> Self {
        ReferenceConditions {
            discharge_pressure_pa: 25e6,
            inlet_pressure_pa: 2e6,
            speed_rpm: 2500.0,
            displacement_m3_per_rad: 1.3375e-6,
            discharge_coefficient: 0.628,
            fluid_density_kg_per_m3: 850.0,
        }
    }
}

/// rpm → rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::TAU / 60.0
}

impl ReferenceConditions {
    /// ω_r [rad/s].
    pub fn speed_rad_s(&self) -> f64 {
        rpm_to_rad_s(self.speed_rpm)
    }

    /// Q̂ = Q / (V_d ω_r): the flow scale [m³/s].
    pub fn flow_scale_m3_s(&self) -> f64 {
        self.displacement_m3_per_rad * self.speed_rad_s()
    }

    /// C_d √(2 P_ir/ρ) [m/s]: orifice flow per unit area at the reference inlet pressure (eq 3.6).
    pub fn orifice_velocity_m_s(&self) -> f64 {
        self.discharge_coefficient
            * (2.0 * self.inlet_pressure_pa / self.fluid_density_kg_per_m3).sqrt()
    }

    /// Â_v = A_v C_d √(2P_ir/ρ) / (V_d ω_r): area [m²] whose ideal flow is the reference flow.
    pub fn area_scale_m2(&self) -> f64 {
        self.flow_scale_m3_s() / self.orifice_velocity_m_s()
    }

    /// T̂ = T / (P_dr V_d) [N·m].
    pub fn torque_scale_nm(&self) -> f64 {
        self.discharge_pressure_pa * self.displacement_m3_per_rad
    }
}

/// Flow-loss coefficients of eq 3.29 (defaults: Table 6.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlowCoefficients {
    /// k̂0: fluid compression.
    pub k0_hat: f64,
    /// k̂1: low-Reynolds-number (laminar) leakage.
    pub k1_hat: f64,
    /// k̂2: high-Reynolds-number (turbulent) leakage.
    pub k2_hat: f64,
}

impl Default for FlowCoefficients {
    fn default() -> Self {
        FlowCoefficients {
            k0_hat: 0.0375,
            k1_hat: 0.0119,
            k2_hat: 0.0029,
        }
    }
}

/// Torque coefficients of eq 3.31 (defaults: Table 6.1). Â is "effectively 0" and B̂ is not
/// given, so the Â·X boundary-lubrication term is dropped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TorqueCoefficients {
    /// ψ̂: thermodynamic fluid properties (compression torque, eq 3.13).
    pub psi_hat: f64,
    /// Ĉ: hydrodynamic lubrication.
    pub c_hat: f64,
    /// T̂_s: starting torque.
    pub starting_torque_hat: f64,
}

impl Default for TorqueCoefficients {
    fn default() -> Self {
        TorqueCoefficients {
            psi_hat: 0.0943,
            c_hat: 0.5631,
            starting_torque_hat: 0.1257,
        }
    }
}

/// Nondimensional operating point of the pump (§3.2.3 scaling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// Â_v (chapter-3 scaling, `ReferenceConditions::area_scale_m2`).
    pub valve_area_hat: f64,
    /// P̂_i = P_i / P_ir.
    pub inlet_pressure_hat: f64,
    /// P̂_d = P_d / P_dr.
    pub discharge_pressure_hat: f64,
    /// ω̂ = ω / ω_r.
    pub speed_hat: f64,
}

impl OperatingPoint {
    /// Ideal flow: the orifice flow Â_v √P̂_i (eq 3.6) capped at the displacement flow ω̂
    /// (eq 3.7: beyond that area the pump runs full and the flow no longer rises).
    pub fn ideal_flow_hat(&self) -> f64 {
        self.orifice_flow_hat().min(self.speed_hat)
    }

    /// The orifice flow Â_v √P̂_i of eq 3.6 alone, the ideal flow below the cap.
    pub fn orifice_flow_hat(&self) -> f64 {
        self.valve_area_hat * self.inlet_pressure_hat.sqrt()
    }

    /// True while the valve, not the displacement, limits the flow (inlet-metering mode, §6.4.1).
    pub fn is_inlet_metering(&self) -> bool {
        self.valve_area_hat * self.inlet_pressure_hat.sqrt() < self.speed_hat
    }

    /// Ideal torque P̂_d q̂ / ω̂ (eq 3.12), with the capped ideal flow q̂.
    pub fn ideal_torque_hat(&self) -> f64 {
        self.discharge_pressure_hat * self.ideal_flow_hat() / self.speed_hat
    }

    /// The regressor multiplying Ĉ in eq 3.31: (P̂_d q̂/ω̂)·Y with Y = √(ω̂ / (P̂_d acos(1 − 2q̂/ω̂))).
    ///
    /// Eq 3.27 prints Y as ω/√(…); eqs 3.26, 3.30 and 3.31 have the square root over the whole
    /// ratio, which is what the Stribeck law (eq 3.15) gives, so that form is used. The capped
    /// flow keeps the acos argument in [−1, 1]. Evaluated as q̂ √(P̂_d / (ω̂ θ)) (algebraically
    /// equal), which tends to 0 as q̂ → 0; no friction for P̂_d ≤ 0 (Y is undefined there).
    pub fn hydrodynamic_friction_regressor(&self) -> f64 {
        let q = self.ideal_flow_hat();
        let p = self.discharge_pressure_hat;
        let theta = (1.0 - 2.0 * q / self.speed_hat).clamp(-1.0, 1.0).acos();
        if q <= 0.0 || p <= 0.0 || theta <= 0.0 {
            return 0.0;
        }
        q * (p / (self.speed_hat * theta)).sqrt()
    }
}

/// √|x| with the sign of x: turbulent leakage reverses with the pressure.
pub fn signed_sqrt(x: f64) -> f64 {
    x.signum() * x.abs().sqrt()
}

/// Discharge flow Q̂_d, eq 3.29 with the eq 3.7 cap on the ideal flow:
/// Q̂_d = (1 − k̂0 P̂_d) q̂ − k̂1 P̂_d − k̂2 √P̂_d.
pub fn discharge_flow_hat(point: &OperatingPoint, coefficients: &FlowCoefficients) -> f64 {
    discharge_flow_from_ideal_hat(
        point.discharge_pressure_hat,
        point.ideal_flow_hat(),
        coefficients,
    )
}

/// Eq 3.29 for a given ideal flow q̂ (either branch of the eq 3.7 cap): the plant's integrator
/// evaluates one branch across a whole step (docs/physics.md, "Integrator").
pub fn discharge_flow_from_ideal_hat(
    discharge_pressure_hat: f64,
    ideal_flow_hat: f64,
    coefficients: &FlowCoefficients,
) -> f64 {
    let p = discharge_pressure_hat;
    (1.0 - coefficients.k0_hat * p) * ideal_flow_hat
        - coefficients.k1_hat * p
        - coefficients.k2_hat * signed_sqrt(p)
}

/// Shaft torque T̂, eq 3.31 without the Â·X term:
/// T̂ = P̂_d q̂/ω̂ + ψ̂ (ω̂ − q̂) + Ĉ (P̂_d q̂/ω̂) Y + T̂_s.
pub fn shaft_torque_hat(point: &OperatingPoint, coefficients: &TorqueCoefficients) -> f64 {
    point.ideal_torque_hat()
        + coefficients.psi_hat * (point.speed_hat - point.ideal_flow_hat())
        + coefficients.c_hat * point.hydrodynamic_friction_regressor()
        + coefficients.starting_torque_hat
}

/// Overall efficiency η = P̂_d Q̂_d / (T̂ ω̂), eq 3.32.
pub fn overall_efficiency(point: &OperatingPoint, flow_hat: f64, torque_hat: f64) -> f64 {
    point.discharge_pressure_hat * flow_hat / (torque_hat * point.speed_hat)
}

/// Valve metering area [m²] from the command voltage, eq 3.10, clamped at 0 (the quadratic is
/// −0.54e-6 m² at 0 V: the valve is closed there).
pub fn valve_area_from_voltage_m2(voltage_v: f64) -> f64 {
    (0.97e-7 * voltage_v * voltage_v + 2.29e-6 * voltage_v - 0.54e-6).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(area: f64, pressure: f64, speed: f64) -> OperatingPoint {
        OperatingPoint {
            valve_area_hat: area,
            inlet_pressure_hat: 1.0,
            discharge_pressure_hat: pressure,
            speed_hat: speed,
        }
    }

    #[test]
    fn ideal_flow_is_capped_by_displacement() {
        assert_eq!(point(0.3, 1.0, 0.4).ideal_flow_hat(), 0.3);
        assert_eq!(point(0.9, 1.0, 0.4).ideal_flow_hat(), 0.4);
        assert!(!point(0.9, 1.0, 0.4).is_inlet_metering());
    }

    #[test]
    fn friction_regressor_at_full_flow_is_closed_form() {
        // q̂ = ω̂ → acos(−1) = π: regressor = ω̂ √(P̂/(ω̂ π)).
        let p = point(2.0, 0.8, 0.5);
        let expected = 0.5 * (0.8 / (0.5 * std::f64::consts::PI)).sqrt();
        assert!((p.hydrodynamic_friction_regressor() - expected).abs() < 1e-12);
        assert_eq!(point(0.0, 0.8, 0.5).hydrodynamic_friction_regressor(), 0.0);
    }

    #[test]
    fn lossless_pump_is_fully_efficient() {
        let p = point(0.5, 1.0, 1.0);
        let flow = discharge_flow_hat(
            &p,
            &FlowCoefficients {
                k0_hat: 0.0,
                k1_hat: 0.0,
                k2_hat: 0.0,
            },
        );
        let torque = shaft_torque_hat(
            &p,
            &TorqueCoefficients {
                psi_hat: 0.0,
                c_hat: 0.0,
                starting_torque_hat: 0.0,
            },
        );
        assert!((overall_efficiency(&p, flow, torque) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn valve_area_is_zero_when_closed() {
        assert_eq!(valve_area_from_voltage_m2(0.0), 0.0);
        let expected = 0.97e-7 * 25.0 + 2.29e-6 * 5.0 - 0.54e-6;
        assert!((valve_area_from_voltage_m2(5.0) - expected).abs() < 1e-18);
    }
}
