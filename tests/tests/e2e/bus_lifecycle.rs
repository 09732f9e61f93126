//! Admission, cleanup and failure behaviour of the bus with real processes and real iceoryx2.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::{
    binaries_dir, bus_options, exclusive, iceoryx_files, our_children, run_bus, run_reference,
    scenario, unique_run_id, workspace_root,
};
use iceoryx2::prelude::*;
use imp_bus::clock::monotonic_ns;
use imp_bus::services::Access;
use imp_bus::RunId;
use imp_controller::ControllerConfig;
use imp_loop_wire::services::{HandshakeServices, LoopServices};
use imp_loop_wire::{Hello, Role, StateSample};
use imp_orchestrator::cosim::BusOptions;
use imp_orchestrator::scenario::Pacing;
use imp_schemas::Verdict;

/// Same layout size as `StateSample` but another type: what a stale participant would bring.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imp::StateSample")]
#[repr(C)]
struct StaleStateSample {
    bytes: [u8; 128],
}

fn external_run_waiting(run_id: &str) -> std::thread::JoinHandle<()> {
    let mut scenario = scenario(
        &workspace_root().join("scenarios/pi.toml"),
        Pacing::Afap,
        None,
    );
    scenario.controller = ControllerConfig::External(Default::default()).into();
    let options = BusOptions {
        run_id: Some(run_id.to_string()),
        attach_timeout: Duration::from_secs(3),
        ..bus_options()
    };
    std::thread::spawn(move || {
        let dir = tempfile::tempdir().unwrap();
        let _ = run_bus(&scenario, &options, dir.path());
    })
}

/// Sends `hello` to the run until its verdict arrives.
fn ask(node: &Node<ipc::Service>, run: &RunId, hello: Hello) -> Verdict {
    let give_up = Instant::now() + Duration::from_secs(10);
    let services = loop {
        match HandshakeServices::new(node, run, Access::Open) {
            Ok(services) => break services,
            Err(_) if Instant::now() < give_up => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => panic!("run never appeared: {e}"),
        }
    };
    let verdicts = services.verdict.subscriber_builder().create().unwrap();
    let hellos = services.hello.publisher_builder().create().unwrap();
    loop {
        hellos.send_copy(hello).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        while let Some(verdict) = verdicts.receive().unwrap() {
            if verdict.nonce == hello.nonce {
                return *verdict;
            }
        }
        assert!(Instant::now() < give_up, "no verdict");
    }
}

#[test]
fn a_participant_of_another_schema_is_refused_naming_both_layouts() {
    let _one_at_a_time = exclusive();
    let run_id = unique_run_id("schema");
    let run = external_run_waiting(&run_id);
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let run_name = RunId::new(&run_id).unwrap();

    let mut stale = Hello::new(Role::Controller, std::process::id(), 42, "stale");
    stale.schema_version = 7;
    stale.state_size = 128;
    let verdict = ask(&node, &run_name, stale);
    assert!(!verdict.is_accepted());
    let message = verdict.message();
    assert!(
        message.contains("schema v7 (state/command/control 128/32/96 B)")
            && message.contains("schema v2 (state/command/control 120/32/96 B)"),
        "{message}"
    );

    // Skipping the handshake does not help: iceoryx2 itself refuses the foreign payload type.
    let name = run_name.service_name("state").unwrap();
    let opened = node
        .service_builder(&name)
        .publish_subscribe::<StaleStateSample>()
        .open();
    assert!(
        opened.is_err(),
        "a different payload layout must not open the state service"
    );
    let genuine = node
        .service_builder(&name)
        .publish_subscribe::<StateSample>()
        .open();
    assert!(genuine.is_ok(), "{:?}", genuine.err());
    drop(genuine);
    run.join().unwrap();
}

#[test]
fn a_run_leaves_no_process_and_no_shared_memory_behind() {
    let _one_at_a_time = exclusive();
    binaries_dir();
    let before = iceoryx_files();
    let dir = tempfile::tempdir().unwrap();
    let scenario = scenario(
        &workspace_root().join("scenarios/pi.toml"),
        Pacing::Afap,
        None,
    );
    run_bus(&scenario, &bus_options(), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let after = iceoryx_files();
    let left: Vec<_> = after.difference(&before).collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    assert!(
        our_children().is_empty(),
        "children left: {:?}",
        our_children()
    );
}

#[test]
fn transport_delay_is_deterministic_across_processes() {
    let _one_at_a_time = exclusive();
    let mut scenario = scenario(
        &workspace_root().join("scenarios/pi.toml"),
        Pacing::Afap,
        None,
    );
    scenario.bus.transport_delay_ticks = 3;
    let dir = tempfile::tempdir().unwrap();
    let (bus_dir, reference_dir) = (dir.path().join("bus"), dir.path().join("ref"));
    std::fs::create_dir_all(&bus_dir).unwrap();
    std::fs::create_dir_all(&reference_dir).unwrap();
    run_bus(&scenario, &bus_options(), &bus_dir).unwrap_or_else(|e| panic!("{e}"));
    run_reference(&scenario, &reference_dir);
    let (bus, reference) = (
        std::fs::read(bus_dir.join("trace.csv")).unwrap(),
        std::fs::read(reference_dir.join("trace.csv")).unwrap(),
    );
    assert!(
        bus == reference,
        "traces differ with a transport delay of 3 ticks"
    );
}

#[test]
fn a_participant_exits_on_its_own_when_the_orchestrator_goes_silent() {
    let _one_at_a_time = exclusive();
    let run = RunId::new(&unique_run_id("silent")).unwrap();
    // A minimal stand-in orchestrator that admits the plant and then never speaks again.
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let handshake = HandshakeServices::new(&node, &run, Access::Create).unwrap();
    let _services = LoopServices::new(&node, &run, Access::Create).unwrap();
    let hellos = handshake.hello.subscriber_builder().create().unwrap();
    let verdicts = handshake.verdict.publisher_builder().create().unwrap();
    let tables = r#"{"plant": {}, "valve": {}, "reference": {"kind": "none"}, "disturbance": {"kind": "none"}}"#;
    let mut plant = Command::new(binaries_dir().join("plant"))
        .args(["--run-id", run.as_str(), "--config", tables])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let admitted_at = loop {
        if let Some(hello) = hellos.receive().unwrap() {
            verdicts
                .send_copy(Verdict::new(hello.nonce, true, "welcome"))
                .unwrap();
            break monotonic_ns();
        }
        assert!(
            plant.try_wait().unwrap().is_none(),
            "plant exited before its hello"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    let status = loop {
        if let Some(status) = plant.try_wait().unwrap() {
            break status;
        }
        assert!(
            monotonic_ns() - admitted_at < 5_000_000_000,
            "plant still running 5 s after the orchestrator went silent"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let silent_for_s = (monotonic_ns() - admitted_at) as f64 * 1e-9;
    let mut stderr = String::new();
    std::io::Read::read_to_string(plant.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!status.success());
    assert!(
        stderr.contains("no message from the orchestrator"),
        "{stderr}"
    );
    assert!(
        (1.9..4.0).contains(&silent_for_s),
        "exited after {silent_for_s} s"
    );
}
