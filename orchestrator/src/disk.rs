//! What a run will write, against the free space of its output directory: a slip of the
//! exponent (`--rate-hz 1e9`, `duration_s = 1e9`) must be refused before it fills the disk.

use std::io;
use std::path::Path;

use imp_recording::RecordingSize;

use crate::row_file::TraceEvery;

/// A run's output estimate is worth a note above this [bytes].
pub const LARGE_OUTPUT_BYTES: u64 = 1_000_000_000;

/// Longest `f64` in Rust's shortest round-trip formatting (`-1.2345678901234567e-300`).
const MAX_F64_CHARS: u64 = 24;
/// Longest `u64` in decimal.
const MAX_U64_CHARS: u64 = 20;

/// Upper bounds of the bytes a run writes, by file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputEstimate {
    pub trace_bytes: u64,
    pub latency_bytes: u64,
    /// run.mcap; 0 without a recording.
    pub recording_bytes: u64,
}

impl OutputEstimate {
    /// `trace_rows` rows of trace.csv (12 columns: the tick and 11 `f64`), and `latency_rows`
    /// rows of latency.csv (tick, latency, jitter), each at its longest possible width, and
    /// `recording_bytes` of run.mcap ([`imp_recording::RecordingSize`]).
    pub fn new(
        trace_rows: u64,
        latency_rows: u64,
        max_tick: u64,
        recording_bytes: u64,
    ) -> OutputEstimate {
        let tick_chars = max_tick.max(1).ilog10() as u64 + 1;
        let trace_row = tick_chars + 11 * MAX_F64_CHARS + 12;
        let latency_row = tick_chars + 2 * MAX_U64_CHARS + 3;
        OutputEstimate {
            trace_bytes: trace_rows.saturating_mul(trace_row),
            latency_bytes: latency_rows.saturating_mul(latency_row),
            recording_bytes,
        }
    }

    /// A run of `ticks` ticks: trace.csv and (`latency_csv`) latency.csv keep the rows `every`
    /// keeps; `recording` sizes run.mcap (`None`: not recorded), the final state included.
    pub fn of_run(
        ticks: u64,
        every: TraceEvery,
        latency_csv: bool,
        recording: Option<RecordingSize>,
    ) -> OutputEstimate {
        let rows = every.rows(ticks);
        OutputEstimate::new(
            rows,
            if latency_csv { rows } else { 0 },
            ticks,
            recording.map_or(0, |size| size.bytes(ticks + 1)),
        )
    }

    pub fn total_bytes(&self) -> u64 {
        self.trace_bytes
            .saturating_add(self.latency_bytes)
            .saturating_add(self.recording_bytes)
    }

    /// `trace.csv up to 1.2 GB, latency.csv up to …, run.mcap up to …`, naming the files written.
    pub fn by_file(&self) -> String {
        [
            ("trace.csv", self.trace_bytes),
            ("latency.csv", self.latency_bytes),
            ("run.mcap", self.recording_bytes),
        ]
        .iter()
        .filter(|(_, bytes)| *bytes > 0)
        .map(|(file, bytes)| format!("{file} up to {}", human_bytes(*bytes)))
        .collect::<Vec<_>>()
        .join(", ")
    }
}

/// Bytes an unprivileged writer may still use in the file system holding `dir`.
pub fn free_bytes(dir: &Path) -> io::Result<u64> {
    let path = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes())
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    // SAFETY: `path` is NUL terminated; `stat` is written by statvfs before it is read.
    let mut stat: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(path.as_ptr(), &mut stat) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok((stat.f_bavail as u64).saturating_mul(stat.f_frsize as u64))
}

/// Bytes as `12.3 GB` (decimal units, as `df -H`).
pub fn human_bytes(bytes: u64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1000.0 && unit + 1 < units.len() {
        value /= 1000.0;
        unit += 1;
    }
    match unit {
        0 => format!("{bytes} B"),
        _ => format!("{value:.1} {}", units[unit]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_bounds_the_longest_rows() {
        // 1000 ticks: ticks 0..999 have at most 3 digits.
        let estimate = OutputEstimate::new(1000, 1000, 999, 0);
        assert_eq!(estimate.trace_bytes, 1000 * (3 + 11 * 24 + 12));
        assert_eq!(estimate.latency_bytes, 1000 * (3 + 40 + 3));
        let longest_row = format!("999{}\n", ",-1.2345678901234567e-300".repeat(11));
        assert_eq!(longest_row.len() as u64, 3 + 11 * 24 + 12);
        // A slip of the exponent: 1e9 Hz for 0.625 s.
        let typo = OutputEstimate::new(625_000_000, 625_000_000, 625_000_000, 7);
        assert!(typo.total_bytes() > 100 * LARGE_OUTPUT_BYTES);
        assert_eq!(
            typo.total_bytes(),
            typo.trace_bytes + typo.latency_bytes + 7
        );
        assert_eq!(
            OutputEstimate::new(1000, 0, 999, 2_500_000).by_file(),
            "trace.csv up to 279.0 kB, run.mcap up to 2.5 MB"
        );
    }

    #[test]
    fn a_run_estimate_follows_the_thinning_and_the_recording() {
        let every = TraceEvery(std::num::NonZeroU64::new(10).unwrap());
        let size = RecordingSize {
            fixed_bytes: 100,
            bytes_per_tick: 10,
        };
        // 25 ticks: rows of ticks 0, 10, 20 and 24; 26 states recorded (the final one too).
        let run = OutputEstimate::of_run(25, every, true, Some(size));
        assert_eq!(run, OutputEstimate::new(4, 4, 25, 100 + 26 * 10));
        let in_process = OutputEstimate::of_run(25, TraceEvery::TICK, false, None);
        assert_eq!(in_process, OutputEstimate::new(25, 0, 25, 0));
    }

    #[test]
    fn free_space_of_a_real_directory_and_units() {
        let dir = tempfile::tempdir().unwrap();
        assert!(free_bytes(dir.path()).unwrap() > 0);
        assert!(free_bytes(&dir.path().join("missing")).is_err());
        assert_eq!(human_bytes(999), "999 B");
        assert_eq!(human_bytes(75_000_000_000), "75.0 GB");
    }
}
