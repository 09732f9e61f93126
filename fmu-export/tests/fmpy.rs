//! imp_plant.fmu checked by FMPy (fmu-export/tests/fmpy_check.py, FMPy from the repo's .venv,
//! installed by scripts/test.sh): its validation passes, its simulation over a table of valve
//! commands and loads equals our in-process plant fed the same table, and its FMU-state
//! get/set/serialise round trip reproduces the continuation.

use std::path::{Path, PathBuf};
use std::process::Command;

use imp_plant::{Fidelity, Plant, PlantConfig, PlantOutput, Signal, ValveConfig, ValvePreset};

/// Relative agreement required of FMPy's run against the in-process plant.
const TOLERANCE: f64 = 1e-12;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The repo's .venv interpreter (scripts/test.sh creates it with FMPy).
fn python() -> PathBuf {
    let venv = workspace_root().join(".venv/bin/python");
    assert!(
        venv.is_file(),
        "{} missing: run scripts/test.sh (it installs FMPy from fmu-export/tests/requirements.txt)",
        venv.display()
    );
    venv
}

fn build_fmu(dir: &Path) -> PathBuf {
    let fmu = dir.join("imp_plant.fmu");
    let status = Command::new(env!("CARGO_BIN_EXE_plant-fmu"))
        .arg("--out")
        .arg(&fmu)
        .status()
        .unwrap();
    assert!(status.success());
    fmu
}

struct Case {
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

/// (the output columns after `time`, the rows).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let columns = header.split(',').skip(1).map(str::to_owned).collect();
    let rows = lines
        .map(|line| line.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (columns, rows)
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

/// max over all channels of |a − b| / max(|b| over the channel) (NaN must meet NaN).
fn relative_difference(rows: &[Vec<f64>], expected: &[Vec<f64>]) -> f64 {
    assert_eq!(rows.len(), expected.len());
    let mut worst: f64 = 0.0;
    for channel in 1..expected[0].len() {
        let scale = expected
            .iter()
            .map(|row| row[channel].abs())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        for (row, want) in rows.iter().zip(expected) {
            let (got, want) = (row[channel], want[channel]);
            if want.is_nan() {
                assert!(
                    got.is_nan(),
                    "channel {channel}: {got} where NaN was expected"
                );
                continue;
            }
            let difference = (got - want).abs();
            worst = worst.max(if scale > 0.0 {
                difference / scale
            } else {
                difference
            });
        }
    }
    worst
}

fn check(case: Case) {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build_fmu(dir.path());
    let table = inputs(&case);
    let mut csv = String::from("time,command,load_force_hat\n");
    for (t, command, load) in &table {
        csv.push_str(&format!("{t:?},{command:?},{load:?}\n"));
    }
    let inputs_path = dir.path().join("inputs.csv");
    std::fs::write(&inputs_path, csv).unwrap();
    let output = Command::new(python())
        .arg(workspace_root().join("fmu-export/tests/fmpy_check.py"))
        .args([&fmu, &inputs_path])
        .arg(case.start_values)
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "fmpy_check.py failed:\n{stdout}\n{stderr}"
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
        "{:?}/{:?}: FMPy vs in-process, max relative difference {difference:e}",
        case.fidelity, case.preset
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

#[test]
fn nonlinear_plant_with_the_test_rig_valve() {
    check(Case {
        fidelity: Fidelity::Nonlinear,
        preset: ValvePreset::Slow,
        start_values: r#"{"plant.fidelity": 1, "valve.preset": 1}"#,
        bus_step_s: 0.001,
        ticks: 400,
    });
}

#[test]
fn linear_plant_with_the_fast_valve_and_a_fractional_dead_time() {
    // t_d = τ/100 = 0.625 ms = 1.25 steps of 0.5 ms.
    check(Case {
        fidelity: Fidelity::Linear,
        preset: ValvePreset::Fast,
        start_values: r#"{"plant.fidelity": 0, "valve.preset": 2}"#,
        bus_step_s: 0.0005,
        ticks: 600,
    });
}
