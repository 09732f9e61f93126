//! `trace.csv`: one row per bus tick.
//!
//! Both runners (in-process and multi-process) feed the same writer with the exact `f64` values
//! they computed or received, and `f64` is printed with Rust's shortest round-trip formatting, so
//! equal values give equal bytes. That is what makes the byte-for-byte determinism test possible.

use crate::progress::Progress;
use crate::row_file::{RowFile, Thinned, TraceEvery};
use std::io::{self, Write};
use std::path::Path;

use imp_plant::PlantOutput;

use crate::metrics::{MetricsAccumulator, ResponseMetrics};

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

/// Where the rows of a run go: kept in memory (sweeps, rate studies, tests), or streamed to
/// `trace.csv` and nowhere else, so a run of any length records in constant memory.
///
/// Every pushed row feeds the response metrics; the sink keeps the ticks [`TraceEvery`] keeps
/// (every tick unless [`TraceWriter::every`] says otherwise). Rows reach the file whole
/// ([`RowFile`]): a reader, also one after a SIGKILL of the run, never sees half a row.
/// [`TraceWriter::finish`] (also called on drop) adds the last row and flushes, so a run that
/// stops on an error still leaves every recorded row on disk.
pub struct TraceWriter {
    sink: Sink,
    rows: Thinned<TraceRow>,
    last_tick: Option<u64>,
    metrics: MetricsAccumulator,
    progress: Option<Progress>,
}

enum Sink {
    Memory(Vec<TraceRow>),
    File(RowFile),
}

impl TraceWriter {
    /// A writer that keeps rows in memory.
    pub fn in_memory() -> Self {
        Self::with_sink(Sink::Memory(Vec::new()))
    }

    /// A writer that streams to `path`, header first.
    pub fn create(path: &Path) -> io::Result<Self> {
        Ok(Self::with_sink(Sink::File(RowFile::create(
            path,
            TRACE_HEADER,
        )?)))
    }

    fn with_sink(sink: Sink) -> Self {
        Self {
            sink,
            rows: Thinned::new(TraceEvery::TICK),
            last_tick: None,
            metrics: MetricsAccumulator::default(),
            progress: None,
        }
    }

    /// Keeps only the ticks `every` keeps; the metrics still see every tick.
    pub fn every(mut self, every: TraceEvery) -> Self {
        self.rows = Thinned::new(every);
        self
    }

    /// Which ticks the sink keeps (a run's latency.csv keeps the same).
    pub fn trace_every(&self) -> TraceEvery {
        self.rows.every()
    }

    /// Advances `progress` by one tick per pushed row: both runners push exactly one row per
    /// completed tick, so this is where their progress is counted.
    pub fn with_progress(mut self, progress: Progress) -> Self {
        self.progress = Some(progress);
        self
    }

    pub fn push(&mut self, row: TraceRow) -> io::Result<()> {
        self.metrics.push(&row);
        self.last_tick = Some(row.output.tick);
        if let Some(progress) = &self.progress {
            progress.advance(1);
        }
        match self.rows.offer(row.output.tick, row) {
            Some(row) => self.keep(row),
            None => Ok(()),
        }
    }

    fn keep(&mut self, row: TraceRow) -> io::Result<()> {
        match &mut self.sink {
            Sink::Memory(rows) => rows.push(row),
            Sink::File(out) => out.push(row.output.tick, |text| write_row(text, &row))?,
        }
        Ok(())
    }

    /// The kept rows of an in-memory writer; empty for one that streams to a file.
    pub fn rows(&self) -> &[TraceRow] {
        match &self.sink {
            Sink::Memory(rows) => rows,
            Sink::File(_) => &[],
        }
    }

    /// Tick of the last row pushed.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// Step-response metrics of every row pushed so far, kept or not.
    pub fn metrics(&self, dt_s: f64) -> Option<ResponseMetrics> {
        self.metrics.metrics(dt_s)
    }

    /// Hands the whole rows kept so far to the file (a multi-process run does so every
    /// millisecond); safe to call at any time.
    pub fn flush(&mut self) -> io::Result<()> {
        match &mut self.sink {
            Sink::File(out) => out.flush(),
            Sink::Memory(_) => Ok(()),
        }
    }

    /// Keeps the last row pushed (the run's last completed tick) and flushes; safe to call
    /// more than once.
    pub fn finish(&mut self) -> io::Result<()> {
        if let Some(row) = self.rows.take_held() {
            self.keep(row)?;
        }
        self.flush()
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
    fn a_thinned_trace_keeps_every_nth_and_the_last_row_and_all_metrics() {
        let dir = tempfile::tempdir().unwrap();
        let (full_path, thin_path) = (dir.path().join("full.csv"), dir.path().join("thin.csv"));
        let mut full = TraceWriter::create(&full_path).unwrap();
        let every = TraceEvery(std::num::NonZeroU64::new(10).unwrap());
        let mut thin = TraceWriter::create(&thin_path).unwrap().every(every);
        let mut memory = TraceWriter::in_memory();
        for k in 0..57u64 {
            let t = k as f64 * 1e-3;
            let mut row = test_row(
                k,
                t,
                0.8,
                0.8 * (1.0 - (-t / 0.01).exp()),
                if k >= 40 { 0.75 } else { 0.0 },
            );
            row.command = 1.0 / (k as f64 + 3.0);
            for writer in [&mut full, &mut thin, &mut memory] {
                writer.push(row).unwrap();
            }
        }
        full.finish().unwrap();
        thin.finish().unwrap();
        thin.finish().unwrap();
        let full_text = std::fs::read_to_string(&full_path).unwrap();
        let thin_text = std::fs::read_to_string(&thin_path).unwrap();
        let full_rows: Vec<&str> = full_text.lines().skip(1).collect();
        let thin_rows: Vec<&str> = thin_text.lines().skip(1).collect();
        let ticks: Vec<u64> = thin_rows
            .iter()
            .map(|line| line.split(',').next().unwrap().parse().unwrap())
            .collect();
        assert_eq!(
            ticks,
            [0, 10, 20, 30, 40, 50, 56],
            "every 10th and the last, once"
        );
        for (line, tick) in thin_rows.iter().zip(&ticks) {
            assert_eq!(*line, full_rows[*tick as usize]);
        }
        assert_eq!(memory.rows().len(), 57);
        assert!(
            full.rows().is_empty(),
            "a file writer keeps no rows in memory"
        );
        let metrics = memory.metrics(1e-3).unwrap();
        assert_eq!(metrics.steps, 57);
        assert_eq!(thin.metrics(1e-3), Some(metrics.clone()));
        assert_eq!(full.metrics(1e-3), Some(metrics));
        assert_eq!(thin.last_tick(), Some(56));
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
