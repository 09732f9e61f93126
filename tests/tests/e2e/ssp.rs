//! SSP systems through the command line (docs/ssp.md, "Running an SSP system"): the shipped
//! example (examples/ssp/: the FMI 2.0 plant FMU and the pythonfmu PI controller in one .ssp),
//! built by its script, printed by `orchestrator system` and run by `orchestrator run`, against
//! libcosim and FMPy's simulate_ssp running the same .ssp (fmu-export/tests/ssp_check.py);
//! every bad input refused with exit 2 and nothing written; an FMU failing mid-run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::support::{binaries_dir, columns, python, workspace_root};

/// Required agreement of our trace with each independent master's.
const TOLERANCE: f64 = 1e-12;
/// The example's experiment (examples/ssp/SystemStructure.ssd).
const STEP_S: f64 = 0.001;
const STOP_S: f64 = 0.625;
const TICKS: usize = 625;

/// The example, built into `dir` by examples/ssp/build.sh: (loop.ssp, the libpython to
/// preload). `dir` also holds the two FMUs it packed.
fn build_example(dir: &Path) -> (PathBuf, PathBuf) {
    let output = Command::new(workspace_root().join("examples/ssp/build.sh"))
        .arg(dir)
        .env("PLANT_FMU", binaries_dir().join("plant-fmu"))
        .env("PYTHON", python())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(
        output.status.success() && lines.len() == 2,
        "examples/ssp/build.sh (scripts/test.sh installs pythonfmu into .venv): {stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    (lines[0].into(), lines[1].into())
}

fn orchestrator(args: &[&str]) -> Output {
    Command::new(binaries_dir().join("orchestrator"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn text(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// `orchestrator run SSP --out OUT --preload LIBPYTHON ARGS...`
fn run(ssp: &Path, out: &Path, libpython: &Path, args: &[&str]) -> Output {
    let mut all = vec![
        "run",
        text(ssp),
        "--out",
        text(out),
        "--preload",
        text(libpython),
    ];
    all.extend(args);
    orchestrator(&all)
}

/// The rows of a CSV file written by ssp_check.py: time, then its connectors.
fn master_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    columns(&std::fs::read_to_string(path).unwrap())
}

#[test]
fn the_shipped_ssp_example_runs_as_libcosim_and_fmpy_run_it() {
    let dir = tempfile::tempdir().unwrap();
    let (ssp, libpython) = build_example(dir.path());

    let printed = orchestrator(&["system", text(&ssp)]);
    let stdout = String::from_utf8_lossy(&printed.stdout);
    assert!(
        printed.status.success(),
        "{}",
        String::from_utf8_lossy(&printed.stderr)
    );
    for expected in [
        "system plant-pi-loop (",
        "step 0.001 s, stop time 0.625 s",
        "  plant (fmu (FMI 2.0), ",
        "  controller (fmu (FMI 2.0), ",
        "port fingerprint ",
        "  plant.velocity -> controller.velocity",
        "  controller.command -> plant.command",
        "master: jacobi",
        "step order: plant, controller (each reads the outputs of the previous tick)",
    ] {
        assert!(stdout.contains(expected), "{expected:?} in\n{stdout}");
    }
    // The bound reference is the unconnected input's start value.
    assert!(
        stdout.contains("(unconnected: controller.reference keeps its start value 1)"),
        "{stdout}"
    );

    // Without --in-process: each FMU in a process of its own, on the bus.
    let out = dir.path().join("out");
    let output = run(&ssp, &out, &libpython, &["--plot"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        stdout.contains("(afap, jacobi, 2 participants)") && stdout.contains("round trip p50"),
        "{stdout}"
    );
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    // The plant FMU has no `reference` output: not the loop's figure, every signal instead.
    let (header, _) = columns(&trace);
    let texts = imp_plots::test_support::svg_texts(&out.join("plot.svg"));
    for signal in &header[2..] {
        assert!(texts.contains(signal), "{signal} not in plot.svg");
    }
    let recorded = crate::systems::recording_check(&out);
    assert!(
        recorded.contains(&format!("ok: {TICKS} rows x 2 participants")),
        "{recorded}"
    );
    let (header, ours) = columns(&trace);
    assert_eq!(ours.len(), TICKS);
    let column = |name: &str| {
        header
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let (velocity, command) = (column("plant.velocity"), column("controller.command"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed", "{summary}");
    assert_eq!(summary["mode"], "afap", "{summary}");
    assert_eq!(
        summary["participants"][1]["name"], "controller",
        "{summary}"
    );
    assert_eq!(
        summary["last_completed_tick"],
        TICKS as u64 - 1,
        "{summary}"
    );

    let check = workspace_root().join("fmu-export/tests/ssp_check.py");
    let masters = Command::new(python())
        .arg(check)
        .arg(&ssp)
        .arg(dir.path())
        .arg(format!("{STOP_S:?}"))
        .arg(format!("{STEP_S:?}"))
        .output()
        .unwrap();
    assert!(
        masters.status.success(),
        "ssp_check.py: {}\n{}",
        String::from_utf8_lossy(&masters.stdout),
        String::from_utf8_lossy(&masters.stderr)
    );
    // Our tick k holds the outputs at t_k; a master's row j those after its step j, at
    // t_{j+1}: our row j + 1. Their last row, at the stop time, has no partner.
    let mut largest = Vec::new();
    for master in ["fmpy", "libcosim"] {
        let (names, theirs) = master_rows(&dir.path().join(format!("{master}.csv")));
        assert_eq!(names, ["time", "plant.velocity", "controller.command"]);
        assert_eq!(theirs.len(), TICKS, "{master}");
        let mut difference = 0.0_f64;
        for (row, their) in ours[1..].iter().zip(&theirs) {
            assert!(
                (row[1] - their[0]).abs() < 1e-9,
                "{master}: t {row:?} {their:?}"
            );
            difference = difference
                .max((row[velocity] - their[1]).abs())
                .max((row[command] - their[2]).abs());
        }
        largest.push(difference);
    }
    println!(
        "orchestrator run loop.ssp against FMPy simulate_ssp: {:e}, against libcosim: {:e} \
         (max |difference| over plant.velocity and controller.command, {} samples)",
        largest[0],
        largest[1],
        TICKS - 1
    );
    assert!(largest.iter().all(|&d| d <= TOLERANCE), "{largest:?}");
    // The loop works: the velocity reaches the reference before the load step at 0.3125 s and
    // dips after it.
    let before_load = ours[312][velocity];
    assert!((before_load - 1.0).abs() < 0.2, "{before_load}");
    let dip = ours[313..]
        .iter()
        .map(|r| r[velocity])
        .fold(f64::MAX, f64::min);
    assert!(dip < before_load - 0.01, "{dip} after {before_load}");

    // In this process, and on the bus paced in real time, the same trace byte for byte
    // (compared as text: equal bytes are equal values, NaN, the linear plant's torque, included).
    for (how, flags) in [
        ("in process", &["--in-process"][..]),
        ("realtime", &["--pacing", "realtime"]),
    ] {
        let again = dir.path().join(how);
        let output = run(&ssp, &again, &libpython, flags);
        assert!(
            output.status.success(),
            "{how}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            std::fs::read_to_string(again.join("trace.csv")).unwrap() == trace,
            "{how}: the trace differs from the afap run's on the bus"
        );
    }

    // No output has direct feedthrough, so Gauss-Seidel reads the same values as Jacobi; a
    // shorter stop time keeps the first rows, in process and on the bus.
    for (how, mode, on_the_bus) in [
        ("in process", "in_process", false),
        ("on the bus", "afap", true),
    ] {
        let short = dir.path().join(format!("short {how}"));
        let mut flags = vec!["--master", "gauss-seidel", "--duration-s", "0.05"];
        if !on_the_bus {
            flags.push("--in-process");
        }
        let output = run(&ssp, &short, &libpython, &flags);
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(
            output.status.success(),
            "{how}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            stdout.contains(&format!("({mode}, gauss-seidel, 2 participants)")),
            "{how}: {stdout}"
        );
        let short_trace = std::fs::read_to_string(short.join("trace.csv")).unwrap();
        let short_lines: Vec<&str> = short_trace.lines().collect();
        assert_eq!(short_lines.len(), 1 + 50, "{how}");
        assert_eq!(
            short_lines[..],
            trace.lines().take(1 + 50).collect::<Vec<_>>()[..],
            "{how}"
        );
    }
}

/// A folder holding the example's SystemStructure.ssd edited by `edit` and its two FMUs (from
/// `built`, build.sh's output folder) under resources/.
fn bare_example(built: &Path, into: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    let ssd =
        std::fs::read_to_string(workspace_root().join("examples/ssp/SystemStructure.ssd")).unwrap();
    let edited = edit(&ssd);
    assert_ne!(edited, ssd, "the edit changed nothing");
    std::fs::create_dir_all(into.join("resources")).unwrap();
    std::fs::write(into.join("SystemStructure.ssd"), edited).unwrap();
    for fmu in ["imp_plant.fmu", "PiController.fmu"] {
        std::fs::copy(built.join(fmu), into.join("resources").join(fmu)).unwrap();
    }
    into.to_path_buf()
}

/// The line of `ssd` (1-based) that contains `needle`.
fn line_of(ssd: &str, needle: &str) -> usize {
    ssd.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn the_ssp_examples_controller_fmu_on_another_host_gives_the_local_trace() {
    let _one_at_a_time = crate::support::exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (ssp, libpython) = build_example(dir.path());
    let local = dir.path().join("local");
    let run_here = run(&ssp, &local, &libpython, &[]);
    assert!(
        run_here.status.success(),
        "{}",
        String::from_utf8_lossy(&run_here.stderr)
    );

    let endpoint = crate::system_link::free_endpoint();
    let far_run_id = crate::support::unique_run_id("far-ssp");
    let participant = binaries_dir().join("orchestrator");
    let command = [
        text(&participant),
        "participant",
        "--name",
        "controller",
        "--run-id",
        &far_run_id,
        "--ssp",
        text(&ssp),
        "--preload",
        text(&libpython),
        "--pacing",
        "afap",
    ];
    let far = crate::system_link::far("controller", &far_run_id, &endpoint, &command);
    let remote = dir.path().join("remote");
    let link = [
        "--remote",
        "controller",
        "--link-listen",
        &endpoint,
        "--insecure-link",
    ];
    let run_there = run(&ssp, &remote, &libpython, &link);
    let (far_code, _, far_err) = crate::system_link::finished(far);
    assert!(
        run_there.status.success(),
        "{}\nfar: {far_err}",
        String::from_utf8_lossy(&run_there.stderr)
    );
    assert_eq!(far_code, Some(0), "{far_err}");
    let read = |out: &Path| std::fs::read(out.join("trace.csv")).unwrap();
    assert!(
        read(&remote) == read(&local),
        "the trace with the controller FMU across the link differs"
    );
}

#[test]
fn bad_ssp_input_is_refused_with_exit_2_and_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let (_ssp, libpython) = build_example(dir.path());
    let shipped =
        std::fs::read_to_string(workspace_root().join("examples/ssp/SystemStructure.ssd")).unwrap();
    type Edit = Box<dyn Fn(&str) -> String>;
    let cases: Vec<(&str, Edit, String)> = vec![
        (
            "missing-fmu",
            Box::new(|s: &str| s.replace("resources/PiController.fmu", "resources/Missing.fmu")),
            format!(
                "SystemStructure.ssd:{}: <Component>: component \"controller\": FMU \
                 \"resources/Missing.fmu\" not found",
                line_of(&shipped, "resources/PiController.fmu")
            ),
        ),
        (
            "not-ssd",
            Box::new(|s: &str| {
                s.replace("<ssd:System name", "<ssd:Sistem name")
                    .replace("</ssd:System>", "</ssd:Sistem>")
            }),
            format!(
                "SystemStructure.ssd:{}: <SystemStructureDescription>: not valid SSD: no \
                 <ssd:System> element",
                line_of(&shipped, "<ssd:SystemStructureDescription")
            ),
        ),
        (
            "binding-names-no-variable",
            Box::new(|s: &str| s.replace("\"disturbance.amplitude\"", "\"disturbance.amplitud\"")),
            format!(
                "SystemStructure.ssd:{}: parameter \"disturbance.amplitud\" names no variable of \
                 component \"plant\"",
                line_of(&shipped, "\"disturbance.amplitude\"")
            ),
        ),
    ];
    for (name, edit, expected) in cases {
        let folder = bare_example(dir.path(), &dir.path().join(name), edit);
        let out = dir.path().join(format!("{name}-out"));
        // The folder, as `system` and `run` take it, and the .ssd itself.
        for path in [folder.clone(), folder.join("SystemStructure.ssd")] {
            for output in [
                orchestrator(&["system", text(&path)]),
                run(&path, &out, &libpython, &[]),
            ] {
                let stderr = String::from_utf8_lossy(&output.stderr);
                assert_eq!(output.status.code(), Some(2), "{name}: {stderr}");
                let first = stderr.lines().next().unwrap_or_default();
                assert!(
                    first.starts_with("error: ") && first.contains(&expected),
                    "{name}: expected {expected:?} in\n{stderr}"
                );
                assert!(!out.exists(), "{name}: {} was written", out.display());
            }
        }
    }

    // The pythonfmu controller without its libpython: bad input naming the flag.
    let ssp = dir.path().join("loop.ssp");
    let out = dir.path().join("no-preload-out");
    let output = orchestrator(&["run", text(&ssp), "--out", text(&out)]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("PiController") && stderr.contains("--preload LIB"),
        "{stderr}"
    );
    assert!(!out.exists());
    // What only a scenario's run has.
    let output = run(
        &ssp,
        &out,
        &libpython,
        &["--rate-hz", "2000", "--trace-every", "2"],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--rate-hz, --trace-every cannot be used with it"),
        "{stderr}"
    );
    assert!(!out.exists());
    // A participant process for a component the file does not have.
    let output = orchestrator(&[
        "participant",
        "--ssp",
        text(&ssp),
        "--name",
        "observer",
        "--run-id",
        "never-started",
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("there is no component `observer` (components: plant, controller)"),
        "{stderr}"
    );
}

#[test]
fn an_fmu_failing_mid_run_keeps_the_rows_done_and_names_participant_and_tick() {
    let dir = tempfile::tempdir().unwrap();
    let (_ssp, libpython) = build_example(dir.path());
    let tick = 40;
    // The controller's fault injection (fmu-import/tests/pi_controller.py): its doStep number
    // `fail_at_tick` raises, which pythonfmu returns as fmi2Fatal.
    let folder = bare_example(dir.path(), &dir.path().join("failing"), |s| {
        s.replace(
            r#"<ssv:Parameter name="reference">"#,
            &format!(
                r#"<ssv:Parameter name="fail_at_tick"><ssv:Integer value="{tick}"/></ssv:Parameter><ssv:Parameter name="reference">"#
            ),
        )
    });
    let named = format!("participant `controller` at tick {tick}: FMU ");
    for (how, flags) in [("in process", &["--in-process"][..]), ("on the bus", &[])] {
        let out = dir.path().join(format!("out {how}"));
        let output = run(&folder, &out, &libpython, flags);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{how}: {stderr}");
        let error = stderr
            .lines()
            .find(|l| l.starts_with("error:"))
            .unwrap_or_default();
        assert!(
            error.contains(&named) && error.contains("fmi2DoStep returned"),
            "{how}: {stderr}"
        );
        let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
        let (header, rows) = columns(&trace);
        assert_eq!(rows.len(), tick, "{how}");
        assert!(rows.iter().all(|row| row.len() == header.len()));
        assert!(trace.ends_with('\n'));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["status"], "failed", "{how}: {summary}");
        assert_eq!(
            summary["last_completed_tick"],
            tick as u64 - 1,
            "{how}: {summary}"
        );
        let reason = summary["reason"].as_str().unwrap_or_default();
        assert!(reason.contains(&named), "{how}: {summary}");
    }

    // `fail_at_start` = 1 fails fmi2ExitInitializationMode: the run stops before its first row.
    let folder = bare_example(dir.path(), &dir.path().join("failing-at-start"), |s| {
        s.replace(
            r#"<ssv:Parameter name="reference">"#,
            r#"<ssv:Parameter name="fail_at_start"><ssv:Integer value="1"/></ssv:Parameter><ssv:Parameter name="reference">"#,
        )
    });
    let out = dir.path().join("out-at-start");
    let output = run(&folder, &out, &libpython, &["--in-process"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    let failed_to_start = |stderr: &str| {
        stderr.contains("participant `controller` while initialising: FMU ")
            && stderr.contains("fmi2ExitInitializationMode returned")
    };
    assert!(failed_to_start(&stderr), "{stderr}");
    let (_, rows) = columns(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    assert!(rows.is_empty());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed", "{summary}");
    assert_eq!(
        summary["last_completed_tick"],
        serde_json::Value::Null,
        "{summary}"
    );
    // On the bus its process ends before it joins: the run is refused, nothing written.
    let out = dir.path().join("out-at-start-on-the-bus");
    let output = run(&folder, &out, &libpython, &[]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        failed_to_start(&stderr) && stderr.contains("before it joined"),
        "{stderr}"
    );
    assert!(!out.exists(), "{}", out.display());
}

/// The linear plant FMU's shaft torque is NaN (not modelled): connected to the controller's
/// input, it stops the run under both masters at the first tick that reads it, naming the output,
/// the input and the tick, with the trace's header written whole.
#[test]
fn a_nan_on_a_connection_stops_the_run_naming_output_input_and_tick() {
    let dir = tempfile::tempdir().unwrap();
    let (_ssp, libpython) = build_example(dir.path());
    let folder = bare_example(dir.path(), &dir.path().join("torque"), |s| {
        s.replace(
            r#"<ssd:Connector name="velocity" kind="output"><ssc:Real/></ssd:Connector>"#,
            r#"<ssd:Connector name="velocity" kind="output"><ssc:Real/></ssd:Connector><ssd:Connector name="shaft_torque_nm" kind="output"><ssc:Real/></ssd:Connector>"#,
        )
        .replace(
            r#"startConnector="velocity""#,
            r#"startConnector="shaft_torque_nm""#,
        )
    });
    let named = "participant `plant` at tick 0: output `shaft_torque_nm` is NaN, read by \
                 `controller.velocity`: the bus takes finite values only";
    for (how, flags) in [("in process", &["--in-process"][..]), ("on the bus", &[])] {
        let out = dir.path().join(format!("out {how}"));
        let output = run(&folder, &out, &libpython, flags);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{how}: {stderr}");
        assert!(stderr.contains(named), "{how}: {stderr}");
        let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
        assert!(
            trace.starts_with("tick,t_s,") && trace.lines().count() == 1 && trace.ends_with('\n'),
            "{how}: {trace}"
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["status"], "failed", "{how}: {summary}");
        assert_eq!(summary["last_completed_tick"], serde_json::Value::Null);
        assert!(
            summary["reason"]
                .as_str()
                .unwrap_or_default()
                .contains(named),
            "{how}: {summary}"
        );
    }
}

/// The example's system written as a scenario of two `fmu` participants (docs/systems.md): the
/// .ssp's trace byte for byte, in process and on the bus; a bad start value is bad input naming
/// the table key and its line.
#[test]
fn the_example_as_a_toml_system_of_fmu_participants_gives_the_ssp_trace() {
    let dir = tempfile::tempdir().unwrap();
    let (ssp, libpython) = build_example(dir.path());
    let out = dir.path().join("from-ssp");
    let output = run(&ssp, &out, &libpython, &["--in-process"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let expected = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let scenario = |plant_parameters: &str| {
        format!(
            r#"description = "examples/ssp as a scenario"
duration_s = 0.625

[bus]
rate_hz = 1000.0
master = "jacobi"
pacing = "afap"

[[participant]]
name = "plant"
kind = "fmu"
path = "{}"
parameters = {{ {plant_parameters} }}

[[participant]]
name = "controller"
kind = "fmu"
path = "{}"
preload = ["{}"]
parameters = {{ reference = 1 }}

[[connection]]
from = "plant.velocity"
to = ["controller.velocity"]

[[connection]]
from = "controller.command"
to = ["plant.command"]
"#,
            dir.path().join("imp_plant.fmu").display(),
            dir.path().join("PiController.fmu").display(),
            libpython.display()
        )
    };
    let file = dir.path().join("loop.toml");
    std::fs::write(
        &file,
        scenario(
            r#""plant.fidelity" = "linear", "disturbance.amplitude" = 0.75, "disturbance.start_s" = 0.3125"#,
        ),
    )
    .unwrap();
    let printed = orchestrator(&["system", text(&file)]);
    let stdout = String::from_utf8_lossy(&printed.stdout);
    assert!(
        printed.status.success(),
        "{}",
        String::from_utf8_lossy(&printed.stderr)
    );
    assert!(
        stdout.contains("  plant (fmu (FMI 2.0), ")
            && stdout.contains("step order: plant, controller"),
        "{stdout}"
    );
    for (how, flags) in [("in process", &["--in-process"][..]), ("on the bus", &[])] {
        let out = dir.path().join(format!("from-toml {how}"));
        let output = orchestrator(&[&["run", text(&file), "--out", text(&out)], flags].concat());
        assert!(
            output.status.success(),
            "{how}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            std::fs::read_to_string(out.join("trace.csv")).unwrap() == expected,
            "{how}: the scenario's trace differs from the .ssp's"
        );
    }

    // An enumeration item the FMU does not have, and a parameter it does not have.
    for (parameters, expected) in [
        (
            r#""valve.preset" = "medium""#,
            "loop.toml:9: invalid `participant.0.parameters.valve.preset`: `valve.preset` has no \
             item `medium` (items: none, slow, fast, custom)",
        ),
        (
            r#""disturbance.amplitud" = 1.0"#,
            "loop.toml:9: invalid `participant.0.parameters.disturbance.amplitud`: \
             `disturbance.amplitud` is no variable of the FMU",
        ),
    ] {
        std::fs::write(&file, scenario(parameters)).unwrap();
        let out = dir.path().join("refused");
        let output = orchestrator(&["run", text(&file), "--out", text(&out)]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(expected), "{expected:?} in\n{stderr}");
        assert!(!out.exists());
    }
}
