//! The FMI 2.0 plant FMU in co-simulation masters that are not ours: a two-FMU velocity loop
//! (the plant and the pythonfmu PI controller of fmu-import/tests/pi_controller.py) described
//! by an .ssp this test writes, run by libcosim (libcosimpy) and by FMPy's simulate_ssp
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
/// The controller's reference v̂_ref and the plant's built-in load step F̂ and its time: the
/// scenarios/pi.toml experiment, set through the .ssd's parameter bindings.
const REFERENCE: f64 = 1.0;
const LOAD_STEP_HAT: f64 = 0.75;
const LOAD_STEP_S: f64 = 0.3125;

/// SystemStructure.ssd: plant.velocity → controller.velocity, controller.command →
/// plant.command; the step size both as SSP DefaultExperiment and as libcosim's annotation
/// (libcosim reads only the latter).
fn system_structure(plant: &str, controller: &str) -> String {
    let real = |name: &str, value: f64| {
        format!("<ssv:Parameter name=\"{name}\"><ssv:Real value=\"{value:?}\"/></ssv:Parameter>")
    };
    let bindings = |set: &str, parameters: &[String]| {
        format!(
            "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>\
             <ssv:ParameterSet version=\"1.0\" name=\"{set}\"><ssv:Parameters>{}</ssv:Parameters>\
             </ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>",
            parameters.concat()
        )
    };
    let connector = |name: &str, kind: &str| {
        format!("<ssd:Connector name=\"{name}\" kind=\"{kind}\"><ssc:Real/></ssd:Connector>")
    };
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="plant-pi-loop"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">
  <ssd:System name="loop">
    <ssd:Elements>
      <ssd:Component name="plant" type="application/x-fmu-sharedlibrary" source="resources/{plant}">
        <ssd:Connectors>{}{}</ssd:Connectors>
        {}
      </ssd:Component>
      <ssd:Component name="controller" type="application/x-fmu-sharedlibrary" source="resources/{controller}">
        <ssd:Connectors>{}{}</ssd:Connectors>
        {}
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="plant" startConnector="velocity" endElement="controller" endConnector="velocity"/>
      <ssd:Connection startElement="controller" startConnector="command" endElement="plant" endConnector="command"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="{STOP_S:?}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{STEP_S:?}"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"#,
        connector("command", "input"),
        connector("velocity", "output"),
        bindings(
            "plant",
            &[
                real("disturbance.amplitude", LOAD_STEP_HAT),
                real("disturbance.start_s", LOAD_STEP_S),
            ]
        ),
        connector("velocity", "input"),
        connector("command", "output"),
        bindings("controller", &[real("reference", REFERENCE)]),
    )
}

/// The .ssp archive (zipped: FMPy reads only archives): the .ssd and both FMUs.
fn write_ssp(dir: &Path, plant: &Path, controller: &Path) -> PathBuf {
    let name = |path: &Path| path.file_name().unwrap().to_string_lossy().into_owned();
    let ssp = dir.join("loop.ssp");
    let mut archive = zip::ZipWriter::new(std::fs::File::create(&ssp).unwrap());
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    archive.start_file("SystemStructure.ssd", options).unwrap();
    archive
        .write_all(system_structure(&name(plant), &name(controller)).as_bytes())
        .unwrap();
    for fmu in [plant, controller] {
        archive
            .start_file(format!("resources/{}", name(fmu)), options)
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
