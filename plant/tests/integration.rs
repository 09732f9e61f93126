//! The fixed RK4 step is converged: halving it changes the whole response by < 1e-6.

mod common;

use common::relative_max_difference;
use imp_plant::{Fidelity, Plant, PlantConfig, ValveConfig, ValvePreset};

const BUS_STEP_S: f64 = 0.001;
/// Relative max-norm change allowed when the internal step is halved. RK4's global error is
/// O(h⁴) ≈ (0.1)⁴ relative at the default |λ h| = 0.1; halving removes 15/16 of it.
const TOLERANCE: f64 = 1e-6;

/// Velocity and pressure trajectories (nondimensional and SI respectively) for 1 s of the
/// default scenario (reference step signal is not applied: constant command 0.65).
fn trajectory(config: &PlantConfig, step_divisor: f64) -> (Vec<f64>, Vec<f64>) {
    let default_step = Plant::new(config, BUS_STEP_S).unwrap().internal_step_s();
    let config = PlantConfig {
        max_internal_step_s: Some(default_step / step_divisor),
        ..config.clone()
    };
    let mut plant = Plant::new(&config, BUS_STEP_S).unwrap();
    let (mut velocity, mut pressure) = (vec![], vec![]);
    for _ in 0..1000 {
        plant.step(0.65);
        velocity.push(plant.output().velocity);
        pressure.push(plant.output().pressure);
    }
    (velocity, pressure)
}

fn assert_converged(config: PlantConfig) {
    let (v1, p1) = trajectory(&config, 1.0);
    let (v2, p2) = trajectory(&config, 2.0);
    let dv = relative_max_difference(&v1, &v2);
    let dp = relative_max_difference(&p1, &p2);
    assert!(
        dv < TOLERANCE && dp < TOLERANCE,
        "velocity {dv:e}, pressure {dp:e}"
    );
}

#[test]
fn halving_the_internal_step_changes_the_nonlinear_slow_valve_response_by_under_1e_6() {
    assert_converged(PlantConfig {
        fidelity: Fidelity::Nonlinear,
        valve: ValveConfig {
            preset: ValvePreset::Slow,
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    });
}

#[test]
fn halving_the_internal_step_changes_the_linear_fast_valve_response_by_under_1e_6() {
    assert_converged(PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Fast,
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    });
}

#[test]
fn default_step_is_a_tenth_of_the_fastest_time_scale() {
    let none = Plant::new(&PlantConfig::default(), BUS_STEP_S).unwrap();
    // Table 5.1 plant: |λ| = √((b̂ + ξ2)/m̂) (complex pair) per unit t̂.
    let plant_rate = (10.2f64 / 0.09).sqrt() / 0.0625;
    assert!((none.internal_step_s() - 0.1 / plant_rate).abs() < 1e-15);
    let fast = PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Fast,
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    };
    let fast = Plant::new(&fast, BUS_STEP_S).unwrap();
    assert!((fast.internal_step_s() - 0.1 / 8500.0).abs() < 1e-15);
}
