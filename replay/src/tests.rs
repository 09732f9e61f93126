use std::collections::BTreeMap;

use imp_controller::{ControllerConfig, PidConfig};
use imp_loop_wire::{CommandSample, StateSample};
use imp_plant::{Plant, PlantConfig, Signal};
use imp_recording::{MachineInfo, Recorder, Recording, RunMetadata, RunMode};

use crate::{compare_commands, compare_states, replay_controller};

const DT_S: f64 = 1e-3;
const STEPS: u64 = 300;

fn pid(kp: f64) -> ControllerConfig {
    ControllerConfig::Pid(PidConfig {
        kp,
        ki: 0.8,
        kd: 0.0,
        derivative_filter_tau: None,
    })
}

/// The default plant with the reference step at 0.05 s, so the loop idles for 50 ticks first.
fn build(kp: f64) -> (Plant, Box<dyn imp_controller::Controller>) {
    let config = PlantConfig {
        reference: Signal::Step {
            amplitude: 0.1,
            start_s: Some(0.05),
        },
        ..PlantConfig::default()
    };
    let plant = Plant::new(&config, DT_S).unwrap();
    let dt_nd = DT_S / plant.time_constant_s();
    let controller = imp_controller::build(
        &pid(kp),
        dt_nd,
        imp_controller::CommandLimits {
            range: plant.command_range(),
            area_limit: plant.area_limit_command_range(),
        },
    )
    .unwrap();
    (plant, controller)
}

fn state(plant: &Plant, flags: u32) -> StateSample {
    let o = plant.output();
    StateSample {
        flags,
        tick: o.tick,
        t_s: o.t_s,
        reference: o.reference,
        velocity: o.velocity,
        pressure: o.pressure,
        valve_area: o.valve_area,
        position: o.position,
        disturbance: o.disturbance,
        shaft_torque_nm: o.shaft_torque_nm,
        hydraulic_power_w: o.hydraulic_power_w,
        pump_efficiency: o.pump_efficiency,
        ..StateSample::default()
    }
}

/// Runs the loop with gain `kp` and records it; `perturb` changes the command of one tick
/// in the recording only (as if the plant had applied another command).
fn record(kp: f64, perturbed_tick: Option<u64>) -> Recording {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let metadata = RunMetadata {
        scenario_name: "test".into(),
        scenario_toml: String::new(),
        scenario_overrides: Vec::new(),
        schema_version: imp_schemas::SCHEMA_VERSION,
        program_version: "test".into(),
        mode: RunMode::InProcess,
        bus: BTreeMap::new(),
        machine: MachineInfo::this_machine(),
    };
    let mut recorder = Recorder::create(&path, &metadata).unwrap();
    let (mut plant, mut controller) = build(kp);
    for tick in 0..STEPS {
        let sample = state(&plant, 0);
        recorder.state(&sample, tick).unwrap();
        let command = controller.step(&imp_controller::Measurement {
            tick,
            reference: sample.reference,
            velocity: sample.velocity,
        });
        let recorded = match perturbed_tick == Some(tick) {
            true => command + 1e-3,
            false => command,
        };
        recorder
            .command(&CommandSample::new(tick, recorded, 0), tick)
            .unwrap();
        plant.step(command);
    }
    recorder
        .state(&state(&plant, imp_loop_wire::STATE_FLAG_FINAL), STEPS)
        .unwrap();
    recorder.finish(None).unwrap();
    Recording::read(&path).unwrap()
}

/// First tick whose control error r - v is non-zero: where a proportional gain first matters.
fn first_nonzero_error(recording: &Recording) -> u64 {
    recording
        .states
        .iter()
        .find(|s| s.sample.reference - s.sample.velocity != 0.0)
        .map(|s| s.sample.tick)
        .unwrap()
}

#[test]
fn the_recorded_controller_replays_identically_and_a_changed_gain_diverges_where_it_matters() {
    let recording = record(0.12, None);
    let (_, mut same) = build(0.12);
    let comparison = replay_controller(&recording, same.as_mut()).unwrap();
    assert!(comparison.identical(), "{}", comparison.verdict());
    assert_eq!(comparison.ticks, STEPS);

    let (_, mut changed) = build(0.13);
    let comparison = replay_controller(&recording, changed.as_mut()).unwrap();
    let first = comparison.first_divergence().unwrap();
    let expected = first_nonzero_error(&recording);
    assert_eq!(expected, 50, "the reference steps at 0.05 s");
    assert_eq!(first.tick, expected, "{}", comparison.verdict());
    assert!(comparison.max_abs_delta() > 0.0);
    assert!(!comparison.within(comparison.max_abs_delta() / 2.0));
    assert!(comparison.within(comparison.max_abs_delta()));
}

/// The states a plant publishes when fed the recorded commands through the plant's command
/// gate, in arrival order: what the plant process of a replay on the bus sends.
fn driven_by_recorded_commands(recording: &Recording) -> Vec<StateSample> {
    let (mut plant, _) = build(0.12);
    let mut gate = imp_loop_wire::CommandGate::new(plant.command_range());
    let mut commands = recording.commands.iter().map(|stamped| &stamped.sample);
    let mut states = Vec::new();
    for _ in 0..STEPS {
        states.push(state(&plant, 0));
        let applied = loop {
            if let Some(applied) = gate.admit(commands.next().unwrap()).unwrap() {
                break applied;
            }
        };
        plant.step(applied);
    }
    states.push(state(&plant, imp_loop_wire::STATE_FLAG_FINAL));
    states
}

#[test]
fn the_plant_replays_identically_and_a_changed_command_moves_the_next_state() {
    let recording = record(0.12, None);
    let replayed = driven_by_recorded_commands(&recording);
    let comparison = compare_states(&recording, &replayed).unwrap();
    assert!(comparison.identical(), "{}", comparison.verdict());
    assert_eq!(comparison.ticks, STEPS + 1, "every state and the final one");

    let recording = record(0.12, Some(150));
    let replayed = driven_by_recorded_commands(&recording);
    let comparison = compare_states(&recording, &replayed).unwrap();
    // The default plant has a valve dead time, so the command reaches the velocity later,
    // but the valve's own state moves one tick after the command.
    let first = comparison.first_divergence().unwrap();
    assert_eq!(first.tick, 151, "{}", comparison.verdict());

    let error = compare_states(&recording, &replayed[..10]).unwrap_err();
    assert!(error.to_string().contains("sent 10 states"), "{error}");
}

#[test]
fn commands_collected_elsewhere_compare_tick_by_tick_and_gaps_are_reported() {
    let recording = record(0.12, None);
    let mut replayed: Vec<CommandSample> = recording.commands.iter().map(|c| c.sample).collect();
    assert!(compare_commands(&recording, &replayed).unwrap().identical());
    replayed[7].command = f64::NAN;
    let comparison = compare_commands(&recording, &replayed).unwrap();
    assert_eq!(comparison.first_divergence().unwrap().tick, 7);
    assert_eq!(comparison.max_abs_delta(), f64::INFINITY);
    replayed.remove(9);
    assert!(compare_commands(&recording, &replayed).is_err());

    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("diff.csv");
    comparison.write_csv(&csv).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "tick,channel,recorded,replayed,delta");
    assert!(
        lines[1].starts_with("7,command,") && lines[1].ends_with(",NaN,NaN"),
        "{text}"
    );
    assert_eq!(lines.len(), 2);
}
