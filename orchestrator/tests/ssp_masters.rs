//! An SSP system of two third-party FMI 2.0 FMUs (pythonfmu, orchestrator/tests/ssp_masters/)
//! run by our executor with the Jacobi master, against the same .ssp run by two independent
//! Jacobi masters, FMPy's `simulate_ssp` and libcosim (`libcosimpy`), each in its own Python
//! process (libcosim takes its host down on some bad input). Also: what `system_from_ssp` makes
//! of the file, each bad input it refuses, and an FMU failing mid-run.
//!
//! Tick alignment: after our tick k the executor holds the outputs at t_k = k h (published
//! before that tick's doStep). Both masters record the outputs after each step, at its end:
//! their j-th value is the output at t_{j+1}, our tick j + 1.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use imp_orchestrator::fmu_model::FmuParticipant;
use imp_orchestrator::ssp_system::{system_from_ssp, SspOptions, SspRun};
use imp_system::{Executor, Location, Master, PortKind, System};

#[path = "../../fmu-import/tests/support/pythonfmu.rs"]
mod pythonfmu;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn python() -> PathBuf {
    let venv = workspace_root().join(".venv/bin/python");
    assert!(
        venv.is_file(),
        "{} missing: run scripts/test.sh (it installs pythonfmu, FMPy and libcosimpy)",
        venv.display()
    );
    venv
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/ssp_masters")
        .join(name)
}

/// (loop.ssp, libpython), built into `dir` by build_system.py with `arguments`.
fn build_system(dir: &Path, arguments: &[&str]) -> (PathBuf, PathBuf) {
    let output = Command::new(python())
        .arg(script("build_system.py"))
        .arg(dir)
        .args(arguments)
        .output()
        .unwrap();
    let stdout = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(
        output.status.success() && lines.len() == 2,
        "build_system.py: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    (lines[0].into(), lines[1].into())
}

type Trace = BTreeMap<String, Vec<f64>>;

/// The trace of `master` (fmpy or libcosim) run on `ssp` in a Python process of its own.
fn independent_trace(master: &str, ssp: &Path, dir: &Path) -> Trace {
    let out = dir.join(format!("{master}.json"));
    let output = Command::new(python())
        .arg(script("run_master.py"))
        .arg(master)
        .arg(ssp)
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    let tail: Vec<&str> = stderr.lines().rev().take(12).collect();
    let tail: Vec<&str> = tail.into_iter().rev().collect();
    if let Some(signal) = std::os::unix::process::ExitStatusExt::signal(&output.status) {
        panic!(
            "{master} crashed (signal {signal}) running {}; its last messages:\n{}",
            ssp.display(),
            tail.join("\n")
        );
    }
    assert!(
        output.status.success(),
        "{master} failed on {}: {}",
        ssp.display(),
        tail.join("\n")
    );
    serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

/// Our run: the outputs after ticks 1..ticks, named `participant.port`, and time_s = k h.
fn our_trace(run: SspRun) -> Trace {
    let plan = run.system.plan().unwrap();
    let names = run.system.signal_names();
    let ticks = run.ticks();
    let step_size_s = run.step_size_s;
    let mut executor = Executor::new(&run.system, &plan, run.models);
    let mut trace: Trace = names.iter().map(|n| (n.clone(), Vec::new())).collect();
    trace.insert("time_s".into(), Vec::new());
    for tick in 0..ticks {
        executor.tick(tick).unwrap();
        if tick == 0 {
            continue;
        }
        for (name, value) in names.iter().zip(executor.outputs()) {
            trace.get_mut(name).unwrap().push(*value);
        }
        trace
            .get_mut("time_s")
            .unwrap()
            .push(tick as f64 * step_size_s);
    }
    trace
}

/// The largest difference between `ours` and `theirs` over our samples (theirs has one more:
/// the output at the stop time, which our run would need a tick beyond it for).
fn largest_difference(ours: &Trace, theirs: &Trace) -> f64 {
    assert_eq!(
        ours.keys().collect::<Vec<_>>(),
        theirs.keys().collect::<Vec<_>>()
    );
    let mut largest = 0.0_f64;
    for (name, values) in ours {
        let other = &theirs[name];
        assert_eq!(values.len() + 1, other.len(), "{name}");
        for (a, b) in values.iter().zip(other) {
            largest = largest.max((a - b).abs());
        }
    }
    largest
}

fn open(ssp: &Path, libpython: &Path) -> SspRun {
    let options = SspOptions {
        preload: vec![libpython.to_path_buf()],
        ..SspOptions::default()
    };
    system_from_ssp(ssp, &options).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn jacobi_equals_fmpy_and_libcosim_to_1e_12() {
    let dir = tempfile::tempdir().unwrap();
    let (ssp, libpython) = build_system(dir.path(), &[]);
    let ours = our_trace(open(&ssp, &libpython));
    let fmpy = independent_trace("fmpy", &ssp, dir.path());
    let libcosim = independent_trace("libcosim", &ssp, dir.path());
    // The loop is not trivial: the speed rises towards the setpoint.
    let speed = &ours["plant.speed"];
    assert!(
        speed[5] > 0.3 && speed.iter().all(|v| v.is_finite()),
        "{speed:?}"
    );
    assert_eq!(speed.len(), 127);
    let to_fmpy = largest_difference(&ours, &fmpy);
    let to_libcosim = largest_difference(&ours, &libcosim);
    println!("largest difference: to FMPy {to_fmpy:e}, to libcosim {to_libcosim:e}");
    assert!(to_fmpy <= 1e-12, "FMPy: {to_fmpy:e}");
    assert!(to_libcosim <= 1e-12, "libcosim: {to_libcosim:e}");
}

#[test]
fn a_parameter_binding_is_applied_as_libcosim_applies_it_and_fmpy_ignores_it() {
    let dir = tempfile::tempdir().unwrap();
    let (ssp, libpython) = build_system(dir.path(), &["--proportional-gain", "1.5"]);
    let run = open(&ssp, &libpython);
    let controller = run.system.participant("controller").unwrap();
    assert_eq!(
        controller.port("proportional_gain").unwrap().start,
        vec![1.5]
    );
    let ours = our_trace(run);
    let libcosim = independent_trace("libcosim", &ssp, dir.path());
    let fmpy = independent_trace("fmpy", &ssp, dir.path());
    assert!(largest_difference(&ours, &libcosim) <= 1e-12);
    // FMPy runs the FMU's own start value 0.8.
    assert!(largest_difference(&ours, &fmpy) > 1e-3);
}

#[test]
fn the_system_has_every_fmu_variable_as_a_port_with_units_and_feedthrough() {
    let dir = tempfile::tempdir().unwrap();
    let (ssp, libpython) = build_system(dir.path(), &[]);
    let run = open(&ssp, &libpython);
    assert_eq!(
        (run.step_size_s, run.stop_time_s, run.ticks()),
        (0.015625, 2.0, 128)
    );
    assert_eq!(run.system.master, Master::Jacobi);
    let describe = |system: &System| -> Vec<String> {
        system
            .participants
            .iter()
            .flat_map(|p| {
                p.ports.iter().map(move |port| {
                    format!(
                        "{}.{} {} {} {:?} feedthrough={}",
                        p.name,
                        port.name,
                        port.kind.as_str(),
                        port.unit.as_deref().unwrap_or("-"),
                        port.start,
                        port.feedthrough
                    )
                })
            })
            .collect()
    };
    assert_eq!(
        describe(&run.system),
        [
            "plant.gain parameter m/(s.V) [2.0] feedthrough=false",
            "plant.time_constant parameter s [0.25] feedthrough=false",
            "plant.drive input V [0.0] feedthrough=false",
            "plant.speed output m/s [0.0] feedthrough=false",
            "controller.setpoint parameter m/s [1.0] feedthrough=false",
            "controller.proportional_gain parameter V.s/m [0.8] feedthrough=false",
            "controller.integral_gain parameter V/m [3.0] feedthrough=false",
            "controller.measurement input m/s [0.0] feedthrough=false",
            "controller.actuation output V [0.0] feedthrough=false",
        ]
    );
    let connections: Vec<String> = run
        .system
        .connections
        .iter()
        .map(|c| format!("{} -> {} (line {:?})", c.from, c.to[0], c.location.line))
        .collect();
    assert_eq!(
        connections,
        [
            "controller.actuation -> plant.drive (line Some(34))",
            "plant.speed -> controller.measurement (line Some(35))",
        ]
    );

    // Without declared dependencies every output counts as feedthrough, so Gauss-Seidel sees an
    // algebraic loop.
    let undeclared = tempfile::tempdir().unwrap();
    let (ssp, libpython) = build_system(undeclared.path(), &["--undeclared-dependencies"]);
    let mut run = open(&ssp, &libpython);
    let outputs: Vec<bool> = run
        .system
        .participants
        .iter()
        .flat_map(|p| p.ports_of(PortKind::Output).map(|port| port.feedthrough))
        .collect();
    assert_eq!(outputs, [true, true]);
    run.system.master = Master::GaussSeidel;
    let refused = run.system.plan().unwrap_err().to_string();
    assert!(refused.contains("loop"), "{refused}");
}

/// The .ssp's SSD, extracted beside its FMUs so that edited copies can be read as bare SSDs.
fn bare_system(dir: &Path) -> (PathBuf, String, PathBuf) {
    let (ssp, libpython) = build_system(dir, &[]);
    let archive = std::fs::File::open(&ssp).unwrap();
    let mut archive = zip::ZipArchive::new(archive).unwrap();
    archive.extract(dir.join("bare")).unwrap();
    let ssd = std::fs::read_to_string(dir.join("bare/SystemStructure.ssd")).unwrap();
    (dir.join("bare/SystemStructure.ssd"), ssd, libpython)
}

fn refusal(ssd_path: &Path, ssd: &str, libpython: &Path) -> String {
    std::fs::write(ssd_path, ssd).unwrap();
    let options = SspOptions {
        preload: vec![libpython.to_path_buf()],
        ..SspOptions::default()
    };
    match system_from_ssp(ssd_path, &options) {
        Ok(_) => panic!("accepted:\n{ssd}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_input_is_refused_naming_file_and_element() {
    let dir = tempfile::tempdir().unwrap();
    let (path, ssd, libpython) = bare_system(dir.path());
    let file = path.display().to_string();
    let cases = [
        (
            ssd.replace("FirstOrderPlant.fmu", "Missing.fmu"),
            format!("{file}:9: <Component>: component \"plant\": FMU \"resources/Missing.fmu\" not found"),
        ),
        (
            ssd.replace("ssd:System name", "ssd:Sistem name")
                .replace("</ssd:System>", "</ssd:Sistem>"),
            format!("{file}:2: <SystemStructureDescription>: not valid SSD: no <ssd:System> element"),
        ),
        (
            "not xml".to_string(),
            format!("{file}: not well-formed XML"),
        ),
        (
            ssd.replace(
                r#"name="proportional_gain""#,
                r#"name="proportional_gian""#,
            ),
            "parameter \"proportional_gian\" names no variable of component \"controller\""
                .into(),
        ),
        (
            ssd.replace(r#"name="drive" kind="input""#, r#"name="throttle" kind="input""#)
                .replace(r#"endConnector="drive""#, r#"endConnector="throttle""#),
            format!(
                "{file}:11: <Connector>: component \"plant\", connector \"throttle\": the FMU has no such port (its ports: gain, time_constant, drive, speed)"
            ),
        ),
        (
            ssd.replace(
                r#"name="measurement" kind="input""#,
                r#"name="measurement" kind="parameter""#,
            ),
            format!(
                "{file}:17: <Connector>: component \"controller\", connector \"measurement\": declared parameter, but the FMU's variable is an input"
            ),
        ),
        (
            ssd.replace(r#"endConnector="drive""#, r#"endConnector="brake""#),
            format!("{file}:34: <Connection>: component \"plant\" has no connector named \"brake\""),
        ),
        (
            ssd.replace(r#"<ssv:Real value="0.8"/>"#, r#"<ssv:String value="fast"/>"#),
            "parameter `controller.proportional_gain`: String(\"fast\") values cannot be set"
                .into(),
        ),
        (
            ssd.replace(r#"name="proportional_gain""#, r#"name="actuation""#),
            "parameter `controller.actuation`: `actuation` is an output, which the FMU computes: it cannot be set".into(),
        ),
        (
            ssd.replace(
                r#"<ssc:Annotation type="com.opensimulationplatform">"#,
                r#"<ssc:Annotation type="org.example">"#,
            ),
            format!("{file}: no step size: give DefaultExperiment an annotation"),
        ),
    ];
    for (edited, expected) in cases {
        assert_ne!(edited, ssd, "the edit for {expected:?} changed nothing");
        let message = refusal(&path, &edited, &libpython);
        assert!(
            message.contains(&expected),
            "expected {expected:?} in\n{message}"
        );
    }
}

#[test]
fn an_fmu_failing_mid_run_is_named_with_the_call_and_the_tick() {
    let dir = tempfile::tempdir().unwrap();
    let (pi, libpython) = pythonfmu::pi_fmu(&python(), dir.path());
    let mut participant = FmuParticipant::open("pi", &pi, Location::new("test", None))
        .unwrap_or_else(|e| panic!("{e}"));
    // An Integer parameter, a port like the Real ones.
    let fail_at = participant.participant().port("fail_at_tick").unwrap();
    assert_eq!(
        (fail_at.kind, fail_at.start.clone()),
        (PortKind::Parameter, vec![-1.0])
    );
    assert!(participant
        .set_start("fail_at_tick", 2.5)
        .unwrap_err()
        .contains("not an integer"));
    participant.set_start("fail_at_tick", 3.0).unwrap();
    let system = System {
        participants: vec![participant.participant().clone()],
        connections: Vec::new(),
        master: Master::Jacobi,
    };
    let model = participant.instantiate(0.001, 1.0, &[libpython]).unwrap();
    let plan = system.plan().unwrap();
    let mut executor = Executor::new(&system, &plan, vec![Box::new(model)]);
    let failure = (0..10)
        .find_map(|tick| executor.tick(tick).err())
        .expect("the FMU fails at its fourth doStep");
    let message = failure.to_string();
    assert_eq!(failure.tick, 3, "{message}");
    assert!(
        message.starts_with("participant `pi` at tick 3: FMU ")
            && message.contains("fmi2DoStep returned")
            && message.contains("fail_at_tick = 3"),
        "{message}"
    );
}

#[test]
fn without_a_step_size_we_refuse_what_libcosim_crashes_on_and_the_crash_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (path, ssd, libpython) = bare_system(dir.path());
    let unannotated = ssd.replace(
        r#"<ssc:Annotation type="com.opensimulationplatform">"#,
        r#"<ssc:Annotation type="org.example">"#,
    );
    let ours = refusal(&path, &unannotated, &libpython);
    assert!(ours.contains("no step size"), "{ours}");
    let ssp = dir.path().join("unannotated.ssp");
    let mut archive = zip::ZipWriter::new(std::fs::File::create(&ssp).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    for name in ["FirstOrderPlant.fmu", "PiSpeedController.fmu"] {
        archive
            .start_file(format!("resources/{name}"), options)
            .unwrap();
        let bytes = std::fs::read(dir.path().join("bare/resources").join(name)).unwrap();
        std::io::Write::write_all(&mut archive, &bytes).unwrap();
    }
    archive.start_file("SystemStructure.ssd", options).unwrap();
    std::io::Write::write_all(&mut archive, unannotated.as_bytes()).unwrap();
    archive.finish().unwrap();
    let crash = std::panic::catch_unwind(|| independent_trace("libcosim", &ssp, dir.path()))
        .expect_err("libcosim ran an SSP without a step size");
    let message = crash.downcast_ref::<String>().cloned().unwrap_or_default();
    assert!(
        message.starts_with("libcosim crashed (signal 11)"),
        "{message}"
    );
}

#[test]
fn the_exported_fmi3_plant_is_a_participant_with_every_variable_a_port() {
    let exe = std::env::current_exe().unwrap();
    let packer = exe.parent().unwrap().parent().unwrap().join("plant-fmu");
    assert!(
        packer.is_file(),
        "{} missing: run `cargo build --workspace --release` first",
        packer.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("imp_plant.fmu");
    let status = Command::new(&packer)
        .arg("--out")
        .arg(&fmu)
        .status()
        .unwrap();
    assert!(status.success());
    let mut plant = FmuParticipant::open("plant", &fmu, Location::new("test", Some(1))).unwrap();
    let participant = plant.participant().clone();
    let count = |kind| participant.ports_of(kind).count();
    // Two inputs and eight outputs; 36 Float64 and 2 Enumeration parameters; `time`
    // (independent) is no port.
    assert_eq!(
        (
            count(PortKind::Input),
            count(PortKind::Output),
            count(PortKind::Parameter)
        ),
        (2, 8, 38)
    );
    assert!(participant.port("time").is_none());
    let mass = participant.port("plant.nonlinear.mass_kg").unwrap();
    assert_eq!(
        (mass.unit.as_deref(), mass.start.clone()),
        (Some("kg"), vec![50.0])
    );
    // Its ModelStructure declares no dependencies on inputs: no output has feedthrough.
    assert!(participant
        .ports_of(PortKind::Output)
        .all(|p| !p.feedthrough));
    assert_eq!(participant.kind, "fmu (FMI 3.0)");
    plant.set_start("command", 0.5).unwrap();
    let system = System {
        participants: vec![plant.participant().clone()],
        connections: Vec::new(),
        master: Master::Jacobi,
    };
    let model = plant.instantiate(0.001, 1.0, &[]).unwrap();
    let plan = system.plan().unwrap();
    let mut executor = Executor::new(&system, &plan, vec![Box::new(model)]);
    for tick in 0..50 {
        executor.tick(tick).unwrap();
    }
    let names = system.signal_names();
    let velocity = names.iter().position(|n| n == "plant.velocity").unwrap();
    assert!(
        executor.outputs()[velocity] > 0.0,
        "{:?}",
        executor.outputs()
    );
}
