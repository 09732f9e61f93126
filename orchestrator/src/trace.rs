//! `trace.csv`: one row per bus tick.
//!
//! Both runners (in-process and multi-process) feed the same writer with the exact `f64` values
//! they computed or received, and `f64` is printed with Rust's shortest round-trip formatting, so
//! equal values give equal bytes. That is what makes the byte-for-byte determinism test possible.

use crate::progress::Progress;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use imp_plant::PlantOutput;

/// Column names, in order. Units depend on the plant fidelity (see README).
pub const TRACE_HEADER: &str =
    "tick,t_s,reference,velocity,pressure,valve_area,command,disturbance,\
position,shaft_torque_nm,hydraulic_power_w,pump_efficiency";

/// One bus tick: the plant's outputs at t_k and the command computed from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub output: PlantOutput,
    /// Command issued by the controller for this tick (before any transport delay).
    pub command: f64,
}

impl TraceRow {
    /// Row from the plant's outputs at a tick and the command answered for it.
    pub fn new(output: &PlantOutput, command: f64) -> Self {
        Self {
            output: *output,
            command,
        }
    }
}

/// Collects rows for the metrics and streams them to `trace.csv` when an output file is set.
///
/// Rows are buffered by a `BufWriter`; [`TraceWriter::finish`] (also called on drop) flushes,
/// so a run that stops on an error still leaves every recorded row on disk.
pub struct TraceWriter {
    file: Option<BufWriter<File>>,
    rows: Vec<TraceRow>,
    progress: Option<Progress>,
}

impl TraceWriter {
    /// A writer that keeps rows in memory only (benchmarks, sweeps, tests).
    pub fn in_memory() -> Self {
        Self {
            file: None,
            rows: Vec::new(),
            progress: None,
        }
    }

    /// A writer that also streams to `path`, header first.
    pub fn create(path: &Path) -> io::Result<Self> {
        let mut file = BufWriter::new(File::create(path)?);
        writeln!(file, "{TRACE_HEADER}")?;
        Ok(Self {
            file: Some(file),
            rows: Vec::new(),
            progress: None,
        })
    }

    /// Advances `progress` by one tick per pushed row: both runners push exactly one row per
    /// completed tick, so this is where their progress is counted.
    pub fn with_progress(mut self, progress: Progress) -> Self {
        self.progress = Some(progress);
        self
    }

    pub fn push(&mut self, row: TraceRow) -> io::Result<()> {
        if let Some(file) = self.file.as_mut() {
            write_row(file, &row)?;
        }
        self.rows.push(row);
        if let Some(progress) = &self.progress {
            progress.advance(1);
        }
        Ok(())
    }

    pub fn rows(&self) -> &[TraceRow] {
        &self.rows
    }

    /// Flushes the file; safe to call more than once.
    pub fn finish(&mut self) -> io::Result<()> {
        match self.file.as_mut() {
            Some(file) => file.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for TraceWriter {
    fn drop(&mut self) {
        // Errors cannot be reported from drop; `finish` is the checked path.
        let _ = self.finish();
    }
}

fn write_row(out: &mut impl Write, r: &TraceRow) -> io::Result<()> {
    writeln!(
        out,
        "{},{},{},{},{},{},{},{},{},{},{},{}",
        r.output.tick,
        r.output.t_s,
        r.output.reference,
        r.output.velocity,
        r.output.pressure,
        r.output.valve_area,
        r.command,
        r.output.disturbance,
        r.output.position,
        r.output.shaft_torque_nm,
        r.output.hydraulic_power_w,
        r.output.pump_efficiency
    )
}

/// A synthetic row for unit tests of trace consumers: the given loop signals, a linear-plant
/// row otherwise (zero pressure, area, command and position; NaN pump outputs).
#[cfg(test)]
pub(crate) fn test_row(
    tick: u64,
    t_s: f64,
    reference: f64,
    velocity: f64,
    disturbance: f64,
) -> TraceRow {
    TraceRow {
        output: PlantOutput {
            tick,
            t_s,
            reference,
            velocity,
            pressure: 0.0,
            valve_area: 0.0,
            position: 0.0,
            disturbance,
            shaft_torque_nm: f64::NAN,
            hydraulic_power_w: f64::NAN,
            pump_efficiency: f64::NAN,
        },
        command: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(tick: u64, velocity: f64) -> TraceRow {
        test_row(tick, tick as f64 * 1e-3, 0.8, velocity, 0.0)
    }

    #[test]
    fn values_round_trip_through_the_csv_text() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trace.csv");
        let awkward = [0.1 + 0.2, 1.0 / 3.0, -2.5e-300, 7.0];
        {
            let mut writer = TraceWriter::create(&path).unwrap();
            for (k, v) in awkward.iter().enumerate() {
                writer.push(row(k as u64, *v)).unwrap();
            }
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(TRACE_HEADER));
        for (line, expected) in lines.zip(awkward) {
            let velocity: f64 = line.split(',').nth(3).unwrap().parse().unwrap();
            assert_eq!(velocity.to_bits(), expected.to_bits());
        }
    }

    #[test]
    fn header_names_every_field_once() {
        let columns: Vec<&str> = TRACE_HEADER.split(',').collect();
        assert_eq!(columns.len(), 12);
        let mut sorted = columns.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), columns.len());
    }
}
