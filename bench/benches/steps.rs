//! In-process step costs: the plant per fidelity and valve, every controller, and one full
//! in-process tick. Same cases as `orchestrator bench` (orchestrator/src/bench/steps.rs).
//!
//! `cargo bench -p imp-bench --bench steps`

mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use imp_bench::steps;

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
    config = common::config();
    targets = plant_steps, controller_steps
}
criterion_main!(benches);
