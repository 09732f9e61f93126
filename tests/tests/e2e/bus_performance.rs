//! Latency, jitter, deadline misses and CPU of the bus per pacing mode and wait strategy.
//! Timing depends on the machine and its load, so these only print (and check completion):
//!
//! `cargo test -p imp-tests --release --test bus_performance -- --ignored --nocapture --test-threads 1`

use crate::support::{bus_options, exclusive, run_bus, scenario, workspace_root};
use imp_bus::SpinMargin;
use imp_orchestrator::cosim::{BusOptions, WaitSettings, WaitStrategy};
use imp_orchestrator::scenario::Pacing;

fn measure(pacing: Pacing, rate_hz: f64, duration_s: f64, strategy: Option<WaitStrategy>) {
    measure_with_margin(
        pacing,
        rate_hz,
        duration_s,
        strategy,
        WaitSettings::default().spin_margin,
    );
}

fn measure_with_margin(
    pacing: Pacing,
    rate_hz: f64,
    duration_s: f64,
    strategy: Option<WaitStrategy>,
    spin_margin: SpinMargin,
) {
    let _one_at_a_time = exclusive();
    let mut scenario = scenario(
        &workspace_root().join("scenarios/pi.toml"),
        pacing,
        Some(duration_s),
    );
    scenario.bus.rate_hz = rate_hz;
    let options = BusOptions {
        wait: WaitSettings {
            strategy,
            spin_margin,
        },
        ..bus_options()
    };
    let dir = tempfile::tempdir().unwrap();
    let report = run_bus(&scenario, &options, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(report.ticks, scenario.steps());
    let us = |ns: u64| ns as f64 / 1e3;
    let jitter = report.jitter_ns.map_or("-".to_string(), |j| {
        format!(
            "p50 {:.1} / p99.9 {:.1} / max {:.1} µs",
            us(j.p50),
            us(j.p999),
            us(j.max)
        )
    });
    eprintln!(
        "{pacing} {rate_hz} Hz {} (margin {spin_margin} µs): {} ticks, {:.0} ticks/s | latency p50 {:.1} / p99 {:.1} / p99.9 {:.1} / max {:.1} µs | jitter {jitter} | misses {} | cpu plant {:?} controller {:?} orchestrator {:.2} s",
        report.wait_strategy,
        report.ticks,
        report.ticks_per_s,
        us(report.latency_ns.p50),
        us(report.latency_ns.p99),
        us(report.latency_ns.p999),
        us(report.latency_ns.max),
        report.deadline_misses,
        report.cpu_s.plant,
        report.cpu_s.controller,
        report.cpu_s.orchestrator,
    );
    eprintln!("  {}", report.table_line());
}

#[test]
#[ignore = "timing report; run explicitly (see module docs)"]
fn realtime_1_khz() {
    for strategy in [
        None,
        Some(WaitStrategy::SpinYield),
        Some(WaitStrategy::Event),
    ] {
        measure(Pacing::Realtime, 1000.0, 2.0, strategy);
    }
}

#[test]
#[ignore = "timing report; run explicitly (see module docs)"]
fn realtime_10_khz() {
    for strategy in [None, Some(WaitStrategy::SpinYield)] {
        measure(Pacing::Realtime, 10_000.0, 2.0, strategy);
    }
}

#[test]
#[ignore = "timing report; run explicitly (see module docs)"]
fn afap() {
    for strategy in [None, Some(WaitStrategy::Spin), Some(WaitStrategy::Event)] {
        measure(Pacing::Afap, 1000.0, 20.0, strategy);
    }
}

#[test]
#[ignore = "timing report; run explicitly (see module docs)"]
fn realtime_sleep_spin_margins() {
    for rate_hz in [1000.0, 10_000.0] {
        for margin in [10, 30, 100, 300]
            .map(|us| SpinMargin::Fixed { us })
            .into_iter()
            .chain([SpinMargin::Auto])
        {
            measure_with_margin(
                Pacing::Realtime,
                rate_hz,
                2.0,
                Some(WaitStrategy::SleepSpin),
                margin,
            );
        }
    }
}
