//! Bad input from outside, end to end: scenario files the orchestrator must refuse before it
//! starts anything, and an external controller that sends bad commands (the
//! `misbehaving-controller` test binary). Policy: imp_bus::command_gate, docs/reliability.md.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::support::{
    binaries_dir, bus_options, exclusive, iceoryx_files, run_bus, scenario, unique_run_id,
    workspace_root,
};
use imp_controller::ControllerConfig;
use imp_loop_wire::command_gate::NON_FINITE_STREAK_LIMIT;
use imp_orchestrator::cosim::{BusOptions, BusReport, BusRunError};
use imp_orchestrator::scenario::{Pacing, Scenario};

/// (file text, key the error must name, line it must name).
const BAD_SCENARIOS: &[(&str, &str, usize)] = &[
    ("duration_s = 1.0\n[bus]\nrate_hz = 1000.0\nspeed = 3\n", "speed", 4),
    ("\nduration_s = \"long\"\n", "duration_s", 2),
    ("[bus]\nrate_hz =\n", "rate_hz", 2),
    ("[bus]\n\nrate_hz = 0.0\n", "bus.rate_hz", 3),
    ("[bus]\nrate_hz = -1000.0\n", "bus.rate_hz", 2),
    ("duration_s = -1.0\n", "duration_s", 1),
    ("duration_s = 0.0001\n", "duration_s", 1),
    ("duration_s = 1e300\n", "duration_s", 1),
    ("[bus]\ntransport_delay_ticks = -3\n", "transport_delay_ticks", 2),
    (
        "[plant]\nfidelity = \"nonlinear\"\n\n[plant.nonlinear]\nbulk_modulus_pa = -2e9\n",
        "plant.nonlinear.bulk_modulus_pa",
        5,
    ),
    (
        "[valve]\npreset = \"custom\"\nnatural_frequency_rad_s = 300.0\ndamping_ratio = 0.0\ndead_time_s = 0.001\nstatic_gain = 1.0\n",
        "valve.damping_ratio",
        4,
    ),
    ("[valve]\npreset = \"slow\"\ndamping_ratio = -0.5\n", "valve.damping_ratio", 3),
    ("[controller]\nkind = \"pid\"\nki = 0.8\nkp = \"fast\"\n", "controller.kp", 4),
    ("[controller]\nkind = \"pd\"\nkp = 1.0\nkd = 0.1\nkdd = 2.0\n", "controller.kdd", 5),
];

#[test]
fn bad_scenario_files_are_refused_naming_key_and_line_with_nothing_started() {
    let _one_at_a_time = exclusive();
    let orchestrator = binaries_dir().join("orchestrator");
    let before = iceoryx_files();
    for (text, key, line) in BAD_SCENARIOS {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("bad.toml");
        std::fs::write(&file, text).unwrap();
        let out = dir.path().join("out");
        let output = Command::new(&orchestrator)
            .arg("run")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{text}: {stderr}");
        assert!(
            stderr.contains(key),
            "{text}: key {key} not named: {stderr}"
        );
        assert!(
            stderr.contains(&format!("bad.toml:{line}:"))
                || stderr.contains(&format!("line {line}")),
            "{text}: line {line} not named: {stderr}"
        );
        assert!(
            !out.exists(),
            "{text}: output written for a refused scenario"
        );
    }
    let created: Vec<_> = iceoryx_files().difference(&before).cloned().collect();
    assert!(created.is_empty(), "iceoryx2 files created: {created:?}");
}

/// The PI scenario (1250 afap ticks) with the Rust example as a misbehaving external controller.
/// scenarios/pi.toml with the rig's 0-5 V valve driver, so that a command can be out of range.
fn pi_with_driver_range(pacing: Pacing, duration_s: Option<f64>) -> Scenario {
    let mut scenario = scenario(
        &workspace_root().join("scenarios/pi.toml"),
        pacing,
        duration_s,
    );
    scenario.valve.driver_range_v = Some([0.0, 5.0]);
    scenario
}

fn run_misbehaving(kind: &str, dir: &Path) -> (Result<BusReport, BusRunError>, String) {
    let mut scenario = pi_with_driver_range(Pacing::Afap, Some(1.25));
    scenario.controller = ControllerConfig::External(Default::default()).into();
    let run_id = unique_run_id(kind);
    let options = BusOptions {
        run_id: Some(run_id.clone()),
        attach_timeout: Duration::from_secs(if kind == "schema" { 2 } else { 30 }),
        ..bus_options()
    };
    let controller = Command::new(env!("CARGO_BIN_EXE_misbehaving-controller"))
        .args(["--run-id", &run_id, "--misbehave", kind])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let dir = dir.to_path_buf();
    let run = std::thread::spawn(move || run_bus(&scenario, &options, &dir));
    let output = controller.wait_with_output().unwrap();
    (
        run.join().unwrap(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Every command in the trace is finite and within the plant's command saturation.
fn assert_trace_commands_valid(dir: &Path) {
    let scenario = pi_with_driver_range(Pacing::Afap, None);
    let plant = imp_plant::Plant::new(&scenario.plant_config(), 1e-3).unwrap();
    let (low, high) = plant.command_range();
    let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let column = header
        .iter()
        .position(|h| h.starts_with("command"))
        .unwrap();
    for line in text.lines().skip(1) {
        let command: f64 = line.split(',').nth(column).unwrap().parse().unwrap();
        assert!(
            command.is_finite() && (low..=high).contains(&command),
            "command {command} reached the trace (saturation {low}..{high})"
        );
    }
}

/// Bad ticks of a 1250-tick run: 100, 150, .., 1200.
const BAD_TICKS: u64 = 23;

#[test]
fn recoverable_bad_commands_are_counted_and_never_reach_the_physics() {
    let _one_at_a_time = exclusive();
    for kind in ["non-finite", "out-of-range", "stale", "duplicate"] {
        let dir = tempfile::tempdir().unwrap();
        let (report, stderr) = run_misbehaving(kind, dir.path());
        let report = report.unwrap_or_else(|e| panic!("{kind}: {e} ({stderr})"));
        let counts = report.bad_commands;
        let counted = match kind {
            "non-finite" => counts.non_finite,
            "out-of-range" => counts.out_of_range,
            "stale" => counts.stale,
            _ => counts.duplicate,
        };
        assert_eq!(counted, BAD_TICKS, "{kind}: {counts:?}");
        assert_eq!(counts.total(), BAD_TICKS, "{kind}: {counts:?}");
        assert_eq!(report.ticks, 1250);
        assert_trace_commands_valid(dir.path());
    }
}

#[test]
fn a_command_from_the_future_is_a_protocol_error() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (report, stderr) = run_misbehaving("future", dir.path());
    let error = report.unwrap_err().to_string();
    assert!(
        error.contains("command for tick 101 while tick 100 was due"),
        "{error}"
    );
    assert!(stderr.contains("run stopped"), "controller: {stderr}");
}

#[test]
fn a_stream_of_non_finite_commands_stops_the_run() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (report, _) = run_misbehaving("non-finite-stream", dir.path());
    let error = report.unwrap_err().to_string();
    let last = 100 + u64::from(NON_FINITE_STREAK_LIMIT) - 1;
    assert!(
        error.contains(&format!(
            "non-finite commands in a row (last at tick {last})"
        )),
        "{error}"
    );
    assert_trace_commands_valid(dir.path());
}

#[test]
fn a_controller_built_against_another_schema_is_refused_naming_both_versions() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let (report, stderr) = run_misbehaving("schema", dir.path());
    let version = imp_schemas::SCHEMA_VERSION;
    assert!(
        stderr.contains(&format!("built against schema v{}", version + 1))
            && stderr.contains(&format!("run speaks schema v{version}")),
        "{stderr}"
    );
    assert!(report
        .unwrap_err()
        .to_string()
        .contains("no controller joined"));
}

/// `orchestrator run --remote` checks the link's TLS material and endpoints (`imp-link check`)
/// before it starts anything: each mistake is exit code 2 naming what is wrong.
#[test]
fn bad_link_material_or_endpoints_are_refused_before_a_remote_run_starts() {
    let orchestrator = binaries_dir().join("orchestrator");
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-host");
    let cases: [(&[&str], String); 3] = [
        (
            &["--link-listen", "tls/127.0.0.1:9", "--link-tls"],
            missing.join("ca.pem").display().to_string(),
        ),
        (
            &["--link-listen", "tls/127.0.0.1:9", "--insecure-link"],
            "endpoint tls/127.0.0.1:9".into(),
        ),
        (
            &["--link-listen", "tcp/127.0.0.1:9"],
            "no TLS material".into(),
        ),
    ];
    for (flags, named) in cases {
        let out = dir.path().join("out");
        let mut command = Command::new(&orchestrator);
        command
            .arg("run")
            .arg(workspace_root().join("scenarios/pi.toml"))
            .args(["--remote", "controller", "--out"])
            .arg(&out)
            .args(flags);
        if flags.ends_with(&["--link-tls"]) {
            command.arg(&missing);
        }
        let output = command.stdin(Stdio::null()).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(
            stderr.contains(&named),
            "{flags:?}: {named} not named: {stderr}"
        );
        assert!(!out.exists(), "{flags:?}: output written for a refused run");
    }
}
