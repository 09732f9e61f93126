//! Fault injection with real processes: participants killed or stopped mid-run, the
//! orchestrator killed (whole rows left in its files), SIGINT/SIGTERM, a full disk, and 20
//! crash-and-restart cycles. Each test drives the
//! real `orchestrator` binary; the bounds asserted are generous (shared 2-core machine), the
//! measured ones are printed (`--nocapture`) and recorded in docs/reliability.md.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::fault_support::{
    alive, children, random_between, send, wait_gone, Ended, OrchestratorRun, Outputs, PATIENCE,
};
use crate::support::{binaries_dir, exclusive, iceoryx_files, workspace_root};
use imp_orchestrator::scenario::Scenario;
use imp_recording::Recording;

/// The default stall timeout of the 1 kHz runs below (max(100 ms, 100·dt)).
const STALL_TIMEOUT: Duration = Duration::from_millis(100);
/// How soon after its stall timeout a stalled run must have ended (exit grace after a stall,
/// writing trace and summary). Measured 64-104 ms in 12 runs at load 6.5-7.2, 64-108 ms in 8
/// earlier ones and once 547 ms at load 9 (docs/reliability.md); with the 1 s grace of a failure
/// for the stalled participant, runs ended 0.69-1.35 s after it, which this bound refuses.
const STALL_END_BOUND: Duration = Duration::from_millis(600);

/// 3 s of realtime ticks at 1 kHz: long enough to strike anywhere in the middle.
const REALTIME_RUN: [&str; 4] = ["--pacing", "realtime", "--duration-s", "3"];

/// Starts a realtime run and waits until it is ticking, plus a random part of a second.
fn ticking_run(extra: &[&str]) -> (OrchestratorRun, u32, u32) {
    let args: Vec<&str> = REALTIME_RUN.iter().chain(extra).copied().collect();
    let run = OrchestratorRun::start("pi.toml", &args);
    let (plant, controller) = (run.participant("plant"), run.participant("controller"));
    std::thread::sleep(random_between(
        Duration::from_millis(150),
        Duration::from_millis(900),
    ));
    (run, plant, controller)
}

/// A failed run wrote a summary with the reason and the last tick in its trace, plus the bus
/// figures of the completed ticks.
fn assert_failed_summary(outputs: &Outputs, reason_mentions: &str) {
    let summary = &outputs.summary;
    assert_eq!(summary["status"], "failed", "{summary}");
    let reason = summary["reason"].as_str().unwrap();
    assert!(reason.contains(reason_mentions), "{reason}");
    assert!(outputs.trace_rows > 0, "no trace rows recorded");
    assert_eq!(
        summary["last_completed_tick"].as_u64(),
        Some(outputs.trace_rows - 1),
        "{summary}"
    );
    assert_eq!(summary["ticks"].as_u64(), Some(outputs.trace_rows));
    assert!(summary["latency_ns"]["p50"].as_u64().is_some(), "{summary}");
    // The recording is closed normally, with the failed run's summary inside.
    let recording = outputs.recording.as_ref().expect("run.mcap reads");
    assert_eq!(recording.truncation, None);
    assert!(recording.states.len() as u64 >= outputs.trace_rows);
    let recorded_summary: serde_json::Value =
        serde_json::from_str(recording.summary_json.as_deref().expect("summary inside")).unwrap();
    assert_eq!(recorded_summary["reason"], summary["reason"]);
}

fn kill_participant_mid_run(victim: &str) {
    let _one_at_a_time = exclusive();
    let (run, plant, controller) = ticking_run(&[]);
    let (victim_pid, survivor) = match victim {
        "plant" => (plant, controller),
        _ => (controller, plant),
    };
    let killed_at = send("KILL", victim_pid);
    let (ended, outputs) = run.wait(killed_at);
    eprintln!(
        "{victim} SIGKILL -> orchestrator exited after {:?}",
        ended.elapsed
    );
    assert_eq!(ended.status.code(), Some(1), "{}", ended.stderr);
    assert!(
        ended
            .stderr
            .contains(&format!("participant lost: {victim}")),
        "{}",
        ended.stderr
    );
    assert_failed_summary(&outputs, victim);
    assert!(
        !alive(survivor),
        "the surviving participant is still running"
    );
}

#[test]
fn a_killed_plant_stops_the_run_and_is_named() {
    kill_participant_mid_run("plant");
}

#[test]
fn a_killed_controller_stops_the_run_and_is_named() {
    kill_participant_mid_run("controller");
}

fn stop_participant_mid_run(victim: &str, awaited: &str) {
    let _one_at_a_time = exclusive();
    let (run, plant, controller) = ticking_run(&[]);
    let victim_pid = if victim == "plant" { plant } else { controller };
    let stopped_at = send("STOP", victim_pid);
    let (ended, outputs) = run.wait(stopped_at);
    // The watchdog fires a stall timeout after the last completed tick, which is at most the
    // tick in flight (1 ms) before the stop; what follows is the end of the run.
    let after_timeout = ended.elapsed.saturating_sub(STALL_TIMEOUT);
    eprintln!(
        "{victim} SIGSTOP -> orchestrator exited after {:?}: {after_timeout:?} after the 100 ms stall timeout (50 ms exit grace after a stall, then SIGKILL)",
        ended.elapsed
    );
    assert!(
        ended.elapsed >= STALL_TIMEOUT,
        "ended before the stall timeout: {:?}",
        ended.elapsed
    );
    assert!(
        after_timeout < STALL_END_BOUND,
        "a stalled run took {after_timeout:?} after its stall timeout to end"
    );
    assert_eq!(ended.status.code(), Some(1), "{}", ended.stderr);
    assert!(
        ended.stderr.contains("no tick completed"),
        "{}",
        ended.stderr
    );
    assert!(ended.stderr.contains(awaited), "{}", ended.stderr);
    // /proc showed it stopped, so the watchdog did not wait as for a starved participant.
    assert!(
        ended.stderr.contains(&format!(
            "the {victim} (pid {victim_pid}) is stopped (SIGSTOP)"
        )),
        "{}",
        ended.stderr
    );
    assert!(
        ended.stderr.contains("--stall-timeout-s"),
        "{}",
        ended.stderr
    );
    assert_failed_summary(&outputs, awaited);
    assert!(
        !alive(plant) && !alive(controller),
        "the stopped participant was not ended"
    );
}

#[test]
fn a_stopped_controller_trips_the_tick_watchdog() {
    stop_participant_mid_run("controller", "the controller has not answered state");
}

#[test]
fn a_stopped_plant_trips_the_tick_watchdog() {
    stop_participant_mid_run("plant", "the plant has not published state");
}

/// Every line of `path` after the header has `columns` fields that parse as numbers (or are
/// empty, as latency.csv's afap jitter), and the file ends with a newline.
fn assert_whole_rows(path: &std::path::Path, columns: usize) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.ends_with('\n'),
        "{} ends in half a row",
        path.display()
    );
    let rows: Vec<&str> = text.lines().skip(1).collect();
    for (i, line) in rows.iter().enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), columns, "{} row {i}: {line}", path.display());
        for field in fields.iter().filter(|f| !f.is_empty()) {
            assert!(
                field.parse::<f64>().is_ok(),
                "{} row {i}: {line}",
                path.display()
            );
        }
        assert_eq!(
            fields[0].parse::<usize>().ok(),
            Some(i),
            "{}",
            path.display()
        );
    }
    rows.len()
}

#[test]
fn a_killed_orchestrator_leaves_whole_rows_in_trace_and_latency_csv() {
    let _one_at_a_time = exclusive();
    let (run, plant, controller) = ticking_run(&[]);
    let killed_at = send("KILL", run.pid());
    // The participants die with the orchestrator (parent-death signal): once they are gone, so
    // is it, and nothing writes the files any more. Read them before `wait` removes the run's
    // directory.
    wait_gone(plant, killed_at);
    wait_gone(controller, killed_at);
    let trace_rows = assert_whole_rows(&run.out.join("trace.csv"), 12);
    let latency_rows = assert_whole_rows(&run.out.join("latency.csv"), 3);
    let _ = run.wait(killed_at);
    eprintln!(
        "orchestrator SIGKILL: trace.csv {trace_rows} whole rows, latency.csv {latency_rows}"
    );
    assert!(trace_rows > 0, "nothing reached trace.csv before the kill");
}

#[test]
fn spawned_participants_exit_when_the_orchestrator_is_killed() {
    let _one_at_a_time = exclusive();
    let (run, plant, controller) = ticking_run(&[]);
    let killed_at = send("KILL", run.pid());
    let plant_after = wait_gone(plant, killed_at);
    let controller_after = wait_gone(controller, killed_at);
    eprintln!(
        "orchestrator SIGKILL -> plant gone after {plant_after:?}, controller after {controller_after:?}"
    );
    let (ended, _) = run.wait(killed_at);
    assert_eq!(ended.status.code(), None, "killed by a signal");
}

/// The shipped `controller` binary attached from outside (no parent-death signal): it relies on
/// iceoryx2's dead-node detection.
fn external_controller_command(run_id: &str) -> Command {
    let scenario = Scenario::load(&workspace_root().join("scenarios/pi.toml")).unwrap();
    let mut command = Command::new(binaries_dir().join("controller"));
    command
        .args(["--run-id", run_id, "--name", "external-controller"])
        .arg("--config")
        .arg(serde_json::to_string(&scenario.controller).unwrap());
    command
}

fn rust_external_controller_command(run_id: &str) -> Command {
    let mut command = Command::new(binaries_dir().join("rust-external-controller"));
    command.args(["--run-id", run_id]);
    command
}

fn external_controller_exits_when_the_orchestrator_is_killed(command: fn(&str) -> Command) {
    let _one_at_a_time = exclusive();
    let run = OrchestratorRun::start(
        "pi.toml",
        &[&REALTIME_RUN[..], &["--external-controller"]].concat(),
    );
    let mut controller = command(&run.run_id)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = run.participant("plant");
    // Attached and ticking: the run's trace grows only once the controller answers.
    std::thread::sleep(random_between(
        Duration::from_millis(400),
        Duration::from_millis(900),
    ));
    assert!(
        controller.try_wait().unwrap().is_none(),
        "controller ended early"
    );
    let killed_at = send("KILL", run.pid());
    let status = loop {
        if let Some(status) = controller.try_wait().unwrap() {
            break status;
        }
        assert!(
            killed_at.elapsed() < PATIENCE,
            "external controller still running"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    let elapsed = killed_at.elapsed();
    let mut stderr = String::new();
    std::io::Read::read_to_string(controller.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    eprintln!("orchestrator SIGKILL -> external controller exited after {elapsed:?}: {stderr}");
    assert!(!status.success());
    assert!(stderr.contains("gone"), "{stderr}");
    wait_gone(plant, killed_at);
    let _ = run.wait(killed_at);
}

#[test]
fn the_external_controller_binary_exits_when_the_orchestrator_is_killed() {
    external_controller_exits_when_the_orchestrator_is_killed(external_controller_command);
}

#[test]
fn the_rust_external_controller_exits_when_the_orchestrator_is_killed() {
    external_controller_exits_when_the_orchestrator_is_killed(rust_external_controller_command);
}

fn signal_stops_the_run_cleanly(signal: &str, exit_code: i32) {
    let _one_at_a_time = exclusive();
    let (run, plant, controller) = ticking_run(&[]);
    let sent_at = send(signal, run.pid());
    let (ended, outputs): (Ended, Outputs) = run.wait(sent_at);
    eprintln!(
        "SIG{signal} -> orchestrator exited after {:?}",
        ended.elapsed
    );
    assert_eq!(ended.status.code(), Some(exit_code), "{}", ended.stderr);
    assert_failed_summary(&outputs, &format!("interrupted by SIG{signal}"));
    assert!(!alive(plant) && !alive(controller));
}

#[test]
fn sigint_stops_the_run_cleanly_with_exit_code_130() {
    signal_stops_the_run_cleanly("INT", 130);
}

#[test]
fn sigterm_stops_the_run_cleanly_with_exit_code_143() {
    signal_stops_the_run_cleanly("TERM", 143);
}

/// A short afap run that must succeed.
fn clean_run() {
    let run = OrchestratorRun::start("pi.toml", &["--pacing", "afap"]);
    let started = Instant::now();
    let (ended, outputs) = run.wait(started);
    assert!(
        ended.status.success(),
        "run after a crash failed: {}",
        ended.stderr
    );
    assert_eq!(outputs.summary["status"], "completed");
}

#[test]
fn twenty_crash_and_restart_cycles_leave_no_iceoryx_files_behind() {
    let _one_at_a_time = exclusive();
    clean_run();
    let baseline = iceoryx_files();
    for cycle in 0..20 {
        let victim = ["plant", "controller", "orchestrator"][cycle % 3];
        let run = OrchestratorRun::start("pi.toml", &REALTIME_RUN);
        let participants = [run.participant("plant"), run.participant("controller")];
        std::thread::sleep(random_between(
            Duration::from_millis(50),
            Duration::from_millis(300),
        ));
        let pid = match victim {
            "plant" => participants[0],
            "controller" => participants[1],
            _ => run.pid(),
        };
        let killed_at = send("KILL", pid);
        for participant in participants {
            wait_gone(participant, killed_at);
        }
        let (ended, _) = run.wait(killed_at);
        assert!(
            !ended.status.success(),
            "cycle {cycle}: the run survived the kill"
        );
        clean_run();
        let grown: Vec<_> = iceoryx_files().difference(&baseline).cloned().collect();
        assert!(
            grown.is_empty(),
            "cycle {cycle} ({victim} killed) left iceoryx2 files: {grown:?}"
        );
    }
    assert!(children(std::process::id()).is_empty());
}

/// The script run in a private mount namespace: a 4 MiB tmpfs as the output directory, a
/// realtime run into it, and after 0.5 s a filler file that takes the rest of the space.
/// The run records (run.mcap), so whichever of its three files meets the full disk first
/// stops it.
const FULL_DISK_SCRIPT: &str = r#"
mount -t tmpfs -o size=4m tmpfs "$MNT" || exit 90
"$ORCHESTRATOR" run "$SCENARIO" --out "$MNT/run" --run-id "$RUN_ID" --pacing realtime \
    --duration-s 3 > /dev/null 2> "$HOST/stderr" &
run=$!
sleep 0.5
dd if=/dev/zero of="$MNT/filler" bs=64k 2> /dev/null
wait $run
echo $? > "$HOST/code"
cp "$MNT/run/trace.csv" "$MNT/run/latency.csv" "$MNT/run/run.mcap" "$HOST/"
"#;

#[test]
fn a_full_disk_mid_run_is_a_clean_stop_with_whole_rows() {
    let _one_at_a_time = exclusive();
    let host = tempfile::tempdir().unwrap();
    let mount_point = tempfile::tempdir().unwrap();
    let run_id = crate::support::unique_run_id("enospc");
    let status = Command::new("unshare")
        .args([
            "--mount",
            "--propagation",
            "private",
            "sh",
            "-c",
            FULL_DISK_SCRIPT,
        ])
        .env("MNT", mount_point.path())
        .env("HOST", host.path())
        .env("ORCHESTRATOR", binaries_dir().join("orchestrator"))
        .env("SCENARIO", workspace_root().join("scenarios/pi.toml"))
        .env("RUN_ID", &run_id)
        .status()
        .expect("unshare runs");
    assert!(
        status.success(),
        "the mount namespace script failed ({status}); it needs root or CAP_SYS_ADMIN"
    );
    let code = std::fs::read_to_string(host.path().join("code")).unwrap();
    let stderr = std::fs::read_to_string(host.path().join("stderr")).unwrap();
    eprintln!("full disk: exit {code}{stderr}");
    assert_eq!(code.trim(), "1", "{stderr}");
    assert!(stderr.contains("No space left on device"), "{stderr}");
    assert!(
        ["trace.csv", "latency.csv", "run.mcap"]
            .iter()
            .any(|file| stderr.contains(file)),
        "the reason names the file: {stderr}"
    );
    assert!(
        stderr.contains("up to tick"),
        "the reason names the tick: {stderr}"
    );
    let trace_rows = assert_whole_rows(&host.path().join("trace.csv"), 12);
    assert_whole_rows(&host.path().join("latency.csv"), 3);
    assert!(trace_rows > 0 && trace_rows < 3000, "{trace_rows} rows");
    // The recording reads up to its last complete message: every tick from 0 on, in order.
    let recording = Recording::read(&host.path().join("run.mcap")).unwrap();
    eprintln!(
        "run.mcap: {} states, {} commands, {}",
        recording.states.len(),
        recording.commands.len(),
        recording.truncation.as_deref().unwrap_or("complete")
    );
    assert!(!recording.states.is_empty());
    if stderr.contains("run.mcap") {
        let kept = recording.states.last().unwrap().sample.tick;
        assert!(
            stderr.contains(&format!("it keeps every message up to tick {kept}")),
            "the reason names the recording's last tick {kept}: {stderr}"
        );
    }
    for (tick, stamped) in recording.states.iter().enumerate() {
        assert_eq!(stamped.sample.tick, tick as u64);
    }
    for (tick, stamped) in recording.commands.iter().enumerate() {
        assert_eq!(stamped.sample.tick, tick as u64);
    }
    // No participant of the run is left behind.
    let left: Vec<String> = std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|entry| std::fs::read(entry.ok()?.path().join("cmdline")).ok())
        .map(|cmdline| String::from_utf8_lossy(&cmdline).replace('\0', " "))
        .filter(|cmdline| cmdline.contains(&run_id))
        .collect();
    assert!(left.is_empty(), "still running: {left:?}");
}
