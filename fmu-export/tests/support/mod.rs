//! What the FMU tests share: the repo's Python, the FMU built by `plant-fmu`, the Python
//! checks, the CSV files they write and the difference measure.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The repo's .venv interpreter (scripts/test.sh creates it with FMPy).
pub fn python() -> PathBuf {
    let venv = workspace_root().join(".venv/bin/python");
    assert!(
        venv.is_file(),
        "{} missing: run scripts/test.sh (it installs FMPy from fmu-export/tests/requirements.txt)",
        venv.display()
    );
    venv
}

/// Runs fmu-export/tests/`script` with the repo's Python; fails the test with its output if
/// the script fails.
pub fn run_check<I: AsRef<OsStr>>(script: &str, args: impl IntoIterator<Item = I>) {
    let output = Command::new(python())
        .arg(workspace_root().join("fmu-export/tests").join(script))
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "{script} failed:\n{stdout}\n{stderr}"
    );
}

/// `plant-fmu --fmi-version <version>`.
pub fn build_fmu(dir: &Path, version: &str) -> PathBuf {
    let fmu = dir.join("imp_plant.fmu");
    let status = Command::new(env!("CARGO_BIN_EXE_plant-fmu"))
        .arg("--out")
        .arg(&fmu)
        .args(["--fmi-version", version])
        .status()
        .unwrap();
    assert!(status.success());
    fmu
}

/// (the output columns after `time`, the rows).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let columns = header.split(',').skip(1).map(str::to_owned).collect();
    let rows = lines
        .map(|line| line.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (columns, rows)
}

/// max over all channels of |a − b| / max(|b| over the channel) (NaN must meet NaN).
pub fn relative_difference(rows: &[Vec<f64>], expected: &[Vec<f64>]) -> f64 {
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
