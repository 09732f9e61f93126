//! Pump-fed cylinder dynamics (pressure P, velocity v, position y) for both fidelities, as
//! time derivatives per second so one integrator serves both.

use crate::config::{LinearParams, NonlinearParams};
use crate::pump::{self, FlowCoefficients, OperatingPoint, ReferenceConditions};

/// Physical outputs derived from the state (NaN where a fidelity has no such quantity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerOutputs {
    pub shaft_torque_nm: f64,
    pub hydraulic_power_w: f64,
    pub pump_efficiency: f64,
}

/// Linear nondimensional model, eqs 5.9 and 5.11 (states P̂_d, v̂, ŷ = y/(v_r τ)).
#[derive(Debug, Clone)]
pub struct LinearCylinder {
    groups: LinearParams,
}

/// Nonlinear SI model: eq 5.2, eq 5.3 with the volume V_o + A_A y, and the chapter-3 pump flow
/// (eqs 3.5-3.8 in the form of eq 3.29, flow cap eq 3.7) as Q_d.
#[derive(Debug, Clone)]
pub struct NonlinearCylinder {
    params: NonlinearParams,
    pump_reference: ReferenceConditions,
    flow_coefficients: FlowCoefficients,
    /// ω̂ = ω/ω_r.
    speed_hat: f64,
    /// P̂_i = P_i/P_ir.
    inlet_pressure_hat: f64,
}

/// The model selected by `Fidelity`.
#[derive(Debug, Clone)]
pub enum Cylinder {
    Linear(LinearCylinder),
    Nonlinear(Box<NonlinearCylinder>),
}

impl Cylinder {
    pub fn linear(groups: LinearParams) -> Cylinder {
        Cylinder::Linear(LinearCylinder { groups })
    }

    pub fn nonlinear(params: NonlinearParams) -> Cylinder {
        let pump_reference = params.pump_reference();
        Cylinder::Nonlinear(Box::new(NonlinearCylinder {
            params,
            pump_reference,
            flow_coefficients: params.flow_coefficients(),
            speed_hat: params.pump_speed_rpm / params.reference_pump_speed_rpm,
            inlet_pressure_hat: params.inlet_pressure_pa / params.reference_inlet_pressure_pa,
        }))
    }

    /// d/dt of [P, v, y] [per second] for valve area Â_v and disturbance F̂, with the ideal
    /// pump flow on the branch `full_flow` of the eq 3.7 cap (the displacement flow when true,
    /// the orifice flow otherwise, whichever is smaller or not: the caller picks the branch of
    /// the piece it integrates on; the linear model has no cap).
    pub fn derivative(
        &self,
        state: [f64; 3],
        valve_area_hat: f64,
        full_flow: bool,
        disturbance_hat: f64,
    ) -> [f64; 3] {
        match self {
            Cylinder::Linear(model) => model.derivative(state, valve_area_hat, disturbance_hat),
            Cylinder::Nonlinear(model) => {
                model.derivative(state, valve_area_hat, full_flow, disturbance_hat)
            }
        }
    }

    /// Â_v (chapter-5 scale, area/A_max) at which the orifice flow reaches the displacement
    /// flow V_d ω (eq 3.7); infinite for the linear model, which has no cap.
    pub fn full_flow_area_hat(&self) -> f64 {
        match self {
            Cylinder::Linear(_) => f64::INFINITY,
            Cylinder::Nonlinear(model) => {
                let unit_area = model.pump_point(0.0, 1.0);
                unit_area.speed_hat / unit_area.orifice_flow_hat()
            }
        }
    }

    /// Velocity in units of v_r (the loop signal is nondimensional for both fidelities).
    pub fn velocity_hat(&self, velocity: f64) -> f64 {
        match self {
            Cylinder::Linear(_) => velocity,
            Cylinder::Nonlinear(model) => velocity / model.params.reference_velocity_m_per_s,
        }
    }

    /// Valve area in the model's units (Â_v for linear, m² for nonlinear).
    pub fn valve_area(&self, valve_area_hat: f64) -> f64 {
        match self {
            Cylinder::Linear(_) => valve_area_hat,
            Cylinder::Nonlinear(model) => valve_area_hat * model.params.max_valve_area_m2,
        }
    }

    /// Disturbance in the model's units (F̂ for linear, N for nonlinear).
    pub fn disturbance(&self, disturbance_hat: f64) -> f64 {
        match self {
            Cylinder::Linear(_) => disturbance_hat,
            Cylinder::Nonlinear(model) => disturbance_hat * model.params.force_scale_n(),
        }
    }

    pub fn power_outputs(&self, pressure: f64, valve_area_hat: f64) -> PowerOutputs {
        match self {
            Cylinder::Linear(_) => PowerOutputs {
                shaft_torque_nm: f64::NAN,
                hydraulic_power_w: f64::NAN,
                pump_efficiency: f64::NAN,
            },
            Cylinder::Nonlinear(model) => model.power_outputs(pressure, valve_area_hat),
        }
    }
}

impl LinearCylinder {
    fn derivative(&self, [pressure, velocity, _]: [f64; 3], area: f64, force: f64) -> [f64; 3] {
        let g = &self.groups;
        let tau = g.time_constant_s;
        [
            (-pressure + g.xi_1 * area * g.inlet_pressure_hat.sqrt() - g.xi_2 * velocity) / tau,
            (-g.damping_hat * velocity + g.force_efficiency * pressure - force)
                / (g.mass_hat * tau),
            velocity / tau,
        ]
    }
}

impl NonlinearCylinder {
    fn pump_point(&self, pressure_pa: f64, valve_area_hat: f64) -> OperatingPoint {
        OperatingPoint {
            valve_area_hat: valve_area_hat * self.params.max_valve_area_m2
                / self.pump_reference.area_scale_m2(),
            inlet_pressure_hat: self.inlet_pressure_hat,
            discharge_pressure_hat: pressure_pa / self.pump_reference.discharge_pressure_pa,
            speed_hat: self.speed_hat,
        }
    }

    /// Q_d [m³/s]: (1 − k0 P) min(C_d A_v √(2P_i/ρ), V_d ω) − k1 P − k2 sgn(P)√|P|.
    fn discharge_flow_m3_s(&self, pressure_pa: f64, valve_area_hat: f64) -> f64 {
        let point = self.pump_point(pressure_pa, valve_area_hat);
        pump::discharge_flow_hat(&point, &self.flow_coefficients)
            * self.pump_reference.flow_scale_m3_s()
    }

    fn derivative(
        &self,
        [pressure, velocity, position]: [f64; 3],
        area: f64,
        full_flow: bool,
        force_hat: f64,
    ) -> [f64; 3] {
        let p = &self.params;
        let point = self.pump_point(pressure, area);
        let ideal_flow_hat = if full_flow {
            point.speed_hat
        } else {
            point.orifice_flow_hat()
        };
        let flow = pump::discharge_flow_from_ideal_hat(
            point.discharge_pressure_hat,
            ideal_flow_hat,
            &self.flow_coefficients,
        ) * self.pump_reference.flow_scale_m3_s();
        let volume = p.initial_volume_m3 + p.piston_area_m2 * position;
        [
            p.bulk_modulus_pa / volume * (flow - p.piston_area_m2 * velocity),
            (p.force_efficiency * pressure * p.piston_area_m2
                - p.damping_n_s_per_m * velocity
                - force_hat * p.force_scale_n())
                / p.mass_kg,
            velocity,
        ]
    }

    /// Shaft torque from eq 3.31 (T = T̂ P_dr V_d, pressure clamped at 0: the pump is not
    /// driven by suction), hydraulic power P_d Q_d, and efficiency P_d Q_d/(T ω) (eq 3.1/3.32).
    fn power_outputs(&self, pressure_pa: f64, valve_area_hat: f64) -> PowerOutputs {
        let point = self.pump_point(pressure_pa.max(0.0), valve_area_hat);
        let torque = pump::shaft_torque_hat(&point, &self.params.torque)
            * self.pump_reference.torque_scale_nm();
        let power = pressure_pa * self.discharge_flow_m3_s(pressure_pa, valve_area_hat);
        PowerOutputs {
            shaft_torque_nm: torque,
            hydraulic_power_w: power,
            pump_efficiency: power / (torque * self.params.pump_speed_rad_s()),
        }
    }
}
