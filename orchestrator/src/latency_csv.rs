//! `latency.csv` of a multi-process run: one row per tick with its loop latency and tick-start
//! jitter [ns], the data behind `plot::latency_plot_from_run` and the percentiles in
//! `summary.json`.

use crate::bus::TickTimings;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

pub const LATENCY_HEADER: &str = "tick,latency_ns,jitter_ns";

/// Writes `timings` to `path`; `jitter_ns` is empty for afap runs, which have no schedule.
pub fn write_latency_csv(path: &Path, timings: &TickTimings) -> io::Result<()> {
    let mut out = BufWriter::new(File::create(path)?);
    writeln!(out, "{LATENCY_HEADER}")?;
    for (tick, latency_ns) in timings.latency_ns.iter().enumerate() {
        match timings.jitter_ns.get(tick) {
            Some(jitter_ns) => writeln!(out, "{tick},{latency_ns},{jitter_ns}")?,
            None => writeln!(out, "{tick},{latency_ns},")?,
        }
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_tick_with_empty_jitter_when_unscheduled() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("latency.csv");
        let timings = TickTimings {
            latency_ns: vec![1500, 2500],
            jitter_ns: vec![30],
        };
        write_latency_csv(&path, &timings).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "tick,latency_ns,jitter_ns\n0,1500,30\n1,2500,\n");
    }
}
