//! run.mcap end to end: the independent PyPI reader against trace.csv and summary.json, a
//! SIGKILLed orchestrator's recording, re-running from the metadata, replay, bad recordings.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use crate::fault_support::{random_between, send, wait_gone, OrchestratorRun};
use crate::support::{binaries_dir, exclusive, python, unique_run_id, workspace_root};
use imp_loop_wire::{ControlKind, StateSample};
use imp_orchestrator::inprocess::run_in_process;
use imp_orchestrator::scenario::Scenario;
use imp_orchestrator::trace::TraceWriter;
use imp_recording::{Recorder, Recording, RecordingError, RunMode, MAX_LOST_TICKS};

fn orchestrator(args: &[&str]) -> Output {
    Command::new(binaries_dir().join("orchestrator"))
        .args(args)
        .output()
        .expect("orchestrator runs")
}

fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// `orchestrator run SCENARIO --out DIR EXTRA..`, which must succeed.
fn run(scenario: &Path, out: &Path, extra: &[&str]) {
    let run_id = unique_run_id("recording");
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--run-id",
        &run_id,
    ];
    args.extend(extra);
    let output = orchestrator(&args);
    assert!(output.status.success(), "{}", text(&output));
}

fn shipped(name: &str) -> PathBuf {
    workspace_root().join("scenarios").join(name)
}

/// `INTERPRETER SCRIPT DIR SCHEMA_VERSION`: an independent reader's check of `dir`, which must
/// pass. The readers: `recording/python/check_recording.py` with the test venv's Python (PyPI
/// `mcap`), `recording/js/check_recording.mjs` with node (the npm `@mcap/core` and `protobufjs`
/// that Foxglove uses); scripts/test.sh installs both.
fn reader_check(interpreter: &Path, script: &str, dir: &Path) {
    let output = Command::new(interpreter)
        .arg(workspace_root().join(script))
        .arg(dir)
        .arg(imp_schemas::SCHEMA_VERSION.to_string())
        .output()
        .unwrap_or_else(|e| panic!("{} runs: {e}", interpreter.display()));
    eprintln!("{}", text(&output));
    assert!(output.status.success(), "{}", text(&output));
}

fn python_check(dir: &Path) {
    reader_check(&python(), "recording/python/check_recording.py", dir);
}

fn node_check(dir: &Path) {
    reader_check(Path::new("node"), "recording/js/check_recording.mjs", dir);
}

#[test]
fn the_pypi_and_npm_mcap_readers_decode_every_message_and_match_trace_and_summary() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    // Linear plant: its three pump channels are NaN on the wire.
    let bus = dir.path().join("bus");
    run(&shipped("pi.toml"), &bus, &["--pacing", "afap"]);
    python_check(&bus);
    node_check(&bus);
    let in_process = dir.path().join("in-process");
    run(
        &shipped("nonlinear-pi.toml"),
        &in_process,
        &["--in-process"],
    );
    python_check(&in_process);
    node_check(&in_process);
    let recording = Recording::read(&in_process.join("run.mcap")).unwrap();
    assert_eq!(recording.metadata.mode, RunMode::InProcess);
}

fn bits(state: &StateSample) -> [u64; 10] {
    [
        state.t_s,
        state.reference,
        state.velocity,
        state.pressure,
        state.valve_area,
        state.position,
        state.disturbance,
        state.shaft_torque_nm,
        state.hydraulic_power_w,
        state.pump_efficiency,
    ]
    .map(f64::to_bits)
}

#[test]
fn a_sigkilled_orchestrator_leaves_a_recording_readable_up_to_its_last_complete_message() {
    let _one_at_a_time = exclusive();
    let run = OrchestratorRun::start("pi.toml", &["--pacing", "realtime", "--duration-s", "3"]);
    run.participant("plant");
    std::thread::sleep(random_between(
        Duration::from_millis(500),
        Duration::from_millis(1500),
    ));
    let killed_ns = imp_bus::clock::monotonic_ns();
    let killed_at = send("KILL", run.pid());
    wait_gone(run.pid(), killed_at);
    // The run's directory goes with `run`: keep what the killed orchestrator left.
    let kept = tempfile::tempdir().unwrap();
    let out = kept.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let path = out.join("run.mcap");
    std::fs::copy(run.out.join("run.mcap"), &path).unwrap();
    let (ended, _) = run.wait(killed_at);
    assert_eq!(ended.status.code(), None, "killed by a signal");

    let recording = Recording::read(&path).unwrap();
    let reason = recording
        .truncation
        .clone()
        .expect("no footer after a SIGKILL");
    let start = recording
        .controls
        .iter()
        .find(|c| c.sample.kind() == Some(ControlKind::Start))
        .expect("Start is recorded before the first tick")
        .sample
        .start_params()
        .unwrap();
    // Every state up to the last complete message, in order, equal to the reference run.
    let mut scenario = Scenario::load(&shipped("pi.toml")).unwrap();
    scenario.duration_s = 3.0;
    let mut reference = TraceWriter::in_memory();
    run_in_process(&scenario, &mut reference).unwrap();
    assert!(!recording.states.is_empty(), "{reason}");
    for (tick, stamped) in recording.states.iter().enumerate() {
        let row = &reference.rows()[tick];
        let expected = imp_participants::wire::state_sample(&row.output);
        assert_eq!(stamped.sample.tick, tick as u64);
        assert_eq!(bits(&stamped.sample), bits(&expected), "tick {tick}");
        assert_eq!(stamped.log_time_ns, stamped.sample.published_ns);
    }
    for (tick, stamped) in recording.commands.iter().enumerate() {
        let expected = reference.rows()[tick].command;
        assert_eq!(stamped.sample.command.to_bits(), expected.to_bits());
    }
    // Ticks scheduled to have started by the kill, against the ticks on disk.
    let scheduled = (killed_ns - start.epoch_ns) / start.dt_ns() + 1;
    let recorded = recording.states.len() as u64;
    eprintln!(
        "SIGKILL after {scheduled} scheduled ticks: {recorded} states on disk, tail lost {} ticks (bound {MAX_LOST_TICKS}); {reason}",
        scheduled.saturating_sub(recorded)
    );
    assert!(
        scheduled.saturating_sub(recorded) <= MAX_LOST_TICKS,
        "{scheduled} ticks scheduled, {recorded} recorded"
    );

    let inspect = orchestrator(&["inspect", path.to_str().unwrap()]);
    assert_eq!(inspect.status.code(), Some(2), "{}", text(&inspect));
    assert!(text(&inspect).contains("truncated"), "{}", text(&inspect));
    let replay = orchestrator(&["replay", path.to_str().unwrap()]);
    assert_eq!(replay.status.code(), Some(2), "{}", text(&replay));
    assert!(
        !out.join("replay").exists(),
        "a refused replay wrote nothing"
    );
}

#[test]
fn re_running_from_the_recordings_metadata_reproduces_its_trace_byte_for_byte() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let original = dir.path().join("original");
    run(
        &shipped("hinf.toml"),
        &original,
        &["--pacing", "afap", "--duration-s", "0.5"],
    );
    let recording = original.join("run.mcap");
    let trace = std::fs::read(original.join("trace.csv")).unwrap();
    for (name, extra) in [("bus", &[][..]), ("in-process", &["--in-process"][..])] {
        let again = dir.path().join(name);
        let run_id = unique_run_id("rerun");
        let mut args = vec![
            "run",
            "--rerun",
            recording.to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
            "--run-id",
            &run_id,
        ];
        args.extend(extra);
        let output = orchestrator(&args);
        assert!(output.status.success(), "{}", text(&output));
        assert!(
            std::fs::read(again.join("trace.csv")).unwrap() == trace,
            "{name} re-run differs from the recorded run's trace.csv"
        );
    }
}

/// pi.toml with the reference step at 0.05 s, so the loop rests for the first 50 ticks.
fn delayed_step_scenario(dir: &Path, kp: f64) -> PathBuf {
    let text = std::fs::read_to_string(shipped("pi.toml"))
        .unwrap()
        .replace("kp = 0.12", &format!("kp = {kp:?}"));
    let path = dir.join(format!("pi-kp{kp}.toml"));
    std::fs::write(
        &path,
        format!("{text}\n[reference]\nkind = \"step\"\namplitude = 1.0\nstart_s = 0.05\n"),
    )
    .unwrap();
    path
}

/// An afap run of [`delayed_step_scenario`] with kp = 0.12 into `dir`/run: the scenario and
/// the run directory.
fn recorded_delayed_step(dir: &Path) -> (PathBuf, PathBuf) {
    let scenario = delayed_step_scenario(dir, 0.12);
    let out = dir.join("run");
    run(&scenario, &out, &["--pacing", "afap"]);
    (scenario, out)
}

#[test]
fn replay_is_identical_against_its_own_controller_and_diverges_where_a_changed_gain_first_matters()
{
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = recorded_delayed_step(dir.path());
    let recording = out.join("run.mcap");
    let recording = recording.to_str().unwrap();

    let replay = orchestrator(&["replay", recording]);
    assert!(replay.status.success(), "{}", text(&replay));
    assert!(text(&replay).contains("identical"), "{}", text(&replay));

    // The proportional gain first matters at the first tick with a non-zero control error.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let first_error_tick = trace
        .lines()
        .skip(1)
        .map(|line| line.split(',').collect::<Vec<_>>())
        .find(|cols| cols[2].parse::<f64>().unwrap() != cols[3].parse::<f64>().unwrap())
        .map(|cols| cols[0].to_string())
        .unwrap();
    assert_eq!(first_error_tick, "50");
    let changed = delayed_step_scenario(dir.path(), 0.13);
    let changed = changed.to_str().unwrap();
    let replay = orchestrator(&["replay", recording, "--controller", changed]);
    assert_diverges(&replay, &out, &first_error_tick, "command");

    let tolerant = orchestrator(&[
        "replay",
        recording,
        "--controller",
        changed,
        "--tolerance",
        "1",
    ]);
    assert!(tolerant.status.success(), "{}", text(&tolerant));
    let strict = orchestrator(&[
        "replay",
        recording,
        "--controller",
        changed,
        "--tolerance",
        "1e-12",
    ]);
    assert_eq!(strict.status.code(), Some(1), "{}", text(&strict));
}

/// First trace row (tick) whose column `name` is non-zero.
fn first_nonzero(trace: &str, name: &str) -> String {
    let mut lines = trace.lines();
    let column = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap();
    lines
        .map(|line| line.split(',').collect::<Vec<_>>())
        .find(|cols| cols[column].parse::<f64>().unwrap() != 0.0)
        .map(|cols| cols[0].to_string())
        .unwrap()
}

#[test]
fn plant_replay_over_the_bus_is_identical_and_diverges_where_a_changed_damping_first_matters() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (scenario, out) = recorded_delayed_step(dir.path());
    let recording = out.join("run.mcap");
    let recording = recording.to_str().unwrap();

    let replay = orchestrator(&["replay", recording, "--plant"]);
    assert!(replay.status.success(), "{}", text(&replay));
    assert!(text(&replay).contains("identical"), "{}", text(&replay));
    // The states came from a plant process on the bus: the replay's own recording has them,
    // with their publish times, and the hellos of both participants.
    let own = Recording::read(&out.join("replay/run.mcap")).unwrap();
    assert_eq!(own.metadata.mode, RunMode::MultiProcess);
    assert_eq!(own.states.len(), 626, "625 ticks + final");
    assert!(own
        .states
        .iter()
        .all(|s| s.log_time_ns == s.sample.published_ns && s.sample.published_ns > 0));
    assert!(own.channels[&imp_recording::Topic::Hello].messages >= 2);

    // Damping acts on the piston velocity, so a changed b̂ first shows in the first state
    // with a moving piston (the reference steps at 0.05 s, the valve dead time follows).
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let first_motion = first_nonzero(&trace, "velocity");
    assert!(first_motion.parse::<u64>().unwrap() > 50, "{first_motion}");
    let damped = dir.path().join("damped.toml");
    let text_of = std::fs::read_to_string(&scenario).unwrap();
    std::fs::write(
        &damped,
        text_of.replace(
            "fidelity = \"linear\"",
            "fidelity = \"linear\"\n\n[plant.linear]\ndamping_hat = 0.3",
        ),
    )
    .unwrap();
    let replay = orchestrator(&[
        "replay",
        recording,
        &format!("--plant={}", damped.display()),
    ]);
    assert_diverges(&replay, &out, &first_motion, "velocity");
}

/// `replay` exited 1, first diverging at `tick` on `channel`, in its verdict and in the first
/// row of the diff.csv it wrote to `out`/replay.
fn assert_diverges(replay: &Output, out: &Path, tick: &str, channel: &str) {
    assert_eq!(replay.status.code(), Some(1), "{}", text(replay));
    assert!(
        text(replay).contains(&format!("diverges at tick {tick} ({channel}:")),
        "{}",
        text(replay)
    );
    let diff = std::fs::read_to_string(out.join("replay/diff.csv")).unwrap();
    let first_row = diff.lines().nth(1).unwrap();
    assert!(
        first_row.starts_with(&format!("{tick},{channel},")),
        "{diff}"
    );
}

/// `inspect` and `replay` of `path` exit 2 with `mentions` in the message and create nothing.
fn refused(path: &Path, mentions: &str) {
    let out = path.parent().unwrap().join("replay-out");
    for command in ["inspect", "replay"] {
        let mut args = vec![command, path.to_str().unwrap()];
        if command == "replay" {
            args.extend(["--out", out.to_str().unwrap()]);
        }
        let output = orchestrator(&args);
        assert_eq!(
            output.status.code(),
            Some(2),
            "{command}: {}",
            text(&output)
        );
        let message = String::from_utf8_lossy(&output.stderr);
        assert!(message.contains(mentions), "{command}: {message}");
        assert!(
            !out.exists(),
            "{command} of a bad recording wrote {}",
            out.display()
        );
    }
}

#[test]
fn truncated_corrupt_foreign_and_other_version_recordings_exit_2_and_write_nothing() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    run(&shipped("pi.toml"), &out, &["--in-process"]);
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();

    let truncated = dir.path().join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() * 2 / 3]).unwrap();
    refused(&truncated, "truncated");

    // A state message's first key byte (schema_version, tag 1 varint = 0x08) made invalid.
    let corrupt = dir.path().join("corrupt.mcap");
    let mut damaged = bytes.clone();
    let version = u8::try_from(imp_schemas::SCHEMA_VERSION).expect("a one-byte varint");
    let first_state = damaged
        .windows(4)
        .position(|w| w == [0x08, version, 0x10, 0x00])
        .unwrap();
    damaged[first_state] = 0x0F;
    std::fs::write(&corrupt, &damaged).unwrap();
    refused(&corrupt, "does not decode");

    refused(&out.join("trace.csv"), "MCAP magic");

    let other_version = dir.path().join("next-schema.mcap");
    let mut metadata = Recording::read(&out.join("run.mcap")).unwrap().metadata;
    metadata.schema_version += 1;
    Recorder::create(&other_version, &metadata)
        .unwrap()
        .finish(None)
        .unwrap();
    refused(
        &other_version,
        &format!(
            "schema version {}, this program speaks {}",
            imp_schemas::SCHEMA_VERSION + 1,
            imp_schemas::SCHEMA_VERSION
        ),
    );
    assert!(matches!(
        Recording::read(&other_version),
        Err(RecordingError::SchemaVersion { .. })
    ));
}

/// `orchestrator run|replay ARGS..` in the background while `controller` (built for the run
/// id) attaches; returns the orchestrator's output.
fn with_external_controller(args: &[&str], controller: &mut Command) -> Output {
    let orchestrator = Command::new(binaries_dir().join("orchestrator"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("orchestrator starts");
    let controller = controller.output().expect("controller runs");
    assert!(
        controller.status.success(),
        "controller: {}",
        String::from_utf8_lossy(&controller.stderr)
    );
    orchestrator.wait_with_output().unwrap()
}

fn python_example(run_id: &str, kp: &str) -> Command {
    let mut command = Command::new(python());
    command
        .arg(workspace_root().join("examples/python/pi_controller.py"))
        .args(["--run-id", run_id, "--kp", kp, "--ki", "0.8"]);
    command
}

fn rust_example(run_id: &str, kp: &str) -> Command {
    let mut command = Command::new(binaries_dir().join("rust-external-controller"));
    command.args(["--run-id", run_id, "--kp", kp, "--ki", "0.8"]);
    command
}

#[test]
fn both_shipped_external_controllers_replay_their_own_recording_over_the_bus() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let scenario = delayed_step_scenario(dir.path(), 0.12);
    for (name, example) in [
        ("python", python_example as fn(&str, &str) -> Command),
        ("rust", rust_example),
    ] {
        let out = dir.path().join(name);
        let run_id = unique_run_id(name);
        let recorded = with_external_controller(
            &[
                "run",
                scenario.to_str().unwrap(),
                "--pacing",
                "afap",
                "--external-controller",
                "--run-id",
                &run_id,
                "--out",
                out.to_str().unwrap(),
            ],
            &mut example(&run_id, "0.12"),
        );
        assert!(recorded.status.success(), "{}", text(&recorded));
        let recording = out.join("run.mcap");
        let recording = recording.to_str().unwrap();
        for (kp, identical) in [("0.12", true), ("0.13", false)] {
            let run_id = unique_run_id(name);
            let replay = with_external_controller(
                &[
                    "replay",
                    recording,
                    "--external-controller",
                    "--run-id",
                    &run_id,
                ],
                &mut example(&run_id, kp),
            );
            eprintln!("{name} kp {kp}: {}", text(&replay));
            match identical {
                true => {
                    assert!(replay.status.success(), "{}", text(&replay));
                    assert!(text(&replay).contains("identical"), "{}", text(&replay));
                }
                false => {
                    assert_eq!(replay.status.code(), Some(1), "{}", text(&replay));
                    assert!(
                        text(&replay).contains("diverges at tick 50 "),
                        "{}",
                        text(&replay)
                    );
                }
            }
        }
    }
}
