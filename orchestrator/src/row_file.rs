//! A CSV file written in whole rows: rows collect in memory and reach the file only at row
//! boundaries, so a reader (also one that looks after a SIGKILL) sees complete rows only. A
//! failed write (e.g. ENOSPC) cuts the file back to the last whole row, names the file and the
//! tick, and closes the file for good: later rows are refused with the same error, and the
//! whole rows on disk stay readable.

use std::fs::File;
use std::io::{self, Write};
use std::num::NonZeroU64;
use std::path::{Path, PathBuf};

/// Which ticks a per-tick file keeps (`--trace-every N`): tick 0 and every N-th tick after it,
/// plus the last tick pushed before the file is finished, so a thinned file still starts and
/// ends where the run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TraceEvery(pub NonZeroU64);

impl TraceEvery {
    /// Every tick.
    pub const TICK: TraceEvery = TraceEvery(NonZeroU64::MIN);

    /// A multiple of N: kept as it comes.
    pub fn keeps(self, tick: u64) -> bool {
        tick.is_multiple_of(self.0.get())
    }

    /// Rows a file keeps of a run of `ticks` ticks (0..ticks).
    pub fn rows(self, ticks: u64) -> u64 {
        match ticks {
            0 => 0,
            _ => ticks.div_ceil(self.0.get()) + u64::from(!self.keeps(ticks - 1)),
        }
    }
}

/// The rows of a thinned file as they come: a kept tick's row goes out at once, any other is
/// held as the last row so far, for [`Thinned::take_held`] when the file is finished.
#[derive(Debug, Clone)]
pub struct Thinned<R> {
    every: TraceEvery,
    held: Option<R>,
}

impl<R> Thinned<R> {
    pub fn new(every: TraceEvery) -> Self {
        Thinned { every, held: None }
    }

    pub fn every(&self) -> TraceEvery {
        self.every
    }

    /// `Some(row)` when the file keeps `tick` now; otherwise the row is held.
    pub fn offer(&mut self, tick: u64, row: R) -> Option<R> {
        match self.every.keeps(tick) {
            true => {
                self.held = None;
                Some(row)
            }
            false => {
                self.held = Some(row);
                None
            }
        }
    }

    /// The last row offered, if the file has not kept it yet.
    pub fn take_held(&mut self) -> Option<R> {
        self.held.take()
    }
}

impl Default for TraceEvery {
    fn default() -> Self {
        TraceEvery::TICK
    }
}

/// Rows are handed to the kernel in chunks of about this size [bytes]: large enough that the
/// write calls cost nothing per tick, small enough that little is lost to a SIGKILL.
pub const FLUSH_BYTES: usize = 16 * 1024;

pub struct RowFile {
    file: File,
    path: PathBuf,
    pending: Vec<u8>,
    /// Bytes of whole rows on disk.
    written_bytes: u64,
    /// Tick of the last row in `pending`, and of the last row on disk.
    pending_tick: Option<u64>,
    written_tick: Option<u64>,
    /// Why the file was closed by a failed write.
    failure: Option<(io::ErrorKind, String)>,
}

impl RowFile {
    /// Creates `path` with `header` as its first line.
    pub fn create(path: &Path, header: &str) -> io::Result<RowFile> {
        let mut file = RowFile {
            file: File::create(path)?,
            path: path.to_path_buf(),
            pending: Vec::with_capacity(2 * FLUSH_BYTES),
            written_bytes: 0,
            pending_tick: None,
            written_tick: None,
            failure: None,
        };
        writeln!(file.pending, "{header}")?;
        file.flush()?;
        Ok(file)
    }

    /// Appends the row of `tick`, which `write` formats (one line, with its newline).
    pub fn push(
        &mut self,
        tick: u64,
        write: impl FnOnce(&mut Vec<u8>) -> io::Result<()>,
    ) -> io::Result<()> {
        if let Some((kind, message)) = &self.failure {
            return Err(io::Error::new(*kind, message.clone()));
        }
        write(&mut self.pending)?;
        self.pending_tick = Some(tick);
        if self.pending.len() >= FLUSH_BYTES {
            self.flush()?;
        }
        Ok(())
    }

    /// Hands every pending row to the file. On failure the file is cut back to its last whole
    /// row and the error names the file and the ticks; once failed, there is nothing left to
    /// flush.
    pub fn flush(&mut self) -> io::Result<()> {
        if self.pending.is_empty() || self.failure.is_some() {
            return Ok(());
        }
        match self.file.write_all(&self.pending) {
            Ok(()) => {
                self.written_bytes += self.pending.len() as u64;
                self.written_tick = self.pending_tick.or(self.written_tick);
                self.pending.clear();
                Ok(())
            }
            Err(e) => {
                // A partial write may have left half a row: drop it.
                let _ = self.file.set_len(self.written_bytes);
                let kept = self
                    .written_tick
                    .map_or("the header only".to_string(), |t| {
                        format!("rows up to tick {t}")
                    });
                let lost = self
                    .pending_tick
                    .map_or(String::new(), |t| format!(" up to tick {t}"));
                let message = format!(
                    "writing {}: {e}; it keeps {kept} (rows{lost} not written)",
                    self.path.display()
                );
                self.pending.clear();
                self.failure = Some((e.kind(), message.clone()));
                Err(io::Error::new(e.kind(), message))
            }
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_nth_tick_from_zero_and_the_last_one() {
        let every = |n: u64| TraceEvery(NonZeroU64::new(n).unwrap());
        // Ticks 0..25 at N = 10: 0, 10, 20 and the last tick 24.
        let kept: Vec<u64> = (0..25).filter(|&t| every(10).keeps(t) || t == 24).collect();
        assert_eq!(kept, [0, 10, 20, 24]);
        assert_eq!(every(10).rows(25), 4);
        // Ticks 0..21: the last tick 20 is a multiple already.
        assert_eq!(every(10).rows(21), 3);
        assert_eq!(every(1).rows(7), 7);
        assert_eq!(every(3).rows(1), 1);
        assert_eq!(every(3).rows(0), 0);
    }

    #[test]
    fn rows_reach_the_file_whole_and_only_at_flush_size_or_flush() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        let mut file = RowFile::create(&path, "tick,value").unwrap();
        let row = |tick: u64| move |out: &mut Vec<u8>| writeln!(out, "{tick},{}", tick * 3);
        let mut tick = 0;
        // Below the flush size nothing but the header is on disk.
        while std::fs::metadata(&path).unwrap().len() == "tick,value\n".len() as u64 {
            file.push(tick, row(tick)).unwrap();
            tick += 1;
            assert!(tick < 10 * FLUSH_BYTES as u64, "never flushed");
        }
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.ends_with('\n'), "a flush ends on a row boundary");
        assert_eq!(text.lines().count() as u64, tick + 1);
        file.push(tick, row(tick)).unwrap();
        file.flush().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().last().unwrap(), format!("{tick},{}", tick * 3));
    }
}
