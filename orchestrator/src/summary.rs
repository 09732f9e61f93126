//! `summary.json`: what a run did and how well the loop performed.

use crate::metrics::ResponseMetrics;
use crate::sampling::SamplingReport;
use crate::scenario::Scenario;
use crate::trace::TraceWriter;
use serde::Serialize;
use std::path::Path;

/// How the run ended.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    Completed,
    Failed,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub description: String,
    /// `in_process`, `realtime` or `afap`.
    pub mode: String,
    /// The plant's fidelity and the controller's kind; absent for an SSP system, which has
    /// neither of the scenario's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fidelity: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    pub dt_s: f64,
    /// Dead time of the scenario's valve [s]; `None` (null) without a valve. The latency
    /// picture marks it, since the loop latency matters only next to it.
    pub valve_dead_time_s: Option<f64>,
    pub status: RunStatus,
    /// Why the run failed (`None` when completed).
    pub reason: Option<String>,
    /// Last tick whose row is in the trace.
    pub last_completed_tick: Option<u64>,
    /// Ticks the scenario asked for (`duration_s` · `bus.rate_hz`; for an SSP system its stop
    /// time in steps).
    pub planned_ticks: u64,
    /// `interrupted at tick k of n` when the run ended early (k = the first tick not
    /// completed); the metrics cover ticks 0 to k − 1 only. The plot's title repeats it.
    pub interruption: Option<String>,
    #[serde(flatten)]
    pub metrics: Option<ResponseMetrics>,
    /// Sampled-loop check done before the run; its `warnings` say when the bus step is too
    /// coarse for the controller.
    pub sampling: Option<SamplingReport>,
    /// Bus figures (latency, jitter, CPU), multi-process runs only.
    #[serde(flatten)]
    pub bus: Option<serde_json::Value>,
}

impl Summary {
    /// Summary of a (possibly partial) run: the metrics of every tick pushed into `trace`.
    pub fn new(name: &str, scenario: &Scenario, mode: &str, trace: &TraceWriter) -> Self {
        Self::completed(
            name,
            scenario,
            mode,
            trace.last_tick(),
            trace.metrics(scenario.dt_s()),
        )
    }

    /// Summary of a system run (docs/systems.md): its trace has a column per signal, so the
    /// loop's response metrics are not computed.
    pub fn of_system(name: &str, scenario: &Scenario, mode: &str, last_tick: Option<u64>) -> Self {
        Self::completed(name, scenario, mode, last_tick, None)
    }

    /// Summary of a run of an SSP system (docs/ssp.md) named `name`, in steps of `dt_s`;
    /// `mode` as for a scenario's run.
    pub fn of_ssp_system(
        name: &str,
        mode: &str,
        dt_s: f64,
        planned_ticks: u64,
        last_completed_tick: Option<u64>,
    ) -> Self {
        Self {
            scenario: name.to_string(),
            description: String::new(),
            mode: mode.to_string(),
            fidelity: None,
            controller: None,
            dt_s,
            valve_dead_time_s: None,
            status: RunStatus::Completed,
            reason: None,
            last_completed_tick,
            planned_ticks,
            interruption: None,
            metrics: None,
            sampling: None,
            bus: None,
        }
    }

    fn completed(
        name: &str,
        scenario: &Scenario,
        mode: &str,
        last_completed_tick: Option<u64>,
        metrics: Option<ResponseMetrics>,
    ) -> Self {
        Self {
            scenario: name.to_string(),
            description: scenario.description.clone(),
            mode: mode.to_string(),
            fidelity: Some(scenario.plant.fidelity.to_string()),
            controller: Some(scenario.controller.kind().to_string()),
            dt_s: scenario.dt_s(),
            valve_dead_time_s: valve_dead_time_s(scenario),
            status: RunStatus::Completed,
            reason: None,
            last_completed_tick,
            planned_ticks: scenario.steps(),
            interruption: None,
            metrics,
            sampling: None,
            bus: None,
        }
    }

    pub fn failed(mut self, reason: impl Into<String>) -> Self {
        self.status = RunStatus::Failed;
        self.reason = Some(reason.into());
        let stopped_at = self.last_completed_tick.map_or(0, |tick| tick + 1);
        self.interruption = Some(format!(
            "interrupted at tick {stopped_at} of {}",
            self.planned_ticks
        ));
        self
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(path, text + "\n")
    }
}

/// The resolved valve's dead time, or `None` when the scenario has no valve (no lag, no dead
/// time). A scenario that fails to resolve has no valve to speak of either.
fn valve_dead_time_s(scenario: &Scenario) -> Option<f64> {
    let plant = scenario.plant_config();
    let valve = plant.valve.resolve(plant.time_constant_s()).ok()?;
    (valve.lag.is_some() || valve.dead_time_s > 0.0).then_some(valve.dead_time_s)
}
