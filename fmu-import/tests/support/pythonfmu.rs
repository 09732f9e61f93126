//! The third-party FMU of the FMU tests: a PI controller that pythonfmu builds from
//! fmu-import/tests/pi_controller.py. Included with `#[path]` by the importer's tests
//! (fmu-import/tests/import.rs) and the e2e tests (tests/tests/e2e/fmu.rs); both crates sit at
//! the top of the workspace, so the script is found from either manifest directory.

use std::path::{Path, PathBuf};
use std::process::Command;

/// (the pythonfmu PI controller FMU built into `dir`, the libpython its binary needs preloaded),
/// by fmu-import/tests/build_pi_fmu.py run with `python`, an interpreter that has pythonfmu
/// (scripts/test.sh installs it into the repo's .venv from fmu-import/tests/requirements.txt).
pub fn pi_fmu(python: &Path, dir: &Path) -> (PathBuf, PathBuf) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fmu-import/tests/build_pi_fmu.py");
    let output = Command::new(python)
        .arg(&script)
        .arg(dir)
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", python.display()));
    let stdout = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(
        output.status.success() && lines.len() == 2,
        "{} with {} (scripts/test.sh installs pythonfmu into .venv): {}",
        script.display(),
        python.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    (lines[0].into(), lines[1].into())
}
