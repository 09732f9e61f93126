//! In-process step costs: the cases the criterion benches (`orchestrator/benches/steps.rs`) and
//! `orchestrator bench` both measure, built exactly as the runners build them.

use std::hint::black_box;
use std::time::Instant;

use imp_controller::{Controller, Measurement};
use imp_plant::Plant;

use imp_orchestrator::inprocess::{build_loop, run_in_process};
use imp_orchestrator::scenario::Scenario;
use imp_orchestrator::trace::TraceWriter;

/// Plant cases: (name, fidelity, valve preset).
pub const PLANT_CASES: [(&str, &str, &str); 6] = [
    ("linear/none", "linear", "none"),
    ("linear/slow", "linear", "slow"),
    ("linear/fast", "linear", "fast"),
    ("nonlinear/none", "nonlinear", "none"),
    ("nonlinear/slow", "nonlinear", "slow"),
    ("nonlinear/fast", "nonlinear", "fast"),
];

/// Controller cases: (name, `[controller]` table). Gains are the shipped scenarios' ones.
pub const CONTROLLER_CASES: [(&str, &str); 6] = [
    ("open_loop", "kind = \"open_loop\"\ncommand = 0.8"),
    ("p", "kind = \"p\"\nkp = 0.5"),
    ("pd", "kind = \"pd\"\nkp = 100.76\nkd = 11.0"),
    ("pid", "kind = \"pid\"\nkp = 0.12\nki = 0.8\nkd = 0.01"),
    ("hinf", "kind = \"hinf\""),
    ("tdof", "kind = \"tdof\""),
];

/// The bus rate of every step-cost case (the shipped scenarios' default).
pub const STEP_RATE_HZ: f64 = 1000.0;

/// A 1 kHz scenario with this plant and controller (reference and disturbance: defaults).
pub fn scenario(fidelity: &str, valve: &str, controller_table: &str) -> Scenario {
    let text = format!(
        "[plant]\nfidelity = \"{fidelity}\"\n[valve]\npreset = \"{valve}\"\n[controller]\n{controller_table}\n[bus]\nrate_hz = {STEP_RATE_HZ}\npacing = \"afap\"\n"
    );
    Scenario::parse(&text, "bench case").expect("bench cases are valid scenarios")
}

/// The plant of a [`PLANT_CASES`] entry.
pub fn plant(fidelity: &str, valve: &str) -> Plant {
    build_loop(&scenario(fidelity, valve, CONTROLLER_CASES[0].1))
        .expect("bench plant builds")
        .0
}

/// The controller of a [`CONTROLLER_CASES`] entry (against the linear plant with slow valve).
pub fn controller(table: &str) -> Box<dyn Controller> {
    build_loop(&scenario("linear", "slow", table))
        .expect("bench controller builds")
        .1
}

/// One plant step holding a constant command (the cost does not depend on the state).
pub fn plant_step(plant: &mut Plant) {
    plant.step(black_box(0.8));
    black_box(plant.output());
}

/// One controller step on a measurement that changes every call.
pub fn controller_step(controller: &mut dyn Controller, tick: u64) -> f64 {
    let measurement = Measurement {
        tick,
        reference: 1.0,
        velocity: black_box((tick % 1000) as f64 * 1e-3),
    };
    black_box(controller.step(&measurement))
}

/// Mean cost of `n` calls of `step` [ns].
pub fn time_ns(n: u64, mut step: impl FnMut(u64)) -> f64 {
    let start = Instant::now();
    for i in 0..n {
        step(i);
    }
    start.elapsed().as_nanos() as f64 / n as f64
}

/// Mean cost of one tick of [`run_in_process`] for `scenario` (trace kept in memory, as the
/// multi-process runner keeps it in the bench) [ns].
pub fn in_process_tick_ns(scenario: &Scenario) -> f64 {
    let mut trace = TraceWriter::in_memory();
    let start = Instant::now();
    run_in_process(scenario, &mut trace).expect("bench scenario runs in-process");
    start.elapsed().as_nanos() as f64 / scenario.steps() as f64
}
