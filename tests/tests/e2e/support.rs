//! Helpers shared by the end-to-end tests: where the real binaries are, how to run a scenario
//! both ways, and what a run leaves behind in shared memory.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard, Once};

use imp_orchestrator::cosim::{run_multi_process, BusOptions, BusReport, BusRunError};
use imp_orchestrator::inprocess::run_in_process;
use imp_orchestrator::scenario::{Pacing, Scenario};
use imp_orchestrator::trace::TraceWriter;

/// The workspace root (parent of `tests/`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// `target/<profile>/`, where cargo puts the `plant`, `controller`, `fmu-participant`,
/// `orchestrator`, `plant-fmu` and `rust-external-controller` binaries. They belong to other packages, so `CARGO_BIN_EXE_*` is
/// not available for them: the first call builds them (same profile as this test) and later
/// calls reuse them.
pub fn binaries_dir() -> PathBuf {
    static BUILD: Once = Once::new();
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/<test>")
        .to_path_buf();
    BUILD.call_once(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo);
        build.current_dir(workspace_root()).args([
            "build",
            "-p",
            "imp-participants",
            "-p",
            "imp-cli",
            "-p",
            "rust-external-controller",
            "-p",
            "imp-fmu-export",
            "--bins",
        ]);
        if dir.file_name().is_some_and(|name| name == "release") {
            build.arg("--release");
        }
        let status = build.status().expect("cargo runs");
        assert!(status.success(), "building the participant binaries failed");
    });
    dir
}

/// Bus runs share the machine's two cores and /dev/shm; run them one at a time.
pub fn exclusive() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Loads a scenario file with its pacing (and optionally duration) overridden.
pub fn scenario(path: &Path, pacing: Pacing, duration_s: Option<f64>) -> Scenario {
    let mut scenario = Scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
    scenario.bus.pacing = pacing;
    if let Some(duration_s) = duration_s {
        scenario.duration_s = duration_s;
    }
    scenario
}

/// `BusOptions` for tests: binaries from [`binaries_dir`], everything else default.
pub fn bus_options() -> BusOptions {
    BusOptions {
        bin_dir: Some(binaries_dir()),
        ..BusOptions::default()
    }
}

/// Runs `scenario` over the bus, writing `trace.csv` into `dir`.
pub fn run_bus(
    scenario: &Scenario,
    options: &BusOptions,
    dir: &Path,
) -> Result<BusReport, BusRunError> {
    let mut trace = TraceWriter::create(&dir.join("trace.csv")).expect("trace file");
    let report = run_multi_process(scenario, options, &mut trace);
    trace.finish().expect("trace flushed");
    report
}

/// Runs `scenario` in this process, writing `trace.csv` into `dir`.
pub fn run_reference(scenario: &Scenario, dir: &Path) {
    let mut trace = TraceWriter::create(&dir.join("trace.csv")).expect("trace file");
    run_in_process(scenario, &mut trace).unwrap_or_else(|e| panic!("in-process run: {e}"));
    trace.finish().expect("trace flushed");
}

/// Every file iceoryx2 keeps for services and nodes: `/dev/shm/iox2_*` and `/tmp/iceoryx2/**`.
pub fn iceoryx_files() -> BTreeSet<PathBuf> {
    fn walk(dir: &Path, into: &mut BTreeSet<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, into);
            } else {
                into.insert(path);
            }
        }
    }
    let mut files = BTreeSet::new();
    walk(Path::new("/tmp/iceoryx2"), &mut files);
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        files.extend(entries.flatten().map(|e| e.path()).filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("iox2_"))
        }));
    }
    files
}

/// Processes whose executable is one of ours and whose parent is this test process.
pub fn our_children() -> Vec<u32> {
    let me = std::process::id().to_string();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            let after_name = stat.rsplit(')').next().unwrap_or("");
            after_name.split_whitespace().nth(1) == Some(me.as_str())
        })
        .collect()
}

/// A run id no other test (or test run) uses.
pub fn unique_run_id(label: &str) -> String {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("test-{label}-{}-{n}", std::process::id())
}

/// The Python interpreter with the `iceoryx2` package: `$IMP_PYTHON`, the repo's `.venv`, or
/// `python3`.
pub fn python() -> PathBuf {
    if let Some(path) = std::env::var_os("IMP_PYTHON") {
        return path.into();
    }
    let venv = workspace_root().join(".venv/bin/python");
    if venv.is_file() {
        venv
    } else {
        "python3".into()
    }
}

/// The first row at which column `column` of the trace.csv of the runs in `a` and `b` differs
/// in its bits (a changed participant's first effect).
pub fn first_difference(a: &Path, b: &Path, column: &str) -> usize {
    let read = |dir: &Path| columns(&std::fs::read_to_string(dir.join("trace.csv")).unwrap());
    let ((header, first), (_, second)) = (read(a), read(b));
    let at = header.iter().position(|c| c == column).unwrap();
    first
        .iter()
        .zip(&second)
        .position(|(x, y)| x[at].to_bits() != y[at].to_bits())
        .unwrap_or_else(|| panic!("{column} is the same in both runs"))
}

/// (header, rows) of a trace.
pub fn columns(trace: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = trace.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|line| line.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// `orchestrator replay RECORDING --participant NAME [--from FROM] --out OUT`, run by
/// `orchestrator` (each test module starts the binary as its participants need).
fn replay(
    orchestrator: impl Fn(&[&str]) -> std::process::Output,
    recording: &Path,
    participant: &str,
    from: Option<&Path>,
    out: &Path,
) -> std::process::Output {
    let mut args = vec![
        "replay",
        recording.to_str().unwrap(),
        "--participant",
        participant,
    ];
    if let Some(from) = from {
        args.extend(["--from", from.to_str().unwrap()]);
    }
    args.extend(["--out", out.to_str().unwrap()]);
    orchestrator(&args)
}

/// Replaying `participant` against the recording of the run in `run` (its run.mcap) into
/// `out` is identical, every tick, and the replay's own trace is the run's.
pub fn assert_replays_identical(
    orchestrator: impl Fn(&[&str]) -> std::process::Output,
    run: &Path,
    participant: &str,
    out: &Path,
) {
    let output = replay(orchestrator, &run.join("run.mcap"), participant, None, out);
    let what = format!("{participant} of {}", run.display());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{what}: {stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        stdout.contains("identical: 625 ticks, every value bit for bit"),
        "{what}: {stdout}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("trace.csv")).unwrap(),
        std::fs::read_to_string(run.join("trace.csv")).unwrap(),
        "{what}"
    );
}

/// Replaying `participant` from the scenario `from` against `recording` into `out` diverges
/// first at tick `first` in `column` (exit 1); its stdout.
pub fn assert_replay_diverges_at(
    orchestrator: impl Fn(&[&str]) -> std::process::Output,
    (recording, participant, from, out): (&Path, &str, &Path, &Path),
    column: &str,
    first: usize,
) -> String {
    let output = replay(orchestrator, recording, participant, Some(from), out);
    let what = format!("{participant} of {}", recording.display());
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert_eq!(output.status.code(), Some(1), "{what}: {stdout}");
    assert!(
        stdout.contains(&format!("diverges at tick {first} ({column}:")),
        "{what}: first divergence at tick {first}: {stdout}"
    );
    stdout
}
