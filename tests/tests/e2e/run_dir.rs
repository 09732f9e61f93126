//! One run owns its output directory, and what `orchestrator run` says about it, end to end
//! through the real binary: a second run into a busy directory and a run id in use are refused
//! with exit 2 naming the pid, refused runs write nothing, a lock left by a SIGKILLed run is taken
//! over, a directory holds one run's files only, and the messages of flags, plots, interrupted
//! runs and external controllers.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::fault_support::{children, send, wait_gone, PATIENCE};
use crate::support::{binaries_dir, exclusive, unique_run_id, workspace_root};

fn orchestrator() -> Command {
    let mut command = Command::new(binaries_dir().join("orchestrator"));
    command.current_dir(workspace_root()).stdin(Stdio::null());
    command
}

fn run(args: &[&str]) -> Output {
    orchestrator()
        .args(args)
        .output()
        .expect("orchestrator starts")
}

fn spawn(args: &[&str]) -> Child {
    orchestrator()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("orchestrator starts")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn path(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

/// The names in `dir` (one level).
fn listing(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Waits until `dir/run.lock` names `pid` (the run has claimed its directory).
fn wait_for_lock(dir: &Path, pid: u32) {
    let give_up = Instant::now() + PATIENCE;
    while !std::fs::read_to_string(dir.join("run.lock"))
        .is_ok_and(|lock| lock.starts_with(&format!("pid {pid}\n")))
    {
        assert!(Instant::now() < give_up, "no run.lock naming pid {pid}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Waits until `parent` has spawned its plant (the run's services exist by then).
fn wait_for_plant(parent: u32) -> u32 {
    let give_up = Instant::now() + PATIENCE;
    loop {
        if let Some((pid, _)) = children(parent).into_iter().find(|(_, n)| n == "plant") {
            return pid;
        }
        assert!(Instant::now() < give_up, "no plant spawned");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Waits until `dir/trace.csv` holds `rows` rows (the run ticks).
fn wait_for_rows(dir: &Path, rows: usize) {
    let give_up = Instant::now() + PATIENCE;
    while std::fs::read_to_string(dir.join("trace.csv")).map_or(0, |t| t.lines().count()) <= rows {
        assert!(Instant::now() < give_up, "the run does not tick");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A realtime run of pi.toml long enough to be busy while the test acts on it.
fn busy_run(out: &Path, extra: &[&str]) -> Child {
    let mut args = vec!["run", "scenarios/pi.toml", "--out", path(out)];
    args.extend(["--duration-s", "3", "--stall-timeout-s", "5"]);
    args.extend(extra);
    spawn(&args)
}

#[test]
fn a_second_run_into_a_busy_directory_exits_2_naming_the_first_runs_pid() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("D");
    let first = busy_run(&out, &[]);
    wait_for_lock(&out, first.id());
    let second = run(&[
        "run",
        "scenarios/hinf.toml",
        "--out",
        path(&out),
        "--in-process",
    ]);
    let stderr = text(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("in use by another run (pid {})", first.id())),
        "{stderr}"
    );
    let first = first.wait_with_output().unwrap();
    assert!(first.status.success(), "{}", text(&first.stderr));
    // The directory is the first run's alone: its summary, all of its rows, a recording that
    // reads, and no lock left.
    assert_eq!(summary(&out)["scenario"], "pi");
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 1 + 3000);
    let inspect = run(&["inspect", path(&out.join("run.mcap"))]);
    assert!(inspect.status.success(), "{}", text(&inspect.stderr));
    assert!(!out.join("run.lock").exists());
}

#[test]
fn a_lock_left_by_a_sigkilled_run_is_taken_over() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("D");
    let mut killed = busy_run(&out, &[]);
    wait_for_lock(&out, killed.id());
    let plant = wait_for_plant(killed.id());
    wait_for_rows(&out, 100);
    let killed_at = send("KILL", killed.id());
    killed.wait().unwrap();
    wait_gone(plant, killed_at);
    assert!(
        out.join("run.lock").exists() && out.join("latency.csv").exists(),
        "a SIGKILLed run leaves its lock file and its files"
    );
    let next = run(&[
        "run",
        "scenarios/pi.toml",
        "--out",
        path(&out),
        "--in-process",
    ]);
    let (stdout, stderr) = (text(&next.stdout), text(&next.stderr));
    assert!(next.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "was left by pid {}, which is no longer running; this run takes the directory over",
            killed.id()
        )),
        "{stderr}"
    );
    // The killed run's latency.csv is not this (in-process) run's: removed, and said so.
    assert!(
        stdout.contains("removed latency.csv of an earlier run"),
        "{stdout}"
    );
    let expected: BTreeSet<String> = ["run.mcap", "summary.json", "trace.csv"]
        .map(String::from)
        .into();
    assert_eq!(listing(&out), expected);
}

#[test]
fn a_directory_holds_the_last_runs_files_only_and_the_run_names_what_it_removed() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pi");
    let args = ["run", "scenarios/pi.toml", "--out", path(&out)];
    let short = ["--pacing", "afap", "--duration-s", "0.2"];
    let first = run(&[&args[..], &short, &["--plot"]].concat());
    assert!(first.status.success(), "{}", text(&first.stderr));
    std::fs::write(out.join("notes.txt"), "the user's own file").unwrap();
    let second = run(&[&args[..], &short, &["--in-process", "--no-record"]].concat());
    let stdout = text(&second.stdout);
    assert!(second.status.success(), "{}", text(&second.stderr));
    let removed = "  removed run.mcap, latency.csv, plot.png, plot.svg, latency.png, latency.svg \
                   of an earlier run";
    assert!(stdout.contains(removed), "{stdout}");
    assert_eq!(stdout.matches("removed").count(), 1, "{stdout}");
    let expected: BTreeSet<String> = ["notes.txt", "summary.json", "trace.csv"]
        .map(String::from)
        .into();
    assert_eq!(listing(&out), expected);
    assert_eq!(summary(&out)["mode"], "in_process");
}

#[test]
fn run_help_lists_what_the_output_directory_holds() {
    let help = run(&["run", "--help"]);
    let stdout = text(&help.stdout);
    for file in [
        "trace.csv",
        "summary.json",
        "run.mcap",
        "latency.csv",
        "plot.png",
        "latency.png",
        "run.lock",
    ] {
        assert!(
            stdout.contains(file),
            "--help does not name {file}:\n{stdout}"
        );
    }
}

#[test]
fn a_run_id_in_use_exits_2_naming_the_pid_and_the_refused_run_writes_nothing() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let run_id = unique_run_id("dup");
    let first = busy_run(&dir.path().join("first"), &["--run-id", &run_id]);
    wait_for_plant(first.id());
    // An earlier run's file in the refused run's directory survives untouched.
    let out = dir.path().join("second");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("trace.csv"), "an earlier run's trace\n").unwrap();
    let second = run(&[
        "run",
        "scenarios/pi.toml",
        "--out",
        path(&out),
        "--run-id",
        &run_id,
    ]);
    let stderr = text(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{stderr}");
    // The live processes attached to the run's first service: its orchestrator, and its plant
    // too once that has said hello.
    let named = stderr
        .split_once(&format!("run id {run_id:?} is in use by pid"))
        .and_then(|(_, rest)| rest.split_once(';'))
        .map(|(pids, _)| pids.trim_start_matches('s').trim().to_string())
        .unwrap_or_default();
    assert!(
        named.split(", ").any(|pid| pid == first.id().to_string()),
        "the orchestrator's pid {} among {named:?}: {stderr}",
        first.id()
    );
    assert!(!stderr.contains("AlreadyExists"), "{stderr}");
    let expected: BTreeSet<String> = ["trace.csv".to_string()].into();
    assert_eq!(listing(&out), expected);
    assert_eq!(
        std::fs::read_to_string(out.join("trace.csv")).unwrap(),
        "an earlier run's trace\n"
    );
    let first = first.wait_with_output().unwrap();
    assert!(first.status.success(), "{}", text(&first.stderr));
}

#[test]
fn a_run_nobody_attaches_to_writes_nothing() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("waited");
    let args = ["run", "scenarios/pi.toml", "--out", path(&out)];
    let refused = run(&[
        &args[..],
        &["--external-controller", "--attach-timeout-s", "0.3"],
    ]
    .concat());
    let stderr = text(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no controller joined within"), "{stderr}");
    assert!(!out.exists(), "the refused run left {:?}", listing(&out));
}

#[test]
fn bad_flag_values_are_named_by_their_flag_and_negative_numbers_reach_the_check() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    let cases: [(&[&str], &str); 5] = [
        (&["--duration-s=-1"], "--duration-s"),
        (&["--duration-s", "-1"], "--duration-s"),
        (&["--rate-hz", "0"], "--rate-hz"),
        (
            &["--duration-s", "0.0001"],
            "invalid value for --duration-s: 0.0001 s at 1000 Hz is less than one tick",
        ),
        (&["--attach-timeout-s", "-2"], "--attach-timeout-s"),
    ];
    for (flags, expected) in cases {
        let args = [
            &["run", "scenarios/pi.toml", "--out", path(&out)][..],
            flags,
        ]
        .concat();
        let output = run(&args);
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(expected), "{flags:?}: {stderr}");
        assert!(
            !stderr.contains("'-- "),
            "{flags:?} got clap's `--` advice: {stderr}"
        );
        assert!(
            !stderr.contains("pi.toml:?"),
            "{flags:?} blames the file: {stderr}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn plot_of_bad_input_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let linear = dir.path().join("linear");
    let nonlinear = dir.path().join("nonlinear");
    for (scenario, out) in [("pi", &linear), ("nonlinear-pi", &nonlinear)] {
        let scenario = format!("scenarios/{scenario}.toml");
        let done = run(&[
            "run",
            &scenario,
            "--out",
            path(out),
            "--in-process",
            "--duration-s",
            "0.05",
        ]);
        assert!(done.status.success(), "{}", text(&done.stderr));
    }
    let pdf = dir.path().join("x.pdf");
    let cases: [(Vec<&str>, &str); 3] = [
        (vec!["plot", path(&empty)], "trace.csv"),
        (
            vec!["plot", path(&linear), "--out", path(&pdf)],
            "unsupported image format",
        ),
        (
            vec!["plot", path(&linear), path(&nonlinear)],
            "cannot overlay a linear run with a nonlinear run",
        ),
    ];
    for (args, expected) in cases {
        let output = run(&args);
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
    assert!(!pdf.exists());
}

#[test]
fn an_interrupted_run_says_at_which_tick_in_its_output_summary_and_plot() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cut");
    let child = busy_run(&out, &["--plot"]);
    let plant = wait_for_plant(child.id());
    // Well into the run: ticks are in the trace.
    wait_for_rows(&out, 200);
    let sent_at = send("INT", child.id());
    let output = child.wait_with_output().unwrap();
    wait_gone(plant, sent_at);
    let stdout = text(&output.stdout);
    assert_eq!(output.status.code(), Some(130), "{}", text(&output.stderr));
    let summary = summary(&out);
    let rows = summary["last_completed_tick"].as_u64().unwrap() + 1;
    let interruption = format!("interrupted at tick {rows} of 3000");
    assert_eq!(summary["interruption"], interruption.as_str());
    assert_eq!(summary["planned_ticks"], 3000);
    assert!(
        stdout.contains(&format!(
            "  {interruption}: the figures below cover the ticks before it"
        )),
        "{stdout}"
    );
    let svg = std::fs::read_to_string(out.join("plot.svg")).unwrap();
    assert!(
        svg.contains(&interruption),
        "plot.svg does not say {interruption:?}"
    );
}

#[test]
fn an_external_controller_is_named_as_it_joined_and_afap_rates_are_named() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("external");
    let run_id = unique_run_id("named");
    let orchestrator = spawn(&[
        "run",
        "scenarios/pi.toml",
        "--out",
        path(&out),
        "--external-controller",
        "--run-id",
        &run_id,
        "--pacing",
        "afap",
        "--duration-s",
        "0.3",
        "--attach-timeout-s",
        "30",
    ]);
    let controller = Command::new(binaries_dir().join("rust-external-controller"))
        .args(["--run-id", &run_id, "--kp", "0.12", "--ki", "0.8"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
        .wait_with_output()
        .unwrap();
    assert!(controller.status.success(), "{}", text(&controller.stderr));
    let output = orchestrator.wait_with_output().unwrap();
    let (stdout, stderr) = (text(&output.stdout), text(&output.stderr));
    assert!(output.status.success(), "{stderr}");
    assert_eq!(summary(&out)["controller"], "external rust-external-pi");
    assert_eq!(summary(&out)["external_controller"], "rust-external-pi");
    assert!(
        stdout.contains("scenario pi (afap, linear, external rust-external-pi)"),
        "{stdout}"
    );
    // Two rates, each saying what it counts.
    assert!(
        stderr.contains("ticks in ") && stderr.contains(" s of wall clock, start-up included ("),
        "{stderr}"
    );
    assert!(
        stdout.contains(" ticks/s from the first tick to the last, wait "),
        "{stdout}"
    );
}

#[test]
fn replay_over_the_bus_names_every_file_it_writes() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pi");
    let recorded = run(&[
        "run",
        "scenarios/pi.toml",
        "--out",
        path(&out),
        "--pacing",
        "afap",
        "--duration-s",
        "0.1",
    ]);
    assert!(recorded.status.success(), "{}", text(&recorded.stderr));
    let replay = run(&["replay", path(&out.join("run.mcap")), "--plant"]);
    let stdout = text(&replay.stdout);
    assert!(replay.status.success(), "{}", text(&replay.stderr));
    let written: BTreeSet<String> = stdout
        .lines()
        .filter_map(|line| line.trim().strip_prefix("wrote "))
        .map(String::from)
        .collect();
    let on_disk: BTreeSet<String> = listing(&out.join("replay"))
        .into_iter()
        .map(|name| out.join("replay").join(name).display().to_string())
        .collect();
    assert_eq!(written, on_disk, "{stdout}");
    assert_eq!(on_disk.len(), 3);
}
