//! `latency.csv` of a multi-process run: one row per tick with its loop latency and tick-start
//! jitter [ns], the data behind `plot::latency_plot_from_run`. Streamed while the run goes, so a
//! run of any length records it in constant memory and a failed run keeps what it measured, in
//! whole rows ([`RowFile`]). It keeps the ticks trace.csv keeps ([`TraceEvery`]); the latency
//! and jitter figures of `summary.json` are histograms of every tick, whatever the file keeps.

use std::io::{self, Write};
use std::path::Path;

use crate::row_file::{RowFile, Thinned, TraceEvery};

pub const LATENCY_HEADER: &str = "tick,latency_ns,jitter_ns";

pub struct LatencyLog {
    out: RowFile,
    rows: Thinned<TickLatency>,
}

#[derive(Debug, Clone, Copy)]
struct TickLatency {
    tick: u64,
    latency_ns: u64,
    jitter_ns: Option<u64>,
}

impl LatencyLog {
    pub fn create(path: &Path, every: TraceEvery) -> io::Result<LatencyLog> {
        Ok(LatencyLog {
            out: RowFile::create(path, LATENCY_HEADER)?,
            rows: Thinned::new(every),
        })
    }

    /// One tick; `jitter_ns` is `None` for afap runs, which have no schedule (empty field).
    pub fn record(&mut self, tick: u64, latency_ns: u64, jitter_ns: Option<u64>) -> io::Result<()> {
        let row = TickLatency {
            tick,
            latency_ns,
            jitter_ns,
        };
        match self.rows.offer(tick, row) {
            Some(row) => self.keep(row),
            None => Ok(()),
        }
    }

    fn keep(&mut self, row: TickLatency) -> io::Result<()> {
        let TickLatency {
            tick,
            latency_ns,
            jitter_ns,
        } = row;
        self.out.push(tick, |out| match jitter_ns {
            Some(jitter_ns) => writeln!(out, "{tick},{latency_ns},{jitter_ns}"),
            None => writeln!(out, "{tick},{latency_ns},"),
        })
    }

    /// Hands the whole rows kept so far to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// Keeps the last tick recorded and flushes.
    pub fn finish(&mut self) -> io::Result<()> {
        if let Some(row) = self.rows.take_held() {
            self.keep(row)?;
        }
        self.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_tick_with_empty_jitter_when_unscheduled() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("latency.csv");
        let mut log = LatencyLog::create(&path, TraceEvery::TICK).unwrap();
        log.record(0, 1500, Some(30)).unwrap();
        log.record(1, 2500, None).unwrap();
        log.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "tick,latency_ns,jitter_ns\n0,1500,30\n1,2500,\n");
    }

    #[test]
    fn a_thinned_log_keeps_the_ticks_a_thinned_trace_keeps() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("latency.csv");
        let every = TraceEvery(std::num::NonZeroU64::new(4).unwrap());
        let mut log = LatencyLog::create(&path, every).unwrap();
        for tick in 0..10 {
            log.record(tick, 1000 + tick, Some(tick)).unwrap();
        }
        log.flush().unwrap();
        let before_finish = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            before_finish,
            "tick,latency_ns,jitter_ns\n0,1000,0\n4,1004,4\n8,1008,8\n"
        );
        log.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, before_finish + "9,1009,9\n");
    }
}
