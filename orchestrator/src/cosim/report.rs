//! What a multi-process run reports beyond the trace: latency, jitter, deadline misses, CPU,
//! and the loop dead time the bus adds (for `summary.json` and the end-of-run table line).

use hdrhistogram::Histogram;
use imp_loop_wire::BadCommandCounts;
use serde::Serialize;

/// Distribution of a duration [ns].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub max: u64,
    pub mean: f64,
}

impl Percentiles {
    pub fn of(histogram: &Histogram<u64>) -> Percentiles {
        Percentiles {
            p50: histogram.value_at_quantile(0.5),
            p90: histogram.value_at_quantile(0.9),
            p99: histogram.value_at_quantile(0.99),
            p999: histogram.value_at_quantile(0.999),
            max: histogram.max(),
            mean: histogram.mean(),
        }
    }
}

/// CPU time per participant [s]; `None` when the process could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CpuSeconds {
    pub plant: Option<f64>,
    pub controller: Option<f64>,
    pub orchestrator: f64,
}

/// Effective loop dead time t_eff = valve t_d + one bus step + measured latency, and the
/// bandwidth bound it implies, omega_b < 1 / t_eff (eq 5.28), at the median and the p99.9 latency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DeadTime {
    pub valve_dead_time_s: f64,
    pub bus_step_s: f64,
    pub t_eff_p50_s: f64,
    pub t_eff_p999_s: f64,
    pub bandwidth_bound_p50_rad_s: f64,
    pub bandwidth_bound_p999_rad_s: f64,
}

impl DeadTime {
    pub fn new(valve_dead_time_s: f64, bus_step_s: f64, latency_ns: &Percentiles) -> DeadTime {
        let t_eff = |latency_ns: u64| valve_dead_time_s + bus_step_s + latency_ns as f64 * 1e-9;
        let (p50, p999) = (t_eff(latency_ns.p50), t_eff(latency_ns.p999));
        DeadTime {
            valve_dead_time_s,
            bus_step_s,
            t_eff_p50_s: p50,
            t_eff_p999_s: p999,
            bandwidth_bound_p50_rad_s: 1.0 / p50,
            bandwidth_bound_p999_rad_s: 1.0 / p999,
        }
    }
}

/// The bus figures of one run, or of the ticks a failed run completed (`summary.json` flattens
/// this in).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BusReport {
    /// `realtime` or `afap`.
    pub mode: String,
    pub run_id: String,
    /// Wait strategy of the spawned participants (`external` for an attached controller).
    pub wait_strategy: String,
    /// The external controller's name as it joined (`None` when the run spawned its own).
    pub external_controller: Option<String>,
    /// How the link to a participant on another host is protected (`None` on one host):
    /// `mutual TLS`, or what `--insecure-link` gives up.
    pub link_security: Option<String>,
    pub ticks: u64,
    pub ticks_per_s: f64,
    /// Loop latency per tick: state k published -> command k received by the plant.
    pub latency_ns: Percentiles,
    /// Tick start - scheduled start (realtime only; afap has no schedule).
    pub jitter_ns: Option<Percentiles>,
    /// Ticks whose command reached the plant after the next tick's scheduled start (realtime).
    pub deadline_misses: u64,
    /// Command samples the plant did not apply as sent (policy: imp_bus::command_gate).
    pub bad_commands: BadCommandCounts,
    pub cpu_s: CpuSeconds,
    pub dead_time: DeadTime,
}

impl BusReport {
    /// The end-of-run table line.
    pub fn table_line(&self) -> String {
        let d = &self.dead_time;
        let ms = |s: f64| s * 1e3;
        format!(
            "t_eff = t_d {:.3} ms + dt {:.3} ms + latency (p50 {:.1} µs / p99.9 {:.1} µs) = {:.3} / {:.3} ms  =>  ω_b < 1/t_eff = {:.0} / {:.0} rad/s (eq 5.28)",
            ms(d.valve_dead_time_s),
            ms(d.bus_step_s),
            self.latency_ns.p50 as f64 / 1e3,
            self.latency_ns.p999 as f64 / 1e3,
            ms(d.t_eff_p50_s),
            ms(d.t_eff_p999_s),
            d.bandwidth_bound_p50_rad_s,
            d.bandwidth_bound_p999_rad_s,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_time_adds_valve_step_and_latency() {
        let latency = Percentiles {
            p50: 2_000,
            p90: 3_000,
            p99: 4_000,
            p999: 500_000,
            max: 600_000,
            mean: 2_500.0,
        };
        let d = DeadTime::new(0.000625, 0.001, &latency);
        assert!((d.t_eff_p50_s - 0.001627).abs() < 1e-12);
        assert!((d.t_eff_p999_s - 0.002125).abs() < 1e-12);
        assert!((d.bandwidth_bound_p50_rad_s * d.t_eff_p50_s - 1.0).abs() < 1e-12);
    }
}
