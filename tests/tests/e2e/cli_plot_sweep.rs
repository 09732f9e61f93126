//! The figure and sweep subcommands end to end, through the real `orchestrator` binary:
//! `run --plot` on a multi-process run (with its latency picture), `plot` of one run and of an
//! overlay, and a small in-process `sweep` with its sweep.csv.

use crate::support::{binaries_dir, exclusive, workspace_root};
use std::path::Path;
use std::process::{Command, Output};

fn orchestrator(args: &[&str]) -> Output {
    Command::new(binaries_dir().join("orchestrator"))
        .current_dir(workspace_root())
        .args(args)
        .output()
        .expect("orchestrator starts")
}

fn succeeds(args: &[&str]) -> String {
    let output = orchestrator(args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{args:?} failed:\n{stderr}");
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn path(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

#[test]
fn run_with_plot_writes_time_panels_and_the_latency_picture() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("pi");
    succeeds(&[
        "run",
        "scenarios/pi.toml",
        "--out",
        path(&run),
        "--pacing",
        "afap",
        "--duration-s",
        "0.2",
        "--plot",
    ]);
    for file in ["plot.png", "plot.svg", "latency.png", "latency.svg"] {
        assert!(run.join(file).is_file(), "{file} missing");
    }
    let latency = std::fs::read_to_string(run.join("latency.csv")).unwrap();
    assert_eq!(latency.lines().next(), Some("tick,latency_ns,jitter_ns"));
    assert_eq!(latency.lines().count(), 1 + 200, "one row per tick");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["valve_dead_time_s"], 0.015);
    // Re-plotting the directory gives the same files again.
    std::fs::remove_file(run.join("latency.png")).unwrap();
    succeeds(&["plot", path(&run)]);
    assert!(run.join("latency.png").is_file());
}

#[test]
fn plot_overlays_several_runs_with_a_legend_naming_each() {
    let dir = tempfile::tempdir().unwrap();
    let mut runs = Vec::new();
    for name in ["pi", "hinf", "tdof"] {
        let run = dir.path().join(name);
        succeeds(&[
            "run",
            &format!("scenarios/{name}.toml"),
            "--in-process",
            "--out",
            path(&run),
        ]);
        assert!(
            !run.join("latency.csv").exists(),
            "in-process runs have no bus latency"
        );
        runs.push(run);
    }
    let out = dir.path().join("overlay.svg");
    let mut args = vec!["plot"];
    args.extend(runs.iter().map(|r| path(r)));
    args.extend(["--out", path(&out)]);
    succeeds(&args);
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(
        svg.contains("pi vs hinf vs tdof"),
        "legend/title names each run"
    );
}

#[test]
fn sweep_writes_one_csv_row_per_grid_point() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let stdout = succeeds(&[
        "sweep",
        "scenarios/pi.toml",
        "scenarios/hinf.toml",
        "--param",
        "bus.transport_delay_ticks=0:20:3",
        "--set",
        "disturbance.kind=none",
        "--in-process",
        "--out",
        path(&out),
    ]);
    assert!(stdout.contains("first unstable"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("series,bus.transport_delay_ticks,overshoot_pct,"));
    let points: Vec<(&str, &str)> = lines[1..]
        .iter()
        .map(|l| {
            let mut fields = l.split(',');
            (fields.next().unwrap(), fields.next().unwrap())
        })
        .collect();
    let expected: Vec<(&str, &str)> = ["pi", "hinf"]
        .iter()
        .flat_map(|s| ["0", "10", "20"].map(|d| (*s, d)))
        .collect();
    assert_eq!(points, expected);
    assert!(out.join("sweep.png").is_file() && out.join("sweep.svg").is_file());
}

#[test]
fn sweep_of_an_unknown_key_names_it_and_runs_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let output = orchestrator(&[
        "sweep",
        "scenarios/pi.toml",
        "--param",
        "controller.kpp=0.1,0.2",
        "--in-process",
        "--out",
        path(&out),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("`controller.kpp`"), "{stderr}");
    assert!(!out.exists());
}

/// The rows of a sweep.csv without its series name and the linear margins (the plain loop's
/// cross-check, left empty for a system): the swept values and the metrics, as written.
fn swept_metrics(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            cells[1..cells.len() - 2]
                .iter()
                .map(|c| c.to_string())
                .collect()
        })
        .collect()
}

#[test]
fn a_system_sweeps_its_participants_keys_and_a_wire_of_a_sensor_sweeps_as_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let sensor = workspace_root().join("scenarios/systems/sensor.toml");
    let pi = workspace_root().join("scenarios/pi.toml");
    // A sensor with T = 0 and no quantisation is a wire: the system's sweep is the loop's,
    // metric for metric, as written.
    let (system_out, loop_out) = (dir.path().join("system"), dir.path().join("loop"));
    succeeds(&[
        "sweep",
        path(&sensor),
        "--param",
        "controller.kp=0.08,0.12,0.2",
        "--set",
        "sensor.time_constant_s=0",
        "--set",
        "sensor.resolution=0",
        "--in-process",
        "--out",
        path(&system_out),
    ]);
    succeeds(&[
        "sweep",
        path(&pi),
        "--param",
        "controller.kp=0.08,0.12,0.2",
        "--in-process",
        "--out",
        path(&loop_out),
    ]);
    let (system, looped) = (swept_metrics(&system_out), swept_metrics(&loop_out));
    assert_eq!(system.len(), 3);
    assert_eq!(system, looped);

    // The sensor's lag, swept by the participant's name: more lag, more overshoot.
    let lag_out = dir.path().join("lag");
    succeeds(&[
        "sweep",
        path(&sensor),
        "--param",
        "sensor.time_constant_s=0:0.01:3",
        "--in-process",
        "--out",
        path(&lag_out),
    ]);
    let overshoot: Vec<f64> = swept_metrics(&lag_out)
        .iter()
        .map(|row| row[1].parse().unwrap())
        .collect();
    assert!(overshoot.windows(2).all(|w| w[1] > w[0]), "{overshoot:?}");

    // On the bus, each participant its own process at every point: the same metrics.
    let bus_out = dir.path().join("lag-on-the-bus");
    succeeds(&[
        "sweep",
        path(&sensor),
        "--param",
        "sensor.time_constant_s=0:0.01:3",
        "--set",
        "bus.pacing=afap",
        "--out",
        path(&bus_out),
    ]);
    assert_eq!(swept_metrics(&bus_out), swept_metrics(&lag_out));

    // A key the participant does not have: refused before any run.
    let out = dir.path().join("refused");
    let output = orchestrator(&[
        "sweep",
        path(&sensor),
        "--out",
        path(&out),
        "--param",
        "sensor.lag_s=0,0.01",
        "--in-process",
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("`sensor.lag_s`"), "{stderr}");
    assert!(!out.exists());
}

/// A scenario given as `/dev/stdin` (a pipe) is read whole: telling an SSP archive from a
/// scenario by its first bytes must not take them from the pipe.
#[test]
fn a_scenario_piped_through_dev_stdin_runs_as_its_file_does() {
    let _bus = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let run = |scenario: &str, out: &Path| {
        let mut command = Command::new(binaries_dir().join("orchestrator"));
        command
            .current_dir(workspace_root())
            .args([
                "run",
                scenario,
                "--pacing",
                "afap",
                "--duration-s",
                "0.2",
                "--out",
            ])
            .arg(out)
            .stdin(std::fs::File::open(workspace_root().join("scenarios/pi.toml")).unwrap());
        let output = command.output().unwrap();
        assert!(
            output.status.success(),
            "{scenario}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        std::fs::read(out.join("trace.csv")).unwrap()
    };
    let piped = run("/dev/stdin", &dir.path().join("piped"));
    let file = run("scenarios/pi.toml", &dir.path().join("file"));
    assert!(
        piped == file,
        "the piped scenario's trace differs from its file's"
    );
}
