//! Saving and restoring the evolving plant state, and the external load input.

mod common;

use common::quiet;
use imp_plant::{
    Fidelity, Plant, PlantConfig, PlantOutput, PlantStateError, Signal, ValveConfig, ValvePreset,
};

const BUS_STEP_S: f64 = 0.0005;

/// Nonlinear plant, fast valve (fractional dead time: 0.625 ms = 1.25 bus steps), with a
/// transport delay, so every part of the state is non-trivial.
fn nonlinear_fast_valve() -> PlantConfig {
    quiet(PlantConfig {
        fidelity: Fidelity::Nonlinear,
        valve: ValveConfig {
            preset: ValvePreset::Fast,
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    })
}

fn busy_plant() -> Plant {
    let mut plant = Plant::new(&nonlinear_fast_valve(), BUS_STEP_S).unwrap();
    plant.set_transport_delay_ticks(3);
    plant
}

/// Every output as bits (NaN channels of the linear model compare equal to themselves).
fn bits(output: &PlantOutput) -> [u64; 10] {
    output.channels().map(|(_, value)| value.to_bits())
}

fn command(tick: usize) -> f64 {
    0.3 + 0.2 * (tick as f64 * 0.37).sin()
}

fn continue_run(plant: &mut Plant, from_tick: usize, ticks: usize) -> Vec<[u64; 10]> {
    (from_tick..from_tick + ticks)
        .map(|tick| {
            plant.set_load_force_hat(0.1 * (tick % 7) as f64);
            plant.step(command(tick));
            bits(&plant.output())
        })
        .collect()
}

#[test]
fn restored_state_reproduces_the_continuation_bit_for_bit() {
    let mut original = busy_plant();
    continue_run(&mut original, 0, 40);
    let saved = original.state();
    let continuation = continue_run(&mut original, 40, 60);

    let mut branch = busy_plant();
    continue_run(&mut branch, 0, 5); // a different history, overwritten by the restore
    branch.restore_state(&saved).unwrap();
    assert_eq!(continue_run(&mut branch, 40, 60), continuation);
}

#[test]
fn a_state_from_another_bus_step_or_dead_time_is_refused() {
    let saved = busy_plant().state();
    let config = nonlinear_fast_valve();
    let mut other_step = Plant::new(&config, 2.0 * BUS_STEP_S).unwrap();
    assert!(matches!(
        other_step.restore_state(&saved),
        Err(PlantStateError::BusStep { .. })
    ));
    let slow = PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Slow,
            ..ValveConfig::default()
        },
        ..config
    };
    let mut other_valve = Plant::new(&slow, BUS_STEP_S).unwrap();
    assert_eq!(
        other_valve.restore_state(&saved),
        Err(PlantStateError::DeadTime)
    );
}

#[test]
fn a_held_load_equals_a_disturbance_step_on_a_tick_boundary() {
    let start_tick = 100;
    let amplitude = 0.75;
    let with_step = PlantConfig {
        reference: Signal::None,
        disturbance: Signal::Step {
            amplitude,
            start_s: Some(start_tick as f64 * BUS_STEP_S),
        },
        ..PlantConfig::default()
    };
    let mut signal_plant = Plant::new(&with_step, BUS_STEP_S).unwrap();
    let mut load_plant = Plant::new(&quiet(PlantConfig::default()), BUS_STEP_S).unwrap();
    for tick in 0..300 {
        if tick == start_tick {
            load_plant.set_load_force_hat(amplitude);
        }
        assert_eq!(
            bits(&load_plant.output()),
            bits(&signal_plant.output()),
            "tick {tick}"
        );
        signal_plant.step(0.5);
        load_plant.step(0.5);
    }
}
