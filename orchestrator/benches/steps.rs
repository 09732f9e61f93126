//! In-process step costs: the plant per fidelity and valve, every controller, and one full
//! in-process tick. Same cases as `orchestrator bench` (orchestrator/src/bench/steps.rs).
//!
//! `cargo bench -p imp-orchestrator --bench steps`

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use imp_orchestrator::bench::steps;

fn plant_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("plant_step");
    for (name, fidelity, valve) in steps::PLANT_CASES {
        let mut plant = steps::plant(fidelity, valve);
        group.bench_function(name, |b| b.iter(|| steps::plant_step(&mut plant)));
    }
    group.finish();
}

fn controller_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("controller_step");
    for (name, config) in steps::CONTROLLER_CASES {
        let mut controller = steps::controller(config);
        let mut tick = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                tick += 1;
                steps::controller_step(controller.as_mut(), tick)
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    // Two shared cores: short, modest runs (the whole file takes well under a minute). No
    // plots: the plotters backend needs system fonts this machine may not have.
    config = Criterion::default()
        .without_plots()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = plant_steps, controller_steps
}
criterion_main!(benches);
