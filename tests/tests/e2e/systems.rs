//! System scenarios end to end: `orchestrator system` prints the expanded system, a system
//! runs in one process with a column per signal, and every way a system can fail to fit
//! together is bad input (exit 2) naming the file and line, with nothing written.

use std::path::Path;
use std::process::{Command, Output, Stdio};

use crate::support::{binaries_dir, columns, workspace_root};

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
fn a_system_scenario_on_the_bus_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scenario = workspace_root().join("scenarios/systems/sensor.toml");
    let output = orchestrator(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("runs in one process only; run it with --in-process"),
        "{stderr}"
    );
    assert!(!out.exists());
    // The loop-only commands refuse it too.
    let output = orchestrator(&["rates", scenario.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("declares its own participants"));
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
