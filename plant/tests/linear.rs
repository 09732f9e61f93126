//! Linear model: DC gain (eq 5.14), open-loop step response, the state-space export.

mod common;

use common::{open_loop_unit_step_velocity, quiet, quiet_fine, run_constant, ANALYTIC_TOLERANCE};
use imp_plant::valve::DISSERTATION_VALVE_GAIN;
use imp_plant::{LinearParams, Plant, PlantConfig, ValveConfig, ValvePreset};

const BUS_STEP_S: f64 = 0.001;

#[test]
fn steady_velocity_per_unit_area_is_the_dc_gain_of_eq_5_14() {
    let mut plant = Plant::new(&quiet(PlantConfig::default()), BUS_STEP_S).unwrap();
    // 3 s = 48 τ; the slowest mode decays as e^{−σ t̂}, σ = 1.61: e^{−77}.
    let outputs = run_constant(&mut plant, 0.8, 3000);
    let groups = LinearParams::default();
    let dc_gain = groups.force_efficiency * groups.xi_1
        / (groups.damping_hat + groups.force_efficiency * groups.xi_2);
    let last = outputs.last().unwrap();
    assert!(
        (last.velocity - 0.8 * dc_gain).abs() < 1e-9,
        "{}",
        last.velocity
    );
    // Steady pressure from eq 5.11 with v̂' = 0: η_a P̂ = b̂ v̂.
    assert!((last.pressure - groups.damping_hat * last.velocity).abs() < 1e-9);
}

#[test]
fn open_loop_step_matches_the_analytic_second_order_response() {
    let mut plant = Plant::new(&quiet_fine(PlantConfig::default()), BUS_STEP_S).unwrap();
    let groups = LinearParams::default();
    let area = 0.8;
    for output in run_constant(&mut plant, area, 1000) {
        let t_hat = output.t_s / groups.time_constant_s;
        let expected = area * open_loop_unit_step_velocity(&groups, t_hat);
        assert!(
            (output.velocity - expected).abs() < ANALYTIC_TOLERANCE,
            "t̂ = {t_hat}: {} vs {expected}",
            output.velocity
        );
    }
}

#[test]
fn linear_model_has_the_dc_gain_and_poles_of_the_loop() {
    let groups = LinearParams::default();
    let config = PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Slow,
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    };
    let model = Plant::new(&config, BUS_STEP_S).unwrap().linear_model();
    assert_eq!(model.a.nrows(), 5);
    assert_eq!(model.time_constant_s, 0.0625);
    // Padé and valve lag have unit DC gain: the loop gain is g · η_a ξ1/(b̂ + η_a ξ2).
    let expected = DISSERTATION_VALVE_GAIN * groups.dc_gain();
    assert!((model.dc_gain().unwrap() - expected).abs() < 1e-12);
    // Eigenvalues: plant pair (char. polynomial of §5.3), valve pair ω̂_n = 85 τ, Padé −2/t̂_d.
    let eigenvalues = model.a.complex_eigenvalues();
    let sigma = 0.5 * (groups.damping_hat / groups.mass_hat + 1.0);
    let wn_valve = 85.0 * 0.0625;
    let expected_real_parts = [
        -sigma,
        -sigma,
        -0.8 * wn_valve,
        -0.8 * wn_valve,
        -2.0 / 0.24,
    ];
    let mut real_parts: Vec<f64> = eigenvalues.iter().map(|l| l.re).collect();
    real_parts.sort_by(f64::total_cmp);
    let mut expected_sorted = expected_real_parts.to_vec();
    expected_sorted.sort_by(f64::total_cmp);
    for (got, want) in real_parts.iter().zip(&expected_sorted) {
        assert!(
            (got - want).abs() < 1e-9,
            "{real_parts:?} vs {expected_sorted:?}"
        );
    }
}

#[test]
fn command_limits_are_the_driver_range_and_the_static_inverse() {
    let slow = PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Slow,
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    };
    let plant = Plant::new(&slow, BUS_STEP_S).unwrap();
    let (low, high) = plant.area_limit_command_range();
    assert_eq!(low, 0.0);
    assert!((high * DISSERTATION_VALVE_GAIN - 1.0).abs() < 1e-15);
    // No driver range given: the command is not clamped (the dissertation's simulations).
    assert_eq!(plant.command_range(), (f64::NEG_INFINITY, f64::INFINITY));
    // The §4.2 rig's 0-5 V, in units of V_r = 3.7 V.
    let rig = PlantConfig {
        valve: ValveConfig {
            driver_range_v: Some([0.0, 5.0]),
            ..slow.valve
        },
        ..slow.clone()
    };
    let plant = Plant::new(&rig, BUS_STEP_S).unwrap();
    assert_eq!(plant.command_range(), (0.0, 5.0 / 3.7));
    let narrow = PlantConfig {
        valve: ValveConfig {
            driver_range_v: Some([-1.0, 2.0]),
            ..slow.valve
        },
        ..slow.clone()
    };
    let plant = Plant::new(&narrow, BUS_STEP_S).unwrap();
    assert_eq!(plant.command_range(), (-1.0 / 3.7, 2.0 / 3.7));
    // Without a valve the command is the area: no driver, both limits are the area range.
    let none = Plant::new(&PlantConfig::default(), BUS_STEP_S).unwrap();
    assert_eq!(none.command_range(), (0.0, 1.0));
    assert_eq!(none.area_limit_command_range(), (0.0, 1.0));
}

#[test]
fn default_scenario_reference_and_disturbance() {
    let plant = Plant::new(&PlantConfig::default(), BUS_STEP_S).unwrap();
    let output = plant.output();
    assert_eq!(output.reference, 0.8);
    assert_eq!(output.disturbance, 0.0);
    assert!(output.shaft_torque_nm.is_nan() && output.pump_efficiency.is_nan());
    let mut plant = plant;
    let outputs = run_constant(&mut plant, 0.0, 313);
    // Disturbance step at 5 τ = 0.3125 s: off at tick 312, on at tick 313.
    assert_eq!(outputs[312].disturbance, 0.0);
    assert_eq!(outputs[313].disturbance, 0.75);
}
