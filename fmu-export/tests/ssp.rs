//! The FMI 2.0 plant FMU in co-simulation masters that are not ours: a two-FMU velocity loop
//! (the plant and the pythonfmu PI controller of fmu-import/tests/pi_controller.py) described
//! by the shipped example's SystemStructure.ssd (examples/ssp/), packed here, run by libcosim (libcosimpy) and by FMPy's simulate_ssp
//! (fmu-export/tests/ssp_check.py). Both are fixed-step Jacobi masters over the same FMUs, so
//! their traces must agree.

mod support;

use std::io::Write;
use std::path::{Path, PathBuf};

use support::{build_fmu, python, read_csv, relative_difference, run_check};

#[path = "../../fmu-import/tests/support/pythonfmu.rs"]
mod pythonfmu;

/// Relative agreement required of libcosim's trace against FMPy's.
const TOLERANCE: f64 = 1e-12;

const STEP_S: f64 = 0.001;
const STOP_S: f64 = 0.625;
/// The controller's reference v̂_ref and the time of the plant's built-in load step: the
/// scenarios/pi.toml experiment, set through the .ssd's parameter bindings (the step, stop
/// time and these values are those of examples/ssp/SystemStructure.ssd).
const REFERENCE: f64 = 1.0;
const LOAD_STEP_S: f64 = 0.3125;

/// The shipped example's SystemStructure.ssd (examples/ssp/): plant.velocity →
/// controller.velocity, controller.command → plant.command, the experiment above bound as
/// parameters, the step size both as SSP DefaultExperiment and as libcosim's annotation
/// (libcosim reads only the latter). It names the FMUs resources/imp_plant.fmu and
/// resources/PiController.fmu.
fn system_structure() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/ssp/SystemStructure.ssd");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The .ssp archive (zipped: FMPy reads only archives): the .ssd and both FMUs.
fn write_ssp(dir: &Path, plant: &Path, controller: &Path) -> PathBuf {
    let ssp = dir.join("loop.ssp");
    let mut archive = zip::ZipWriter::new(std::fs::File::create(&ssp).unwrap());
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    archive.start_file("SystemStructure.ssd", options).unwrap();
    archive.write_all(system_structure().as_bytes()).unwrap();
    for (fmu, packed) in [(plant, "imp_plant.fmu"), (controller, "PiController.fmu")] {
        archive
            .start_file(format!("resources/{packed}"), options)
            .unwrap();
        archive.write_all(&std::fs::read(fmu).unwrap()).unwrap();
    }
    archive.finish().unwrap();
    ssp
}

#[test]
fn libcosim_runs_the_fmi2_plant_in_a_loop_from_an_ssp_as_fmpy_does() {
    let dir = tempfile::tempdir().unwrap();
    let plant = build_fmu(dir.path(), "2");
    let (controller, _libpython) = pythonfmu::pi_fmu(&python(), dir.path());
    let ssp = write_ssp(dir.path(), &plant, &controller);
    run_check(
        "ssp_check.py",
        [
            ssp.into_os_string(),
            dir.path().as_os_str().to_owned(),
            format!("{STOP_S:?}").into(),
            format!("{STEP_S:?}").into(),
        ],
    );

    let (columns, fmpy) = read_csv(&dir.path().join("fmpy.csv"));
    let (libcosim_columns, libcosim) = read_csv(&dir.path().join("libcosim.csv"));
    assert_eq!(columns, ["plant.velocity", "controller.command"]);
    assert_eq!(libcosim_columns, columns);
    let steps = (STOP_S / STEP_S).round() as usize;
    assert_eq!(fmpy.len(), steps);
    assert_eq!(libcosim.len(), steps);
    for (k, (a, b)) in fmpy.iter().zip(&libcosim).enumerate() {
        let t = (k + 1) as f64 * STEP_S;
        assert!(
            (a[0] - t).abs() < 1e-9 && (b[0] - t).abs() < 1e-9,
            "step {k}: times {} / {}",
            a[0],
            b[0]
        );
    }

    // The loop works: the velocity follows the reference (the bound parameters arrived),
    // and the load step pulls it down.
    let velocity = |t: f64| fmpy[(t / STEP_S).round() as usize - 1][1];
    let before_load = velocity(LOAD_STEP_S - STEP_S);
    assert!(
        (before_load - REFERENCE).abs() < 0.2 * REFERENCE,
        "v̂ = {before_load} before the load step, reference {REFERENCE}"
    );
    let after_load = fmpy
        .iter()
        .filter(|row| row[0] > LOAD_STEP_S)
        .map(|row| row[1])
        .fold(f64::INFINITY, f64::min);
    assert!(
        after_load < before_load - 0.01,
        "{after_load} vs {before_load}"
    );

    let difference = relative_difference(&libcosim, &fmpy);
    let identical = fmpy.iter().zip(&libcosim).all(|(a, b)| {
        a[1..]
            .iter()
            .zip(&b[1..])
            .all(|(x, y)| x.to_bits() == y.to_bits())
    });
    println!(
        "libcosim vs FMPy simulate_ssp, {steps} steps: max relative difference {difference:e}, \
         bit-identical: {identical}"
    );
    assert!(difference <= TOLERANCE, "{difference:e}");
}
