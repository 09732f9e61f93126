//! Cross-process costs, each next to its floor measured in the same run:
//!
//! * `floor/iceoryx2/<wait>`: raw two-process iceoryx2 round trip (StateSample out,
//!   CommandSample back), the floor every other figure is compared with;
//! * `floor/udp/<wait>`: the same lock-step tick (plant here, controller in the peer) over UDP on
//!   127.0.0.1, what a socket-based co-simulation pays;
//! * `lockstep/<wait>`: one full tick of `run_multi_process` (plant, controller, orchestrator as
//!   three processes, afap), per wait strategy. Each sample is one run of `iters` ticks; its time
//!   is the run's tick span (first state published -> final state published), so process start
//!   and admission are excluded.
//!
//! `cargo bench -p imp-bench --bench bus`. The floors come from
//! `imp_bench::floor`, the same code `orchestrator bench` runs; the ratios to the
//! floor are printed by `orchestrator bench` (criterion shows each figure on its own).

mod common;

use std::path::PathBuf;
use std::process::Command;
use std::sync::Once;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use imp_bench::floor::{Floor, Transport};
use imp_bench::DEFAULT_BENCH_SCENARIO;
use imp_orchestrator::cosim::{run_multi_process, BusOptions, WaitSettings, WaitStrategy};
use imp_orchestrator::scenario::{Pacing, Scenario};
use imp_orchestrator::trace::TraceWriter;

/// `target/<profile>/`: the floor peer cargo built for this bench and, once built here, the
/// `plant` and `controller` binaries of the participants package.
fn binaries_dir() -> PathBuf {
    static BUILD: Once = Once::new();
    let peer = PathBuf::from(env!("CARGO_BIN_EXE_floor-peer"));
    let dir = peer.parent().expect("target/<profile>").to_path_buf();
    BUILD.call_once(|| {
        if dir.join("plant").is_file() && dir.join("controller").is_file() {
            return;
        }
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo);
        build.args(["build", "-p", "imp-participants", "--bins"]);
        if dir.file_name().is_some_and(|name| name == "release") {
            build.arg("--release");
        }
        let status = build.status().expect("cargo runs");
        assert!(status.success(), "building plant and controller failed");
    });
    dir
}

fn scenario() -> Scenario {
    let mut scenario = Scenario::parse(DEFAULT_BENCH_SCENARIO, "scenarios/pi.toml").unwrap();
    scenario.bus.pacing = Pacing::Afap;
    scenario
}

fn floors(c: &mut Criterion) {
    let peer = PathBuf::from(env!("CARGO_BIN_EXE_floor-peer"));
    let mut group = c.benchmark_group("floor");
    for wait in WaitStrategy::ALL {
        let mut floor = Floor::start(&peer, Transport::Iceoryx2, wait, None).unwrap();
        group.bench_function(format!("iceoryx2/{wait}"), |b| {
            b.iter(|| floor.round().unwrap())
        });
        floor.finish().unwrap();
    }
    let lockstep = scenario();
    for wait in [WaitStrategy::SpinYield, WaitStrategy::Event] {
        let mut floor = Floor::start(&peer, Transport::Udp, wait, Some(&lockstep)).unwrap();
        let name = match wait {
            WaitStrategy::Event => "udp/blocking".to_string(),
            other => format!("udp/{other}"),
        };
        group.bench_function(name, |b| b.iter(|| floor.round().unwrap()));
        floor.finish().unwrap();
    }
    group.finish();
}

fn lockstep(c: &mut Criterion) {
    let bin_dir = binaries_dir();
    let base = scenario();
    let mut group = c.benchmark_group("lockstep");
    // Every sample spawns three processes: few samples, a short measurement.
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for wait in WaitStrategy::ALL {
        let options = BusOptions {
            wait: WaitSettings {
                strategy: Some(wait),
                ..WaitSettings::default()
            },
            bin_dir: Some(bin_dir.clone()),
            ..BusOptions::default()
        };
        group.bench_function(wait.to_string(), |b| {
            b.iter_custom(|iters| {
                let mut scenario = base.clone();
                // At least 1000 ticks per run, so the tick span dominates its own resolution.
                let ticks = iters.max(1000);
                scenario.duration_s = ticks as f64 * scenario.dt_s();
                let mut trace = TraceWriter::in_memory();
                let report = run_multi_process(&scenario, &options, &mut trace).unwrap();
                assert_eq!(report.ticks, ticks);
                Duration::from_secs_f64(iters as f64 / report.ticks_per_s)
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = common::config();
    targets = floors, lockstep
}
criterion_main!(benches);
