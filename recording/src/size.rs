//! How large a recording grows, measured with the [`Recorder`] itself, so that a run can be
//! refused before it fills the disk (the orchestrator's output estimate).

use imp_loop_wire::{CommandSample, StateSample};

use crate::writer::{Recorder, BATCH_STATES};
use crate::{RecordingError, RunMetadata};

/// Upper bound of the size of a run.mcap, as a fixed part and a part per tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordingSize {
    /// Header, schemas, channels, the run metadata, the summary section and the footer [bytes].
    pub fixed_bytes: u64,
    /// One tick: its state and command samples, their message records [bytes].
    pub bytes_per_tick: u64,
}

impl RecordingSize {
    /// Records whole batches of the largest samples there are (every varint at its longest)
    /// with `metadata`, twice, and takes the difference: what every further tick costs.
    pub fn measure(metadata: &RunMetadata) -> Result<RecordingSize, RecordingError> {
        let dir = tempfile::tempdir().map_err(|source| RecordingError::Io {
            path: std::env::temp_dir().display().to_string(),
            source,
        })?;
        let short_ticks = 4 * BATCH_STATES;
        let short = recorded_bytes(&dir.path().join("short.mcap"), metadata, short_ticks)?;
        let long = recorded_bytes(&dir.path().join("long.mcap"), metadata, 2 * short_ticks)?;
        let bytes_per_tick = (long - short).div_ceil(short_ticks);
        Ok(RecordingSize {
            fixed_bytes: short.saturating_sub(bytes_per_tick * short_ticks),
            bytes_per_tick,
        })
    }

    /// A run of `ticks` ticks.
    pub fn bytes(&self, ticks: u64) -> u64 {
        self.bytes_per_tick
            .saturating_mul(ticks)
            .saturating_add(self.fixed_bytes)
    }
}

/// The size of a finished recording of `ticks` ticks of the largest samples.
fn recorded_bytes(
    path: &std::path::Path,
    metadata: &RunMetadata,
    ticks: u64,
) -> Result<u64, RecordingError> {
    let mut recorder = Recorder::create(path, metadata)?;
    for k in 0..ticks {
        let tick = u64::MAX - k;
        let state = StateSample {
            flags: u32::MAX,
            tick,
            published_ns: u64::MAX,
            prev_command_received_ns: u64::MAX,
            prev_loop_latency_ns: u64::MAX,
            ..StateSample::default()
        };
        recorder.state(&state, u64::MAX)?;
        let command = CommandSample {
            reserved: u32::MAX,
            ..CommandSample::new(tick, -1.0, u64::MAX)
        };
        recorder.command(&command, u64::MAX)?;
    }
    recorder.finish(None)?;
    std::fs::metadata(path)
        .map(|m| m.len())
        .map_err(|source| RecordingError::Io {
            path: path.display().to_string(),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MachineInfo, RunMode};

    #[test]
    fn the_measured_size_bounds_a_real_recording_closely() {
        let metadata = RunMetadata {
            scenario_name: "pi".into(),
            scenario_toml: "duration_s = 1.0\n[controller]\nkind = \"pi\"\n".into(),
            scenario_overrides: vec![],
            schema_version: imp_schemas::SCHEMA_VERSION,
            program_version: "0.1.0".into(),
            mode: RunMode::MultiProcess,
            bus: Default::default(),
            machine: MachineInfo::this_machine(),
        };
        let size = RecordingSize::measure(&metadata).unwrap();
        // A realtime-like run: timestamps near 10^13 ns of uptime, latencies of µs.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let ticks = 1234u64;
        let mut recorder = Recorder::create(&path, &metadata).unwrap();
        for tick in 0..ticks {
            let published_ns = 12_345_678_901_234 + tick * 1_000_000;
            let state = StateSample {
                tick,
                t_s: tick as f64 * 1e-3,
                velocity: 0.8,
                published_ns,
                prev_command_received_ns: published_ns - 990_000,
                prev_loop_latency_ns: 9_500,
                ..StateSample::default()
            };
            recorder.state(&state, published_ns).unwrap();
            let command = CommandSample::new(tick, 0.25, published_ns + 9_000);
            recorder.command(&command, published_ns + 9_000).unwrap();
        }
        recorder.finish(None).unwrap();
        let real = std::fs::metadata(&path).unwrap().len();
        let estimate = size.bytes(ticks);
        assert!(estimate >= real, "estimate {estimate} B < real {real} B");
        assert!(
            (estimate as f64) < 1.25 * real as f64,
            "estimate {estimate} B, real {real} B"
        );
    }
}
