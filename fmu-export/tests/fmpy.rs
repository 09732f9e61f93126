//! imp_plant.fmu, as FMI 3.0 and as FMI 2.0, checked by FMPy (fmu-export/tests/fmpy_check.py,
//! FMPy from the repo's .venv, installed by scripts/test.sh): its validation passes, its
//! simulation over a table of valve commands and loads equals our in-process plant fed the
//! same table, and its FMU-state get/set/serialise round trip reproduces the continuation.

mod support;

use support::{build_fmu, read_csv, relative_difference, run_check};

use imp_plant::{Fidelity, Plant, PlantConfig, PlantOutput, Signal, ValveConfig, ValvePreset};

/// Relative agreement required of FMPy's run against the in-process plant.
const TOLERANCE: f64 = 1e-12;

struct Case {
    /// "2" or "3".
    fmi_version: &'static str,
    fidelity: Fidelity,
    preset: ValvePreset,
    /// FMPy start values: FMU variable name → value (enumerations as item index).
    start_values: &'static str,
    bus_step_s: f64,
    ticks: usize,
}

/// A command table that exercises the valve over its whole range, and a load switching on
/// half-way (F̂).
fn inputs(case: &Case) -> Vec<(f64, f64, f64)> {
    (0..=case.ticks)
        .map(|k| {
            let t = k as f64 * case.bus_step_s;
            let command =
                0.45 + 0.4 * (k as f64 * 0.05).sin() + if k % 50 < 25 { 0.1 } else { 0.0 };
            let load = if k > case.ticks / 2 { 0.3 } else { 0.0 };
            (t, command, load)
        })
        .collect()
}

fn in_process(case: &Case, table: &[(f64, f64, f64)]) -> Vec<PlantOutput> {
    let config = PlantConfig {
        fidelity: case.fidelity,
        valve: ValveConfig {
            preset: case.preset,
            ..ValveConfig::default()
        },
        reference: Signal::None,
        disturbance: Signal::None,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&config, case.bus_step_s).unwrap();
    let mut outputs = vec![plant.output()];
    for &(_, command, load) in &table[..table.len() - 1] {
        plant.set_load_force_hat(load);
        plant.step(command);
        outputs.push(plant.output());
    }
    outputs
}

/// The FMU's outputs (CSV columns after `time`) from an in-process output, by name.
fn fields(output: &PlantOutput, columns: &[String]) -> Vec<f64> {
    let channels = output.channels();
    std::iter::once(output.t_s)
        .chain(columns.iter().map(|name| {
            channels
                .iter()
                .find(|(channel, _)| channel == name)
                .unwrap_or_else(|| panic!("no plant output `{name}`"))
                .1
        }))
        .collect()
}

fn check(case: Case) {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build_fmu(dir.path(), case.fmi_version);
    let table = inputs(&case);
    let mut csv = String::from("time,command,load_force_hat\n");
    for (t, command, load) in &table {
        csv.push_str(&format!("{t:?},{command:?},{load:?}\n"));
    }
    let inputs_path = dir.path().join("inputs.csv");
    std::fs::write(&inputs_path, csv).unwrap();
    run_check(
        "fmpy_check.py",
        [
            fmu.as_os_str(),
            inputs_path.as_os_str(),
            case.start_values.as_ref(),
            dir.path().as_os_str(),
        ],
    );

    let (columns, simulated) = read_csv(&dir.path().join("simulation.csv"));
    let expected: Vec<Vec<f64>> = in_process(&case, &table)
        .iter()
        .map(|output| fields(output, &columns))
        .collect();
    for (row, want) in simulated.iter().zip(&expected) {
        assert!(
            (row[0] - want[0]).abs() <= 1e-9 * case.bus_step_s,
            "time {} vs {}",
            row[0],
            want[0]
        );
    }
    let difference = relative_difference(&simulated, &expected);
    println!(
        "FMI {}, {:?}/{:?}: FMPy vs in-process, max relative difference {difference:e}",
        case.fmi_version, case.fidelity, case.preset
    );
    assert!(difference <= TOLERANCE, "{difference:e}");

    let half = table.len() / 2;
    let (_, continuation) = read_csv(&dir.path().join("continuation.csv"));
    assert_eq!(continuation.len(), table.len() - 1 - half);
    let continuation_difference = relative_difference(&continuation, &expected[half + 1..]);
    assert!(
        continuation_difference <= TOLERANCE,
        "{continuation_difference:e}"
    );
    let bits = |rows: &[Vec<f64>]| -> Vec<Vec<u64>> {
        rows.iter()
            .map(|row| row.iter().map(|v| v.to_bits()).collect())
            .collect()
    };
    for branch in ["rolled_back.csv", "restored.csv"] {
        let (_, rows) = read_csv(&dir.path().join(branch));
        assert_eq!(
            bits(&rows),
            bits(&continuation),
            "{branch} differs from the continuation"
        );
    }
}

fn nonlinear_plant_with_the_test_rig_valve(fmi_version: &'static str) -> Case {
    Case {
        fmi_version,
        fidelity: Fidelity::Nonlinear,
        preset: ValvePreset::Slow,
        start_values: r#"{"plant.fidelity": 1, "valve.preset": 1}"#,
        bus_step_s: 0.001,
        ticks: 400,
    }
}

/// t_d = τ/100 = 0.625 ms = 1.25 steps of 0.5 ms.
fn linear_plant_with_the_fast_valve_and_a_fractional_dead_time(fmi_version: &'static str) -> Case {
    Case {
        fmi_version,
        fidelity: Fidelity::Linear,
        preset: ValvePreset::Fast,
        start_values: r#"{"plant.fidelity": 0, "valve.preset": 2}"#,
        bus_step_s: 0.0005,
        ticks: 600,
    }
}

#[test]
fn fmi3_nonlinear_plant_with_the_test_rig_valve() {
    check(nonlinear_plant_with_the_test_rig_valve("3"));
}

#[test]
fn fmi3_linear_plant_with_the_fast_valve_and_a_fractional_dead_time() {
    check(linear_plant_with_the_fast_valve_and_a_fractional_dead_time(
        "3",
    ));
}

#[test]
fn fmi2_nonlinear_plant_with_the_test_rig_valve() {
    check(nonlinear_plant_with_the_test_rig_valve("2"));
}

#[test]
fn fmi2_linear_plant_with_the_fast_valve_and_a_fractional_dead_time() {
    check(linear_plant_with_the_fast_valve_and_a_fractional_dead_time(
        "2",
    ));
}
