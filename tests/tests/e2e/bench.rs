//! `orchestrator bench` when a phase fails: the phases measured before it stay in bench.json.

use std::process::Command;

use crate::support::{binaries_dir, exclusive};

/// A bin dir with the floor peer and the FMU packer but no `plant`: the step costs and the
/// floors are measured, the first lock-step run cannot start.
#[test]
fn a_failed_bench_phase_keeps_the_phases_measured_before_it() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    for binary in ["floor-peer", "plant-fmu", "libimp_fmu_export.so"] {
        std::fs::copy(binaries_dir().join(binary), bin.join(binary)).unwrap();
    }
    let out = dir.path().join("bench.json");
    let ended = Command::new(binaries_dir().join("orchestrator"))
        .args(["bench", "--quick", "--stall-timeout-s", "5", "--bin-dir"])
        .arg(&bin)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&ended.stderr);
    assert_eq!(ended.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("floors and afap runs, repeat 1/1"),
        "{stderr}"
    );
    assert!(stderr.contains("`plant` binary not found"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("bench.json written")).unwrap();
    let failed = report["failed"].as_str().expect("the failure is named");
    assert!(failed.starts_with("floors and afap runs"), "{failed}");
    let sections: Vec<&str> = report["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["section"].as_str().unwrap())
        .collect();
    assert!(sections.contains(&"in-process"), "{sections:?}");
    let floors = report["figures"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["section"] == "floor")
        .count();
    assert!(floors > 0, "no floor figure kept: {sections:?}");
    // Of the failed phase only what it measured in this process before its first lock-step
    // run: no figure of a run that never started.
    let afap: Vec<&str> = report["figures"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["section"].as_str().unwrap().starts_with("afap"))
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert!(
        afap.iter().all(|name| name.starts_with("in-process")),
        "{afap:?}"
    );
}

/// `--wake-floor-only` (what scripts/sdk_bench.py compares a paced run with): the 1 kHz floor's
/// figures, one per repeat, and no other phase.
#[test]
fn the_wake_floor_alone_is_measured_for_the_asked_duration() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("floor.json");
    let ended = Command::new(binaries_dir().join("orchestrator"))
        .args(["bench", "--wake-floor-only", "--repeats", "2"])
        .args(["--realtime-1khz-s", "0.2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&ended.stderr);
    assert!(ended.status.success(), "{stderr}");
    assert!(stderr.contains("1 kHz wake floor, repeat 2/2"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let figures = report["figures"].as_array().unwrap();
    let names: Vec<&str> = figures
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert!(
        names.iter().all(|name| name.starts_with("1 kHz floor: ")),
        "{names:?}"
    );
    let late = figures
        .iter()
        .find(|f| f["name"] == "1 kHz floor: wake-ups later than one period")
        .expect("the late share is a figure");
    assert_eq!(late["runs"].as_array().map(Vec::len), Some(2), "{late}");
    let late_pct = late["median"].as_f64().unwrap();
    assert!((0.0..=100.0).contains(&late_pct), "{late}");
    assert!(
        report["elapsed_s"].as_f64().unwrap() >= 0.4,
        "two runs of 0.2 s"
    );
    assert_eq!(report["targets"].as_array().map(Vec::len), Some(0));
}
