//! Nonlinear SI model: small-motion agreement with the linear model, the flow cap, outputs.

mod common;

use common::{quiet, relative_max_difference, run_constant};
use imp_plant::{Fidelity, NonlinearParams, Plant, PlantConfig};

const BUS_STEP_S: f64 = 0.001;

fn nonlinear(params: NonlinearParams) -> PlantConfig {
    quiet(PlantConfig {
        fidelity: Fidelity::Nonlinear,
        nonlinear: params,
        ..PlantConfig::default()
    })
}

fn without_k0_k2() -> NonlinearParams {
    NonlinearParams {
        compression_k0_hat: 0.0,
        turbulent_leakage_k2_hat: 0.0,
        ..NonlinearParams::default()
    }
}

#[test]
fn small_motion_matches_the_linear_model_with_the_derived_groups() {
    // Area 1e-4 for 0.5 s: y ≲ 1e-4 · 0.98 · 0.5 m, so A_A y / V_o ≲ 1e-4; that relative volume
    // change is the only nonlinearity left with k0 = k2 = 0 (the cap is far away).
    let params = without_k0_k2();
    let area = 1e-4;
    let mut nonlinear_plant = Plant::new(&nonlinear(params), BUS_STEP_S).unwrap();
    let linear_config = quiet(PlantConfig {
        linear: params.nondimensional_groups(),
        ..PlantConfig::default()
    });
    let mut linear_plant = Plant::new(&linear_config, BUS_STEP_S).unwrap();
    let nl = run_constant(&mut nonlinear_plant, area, 500);
    let lin = run_constant(&mut linear_plant, area, 500);
    let v_nl: Vec<f64> = nl.iter().map(|o| o.velocity).collect();
    let v_lin: Vec<f64> = lin.iter().map(|o| o.velocity).collect();
    let p_nl: Vec<f64> = nl
        .iter()
        .map(|o| o.pressure / params.reference_discharge_pressure_pa)
        .collect();
    let p_lin: Vec<f64> = lin.iter().map(|o| o.pressure).collect();
    let tau = params.time_constant_s();
    let y_nl: Vec<f64> = nl
        .iter()
        .map(|o| o.position / (params.reference_velocity_m_per_s * tau))
        .collect();
    let y_lin: Vec<f64> = lin.iter().map(|o| o.position).collect();
    assert!(nl.last().unwrap().position * params.piston_area_m2 / params.initial_volume_m3 < 1e-4);
    for (name, a, b) in [
        ("v", &v_nl, &v_lin),
        ("P", &p_nl, &p_lin),
        ("y", &y_nl, &y_lin),
    ] {
        let difference = relative_max_difference(a, b);
        assert!(difference < 1e-3, "{name}: {difference:e}");
    }
}

#[test]
fn flow_cap_limits_the_steady_velocity() {
    // ω = 1250 rpm halves the displacement flow: V_d ω < C_d A_r √(2P_i/ρ) at full area.
    // Steady state of eqs 5.2/5.3 with k0 = k2 = 0: A_A v = V_d ω − k1 P and η_a P A_A = b v,
    // so v = V_d ω / (A_A + k1 b/(η_a A_A)).
    let params = NonlinearParams {
        pump_speed_rpm: 1250.0,
        ..without_k0_k2()
    };
    let cap = params.displacement_m3_per_rad * params.pump_speed_rad_s();
    let uncapped = params.discharge_coefficient
        * params.max_valve_area_m2
        * (2.0 * params.inlet_pressure_pa / params.fluid_density_kg_per_m3).sqrt();
    assert!(cap < 0.6 * uncapped);
    let expected = cap
        / (params.piston_area_m2
            + params.laminar_leakage_m3_per_pa_s * params.damping_n_s_per_m
                / (params.force_efficiency * params.piston_area_m2));
    let mut plant = Plant::new(&nonlinear(params), BUS_STEP_S).unwrap();
    let last = *run_constant(&mut plant, 1.0, 3000).last().unwrap();
    let velocity_m_s = last.velocity * params.reference_velocity_m_per_s;
    assert!(
        (velocity_m_s - expected).abs() < 1e-6 * expected,
        "{velocity_m_s} vs {expected}"
    );
}

#[test]
fn power_outputs_are_physical_at_the_loaded_steady_state() {
    let config = PlantConfig {
        disturbance: imp_plant::Signal::default_disturbance(),
        ..nonlinear(NonlinearParams::default())
    };
    let mut plant = Plant::new(&config, BUS_STEP_S).unwrap();
    let last = *run_constant(&mut plant, 0.8, 2000).last().unwrap();
    assert!((last.disturbance - 6562.5).abs() < 1e-9);
    assert!((last.valve_area - 6.5e-6).abs() < 1e-15);
    // Load F = 0.75 P_dr A_A needs P ≥ 0.75 P_dr.
    assert!(last.pressure > 0.75 * 25e6);
    assert!(last.shaft_torque_nm > 0.0 && last.hydraulic_power_w > 0.0);
    assert!(last.pump_efficiency > 0.0 && last.pump_efficiency < 1.0);
    // Hydraulic power P_d Q_d with Q_d = A_A v + V̇ (steady: V̇ → 0): P_d A_A v.
    let flow_power = last.pressure * 3.5e-4 * last.velocity;
    assert!((last.hydraulic_power_w - flow_power).abs() < 1e-6 * flow_power);
}
