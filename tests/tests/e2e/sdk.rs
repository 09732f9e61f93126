//! Participants written with the SDKs (docs/sdk.md) end to end: a program with ports of its
//! own, in Rust or Python, started by the orchestrator or by hand with the environment the
//! orchestrator prints, gives the trace of the built-in participant it replaces, value for
//! value; a program with other ports is refused naming both lists; a non-finite output or a
//! Python exception ends the run naming the participant and the tick, with whole rows; an
//! external participant is refused in one process.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::support::{
    assert_replay_diverges_at, assert_replays_identical, binaries_dir, columns, exclusive,
    first_difference, python, unique_run_id, workspace_root,
};

/// The orchestrator as a user runs it: from the repository root (the Python example's
/// command names its script from there), with the test interpreter's directory first on PATH
/// (its `python3` has imp_cosim).
fn orchestrator_command() -> Command {
    let mut command = Command::new(binaries_dir().join("orchestrator"));
    command.current_dir(workspace_root()).stdin(Stdio::null());
    if let Some(bin) = python().parent().filter(|dir| !dir.as_os_str().is_empty()) {
        let path = std::env::var_os("PATH").unwrap_or_default();
        let dirs = std::iter::once(bin.to_path_buf()).chain(std::env::split_paths(&path));
        command.env("PATH", std::env::join_paths(dirs).unwrap());
    }
    command
}

fn orchestrator(args: &[&str]) -> Output {
    orchestrator_command().args(args).output().unwrap()
}

fn succeeded(output: &Output) -> String {
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(output.status.success(), "{stderr}");
    stderr
}

/// scenarios/systems/`name`.toml with `edit` applied, written into `dir`.
fn shipped_with(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text =
        std::fs::read_to_string(workspace_root().join(format!("scenarios/systems/{name}.toml")))
            .unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, edit(text)).unwrap();
    path
}

fn sdk_sensor_with(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    shipped_with(dir, "rust-sensor", edit)
}

/// The trace of the built-in sensor's scenario in one process, its sensor column named as the
/// SDK sensor's.
fn built_in_sensor_trace(dir: &Path, master: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let text =
        std::fs::read_to_string(workspace_root().join("scenarios/systems/sensor.toml")).unwrap();
    let scenario = dir.join(format!("sensor-{master}.toml"));
    std::fs::write(
        &scenario,
        text.replace("[bus]\n", &format!("[bus]\nmaster = \"{master}\"\n")),
    )
    .unwrap();
    let out = dir.join(format!("built-in-{master}"));
    succeeded(&orchestrator(&[
        "run",
        scenario.to_str().unwrap(),
        "--in-process",
        "--out",
        out.to_str().unwrap(),
    ]));
    let (header, rows) = columns(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    let header = header
        .into_iter()
        .map(|name| match name.as_str() {
            "sensor.output" => "sensor.filtered".to_string(),
            _ => name,
        })
        .collect();
    (header, rows)
}

/// `orchestrator run SCENARIO --pacing afap --out OUT`.
fn run_afap(scenario: &Path, out: &Path) -> Output {
    orchestrator_command()
        .arg("run")
        .arg(scenario)
        .args(["--pacing", "afap", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

/// [`run_afap`] of a run that must exit with `code`, its stderr saying each of `expected`.
pub fn run_afap_ending(scenario: &Path, out: &Path, code: i32, expected: &[&str]) {
    let run = run_afap(scenario, out);
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(run.status.code(), Some(code), "{stderr}");
    for text in expected {
        assert!(stderr.contains(text), "{text:?} in {stderr}");
    }
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// A run that ended early: `summary.json` says failed, naming `participant`, and the trace
/// has whole rows only; the number of rows.
fn failed_with_whole_rows(out: &Path, participant: &str) -> usize {
    let summary = summary(out);
    assert_eq!(summary["status"], "failed", "{summary}");
    assert!(
        summary["reason"]
            .as_str()
            .unwrap()
            .contains(&format!("`{participant}`")),
        "{summary}"
    );
    let (header, rows) = trace(out);
    assert!(
        rows.iter().all(|row| row.len() == header.len()),
        "a torn row"
    );
    rows.len()
}

fn trace(out: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    columns(&std::fs::read_to_string(out.join("trace.csv")).unwrap())
}

#[test]
fn the_rust_and_python_sdk_sensors_give_the_built_in_sensors_trace_under_both_masters() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    for (sdk, master) in [
        ("rust-sensor", "gauss-seidel"),
        ("rust-sensor", "jacobi"),
        ("python-sensor", "gauss-seidel"),
        ("python-sensor", "jacobi"),
    ] {
        let scenario = shipped_with(dir.path(), sdk, |text| {
            text.replace("[bus]\n", &format!("[bus]\nmaster = \"{master}\"\n"))
        });
        let out = dir.path().join(format!("{sdk}-{master}"));
        let run = run_afap(&scenario, &out);
        succeeded(&run);
        let stdout = String::from_utf8_lossy(&run.stdout);
        assert!(
            stdout.contains(&format!("(afap, {master}, 3 participants)")),
            "{stdout}"
        );
        let (header, rows) = trace(&out);
        let (built_in_header, built_in_rows) = built_in_sensor_trace(dir.path(), master);
        assert_eq!(header, built_in_header, "{sdk} {master}");
        assert_eq!(rows.len(), 625, "{sdk} {master}");
        // Bit for bit: f64 equality of every value the trace printed shortest round-trip.
        assert!(rows == built_in_rows, "{sdk} {master}: the traces differ");
        let summary = summary(&out);
        assert_eq!(summary["status"], "completed", "{summary}");
        let sensor = summary["participants"]
            .as_array()
            .unwrap()
            .iter()
            .find(|seat| seat["name"] == "sensor")
            .unwrap_or_else(|| panic!("no sensor in {summary}"));
        assert!(
            sensor["round_trip_ns"]["p50"].as_u64().unwrap() > 0,
            "{sensor}"
        );
    }
}

/// `KEY=VALUE` pairs of the environment the orchestrator prints for a participant it waits for.
fn printed_environment(line: &str) -> Vec<(String, String)> {
    let after = line
        .split("started with this environment: ")
        .nth(1)
        .unwrap_or_else(|| panic!("no environment in {line:?}"));
    after
        .split_whitespace()
        .map(|pair| {
            let (key, value) = pair.split_once('=').unwrap();
            (key.to_string(), value.to_string())
        })
        .collect()
}

/// An orchestrator running `name` without its sensor's command, once it waits for the sensor:
/// the process, the rest of its stderr, and the environment it printed.
fn waiting_for_the_sensor(
    dir: &Path,
    name: &str,
    pacing: &str,
    out: &Path,
) -> (
    std::process::Child,
    impl std::io::Read,
    Vec<(String, String)>,
) {
    use std::io::BufRead;

    let scenario = shipped_with(dir, name, |text| {
        text.lines()
            .filter(|line| !line.starts_with("command = "))
            .map(|line| format!("{line}\n"))
            .collect()
    });
    let mut run = orchestrator_command()
        .arg("run")
        .arg(&scenario)
        .args(["--pacing", pacing, "--run-id", &unique_run_id("sdk-hand")])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = std::io::BufReader::new(run.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("waiting up to") {
        line.clear();
        assert!(
            stderr.read_line(&mut line).unwrap() > 0,
            "the orchestrator ended without waiting"
        );
    }
    let environment = printed_environment(&line);
    let keys: Vec<&str> = environment.iter().map(|(key, _)| key.as_str()).collect();
    for key in ["IMP_RUN_ID", "IMP_PARTICIPANT", "IMP_STEP_S", "IMP_PACING"] {
        assert!(keys.contains(&key), "{key} missing from {line}");
    }
    (run, stderr, environment)
}

#[test]
fn an_sdk_program_started_by_hand_joins_with_the_environment_the_orchestrator_prints() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("by-hand");
    let (mut run, mut stderr, environment) =
        waiting_for_the_sensor(dir.path(), "rust-sensor", "afap", &out);
    let sensor = Command::new(binaries_dir().join("sdk-sensor"))
        .args(["0.002", "0.001"])
        .envs(environment)
        .output()
        .unwrap();
    assert!(
        sensor.status.success(),
        "{}",
        String::from_utf8_lossy(&sensor.stderr)
    );
    let mut rest = String::new();
    stderr.read_to_string(&mut rest).unwrap();
    assert!(run.wait().unwrap().success(), "{rest}");
    let (_, rows) = trace(&out);
    let (_, built_in_rows) = built_in_sensor_trace(dir.path(), "gauss-seidel");
    assert!(rows == built_in_rows, "the traces differ");
}

/// The sensor of examples/python-sdk/sensor.py started with the environment the orchestrator
/// printed, its stderr piped, once it has answered its first tick (it says so on stdout).
fn python_sensor_ticking(dir: &Path, environment: Vec<(String, String)>) -> std::process::Child {
    use std::io::BufRead;

    let script = dir.join("announcing_sensor.py");
    let examples = workspace_root().join("examples/python-sdk");
    std::fs::write(
        &script,
        format!(
            r#"import sys
sys.path.insert(0, {examples:?})
import imp_cosim
from sensor import Sensor


class Announcing(Sensor):
    announced = False

    def step(self, t, inputs, outputs):
        super().step(t, inputs, outputs)
        if not self.announced:
            self.announced = True
            print("ticking", flush=True)


imp_cosim.main(Announcing(0.002, 0.001))
"#
        ),
    )
    .unwrap();
    let mut sensor = Command::new(python())
        .arg(&script)
        .envs(environment)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(sensor.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert_eq!(line, "ticking\n", "the sensor never ticked");
    sensor
}

#[test]
fn ctrl_c_ends_a_python_participant_with_130_and_the_run_names_it() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("interrupted");
    let (mut run, mut stderr, environment) =
        waiting_for_the_sensor(dir.path(), "python-sensor", "realtime", &out);
    let mut sensor = python_sensor_ticking(dir.path(), environment);
    // Realtime: 0.625 s of ticks; interrupt it on the way.
    std::thread::sleep(std::time::Duration::from_millis(100));
    crate::fault_support::send("INT", sensor.id());
    let mut said = String::new();
    sensor
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut said)
        .unwrap();
    assert_eq!(sensor.wait().unwrap().code(), Some(130), "{said}");
    assert!(said.contains("error: terminated by SIGINT"), "{said}");
    let mut rest = String::new();
    stderr.read_to_string(&mut rest).unwrap();
    assert_eq!(run.wait().unwrap().code(), Some(1), "{rest}");
    assert!(
        rest.contains("participant lost: participant `sensor`"),
        "{rest}"
    );
    let rows = failed_with_whole_rows(&out, "sensor");
    assert!(rows > 0 && rows < 625, "{rows} rows");
}

#[test]
fn an_sdk_program_with_other_ports_is_refused_naming_both_lists() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    // The scenario expects an input `speed`; the program declares `measured`.
    let scenario = sdk_sensor_with(dir.path(), |text| {
        text.replace("name = \"measured\"", "name = \"speed\"")
            .replace("sensor.measured", "sensor.speed")
    });
    let out = dir.path().join("out");
    run_afap_ending(
        &scenario,
        &out,
        2,
        &[
            "declares the ports [input measured, output filtered]",
            "but the system's `sensor` has [input speed, output filtered]",
            "nothing was run",
        ],
    );
    assert!(!out.join("trace.csv").exists() && !out.join("summary.json").exists());
}

#[test]
fn a_non_finite_sdk_output_ends_the_run_naming_participant_tick_and_port() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    // A resolution of NaN quantises every value to NaN: the SDK refuses to send it.
    let scenario = sdk_sensor_with(dir.path(), |text| {
        text.replace("\"0.002\", \"0.001\"", "\"0.002\", \"NaN\"")
    });
    let out = dir.path().join("out");
    run_afap_ending(
        &scenario,
        &out,
        1,
        &["participant `sensor` at tick 0: output `filtered` is NaN"],
    );
    assert_eq!(failed_with_whole_rows(&out, "sensor"), 0);
}

#[test]
fn an_external_participant_is_refused_in_one_process_and_a_missing_program_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = workspace_root().join("scenarios/systems/rust-sensor.toml");
    let out = dir.path().join("in-process");
    let run = orchestrator(&[
        "run",
        scenario.to_str().unwrap(),
        "--in-process",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("sensor external"), "{stderr}");
    assert!(!out.exists(), "{out:?} was written");

    let scenario = sdk_sensor_with(dir.path(), |text| {
        text.replace("[\"sdk-sensor\"", "[\"no-such-sdk-program\"")
    });
    let out = dir.path().join("missing");
    run_afap_ending(&scenario, &out, 2, &[
        "participant `sensor`: command: program `no-such-sdk-program` found neither beside the \
         orchestrator",
        "nothing was run",
    ]);
    assert!(!out.join("trace.csv").exists(), "a trace was written");
}

#[test]
fn a_python_exception_ends_the_run_naming_participant_and_tick_with_its_traceback() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("failing.py");
    std::fs::write(
        &script,
        r#"import imp_cosim


class Failing:
    ports = [
        imp_cosim.input("measured", unit="1"),
        imp_cosim.output("filtered", unit="1", feedthrough=True),
    ]

    def step(self, t, inputs, outputs):
        if t > 0.0105:
            raise ZeroDivisionError("the sensor broke")
        outputs[0] = inputs[0]


imp_cosim.main(Failing())
"#,
    )
    .unwrap();
    let scenario = shipped_with(dir.path(), "python-sensor", |text| {
        text.replace(
            "\"examples/python-sdk/sensor.py\", \"0.002\", \"0.001\"",
            &format!("{:?}", script.to_str().unwrap()),
        )
    });
    let out = dir.path().join("out");
    // The participant's own traceback, forwarded, and the orchestrator's one line.
    run_afap_ending(
        &scenario,
        &out,
        1,
        &[
            "failing.py\", line 12, in step",
            "participant `sensor` at tick 11: ZeroDivisionError: the sensor broke",
        ],
    );
    assert_eq!(failed_with_whole_rows(&out, "sensor"), 11);
    assert_eq!(summary(&out)["last_completed_tick"], 10);
}

/// The trace of scenarios/pi.toml in one process, the loop's columns by name.
fn loop_pi_trace(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let out = dir.join("loop-pi");
    succeeded(&orchestrator(&[
        "run",
        "scenarios/pi.toml",
        "--in-process",
        "--out",
        out.to_str().unwrap(),
    ]));
    trace(&out)
}

#[test]
fn the_rust_and_python_sdk_pi_give_the_built_in_pid_loop_bit_for_bit() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (loop_header, loop_rows) = loop_pi_trace(dir.path());
    let loop_column = |name: &str| loop_header.iter().position(|c| c == name).unwrap();
    for sdk in ["rust-pi", "python-pi"] {
        let out = dir.path().join(sdk);
        let scenario = workspace_root().join(format!("scenarios/systems/{sdk}.toml"));
        succeeded(&run_afap(&scenario, &out));
        let (header, rows) = trace(&out);
        assert_eq!(rows.len(), loop_rows.len(), "{sdk}");
        let mut compared = 0;
        for (system_name, loop_name) in [
            ("plant.reference", "reference"),
            ("plant.velocity", "velocity"),
            ("plant.pressure", "pressure"),
            ("plant.valve_area", "valve_area"),
            ("plant.position", "position"),
            ("controller.command", "command"),
        ] {
            let ours = header.iter().position(|c| c == system_name).unwrap();
            let theirs = loop_column(loop_name);
            for (tick, (row, loop_row)) in rows.iter().zip(&loop_rows).enumerate() {
                assert!(
                    row[ours].to_bits() == loop_row[theirs].to_bits(),
                    "{sdk}: {system_name} at tick {tick}: {} against the loop's {}",
                    row[ours],
                    loop_row[theirs]
                );
                compared += 1;
            }
        }
        assert_eq!(compared, 6 * 625);
    }
}

#[test]
fn an_sdk_participant_ends_on_its_own_when_the_orchestrator_is_killed() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("orphaned");
    let (mut run, _stderr, environment) =
        waiting_for_the_sensor(dir.path(), "python-sensor", "realtime", &out);
    let mut sensor = python_sensor_ticking(dir.path(), environment);
    std::thread::sleep(std::time::Duration::from_millis(100));
    let killed_at = crate::fault_support::send("KILL", run.id());
    let _ = run.wait();
    let mut said = String::new();
    sensor
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut said)
        .unwrap();
    let status = sensor.wait().unwrap();
    let after = killed_at.elapsed();
    eprintln!("orchestrator SIGKILL -> Python SDK participant exited after {after:?}");
    assert_eq!(status.code(), Some(1), "{said}");
    assert!(said.contains("error: "), "{said}");
    // docs/reliability.md: the built-in participants take 20-70 ms; far below this bound.
    assert!(after < std::time::Duration::from_secs(2), "{after:?}");
}

/// A program of the user's replayed against its run's recording on the bus (docs/recording.md,
/// "Replaying a participant of a system"): the master gives the plant's and the controller's
/// recorded outputs, the SDK sensor runs as its own process; identical as recorded, and a
/// slower one diverges at the first tick where the closed loop with it differs.
#[test]
fn rust_and_python_sdk_participants_replay_their_recording_on_the_bus() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    for name in ["python-sensor", "rust-sensor"] {
        let scenario = workspace_root().join(format!("scenarios/systems/{name}.toml"));
        let out = dir.path().join(name);
        succeeded(&run_afap(&scenario, &out));
        let replay = out.join("replay");
        assert_replays_identical(orchestrator, &out, "sensor", &replay);

        let slower = shipped_with(dir.path(), name, |text| {
            text.replace("\"0.002\"", "\"0.003\"")
        });
        let closed = dir.path().join(format!("{name}-slower"));
        succeeded(&run_afap(&slower, &closed));
        let first = first_difference(&out, &closed, "sensor.filtered");
        let recording = out.join("run.mcap");
        assert_replay_diverges_at(
            orchestrator,
            (&recording, "sensor", &slower, &replay),
            "sensor.filtered",
            first,
        );
    }
}
