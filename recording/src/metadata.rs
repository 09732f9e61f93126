//! The `run` metadata record: everything needed to re-run a recording, and where it came from.

use std::collections::BTreeMap;

use crate::RecordingError;

/// Name of the metadata record written before the first message.
pub const RUN_METADATA: &str = "run";
/// Name of the metadata record written when the run ends: the run's `summary.json` text.
pub const SUMMARY_METADATA: &str = "summary";

/// The `summary` record of a run whose summary.json is `summary_json`.
pub(crate) fn summary_record(summary_json: &str) -> mcap::records::Metadata {
    mcap::records::Metadata {
        name: SUMMARY_METADATA.into(),
        metadata: BTreeMap::from([("summary_json".to_string(), summary_json.to_string())]),
    }
}

/// Which runner produced the recording, and so which clock `log_time` is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunMode {
    /// Separate processes on the bus: `log_time` is the sample's CLOCK_MONOTONIC publish time.
    MultiProcess,
    /// One process, no bus: `log_time` is simulated time t_k = k·dt, as ns.
    InProcess,
}

impl RunMode {
    pub fn as_str(self) -> &'static str {
        match self {
            RunMode::MultiProcess => "multi_process",
            RunMode::InProcess => "in_process",
        }
    }

    /// The clock of `log_time` and `publish_time` in this mode.
    pub fn time_base(self) -> &'static str {
        match self {
            RunMode::MultiProcess => "CLOCK_MONOTONIC ns (the sample's own publish time)",
            RunMode::InProcess => "simulated time t_k = k*dt in ns (no bus, no wall clock)",
        }
    }

    fn parse(text: &str) -> Option<RunMode> {
        [RunMode::MultiProcess, RunMode::InProcess]
            .into_iter()
            .find(|mode| mode.as_str() == text)
    }
}

/// The machine a recording (or a benchmark) was made on.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct MachineInfo {
    pub cpu_model: String,
    pub cores: usize,
    pub kernel: String,
}

impl MachineInfo {
    /// This machine, from /proc (fields it cannot read say `unknown`).
    pub fn this_machine() -> MachineInfo {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|text| {
                text.lines()
                    .find(|line| line.starts_with("model name"))
                    .and_then(|line| line.split_once(':'))
                    .map(|(_, model)| model.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|text| text.trim().to_string())
            .unwrap_or_else(|_| "unknown".into());
        MachineInfo {
            cpu_model,
            cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
            kernel,
        }
    }
}

/// Contents of the `run` metadata record.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMetadata {
    /// Name of the scenario (file stem).
    pub scenario_name: String,
    /// The scenario file's text, exactly as read.
    pub scenario_toml: String,
    /// `KEY=VALUE` settings applied on top of `scenario_toml` (command-line overrides), in order.
    pub scenario_overrides: Vec<String>,
    /// [`imp_schemas::SCHEMA_VERSION`] of the program that recorded.
    pub schema_version: u32,
    /// Version of the program that recorded.
    pub program_version: String,
    pub mode: RunMode,
    /// Bus options that are not part of the scenario (pacing, rate, wait strategy, transport
    /// delay, ...), as `name -> value` with units in the names.
    pub bus: BTreeMap<String, String>,
    pub machine: MachineInfo,
}

const BUS_PREFIX: &str = "bus.";

impl RunMetadata {
    pub fn to_record(&self) -> BTreeMap<String, String> {
        let mut map = BTreeMap::from([
            ("scenario_name".into(), self.scenario_name.clone()),
            ("scenario_toml".into(), self.scenario_toml.clone()),
            (
                "scenario_overrides".into(),
                self.scenario_overrides.join("\n"),
            ),
            ("schema_version".into(), self.schema_version.to_string()),
            ("program_version".into(), self.program_version.clone()),
            ("mode".into(), self.mode.as_str().into()),
            ("time_base".into(), self.mode.time_base().into()),
            ("machine.cpu_model".into(), self.machine.cpu_model.clone()),
            ("machine.cores".into(), self.machine.cores.to_string()),
            ("machine.kernel".into(), self.machine.kernel.clone()),
        ]);
        for (key, value) in &self.bus {
            map.insert(format!("{BUS_PREFIX}{key}"), value.clone());
        }
        map
    }

    pub fn from_record(map: &BTreeMap<String, String>) -> Result<RunMetadata, RecordingError> {
        let field = |key: &str| {
            map.get(key).cloned().ok_or_else(|| {
                RecordingError::Invalid(format!("the `run` metadata has no `{key}`"))
            })
        };
        let number = |key: &str| {
            field(key)?.parse::<u64>().map_err(|_| {
                RecordingError::Invalid(format!("the `run` metadata's `{key}` is not a number"))
            })
        };
        let mode_text = field("mode")?;
        let mode = RunMode::parse(&mode_text).ok_or_else(|| {
            RecordingError::Invalid(format!(
                "the `run` metadata's mode `{mode_text}` is unknown"
            ))
        })?;
        let overrides = field("scenario_overrides")?;
        Ok(RunMetadata {
            scenario_name: field("scenario_name")?,
            scenario_toml: field("scenario_toml")?,
            scenario_overrides: overrides
                .lines()
                .filter(|line| !line.is_empty())
                .map(str::to_string)
                .collect(),
            schema_version: u32::try_from(number("schema_version")?).map_err(|_| {
                RecordingError::Invalid("the `run` metadata's schema_version is too large".into())
            })?,
            program_version: field("program_version")?,
            mode,
            bus: map
                .iter()
                .filter_map(|(key, value)| {
                    key.strip_prefix(BUS_PREFIX)
                        .map(|name| (name.to_string(), value.clone()))
                })
                .collect(),
            machine: MachineInfo {
                cpu_model: field("machine.cpu_model")?,
                cores: number("machine.cores")? as usize,
                kernel: field("machine.kernel")?,
            },
        })
    }
}
