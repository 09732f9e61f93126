//! System scenarios end to end: `orchestrator system` prints the expanded system, a system
//! runs in one process and on the bus (one process per participant, byte for byte the same
//! trace) with a column per signal, a participant with other ports is refused, a killed one
//! ends the run naming it, and every way a system can fail to fit
//! together is bad input (exit 2) naming the file and line, with nothing written.

use std::path::Path;
use std::process::{Command, Output, Stdio};

use crate::fault_support::{children, random_between, send, wait_gone, OrchestratorRun, PATIENCE};
use crate::support::{
    assert_replay_diverges_at, assert_replays_identical, binaries_dir, columns, exclusive,
    first_difference, python, unique_run_id, workspace_root,
};

fn orchestrator(args: &[&str]) -> Output {
    Command::new(binaries_dir().join("orchestrator"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn shipped(name: &str) -> String {
    std::fs::read_to_string(workspace_root().join("scenarios").join(name)).unwrap()
}

/// 1-based line of the first line of `text` that equals `line` exactly, after `after` lines.
fn line_of(text: &str, line: &str, after: usize) -> usize {
    text.lines()
        .enumerate()
        .skip(after)
        .find(|(_, l)| *l == line)
        .map(|(i, _)| i + 1)
        .unwrap_or_else(|| panic!("no line {line:?}"))
}

/// A broken variant of scenarios/systems/sensor.toml, what its error must say, and the line it
/// must name (the `[[...]]` header of the participant or connection at fault).
fn bad_systems() -> Vec<(&'static str, String, String, usize)> {
    let base = shipped("systems/sensor.toml");
    let connection = |n: usize| {
        // Header line of the n-th [[connection]] (0-based).
        base.lines()
            .enumerate()
            .filter(|(_, l)| *l == "[[connection]]")
            .nth(n)
            .unwrap()
            .0
            + 1
    };
    let participant = |n: usize| {
        base.lines()
            .enumerate()
            .filter(|(_, l)| *l == "[[participant]]")
            .nth(n)
            .unwrap()
            .0
            + 1
    };
    let two_sources =
        format!("{base}\n[[connection]]\nfrom = \"plant.reference\"\nto = [\"sensor.input\"]\n");
    let two_sources_line = line_of(&two_sources, "[[connection]]", base.lines().count());
    let array_sensor = base.replace("unit = \"1\"\n", "unit = \"1\"\nchannels = 2\n");
    let length = format!(
        "{array_sensor}\n[[participant]]\nname = \"logger\"\nkind = \"sensor\"\ntime_constant_s = 0.0\nchannels = 3\n"
    )
    .replace(
        "from = \"plant.velocity\"\nto = [\"sensor.input\"]",
        "from = \"plant.velocity\"\nto = [\"controller.velocity\"]",
    )
    .replace(
        "from = \"sensor.output\"\nto = [\"controller.velocity\"]",
        "from = \"sensor.output\"\nto = [\"logger.input\"]",
    );
    // One line more above it: `channels = 2`.
    let length_line = connection(1) + 1;
    let looped = base
        .replace(
            "from = \"controller.command\"\nto = [\"plant.command\"]",
            "from = \"controller.command\"\nto = [\"sensor.input\"]",
        )
        .replace(
            "from = \"plant.velocity\"\nto = [\"sensor.input\"]",
            "from = \"plant.velocity\"\nto = [\"plant.command\"]",
        );
    vec![
        (
            "two sources",
            two_sources,
            "input `sensor.input` has two sources".into(),
            two_sources_line,
        ),
        (
            "missing port",
            base.replace("to = [\"sensor.input\"]", "to = [\"sensor.inptu\"]"),
            "`sensor` has no such port".into(),
            connection(0),
        ),
        (
            "missing participant",
            base.replace(
                "to = [\"controller.velocity\"]",
                "to = [\"observer.velocity\"]",
            ),
            "no participant `observer`".into(),
            connection(1),
        ),
        (
            "type mismatch",
            array_sensor,
            "type mismatch: `plant.velocity` is f64, `sensor.input` is [f64; 2]".into(),
            // One line more above it: `channels = 2`.
            connection(0) + 1,
        ),
        (
            "array-length mismatch",
            length,
            "array-length mismatch: `sensor.output` is [f64; 2], `logger.input` is [f64; 3]".into(),
            length_line,
        ),
        (
            "algebraic loop",
            looped,
            "algebraic loop".into(),
            participant(1),
        ),
        (
            "duplicate participant",
            base.replace("name = \"sensor\"", "name = \"plant\""),
            format!(
                "participant `plant` is declared twice (first at {{file}}:{})",
                participant(0)
            ),
            participant(1),
        ),
    ]
}

#[test]
fn a_system_that_does_not_fit_together_is_bad_input_naming_file_and_line() {
    for (case, text, message, line) in bad_systems() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("bad.toml");
        std::fs::write(&file, &text).unwrap();
        let file_name = file.display().to_string();
        let message = message.replace("{file}", &file_name);
        let out = dir.path().join("out");
        for args in [
            vec!["system", file_name.as_str()],
            vec![
                "run",
                file_name.as_str(),
                "--in-process",
                "--out",
                out.to_str().unwrap(),
            ],
        ] {
            let output = orchestrator(&args);
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert_eq!(
                output.status.code(),
                Some(2),
                "{case} ({}): {stderr}",
                args[0]
            );
            assert!(
                stderr.contains(&message),
                "{case}: {message:?} not in {stderr}"
            );
            assert!(
                stderr.contains(&format!("{file_name}:{line}:")),
                "{case}: line {line} not named: {stderr}"
            );
            assert!(!out.exists(), "{case}: output written for a refused system");
        }
    }
}

#[test]
fn the_algebraic_loop_is_named_link_by_link() {
    let (_, text, _, _) = bad_systems()
        .into_iter()
        .find(|(case, ..)| *case == "algebraic loop")
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("loop.toml");
    std::fs::write(&file, text).unwrap();
    let output = orchestrator(&["system", file.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    for link in [
        "sensor.output -> controller.velocity",
        "controller.command -> sensor.input",
    ] {
        assert!(stderr.contains(link), "{link} not in {stderr}");
    }
}

#[test]
fn what_a_system_run_does_not_have_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scenario = workspace_root().join("scenarios/systems/sensor.toml");
    for extra in [&["--attach", "observer"][..], &["--trace-every", "2"]] {
        let mut args = vec![
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let output = orchestrator(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains("declares its own participants"), "{stderr}");
        assert!(!out.exists(), "{extra:?}");
    }
    // The loop-only commands refuse it too.
    let output = orchestrator(&["rates", scenario.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("declares its own participants"));
}

#[test]
fn a_system_run_plots_its_signals_and_plot_picks_some_of_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sensor");
    let scenario = workspace_root().join("scenarios/systems/sensor.toml");
    let (scenario, out_text) = (scenario.to_str().unwrap(), out.to_str().unwrap());
    let output = orchestrator(&["run", scenario, "--in-process", "--plot", "--out", out_text]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    // Its plant's signals and the controller's command make the loop's figure.
    let texts = imp_plots::test_support::svg_texts(&out.join("plot.svg"));
    for label in [
        "velocity v/vᵣ [-]",
        "pressure P/(25 MPa) [-]",
        "valve area A/Aᵣ [-]",
        "command u [-]",
    ] {
        assert!(
            texts.iter().any(|t| t == label),
            "{label} not in plot.svg: {texts:?}"
        );
    }
    assert!(out.join("plot.png").exists());
    let header = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let signals: Vec<&str> = header.lines().next().unwrap().split(',').skip(2).collect();
    assert!(signals.contains(&"sensor.output"), "{signals:?}");

    let output = orchestrator(&[
        "plot",
        out_text,
        "--signals",
        "controller.command,sensor.output",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let texts = imp_plots::test_support::svg_texts(&out.join("signals.svg"));
    let shown = |signal: &str| texts.iter().position(|t| t == signal);
    assert!(shown("controller.command").unwrap() < shown("sensor.output").unwrap());
    assert!(shown("plant.velocity").is_none());

    let output = orchestrator(&["plot", out_text, "--signals", "sensor.speed"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("no signal `sensor.speed`") && stderr.contains("sensor.output"),
        "{stderr}"
    );
}

/// `scenarios/systems/<name>` with `[bus] master = "<master>"`, written into `dir`.
fn with_master(dir: &Path, name: &str, master: &str) -> std::path::PathBuf {
    let text: String = shipped(&format!("systems/{name}.toml"))
        .lines()
        .filter(|line| !line.starts_with("master = "))
        .map(|line| match line {
            "[bus]" => format!("[bus]\nmaster = \"{master}\"\n"),
            line => format!("{line}\n"),
        })
        .collect();
    let path = dir.join(format!("{name}-{master}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn run_ok(args: &[&str]) -> String {
    let output = orchestrator(args);
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn systems_on_the_bus_give_the_in_process_trace_byte_for_byte() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    for name in ["valve-split", "sensor"] {
        for master in ["gauss-seidel", "jacobi"] {
            let scenario = with_master(dir.path(), name, master);
            let scenario = scenario.to_str().unwrap();
            let (bus, local) = (
                dir.path().join(format!("{name}-{master}-bus")),
                dir.path().join(format!("{name}-{master}-in")),
            );
            let stdout = run_ok(&[
                "run",
                scenario,
                "--pacing",
                "afap",
                "--out",
                bus.to_str().unwrap(),
            ]);
            assert!(
                stdout.contains(&format!("(afap, {master}, 3 participants)")),
                "{stdout}"
            );
            assert!(stdout.contains("round trip p50"), "{stdout}");
            run_ok(&[
                "run",
                scenario,
                "--in-process",
                "--out",
                local.to_str().unwrap(),
            ]);
            let (bus_trace, local_trace) = (
                std::fs::read(bus.join("trace.csv")).unwrap(),
                std::fs::read(local.join("trace.csv")).unwrap(),
            );
            assert!(
                bus_trace == local_trace,
                "{name} {master}: the traces differ"
            );
            assert_eq!(trace(&bus).1.len(), 625, "{name} {master}");
            let summary: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(bus.join("summary.json")).unwrap())
                    .unwrap();
            assert_eq!(summary["mode"], "afap");
            assert_eq!(summary["status"], "completed");
            let participants = summary["participants"].as_array().unwrap();
            assert_eq!(participants.len(), 3, "{summary}");
            for seat in participants {
                let p50 = seat["round_trip_ns"]["p50"].as_u64().unwrap();
                let p99 = seat["round_trip_ns"]["p99"].as_u64().unwrap();
                assert!(0 < p50 && p50 <= p99, "{seat}");
                assert!(seat["step_ns"]["p99"].as_u64().unwrap() > 0, "{seat}");
            }
            assert!(summary["ticks_per_s"].as_f64().unwrap() > 0.0);
        }
    }
    // Realtime, paced by the orchestrator at the bus rate: the same values, and 0.2 s of
    // ticks take at least 0.2 s.
    let scenario = workspace_root().join("scenarios/systems/sensor.toml");
    let (paced, local) = (dir.path().join("paced"), dir.path().join("paced-in"));
    let started = std::time::Instant::now();
    run_ok(&[
        "run",
        scenario.to_str().unwrap(),
        "--pacing",
        "realtime",
        "--duration-s",
        "0.2",
        "--out",
        paced.to_str().unwrap(),
    ]);
    assert!(started.elapsed() >= std::time::Duration::from_millis(200));
    run_ok(&[
        "run",
        scenario.to_str().unwrap(),
        "--duration-s",
        "0.2",
        "--in-process",
        "--out",
        local.to_str().unwrap(),
    ]);
    assert!(
        std::fs::read(paced.join("trace.csv")).unwrap()
            == std::fs::read(local.join("trace.csv")).unwrap()
    );
    let summary = std::fs::read_to_string(paced.join("summary.json")).unwrap();
    assert!(summary.contains("\"mode\": \"realtime\""), "{summary}");
}

#[test]
fn a_participant_with_other_ports_is_refused_naming_both_lists_and_nothing_runs() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run_id = unique_run_id("ports");
    let root = workspace_root().join("scenarios/systems");
    // The run expects valve-split's plant (input valve_opening); the participant started by
    // hand is sensor.toml's plant (input command).
    let run = Command::new(binaries_dir().join("orchestrator"))
        .arg("run")
        .arg(root.join("valve-split.toml"))
        .args([
            "--attach",
            "plant",
            "--attach-timeout-s",
            "30",
            "--run-id",
            &run_id,
        ])
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let participant = orchestrator(&[
        "participant",
        "--scenario",
        root.join("sensor.toml").to_str().unwrap(),
        "--name",
        "plant",
        "--run-id",
        &run_id,
        "--join-timeout-s",
        "30",
    ]);
    let run = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    let theirs = "declares the ports [input command, output reference,";
    let ours = "but the system's `plant` has [input valve_opening, output reference,";
    assert!(stderr.contains(theirs) && stderr.contains(ours), "{stderr}");
    assert!(stderr.contains("nothing was run"), "{stderr}");
    assert!(!out.join("trace.csv").exists() && !out.join("summary.json").exists());
    let refused = String::from_utf8_lossy(&participant.stderr);
    assert_eq!(participant.status.code(), Some(2), "{refused}");
    assert!(refused.contains("refused by the orchestrator"), "{refused}");
}

/// The pid of the participant `name` the orchestrator `parent` spawned, once it runs.
fn spawned_participant(parent: u32, name: &str) -> u32 {
    let give_up = std::time::Instant::now() + PATIENCE;
    let wanted = format!("\0--name\0{name}\0");
    loop {
        let found = children(parent).into_iter().find(|(pid, _)| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|cmdline| String::from_utf8_lossy(&cmdline).contains(&wanted))
        });
        if let Some((pid, _)) = found {
            return pid;
        }
        assert!(std::time::Instant::now() < give_up, "no participant {name}");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

#[test]
fn a_killed_participant_ends_the_system_run_naming_it_with_whole_rows() {
    let _one_at_a_time = exclusive();
    let run = OrchestratorRun::start(
        "systems/sensor.toml",
        &["--pacing", "realtime", "--duration-s", "3"],
    );
    let victim = spawned_participant(run.pid(), "sensor");
    let survivors = [
        spawned_participant(run.pid(), "plant"),
        spawned_participant(run.pid(), "controller"),
    ];
    std::thread::sleep(random_between(
        std::time::Duration::from_millis(300),
        std::time::Duration::from_millis(1500),
    ));
    let killed_at = send("KILL", victim);
    let (ended, outputs) = run.wait(killed_at);
    eprintln!(
        "sensor SIGKILL -> orchestrator exited after {:?}",
        ended.elapsed
    );
    assert_eq!(ended.status.code(), Some(1), "{}", ended.stderr);
    assert!(
        ended
            .stderr
            .contains("participant lost: participant `sensor`"),
        "{}",
        ended.stderr
    );
    // docs/reliability.md: within 1 ms of housekeeping plus the 1 s exit grace of a failed
    // run at most; measured far below.
    assert!(
        ended.elapsed < std::time::Duration::from_secs(2),
        "{:?}",
        ended.elapsed
    );
    let summary = &outputs.summary;
    assert_eq!(summary["status"], "failed", "{summary}");
    assert!(
        summary["reason"].as_str().unwrap().contains("`sensor`"),
        "{summary}"
    );
    assert!(
        outputs.trace_rows > 0 && outputs.trace_rows < 3000,
        "{}",
        outputs.trace_rows
    );
    assert_eq!(
        summary["last_completed_tick"].as_u64(),
        Some(outputs.trace_rows - 1),
        "{summary}"
    );
    let (header, rows) = columns(&outputs.trace);
    assert!(
        rows.iter().all(|row| row.len() == header.len()),
        "a torn row"
    );
    for pid in survivors {
        wait_gone(pid, killed_at);
    }
    // run.mcap holds every row done, whole, and the failed run's summary.
    let checked = recording_check(&outputs.out);
    assert!(
        checked.contains(&format!("ok: {} rows x 3 participants", outputs.trace_rows)),
        "{checked}"
    );
}

/// recording/python/check_system_recording.py (the PyPI `mcap` reader and the protobuf
/// schemas embedded in the file, none of this project's code) on the run in `out`: its stdout,
/// after asserting it passed.
pub fn recording_check(out: &Path) -> String {
    let output = Command::new(python())
        .arg(workspace_root().join("recording/python/check_system_recording.py"))
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "check_system_recording.py {}: {stdout}{}",
        out.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

#[test]
fn a_system_run_records_run_mcap_that_the_pypi_reader_decodes_as_its_trace() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    // An array port too: a two-channel sensor whose inputs stay unconnected.
    let with_array = dir.path().join("sensor-with-array.toml");
    std::fs::write(
        &with_array,
        shipped("systems/sensor.toml")
            + "
[[participant]]
name = \"pair\"\nkind = \"sensor\"\ntime_constant_s = 0.0\n\
               start = 0.25\nchannels = 2\n",
    )
    .unwrap();
    let valve_split = workspace_root().join("scenarios/systems/valve-split.toml");
    let cases = [
        (
            valve_split.as_path(),
            "on the bus",
            &["--pacing", "afap"][..],
            3,
        ),
        (valve_split.as_path(), "in process", &["--in-process"], 3),
        (with_array.as_path(), "on the bus", &["--pacing", "afap"], 4),
    ];
    for (i, (scenario, how, flags, participants)) in cases.into_iter().enumerate() {
        let out = dir.path().join(format!("run-{i}"));
        let mut args = vec![
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(flags);
        let stdout = run_ok(&args);
        assert!(
            stdout.contains("summary.json and run.mcap"),
            "{how}: {stdout}"
        );
        let checked = recording_check(&out);
        assert!(
            checked.contains(&format!("ok: 625 rows x {participants} participants"))
                && checked.contains("summary record equals summary.json"),
            "{how}: {checked}"
        );
    }
    // `orchestrator inspect` reads it too.
    let inspected = run_ok(&[
        "inspect",
        dir.path().join("run-0/run.mcap").to_str().unwrap(),
    ]);
    for expected in [
        "afap run of the system ",
        "/system/valve",
        "opening [1]",
        "625 rows, ticks 0..=624",
        "summary: present",
    ] {
        assert!(inspected.contains(expected), "{expected:?} in {inspected}");
    }
    let out = dir.path().join("no-record");
    run_ok(&[
        "run",
        valve_split.to_str().unwrap(),
        "--in-process",
        "--no-record",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(out.join("trace.csv").exists() && !out.join("run.mcap").exists());
}

fn trace(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    columns(&std::fs::read_to_string(dir.join("trace.csv")).unwrap())
}

#[test]
fn shipped_systems_print_and_run_in_process() {
    let expected_order = [
        ("systems/valve-split.toml", "then controller, valve, plant"),
        ("systems/sensor.toml", "then sensor, controller, plant"),
    ];
    for (name, order) in expected_order {
        let path = workspace_root().join("scenarios").join(name);
        let output = orchestrator(&["system", path.to_str().unwrap()]);
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(
            output.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(stdout.contains(order), "{name}: {stdout}");
        assert!(stdout.contains("master: gauss-seidel"), "{stdout}");
    }
    // The split against the whole loop it splits (scenarios/pi.toml): the same run but for the
    // valve opening held over each step (docs/systems.md).
    let dir = tempfile::tempdir().unwrap();
    let (split, whole) = (dir.path().join("split"), dir.path().join("whole"));
    let root = workspace_root().join("scenarios");
    for (scenario, out) in [("systems/valve-split.toml", &split), ("pi.toml", &whole)] {
        let output = orchestrator(&[
            "run",
            root.join(scenario).to_str().unwrap(),
            "--in-process",
            "--no-record",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let (header, rows) = trace(&split);
    assert_eq!(
        header[..6],
        [
            "tick",
            "t_s",
            "controller.command",
            "valve.opening",
            "plant.reference",
            "plant.velocity"
        ]
    );
    let (whole_header, whole_rows) = trace(&whole);
    assert_eq!(rows.len(), whole_rows.len());
    let velocity = whole_header.iter().position(|c| c == "velocity").unwrap();
    let largest = rows
        .iter()
        .zip(&whole_rows)
        .map(|(s, w)| (s[5] - w[velocity]).abs())
        .fold(0.0, f64::max);
    assert!(largest > 0.0 && largest < 1e-2, "{largest}");
    let summary = std::fs::read_to_string(split.join("summary.json")).unwrap();
    assert!(summary.contains("\"status\": \"completed\""), "{summary}");
    assert!(
        summary.contains("\"last_completed_tick\": 624"),
        "{summary}"
    );
}

#[test]
fn the_participants_of_a_killed_orchestrator_exit_on_their_own() {
    let _one_at_a_time = exclusive();
    let run = OrchestratorRun::start(
        "systems/valve-split.toml",
        &["--pacing", "realtime", "--duration-s", "3"],
    );
    let participants = ["controller", "valve", "plant"].map(|n| spawned_participant(run.pid(), n));
    std::thread::sleep(random_between(
        std::time::Duration::from_millis(300),
        std::time::Duration::from_millis(1500),
    ));
    let killed_at = send("KILL", run.pid());
    for pid in participants {
        let after = wait_gone(pid, killed_at);
        eprintln!("orchestrator SIGKILL -> participant {pid} gone after {after:?}");
    }
    let (ended, _) = run.wait(killed_at);
    assert_eq!(ended.status.code(), None, "killed by a signal");
}

#[test]
fn each_participant_of_a_system_replays_its_recording_and_a_changed_one_diverges_where_it_first_matters(
) {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let scenario = workspace_root().join("scenarios/systems/sensor.toml");
    let run = dir.path().join("run");
    run_ok(&[
        "run",
        scenario.to_str().unwrap(),
        "--pacing",
        "afap",
        "--out",
        run.to_str().unwrap(),
    ]);
    let recording_path = run.join("run.mcap");
    let recording = recording_path.to_str().unwrap();
    for name in ["plant", "sensor", "controller"] {
        let out = dir.path().join(format!("replay-{name}"));
        assert_replays_identical(orchestrator, &run, name, &out);
    }

    // A slower sensor: the replay diverges at the first tick where the closed loop with that
    // sensor (run in full, in process) differs from the recorded run, in sensor.output.
    let slower = dir.path().join("slower.toml");
    std::fs::write(
        &slower,
        shipped("systems/sensor.toml")
            .replace("time_constant_s = 0.002", "time_constant_s = 0.003"),
    )
    .unwrap();
    let closed = dir.path().join("closed");
    run_ok(&[
        "run",
        slower.to_str().unwrap(),
        "--in-process",
        "--out",
        closed.to_str().unwrap(),
    ]);
    let first = first_difference(&run, &closed, "sensor.output");
    let out = dir.path().join("replay-slower");
    assert_replay_diverges_at(
        orchestrator,
        (&recording_path, "sensor", &slower, &out),
        "sensor.output",
        first,
    );
    let diff = std::fs::read_to_string(out.join("diff.csv")).unwrap();
    assert!(
        diff.lines()
            .nth(1)
            .unwrap()
            .starts_with(&format!("{first},sensor.output,")),
        "{diff}"
    );

    // A participant the system does not have: bad input naming those it has, nothing written.
    let out = dir.path().join("replay-none");
    let output = orchestrator(&[
        "replay",
        recording,
        "--participant",
        "sensr",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("no participant `sensr` (participants: plant, sensor, controller)"),
        "{stderr}"
    );
    assert!(!out.exists());
}
