//! What a run writes into its recording's `run` metadata, and the scenario read back from it.

use std::collections::BTreeMap;

use imp_bus::{WaitSettings, WaitStrategy};
use imp_recording::{MachineInfo, Recording, RunMetadata, RunMode};

use crate::scenario::{Scenario, ScenarioSource};
use crate::sweep::{apply_overrides, Override, OverrideError};

/// A scenario as the user gave it: the file's text plus command-line settings on top, which is
/// what a recording keeps so the run can be repeated from it alone.
#[derive(Debug, Clone)]
pub struct RecordedScenario {
    pub source: ScenarioSource,
    /// `KEY=VALUE` settings applied in order (`bus.pacing=afap`, `duration_s=0.5`).
    pub overrides: Vec<Override>,
}

impl RecordedScenario {
    /// The scenario, parsed and validated with the overrides applied.
    pub fn scenario(&self) -> Result<Scenario, OverrideError> {
        match self.overrides.is_empty() {
            true => Ok(self.source.parse()?),
            false => apply_overrides(&self.source.text, &self.source.origin, &self.overrides),
        }
    }

    /// The scenario a recording was made with; `origin` names the recording in errors.
    pub fn of_recording(recording: &Recording, origin: &str) -> Result<Self, OverrideError> {
        let metadata = &recording.metadata;
        Ok(RecordedScenario {
            source: ScenarioSource {
                name: metadata.scenario_name.clone(),
                text: metadata.scenario_toml.clone(),
                origin: format!("{origin} (recorded scenario)"),
            },
            overrides: metadata
                .scenario_overrides
                .iter()
                .map(|text| text.parse())
                .collect::<Result<_, _>>()?,
        })
    }
}

/// Bus settings of a multi-process run that are not in the scenario.
#[derive(Debug, Clone, Copy)]
pub struct BusSettings {
    pub wait: WaitSettings,
    pub external_controller: bool,
}

/// The `run` metadata of a run of `recorded` (already parsed into `scenario`); `bus` is `None`
/// for an in-process run.
pub fn run_metadata(
    recorded: &RecordedScenario,
    scenario: &Scenario,
    bus: Option<BusSettings>,
) -> RunMetadata {
    let mut options = BTreeMap::from([
        ("pacing".to_string(), scenario.bus.pacing.to_string()),
        ("rate_hz".to_string(), format!("{:?}", scenario.bus.rate_hz)),
        ("dt_s".to_string(), format!("{:?}", scenario.dt_s())),
        ("steps".to_string(), scenario.steps().to_string()),
        (
            "transport_delay_s".to_string(),
            format!("{:?}", scenario.bus.transport_delay_s),
        ),
        (
            "transport_delay_ticks".to_string(),
            scenario.transport_delay_ticks().to_string(),
        ),
    ]);
    if let Some(bus) = bus {
        let strategy = bus
            .wait
            .strategy
            .unwrap_or_else(|| WaitStrategy::default_for(scenario.bus.pacing));
        options.extend([
            ("wait_strategy".to_string(), strategy.to_string()),
            (
                "spin_margin_us".to_string(),
                bus.wait.spin_margin.to_string(),
            ),
            (
                "external_controller".to_string(),
                bus.external_controller.to_string(),
            ),
        ]);
    }
    RunMetadata {
        scenario_name: recorded.source.name.clone(),
        scenario_toml: recorded.source.text.clone(),
        scenario_overrides: recorded.overrides.iter().map(Override::to_string).collect(),
        schema_version: imp_schemas::SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION").to_string(),
        mode: match bus {
            Some(_) => RunMode::MultiProcess,
            None => RunMode::InProcess,
        },
        bus: options,
        machine: MachineInfo::this_machine(),
    }
}

/// What a system run writes into its recording's `system` metadata record: where the system
/// came from (`source`: the scenario or SSP file; `scenario_toml`: a scenario's text), how it
/// ran, and the clock of `log_time` (the port lists are added by the recorder).
pub fn system_metadata(
    source: &str,
    scenario_toml: Option<&str>,
    plan: &imp_system::Plan,
    dt_s: f64,
    mode: &str,
) -> BTreeMap<String, String> {
    let mut metadata = BTreeMap::from([
        ("source".to_string(), source.to_string()),
        ("mode".to_string(), mode.to_string()),
        ("master".to_string(), plan.master.to_string()),
        ("dt_s".to_string(), format!("{dt_s:?}")),
        (
            "time_base".to_string(),
            "simulated time t_k = k*dt in ns, in every mode".to_string(),
        ),
        (
            "imp_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
    ]);
    if let Some(text) = scenario_toml {
        metadata.insert("scenario_toml".into(), text.to_string());
    }
    metadata
}
