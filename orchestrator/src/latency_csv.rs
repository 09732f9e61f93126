//! `latency.csv` of a multi-process run: one row per tick with its loop latency and tick-start
//! jitter [ns], the data behind `plot::latency_plot_from_run`. Streamed while the run goes, so a
//! run of any length records it in constant memory and a failed run keeps what it measured, in
//! whole rows ([`RowFile`]).

use std::io::{self, Write};
use std::path::Path;

use crate::row_file::RowFile;

pub const LATENCY_HEADER: &str = "tick,latency_ns,jitter_ns";

pub struct LatencyLog {
    out: RowFile,
}

impl LatencyLog {
    pub fn create(path: &Path) -> io::Result<LatencyLog> {
        Ok(LatencyLog {
            out: RowFile::create(path, LATENCY_HEADER)?,
        })
    }

    /// One tick; `jitter_ns` is `None` for afap runs, which have no schedule (empty field).
    pub fn record(&mut self, tick: u64, latency_ns: u64, jitter_ns: Option<u64>) -> io::Result<()> {
        self.out.push(tick, |out| match jitter_ns {
            Some(jitter_ns) => writeln!(out, "{tick},{latency_ns},{jitter_ns}"),
            None => writeln!(out, "{tick},{latency_ns},"),
        })
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_tick_with_empty_jitter_when_unscheduled() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("latency.csv");
        let mut log = LatencyLog::create(&path).unwrap();
        log.record(0, 1500, Some(30)).unwrap();
        log.record(1, 2500, None).unwrap();
        log.flush().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "tick,latency_ns,jitter_ns\n0,1500,30\n1,2500,\n");
    }
}
