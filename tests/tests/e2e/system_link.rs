//! A system participant on another host (docs/cross-host.md, "A system participant on another
//! host"): `orchestrator run SYSTEM --remote NAME` puts `imp-link near` in the seat, `imp-link
//! far --participant NAME` hosts the participant, here over loopback TCP with a run id of its
//! own (scripts/cross-host.sh runs the same across network namespaces with TLS). A built-in
//! participant and both SDK programs give the trace of the run without the link, byte for
//! byte; a participant killed on the far host ends the run naming it, with whole rows; a far
//! participant with other ports is refused naming both lists. (An SSP component on another
//! host: `ssp::the_ssp_examples_controller_fmu_on_another_host_gives_the_local_trace`.)

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use crate::support::{binaries_dir, columns, exclusive, python, unique_run_id, workspace_root};

/// A loopback endpoint nobody listens on yet.
pub fn free_endpoint() -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    format!("tcp/{}", listener.local_addr().unwrap())
}

/// `imp-link far --participant NAME` on run `run_id` of this "host", starting `command` (from
/// the repository root, with the test interpreter first on PATH).
pub fn far(name: &str, run_id: &str, endpoint: &str, command: &[&str]) -> Child {
    let mut far = Command::new(binaries_dir().join("imp-link"));
    far.current_dir(workspace_root())
        .args(["far", "--participant", name, "--run-id", run_id])
        .args([
            "--connect",
            endpoint,
            "--insecure-link",
            "--attach-timeout-s",
            "30",
            "--",
        ])
        .args(command)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    with_test_path(&mut far);
    far.spawn().unwrap()
}

/// The test interpreter's directory (its `python3` has imp_cosim), then the binaries, first on
/// PATH.
fn with_test_path(command: &mut Command) {
    let path = std::env::var_os("PATH").unwrap_or_default();
    let python_dir = python().parent().map(Path::to_path_buf).unwrap_or_default();
    let dirs = [python_dir, binaries_dir()]
        .into_iter()
        .filter(|dir| !dir.as_os_str().is_empty())
        .chain(std::env::split_paths(&path));
    command.env("PATH", std::env::join_paths(dirs).unwrap());
}

fn orchestrator(scenario: &str, out: &Path, extra: &[&str]) -> Command {
    let mut run = Command::new(binaries_dir().join("orchestrator"));
    run.current_dir(workspace_root())
        .args(["run", scenario, "--out"])
        .arg(out)
        .args(extra)
        .stdin(Stdio::null());
    with_test_path(&mut run);
    run
}

fn remote_run(scenario: &str, name: &str, endpoint: &str, out: &Path, extra: &[&str]) -> Command {
    let link = [
        "--remote",
        name,
        "--link-listen",
        endpoint,
        "--insecure-link",
        "--attach-timeout-s",
        "30",
    ];
    orchestrator(scenario, out, &[&link[..], extra].concat())
}

/// The far side's exit and what it printed.
pub fn finished(far: Child) -> (Option<i32>, String, String) {
    let output = far.wait_with_output().unwrap();
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_built_in_and_both_sdk_participants_on_another_host_give_the_local_trace_byte_for_byte() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let participant_args = |name: &str, scenario: &str| {
        [
            "orchestrator",
            "participant",
            "--name",
            name,
            "--run-id",
            "PLACEHOLDER",
            "--scenario",
            scenario,
            "--pacing",
            "afap",
        ]
        .map(String::from)
        .to_vec()
    };
    let cases: [(&str, &str, Vec<String>); 3] = [
        (
            "scenarios/systems/sensor.toml",
            "sensor",
            participant_args("sensor", "scenarios/systems/sensor.toml"),
        ),
        (
            "scenarios/systems/rust-pi.toml",
            "controller",
            ["sdk-pi", "0.12", "0.8", "0.0625"]
                .map(String::from)
                .to_vec(),
        ),
        (
            "scenarios/systems/python-pi.toml",
            "controller",
            [
                "python3",
                "examples/python-sdk/pi.py",
                "0.12",
                "0.8",
                "0.0625",
            ]
            .map(String::from)
            .to_vec(),
        ),
    ];
    for (i, (scenario, name, command)) in cases.into_iter().enumerate() {
        let local = dir.path().join(format!("{i}-local"));
        let local_run = orchestrator(scenario, &local, &["--pacing", "afap"])
            .output()
            .unwrap();
        assert!(local_run.status.success(), "{}", stderr(&local_run));

        let endpoint = free_endpoint();
        let far_run_id = unique_run_id("far");
        // A built-in participant names its run: the far side's.
        let command: Vec<&str> = command
            .iter()
            .map(|arg| match arg.as_str() {
                "PLACEHOLDER" => far_run_id.as_str(),
                arg => arg,
            })
            .collect();
        let far_side = far(name, &far_run_id, &endpoint, &command);
        let remote = dir.path().join(format!("{i}-remote"));
        let run = remote_run(scenario, name, &endpoint, &remote, &["--pacing", "afap"])
            .output()
            .unwrap();
        let (far_code, far_out, far_err) = finished(far_side);
        assert!(
            run.status.success(),
            "{scenario}: {}\nfar: {far_err}",
            stderr(&run)
        );
        assert_eq!(far_code, Some(0), "{scenario}: {far_err}");
        assert!(
            far_out.contains(&format!(
                "participant `{name}` on the far host: exited (exit status: 0)"
            )),
            "{far_out}"
        );
        let read = |out: &Path| std::fs::read(out.join("trace.csv")).unwrap();
        assert!(
            read(&remote) == read(&local),
            "{scenario}: the trace across the link differs from the local one"
        );
        let remote_summary = summary(&remote);
        assert!(
            remote_summary["remote"]
                .as_str()
                .is_some_and(|r| r.contains(&format!("participant `{name}` on another host"))),
            "{remote_summary}"
        );
    }
}

/// Waits for the line of `imp-link far` that names the joined participant's pid.
fn joined_pid(far: &mut Child) -> u32 {
    let stderr = far.stderr.take().unwrap();
    let (sender, receiver) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(pid) = line
                .strip_suffix(") admitted")
                .and_then(|rest| rest.rsplit_once("(pid "))
                .and_then(|(_, pid)| pid.parse::<u32>().ok())
            {
                let _ = sender.send(pid);
            }
        }
    });
    receiver
        .recv_timeout(Duration::from_secs(30))
        .expect("the far participant is admitted")
}

#[test]
fn a_participant_killed_on_the_far_host_ends_the_run_naming_it_with_whole_rows() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let endpoint = free_endpoint();
    let mut far_side = far(
        "controller",
        &unique_run_id("far"),
        &endpoint,
        &["sdk-pi", "0.12", "0.8", "0.0625"],
    );
    let out = dir.path().join("killed");
    let run = remote_run(
        "scenarios/systems/rust-pi.toml",
        "controller",
        &endpoint,
        &out,
        &["--pacing", "realtime", "--duration-s", "20"],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let pid = joined_pid(&mut far_side);
    std::thread::sleep(Duration::from_millis(700));
    let killed_at = crate::fault_support::send("KILL", pid);
    let run = run.wait_with_output().unwrap();
    let detected = killed_at.elapsed();
    let far_code = far_side.wait().unwrap().code();
    let message = stderr(&run);
    assert_eq!(run.status.code(), Some(1), "{message}");
    assert!(message.contains("participant `controller`"), "{message}");
    assert!(message.contains("signal: 9"), "{message}");
    assert_eq!(far_code, Some(1));
    assert!(
        detected < Duration::from_secs(5),
        "noticed after {detected:?}"
    );
    let summary = summary(&out);
    assert_eq!(summary["status"], "failed", "{summary}");
    let (header, rows) = columns(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    assert!(rows.len() > 100, "{} rows before the kill", rows.len());
    assert!(
        rows.iter().all(|row| row.len() == header.len()),
        "a torn row"
    );
}

/// `scenarios/systems/rust-pi.toml` afap into `out` with its controller `command` on the far
/// side: the run's output, the far side's exit code and stderr.
fn far_controller_of_rust_pi(command: &[&str], out: &Path) -> (Output, Option<i32>, String) {
    let endpoint = free_endpoint();
    let far_side = far("controller", &unique_run_id("far"), &endpoint, command);
    let run = remote_run(
        "scenarios/systems/rust-pi.toml",
        "controller",
        &endpoint,
        out,
        &["--pacing", "afap"],
    )
    .output()
    .unwrap();
    let (far_code, _, far_err) = finished(far_side);
    (run, far_code, far_err)
}

#[test]
fn a_far_participant_with_other_ports_is_refused_naming_both_lists() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    // The SDK sensor in the controller's seat: its ports are the sensor's.
    let out = dir.path().join("refused");
    let (run, far_code, far_err) =
        far_controller_of_rust_pi(&["sdk-sensor", "0.002", "0.001"], &out);
    let message = stderr(&run);
    assert_eq!(run.status.code(), Some(2), "{message}");
    for text in [
        "declares the ports [input measured, output filtered]",
        "but the system's `controller` has [input reference, input velocity, output command]",
    ] {
        assert!(message.contains(text), "{text:?} in {message}");
    }
    assert_eq!(far_code, Some(1), "{far_err}");
    assert!(
        far_err.contains("refused participant `controller`"),
        "{far_err}"
    );
    assert!(!out.join("trace.csv").exists(), "nothing runs");
}

/// A participant that refuses its own input on host B (exit status 2 before it joins) is bad
/// input on both hosts, as on one host: exit 2, nothing run.
#[test]
fn a_far_participant_refusing_its_input_is_bad_input_on_both_hosts() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bad-input");
    let (run, far_code, far_err) = far_controller_of_rust_pi(&["sdk-pi", "0.12"], &out);
    let message = stderr(&run);
    assert_eq!(run.status.code(), Some(2), "{message}");
    for text in [
        "the far side refuses its input",
        "(exit status: 2) before it joined",
        "nothing was run",
    ] {
        assert!(message.contains(text), "{text:?} in {message}");
    }
    assert_eq!(far_code, Some(2), "{far_err}");
    assert!(far_err.contains("usage: sdk-pi KP KI TAU_S"), "{far_err}");
    assert!(!out.join("trace.csv").exists(), "nothing runs");

    // On one host, the same program with the same arguments.
    let text = std::fs::read_to_string(workspace_root().join("scenarios/systems/rust-pi.toml"))
        .unwrap()
        .replace(
            r#"["sdk-pi", "0.12", "0.8", "0.0625"]"#,
            r#"["sdk-pi", "0.12"]"#,
        );
    let scenario = dir.path().join("bad-arguments.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.path().join("bad-input-here");
    crate::sdk::run_afap_ending(
        &scenario,
        &out,
        2,
        &[
            "usage: sdk-pi KP KI TAU_S",
            "before it joined; nothing was run",
        ],
    );
    assert!(!out.join("trace.csv").exists(), "nothing runs");
}

#[test]
fn a_remote_seat_that_is_no_participant_or_an_unprotected_link_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    let cases: [(&str, &[&str], &str); 4] = [
        (
            "scenarios/systems/sensor.toml",
            &[
                "--remote",
                "filter",
                "--link-listen",
                "tcp/127.0.0.1:1",
                "--insecure-link",
            ],
            "--remote filter: there is no such participant (plant, sensor, controller)",
        ),
        (
            "scenarios/pi.toml",
            &[
                "--remote",
                "sensor",
                "--link-listen",
                "tcp/127.0.0.1:1",
                "--insecure-link",
            ],
            "--remote sensor: a run of the loop has the participants controller and plant",
        ),
        (
            "scenarios/systems/sensor.toml",
            &["--remote", "sensor", "--link-listen", "tcp/127.0.0.1:1"],
            "no TLS material",
        ),
        (
            "scenarios/systems/sensor.toml",
            &["--remote", "sensor", "--in-process", "--insecure-link"],
            "--attach and --remote need a run on the bus",
        ),
    ];
    for (scenario, args, expected) in cases {
        let run = orchestrator(scenario, &out, args).output().unwrap();
        let message = stderr(&run);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {message}");
        assert!(message.contains(expected), "{expected:?} in {message}");
        assert!(!out.exists(), "{args:?}: nothing is written");
    }
}
