//! Valve dead time (exact, whole and fractional bus steps) and the transport FIFO.

mod common;

use common::{open_loop_unit_step_velocity, quiet, quiet_fine, run_constant, ANALYTIC_TOLERANCE};
use imp_plant::{LinearParams, Plant, PlantConfig, ValveConfig, ValvePreset};

const BUS_STEP_S: f64 = 0.001;

fn with_valve(valve: ValveConfig) -> PlantConfig {
    quiet(PlantConfig {
        valve,
        ..PlantConfig::default()
    })
}

#[test]
fn whole_step_dead_time_delays_by_exactly_n_ticks() {
    // Slow valve: t_d = 15 ms = 15 bus steps. Nothing may move before t_15, everything after.
    let slow = with_valve(ValveConfig {
        preset: ValvePreset::Slow,
        ..ValveConfig::default()
    });
    let mut plant = Plant::new(&slow, BUS_STEP_S).unwrap();
    let outputs = run_constant(&mut plant, 0.5, 20);
    for output in &outputs[..=15] {
        assert_eq!(
            (output.valve_area, output.pressure),
            (0.0, 0.0),
            "tick {}",
            output.tick
        );
    }
    assert!(outputs[16].valve_area > 0.0 && outputs[16].pressure > 0.0);
}

#[test]
fn fractional_dead_time_shifts_the_analytic_step_response() {
    // Lag-free valve with t_d = 2.5 bus steps: v̂(t) = step response at t − t_d.
    let dead_time_s = 2.5 * BUS_STEP_S;
    let config = quiet_fine(PlantConfig {
        valve: ValveConfig {
            dead_time_s: Some(dead_time_s),
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    });
    let mut plant = Plant::new(&config, BUS_STEP_S).unwrap();
    let groups = LinearParams::default();
    for output in run_constant(&mut plant, 1.0, 400) {
        let t_hat = (output.t_s - dead_time_s) / groups.time_constant_s;
        let expected = open_loop_unit_step_velocity(&groups, t_hat);
        assert!(
            (output.velocity - expected).abs() < ANALYTIC_TOLERANCE,
            "tick {}: {} vs {expected}",
            output.tick,
            output.velocity
        );
    }
}

#[test]
fn transport_delay_applies_the_command_n_ticks_late() {
    let config = with_valve(ValveConfig::default());
    let mut direct = Plant::new(&config, BUS_STEP_S).unwrap();
    let mut delayed = Plant::new(&config, BUS_STEP_S).unwrap();
    delayed.set_transport_delay_ticks(3);
    let commands: Vec<f64> = (1..=50).map(|k| 0.01 * k as f64).collect();
    let mut direct_velocity = vec![direct.output().velocity];
    let mut delayed_velocity = vec![delayed.output().velocity];
    for &u in &commands {
        direct.step(u);
        delayed.step(u);
        direct_velocity.push(direct.output().velocity);
        delayed_velocity.push(delayed.output().velocity);
    }
    // Delayed plant saw zeros for 3 ticks, then u_0, u_1, …: its tick k+3 equals direct tick k.
    assert!(delayed_velocity[..=3].iter().all(|&v| v == 0.0));
    for k in 0..=(commands.len() - 3) {
        assert_eq!(delayed_velocity[k + 3], direct_velocity[k], "tick {k}");
    }
}
