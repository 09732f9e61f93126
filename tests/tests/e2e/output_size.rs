//! What a run writes: `--trace-every N` keeps every N-th tick of trace.csv and latency.csv while
//! summary.json still covers every tick, and the disk estimate that refuses a run too large for
//! its output directory follows the recording and the trace's thinning.

use std::path::Path;
use std::process::{Command, Output};

use crate::support::{binaries_dir, exclusive, workspace_root};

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
