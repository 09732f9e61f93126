//! What a run writes: `--trace-every N` keeps every N-th tick of trace.csv and latency.csv while
//! summary.json still covers every tick, and the disk estimate that refuses a run too large for
//! its output directory follows the recording and the trace's thinning.

use std::path::Path;
use std::process::{Command, Output};

use crate::support::{binaries_dir, exclusive, workspace_root};
use imp_orchestrator::disk::OutputEstimate;
use imp_orchestrator::row_file::TraceEvery;
use imp_recording::{Recording, RecordingSize};

/// 500 ticks at 1 kHz (0..499): the last tick is no multiple of 10.
const SHORT_RUN: [&str; 4] = ["--pacing", "afap", "--duration-s", "0.5"];

fn orchestrator_run(out: &Path, extra: &[&str]) -> Output {
    Command::new(binaries_dir().join("orchestrator"))
        .current_dir(workspace_root())
        .args(["run", "scenarios/pi.toml", "--out"])
        .arg(out)
        .args(SHORT_RUN)
        .args(extra)
        .output()
        .expect("orchestrator runs")
}

fn run_ok(out: &Path, extra: &[&str]) {
    let output = orchestrator_run(out, extra);
    assert!(
        output.status.success(),
        "{extra:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

/// The data rows of a CSV file, keyed by their first column (the tick).
fn rows(path: &Path) -> Vec<(u64, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .map(|line| {
            (
                line.split(',').next().unwrap().parse().unwrap(),
                line.to_string(),
            )
        })
        .collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The response metrics and run facts of a summary (what does not depend on wall-clock timing).
fn response_fields(summary: &serde_json::Value) -> Vec<(String, serde_json::Value)> {
    [
        "status",
        "last_completed_tick",
        "overshoot_pct",
        "settling_time_s",
        "steady_state_error",
        "final_velocity",
        "peak_velocity",
        "iae",
        "steps",
        "disturbance_onset_s",
        "sampling",
    ]
    .iter()
    .map(|key| (key.to_string(), summary[key].clone()))
    .collect()
}

fn thinned_ticks() -> Vec<u64> {
    (0..500).step_by(10).chain([499]).collect()
}

#[test]
fn trace_every_keeps_every_nth_row_byte_identical_and_the_metrics_of_every_tick() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (full, thin) = (dir.path().join("full"), dir.path().join("thin"));
    run_ok(&full, &["--in-process", "--no-record"]);
    run_ok(
        &thin,
        &["--in-process", "--no-record", "--trace-every", "10"],
    );
    let full_rows = rows(&full.join("trace.csv"));
    let thin_rows = rows(&thin.join("trace.csv"));
    assert_eq!(full_rows.len(), 500);
    let ticks: Vec<u64> = thin_rows.iter().map(|(tick, _)| *tick).collect();
    assert_eq!(
        ticks,
        thinned_ticks(),
        "tick 0, every 10th, and the last tick"
    );
    for (tick, line) in &thin_rows {
        assert_eq!(line, &full_rows[*tick as usize].1, "tick {tick}");
    }
    // In-process runs have no timing in their summary: it is the same file.
    let summary_text = |d: &Path| std::fs::read_to_string(d.join("summary.json")).unwrap();
    assert_eq!(summary_text(&thin), summary_text(&full));
    assert_eq!(summary(&full)["steps"], 500);

    // Multi-process, same thinning: the same rows as in-process, latency.csv at the same ticks,
    // the same response metrics and a latency histogram of all 500 ticks.
    let bus = dir.path().join("bus");
    run_ok(&bus, &["--no-record", "--trace-every", "10"]);
    assert_eq!(
        std::fs::read(bus.join("trace.csv")).unwrap(),
        std::fs::read(thin.join("trace.csv")).unwrap()
    );
    let latency_ticks: Vec<u64> = rows(&bus.join("latency.csv"))
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(latency_ticks, thinned_ticks());
    let bus_summary = summary(&bus);
    assert_eq!(
        response_fields(&bus_summary),
        response_fields(&summary(&full))
    );
    assert_eq!(bus_summary["ticks"], 500, "bus figures of every tick");
}

#[test]
fn trace_every_zero_is_refused_with_exit_code_2_and_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("zero");
    let output = orchestrator_run(&out, &["--in-process", "--trace-every", "0"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--trace-every"), "{stderr}");
    assert!(!out.exists());
}

/// `up to 12.3 PB` after `file` in a refusal message, in bytes.
fn estimate_of(message: &str, file: &str) -> Option<f64> {
    let rest = &message[message.find(&format!("{file} up to "))? + file.len() + 7..];
    let mut words = rest.split([' ', ',', ')']);
    let value: f64 = words.next()?.parse().ok()?;
    let unit = words.next()?;
    let unit = ["B", "kB", "MB", "GB", "TB", "PB", "EB"]
        .iter()
        .position(|u| *u == unit)?;
    Some(value * 1000f64.powi(unit as i32))
}

#[test]
fn the_disk_estimate_follows_the_recording_and_the_trace_thinning() {
    // 10^15 ticks: refused on any disk, whatever is left out.
    let refusal = |extra: &[&str]| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("huge");
        let output = Command::new(binaries_dir().join("orchestrator"))
            .current_dir(workspace_root())
            .args([
                "run",
                "scenarios/pi.toml",
                "--rate-hz",
                "1e9",
                "--duration-s",
                "1e6",
            ])
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr).to_string();
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(!out.exists(), "nothing created");
        eprintln!("{extra:?}: {stderr}");
        stderr
    };
    let full = refusal(&[]);
    let unrecorded = refusal(&["--no-record"]);
    let thinned = refusal(&["--trace-every", "10"]);
    let recording = estimate_of(&full, "run.mcap").expect("the recording is estimated");
    assert!(
        estimate_of(&unrecorded, "run.mcap").is_none(),
        "{unrecorded}"
    );
    assert_eq!(estimate_of(&thinned, "run.mcap"), Some(recording));
    for file in ["trace.csv", "latency.csv"] {
        let (all, tenth) = (
            estimate_of(&full, file).unwrap(),
            estimate_of(&thinned, file).unwrap(),
        );
        assert_eq!(estimate_of(&unrecorded, file), Some(all));
        // One row in ten (the shown figures have four significant digits).
        assert!(
            (all / tenth - 10.0).abs() < 0.01,
            "{file}: {all} vs {tenth}"
        );
    }
}

#[test]
fn the_disk_estimate_bounds_a_real_run_within_a_factor_of_two() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    run_ok(&out, &[]);
    let recording = Recording::read(&out.join("run.mcap")).unwrap();
    let size = RecordingSize::measure(&recording.metadata).unwrap();
    let estimate = OutputEstimate::of_run(500, TraceEvery::TICK, true, Some(size));
    let real = |file: &str| std::fs::metadata(out.join(file)).unwrap().len();
    // Each file's bound: trace.csv and latency.csv take every figure at its longest
    // (24 characters per f64, 20 per u64), run.mcap every varint at its longest.
    for (file, estimated, factor) in [
        ("trace.csv", estimate.trace_bytes, 3.0),
        ("latency.csv", estimate.latency_bytes, 7.0),
        ("run.mcap", estimate.recording_bytes, 1.25),
    ] {
        let ratio = estimated as f64 / real(file) as f64;
        eprintln!(
            "{file}: estimate {estimated} B, real {} B, ratio {ratio:.2}",
            real(file)
        );
        assert!((1.0..factor).contains(&ratio), "{file}: ratio {ratio}");
    }
    let total_real: u64 = ["trace.csv", "latency.csv", "run.mcap"]
        .iter()
        .map(|f| real(f))
        .sum();
    let ratio = estimate.total_bytes() as f64 / total_real as f64;
    eprintln!(
        "total: estimate {} B, real {total_real} B, ratio {ratio:.2}",
        estimate.total_bytes()
    );
    assert!((1.0..2.0).contains(&ratio), "total ratio {ratio}");
}
