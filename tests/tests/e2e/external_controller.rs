//! `controller = "external"`: the orchestrator spawns no controller and waits for one that
//! speaks docs/protocol.md. The shipped Python and Rust examples close the loop, bit for bit as
//! the built-in PI does; a second
//! controller is refused while the first is attached, and the run goes on.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::support::{
    binaries_dir, bus_options, exclusive, python, run_bus, scenario, unique_run_id, workspace_root,
};
use iceoryx2::prelude::*;
use imp_controller::ControllerConfig;
use imp_loop_wire::CommandSample;
use imp_orchestrator::cosim::{BusOptions, BusReport};
use imp_orchestrator::inprocess::run_in_process;
use imp_orchestrator::scenario::{Pacing, Scenario};
use imp_orchestrator::trace::TraceWriter;

/// The PI scenario of §5.4.2.2 with the controller left to an external process, long enough
/// (20 τ) for the loop to settle after the disturbance step.
fn external_pi(pacing: Pacing) -> Scenario {
    let mut scenario = scenario(
        &workspace_root().join("scenarios/pi.toml"),
        pacing,
        Some(1.25),
    );
    scenario.controller = ControllerConfig::External(Default::default()).into();
    scenario
}

fn options(run_id: &str) -> BusOptions {
    BusOptions {
        run_id: Some(run_id.to_string()),
        attach_timeout: Duration::from_secs(30),
        ..bus_options()
    }
}

/// Runs the scenario in a thread while `controller` (already spawned) attaches.
fn run_with(
    scenario: Scenario,
    options: BusOptions,
    dir: &Path,
    controller: Child,
) -> (BusReport, Output) {
    let dir = dir.to_path_buf();
    let run = std::thread::spawn(move || run_bus(&scenario, &options, &dir));
    let output = controller.wait_with_output().unwrap();
    let report = run
        .join()
        .unwrap()
        .unwrap_or_else(|e| panic!("bus run: {e}"));
    (report, output)
}

fn spawn(command: &mut Command) -> Child {
    command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("controller starts")
}

/// Velocity over the last 10 % of the trace is within 2 % of the reference.
fn assert_settled(dir: &Path) {
    let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|line| line.split(',').map(|cell| cell.parse().unwrap()).collect())
        .collect();
    assert!(!rows.is_empty());
    for row in &rows[rows.len() * 9 / 10..] {
        let (reference, velocity) = (row[2], row[3]);
        assert!(
            (velocity - reference).abs() <= 0.02 * reference.abs(),
            "not settled: v {velocity}, r {reference} at t {}",
            row[1]
        );
    }
}

fn rust_controller(run_id: &str) -> Command {
    let mut command = Command::new(binaries_dir().join("rust-external-controller"));
    command.args(["--run-id", run_id, "--kp", "0.12", "--ki", "0.8"]);
    command
}

/// The trace of the same scenario with the built-in `pid` controller, run in-process.
fn built_in_pi_trace() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trace.csv");
    let mut scenario = external_pi(Pacing::Afap);
    scenario.controller = Scenario::load(&workspace_root().join("scenarios/pi.toml"))
        .unwrap()
        .controller;
    let mut trace = TraceWriter::create(&path).unwrap();
    run_in_process(&scenario, &mut trace).unwrap();
    trace.finish().unwrap();
    std::fs::read(&path).unwrap()
}

/// Runs the external-PI scenario with `controller` attached; asserts it exited cleanly, the
/// velocity settled on the reference, and the trace equals the built-in PI's byte for byte:
/// both examples evaluate the PI in the order docs/controllers.md documents.
fn assert_closes_the_loop(language: &str, run_id: &str, controller: &mut Command) -> BusReport {
    let dir = tempfile::tempdir().unwrap();
    let controller = spawn(controller);
    let (report, output) = run_with(
        external_pi(Pacing::Afap),
        options(run_id),
        dir.path(),
        controller,
    );
    assert!(
        output.status.success(),
        "{language} controller: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_settled(dir.path());
    let trace = std::fs::read(dir.path().join("trace.csv")).unwrap();
    assert!(
        trace == built_in_pi_trace(),
        "{language} controller: trace differs from the built-in PI's"
    );
    report
}

#[test]
fn python_pi_controller_closes_the_loop() {
    let _one_at_a_time = exclusive();
    let run_id = unique_run_id("python");
    let report = assert_closes_the_loop(
        "python",
        &run_id,
        Command::new(python())
            .arg(workspace_root().join("examples/python/pi_controller.py"))
            .args(["--run-id", &run_id, "--kp", "0.12", "--ki", "0.8"]),
    );
    assert_eq!(report.ticks, 1250);
}

#[test]
fn rust_external_controller_closes_the_loop() {
    let _one_at_a_time = exclusive();
    let run_id = unique_run_id("rust");
    let report = assert_closes_the_loop("rust", &run_id, &mut rust_controller(&run_id));
    assert!(report.cpu_s.controller.is_some());
}

/// Waits until the run's command service has its publisher: the first controller is attached.
fn wait_for_command_publisher(run_id: &str) {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = ServiceName::new(&format!("imp/{run_id}/command")).unwrap();
    let give_up = Instant::now() + Duration::from_secs(30);
    loop {
        if let Ok(service) = node
            .service_builder(&name)
            .publish_subscribe::<CommandSample>()
            .open()
        {
            if service.dynamic_config().number_of_publishers() == 1 {
                return;
            }
        }
        assert!(Instant::now() < give_up, "first controller never attached");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn second_controller_is_refused_and_the_run_goes_on() {
    let _one_at_a_time = exclusive();
    let run_id = unique_run_id("second");
    let dir = tempfile::tempdir().unwrap();
    let first = spawn(&mut rust_controller(&run_id));
    let (scenario, options, run_dir) = (
        external_pi(Pacing::Realtime),
        options(&run_id),
        dir.path().to_path_buf(),
    );
    let run = std::thread::spawn(move || run_bus(&scenario, &options, &run_dir));
    wait_for_command_publisher(&run_id);
    let second = rust_controller(&run_id).output().unwrap();
    let refusal = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success());
    assert!(refusal.contains("already attached"), "{refusal}");
    let first = first.wait_with_output().unwrap();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let report = run
        .join()
        .unwrap()
        .unwrap_or_else(|e| panic!("bus run: {e}"));
    assert_eq!(report.ticks, 1250);
    assert_settled(dir.path());
}

#[test]
fn no_external_controller_times_out_with_a_clear_message() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let options = BusOptions {
        attach_timeout: Duration::from_secs(1),
        ..options(&unique_run_id("nobody"))
    };
    let error = run_bus(&external_pi(Pacing::Afap), &options, dir.path())
        .unwrap_err()
        .to_string();
    assert!(error.contains("no controller joined"), "{error}");
}

/// Ctrl-C and SIGTERM end either from-scratch client at once, through its normal exit path
/// (exit 128 + the signal, as a shell reports it), and the run stops naming it.
#[test]
fn ctrl_c_and_sigterm_end_the_python_and_rust_clients_with_128_plus_the_signal() {
    let _one_at_a_time = exclusive();
    let clients = [
        (
            "python",
            python(),
            vec![workspace_root().join("examples/python/pi_controller.py")],
        ),
        (
            "rust",
            binaries_dir().join("rust-external-controller"),
            vec![],
        ),
    ];
    let cases = clients
        .iter()
        .flat_map(|client| [(client, "INT", 130), (client, "TERM", 143)]);
    for ((client_name, program, args), signal, code) in cases {
        let run_id = unique_run_id("client-signal");
        let dir = tempfile::tempdir().unwrap();
        let mut scenario = external_pi(Pacing::Realtime);
        scenario.duration_s = 30.0;
        let (options, run_dir) = (options(&run_id), dir.path().to_path_buf());
        let run = std::thread::spawn(move || run_bus(&scenario, &options, &run_dir));
        let mut client = spawn(Command::new(program).args(args).args(["--run-id", &run_id]));
        // Its line at Start: from then on it answers every tick.
        let mut stderr = std::io::BufReader::new(client.stderr.take().unwrap());
        let mut line = String::new();
        while !line.contains("ticks of") {
            line.clear();
            let read = std::io::BufRead::read_line(&mut stderr, &mut line).unwrap();
            assert!(read > 0, "the client ended before Start");
        }
        std::thread::sleep(Duration::from_millis(200));
        let sent = crate::fault_support::send(signal, client.id());
        let status = client.wait().unwrap();
        let took = sent.elapsed();
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
        eprintln!("SIG{signal} -> the {client_name} client exited after {took:?}");
        assert_eq!(
            status.code(),
            Some(code),
            "{client_name}, SIG{signal}: {rest}"
        );
        assert!(
            rest.contains(&format!("SIG{signal}: leaving the run")),
            "{rest}"
        );
        assert!(took < Duration::from_secs(2), "SIG{signal}: {took:?}");
        let ended = run.join().unwrap();
        let error = ended.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            error.contains("participant lost"),
            "SIG{signal}: the run ended with {error:?}"
        );
    }
}
