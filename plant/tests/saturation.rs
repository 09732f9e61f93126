//! The two limits of the valve (docs/physics.md, "Valve"): a command inside the driver's range
//! is applied as is, and the area output saturates at [0, A_max] while the spool follows the
//! unclamped command.

mod common;

use common::{quiet_fine, run_constant};
use imp_plant::valve::DISSERTATION_VALVE_GAIN;
use imp_plant::{LinearParams, Plant, PlantConfig, ValveConfig, ValvePreset};

const BUS_STEP_S: f64 = 0.001;

/// Spool position of eq 5.24 for a command step `command` at t = 0 with dead time t_d:
/// x(t) = g u (1 − e^{−ζω_n s}(cos ω_d s + ζ/√(1−ζ²) sin ω_d s)), s = t − t_d > 0, ω_d = ω_n √(1−ζ²).
fn spool_step_response(command: f64, t_s: f64) -> f64 {
    let (wn, zeta, dead_time_s): (f64, f64, f64) = (85.0, 0.8, 0.015);
    let s = t_s - dead_time_s;
    if s <= 0.0 {
        return 0.0;
    }
    let root = (1.0 - zeta * zeta).sqrt();
    let wd = wn * root;
    DISSERTATION_VALVE_GAIN
        * command
        * (1.0 - (-zeta * wn * s).exp() * ((wd * s).cos() + zeta / root * (wd * s).sin()))
}

#[test]
fn a_command_above_the_static_inverse_saturates_the_area_not_the_command() {
    let config = quiet_fine(PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Slow,
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    });
    let mut plant = Plant::new(&config, BUS_STEP_S).unwrap();
    // 1.2 lies inside the driver range [0, 5/3.7] and above 1/g = 0.813: its static area
    // g·1.2 = 1.475 exceeds the maximum.
    let command = 1.2;
    let (_, driver_max) = plant.command_range();
    let (_, area_limit_max) = plant.area_limit_command_range();
    assert!(command < driver_max && command > area_limit_max);
    // 2 s: the valve's envelope e^{−ζω_n t} has decayed to e^{−136}, the plant's to e^{−51}.
    let outputs = run_constant(&mut plant, command, 2000);
    for output in &outputs {
        let expected = spool_step_response(command, output.t_s).clamp(0.0, 1.0);
        assert!(
            (output.valve_area - expected).abs() < 1e-9,
            "t {} s: area {} vs clamp(x) {expected}",
            output.t_s,
            output.valve_area
        );
    }
    let saturated = outputs.iter().filter(|o| o.valve_area == 1.0).count();
    assert!(saturated > 1900, "area at its maximum on {saturated} ticks");
    // Steady state: the velocity of the full area, v̂ = η_a ξ1/(b̂ + η_a ξ2) · 1 (eq 5.14),
    // not of the commanded 1.475.
    let dc_gain = LinearParams::default().dc_gain();
    let last = outputs.last().unwrap();
    assert!((last.velocity - dc_gain).abs() < 1e-9, "{}", last.velocity);
}

#[test]
fn the_driver_range_is_configurable_and_validated() {
    let with_range = |preset, range| PlantConfig {
        valve: ValveConfig {
            preset,
            driver_range_v: Some(range),
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    };
    let error = |config: &PlantConfig| Plant::new(config, BUS_STEP_S).err().unwrap();
    let reversed = error(&with_range(ValvePreset::Slow, [5.0, 0.0]));
    assert_eq!(reversed.key(), "valve.driver_range_v");
    let infinite = error(&with_range(ValvePreset::Fast, [0.0, f64::INFINITY]));
    assert_eq!(infinite.key(), "valve.driver_range_v");
    // `none` has no driver: its command is the area.
    let no_driver = error(&with_range(ValvePreset::None, [0.0, 5.0]));
    assert_eq!(no_driver.key(), "valve.driver_range_v");
    let parsed: ValveConfig =
        toml::from_str("preset = 'slow'\ndriver_range_v = [0.0, 10.0]").unwrap();
    let plant = Plant::new(
        &PlantConfig {
            valve: parsed,
            ..PlantConfig::default()
        },
        BUS_STEP_S,
    )
    .unwrap();
    assert_eq!(plant.command_range(), (0.0, 10.0 / 3.7));
}
