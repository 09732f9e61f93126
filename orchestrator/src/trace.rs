//! `trace.csv`: one row per bus tick.
//!
//! Both runners (in-process and multi-process) feed the same writer with the exact `f64` values
//! they computed or received, and `f64` is printed with Rust's shortest round-trip formatting, so
//! equal values give equal bytes. That is what makes the byte-for-byte determinism test possible.

use crate::progress::Progress;
use crate::row_file::RowFile;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Write};
use std::path::Path;

use imp_plant::PlantOutput;

use crate::metrics::{response_metrics, streamed_metrics, ResponseMetrics};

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
/// Rows reach the file whole ([`RowFile`]): a reader, also one after a SIGKILL of the run,
/// never sees half a row. [`TraceWriter::finish`] (also called on drop) flushes, so a run that
/// stops on an error still leaves every recorded row on disk.
pub struct TraceWriter {
    sink: Sink,
    last_tick: Option<u64>,
    progress: Option<Progress>,
}

enum Sink {
    Memory(Vec<TraceRow>),
    File(RowFile),
}

impl TraceWriter {
    /// A writer that keeps rows in memory.
    pub fn in_memory() -> Self {
        Self {
            sink: Sink::Memory(Vec::new()),
            last_tick: None,
            progress: None,
        }
    }

    /// A writer that streams to `path`, header first.
    pub fn create(path: &Path) -> io::Result<Self> {
        Ok(Self {
            sink: Sink::File(RowFile::create(path, TRACE_HEADER)?),
            last_tick: None,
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
        match &mut self.sink {
            Sink::Memory(rows) => rows.push(row),
            Sink::File(out) => out.push(row.output.tick, |text| write_row(text, &row))?,
        }
        self.last_tick = Some(row.output.tick);
        if let Some(progress) = &self.progress {
            progress.advance(1);
        }
        Ok(())
    }

    /// The rows of an in-memory writer; empty for one that streams to a file.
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

    /// Step-response metrics of every row pushed so far; a file writer is flushed and read
    /// back row by row.
    pub fn metrics(&mut self, dt_s: f64) -> io::Result<Option<ResponseMetrics>> {
        self.finish()?;
        match &self.sink {
            Sink::Memory(rows) => Ok(response_metrics(rows, dt_s)),
            Sink::File(out) => streamed_metrics(|| read_rows(out.path()), dt_s),
        }
    }

    /// Flushes the file; safe to call more than once.
    pub fn finish(&mut self) -> io::Result<()> {
        match &mut self.sink {
            Sink::File(out) => out.flush(),
            Sink::Memory(_) => Ok(()),
        }
    }
}

/// The rows of a `trace.csv`, in order. Opening or reading errors surface as the first item.
pub fn read_rows(path: &Path) -> impl Iterator<Item = io::Result<TraceRow>> {
    let lines = File::open(path).map(|f| BufReader::new(f).lines().skip(1));
    let (lines, error) = match lines {
        Ok(lines) => (Some(lines), None),
        Err(e) => (None, Some(Err(e))),
    };
    error
        .into_iter()
        .chain(lines.into_iter().flatten().map(|line| parse_row(&line?)))
}

/// Parses one line written by `write_row` (columns in [`TRACE_HEADER`] order).
fn parse_row(line: &str) -> io::Result<TraceRow> {
    let bad = || {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("malformed trace row `{line}`"),
        )
    };
    let mut fields = line.split(',');
    let tick: u64 = fields.next().and_then(|f| f.parse().ok()).ok_or_else(bad)?;
    let mut v = [0.0f64; 11];
    for slot in &mut v {
        *slot = fields.next().and_then(|f| f.parse().ok()).ok_or_else(bad)?;
    }
    if fields.next().is_some() {
        return Err(bad());
    }
    let [t_s, reference, velocity, pressure, valve_area, command, disturbance, position, shaft_torque_nm, hydraulic_power_w, pump_efficiency] =
        v;
    Ok(TraceRow {
        output: PlantOutput {
            tick,
            t_s,
            reference,
            velocity,
            pressure,
            valve_area,
            position,
            disturbance,
            shaft_torque_nm,
            hydraulic_power_w,
            pump_efficiency,
        },
        command,
    })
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
    fn rows_read_back_bit_exact_and_metrics_agree_with_memory() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trace.csv");
        let mut file = TraceWriter::create(&path).unwrap();
        let mut memory = TraceWriter::in_memory();
        for k in 0..50u64 {
            let t = k as f64 * 1e-3;
            let mut row = test_row(
                k,
                t,
                0.8,
                0.8 * (1.0 - (-t / 0.01).exp()),
                if k >= 40 { 0.75 } else { 0.0 },
            );
            row.command = 1.0 / (k as f64 + 3.0);
            row.output.shaft_torque_nm = f64::NAN;
            file.push(row).unwrap();
            memory.push(row).unwrap();
        }
        file.finish().unwrap();
        let read: Vec<TraceRow> = read_rows(&path).map(Result::unwrap).collect();
        assert_eq!(read.len(), 50);
        for (a, b) in read.iter().zip(memory.rows()) {
            assert_eq!(a.command.to_bits(), b.command.to_bits());
            assert_eq!(a.output.velocity.to_bits(), b.output.velocity.to_bits());
            assert!(a.output.shaft_torque_nm.is_nan());
        }
        assert!(
            file.rows().is_empty(),
            "a file writer keeps no rows in memory"
        );
        assert_eq!(file.metrics(1e-3).unwrap(), memory.metrics(1e-3).unwrap());
        assert_eq!(file.last_tick(), Some(49));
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
