//! One run owns its output directory: a lock that refuses a second run into it, and the files
//! an earlier run left there.
//!
//! The lock is `run.lock`, held with `flock(2)` for the life of the run. The kernel releases a
//! `flock` when its holder dies, SIGKILL included, so a lock file left by a killed run is free
//! and the next run takes it over; the pid and the process start time written into the file
//! only name the holder in messages (the start time tells a recycled pid from the holder).
//! Where `flock` is not supported (some network file systems) the recorded process itself
//! decides: alive with the same start time = busy.
//!
//! Files of an earlier run are set aside into `.earlier-run/` when the run starts. A run that is
//! refused before its first tick (run id in use, nothing attached in time) puts them back and
//! leaves no file of its own; a run that went ahead removes them and names, in one line, those
//! it did not write again. Only the names in [`RUN_FILES`] are touched, never a user's files.

use std::fs::{File, OpenOptions};
use std::io::Read;
use std::os::unix::fs::{FileExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The lock file in the output directory.
pub const LOCK_FILE: &str = "run.lock";
/// Where an earlier run's files wait while this run has not started.
const EARLIER_DIR: &str = ".earlier-run";

/// Every file `orchestrator run` writes into its output directory (`--plot` included), and
/// those `orchestrator replay` writes into `replay/` beside the recording.
pub const RUN_FILES: &[&str] = &[
    "trace.csv",
    "summary.json",
    "run.mcap",
    "latency.csv",
    "plot.png",
    "plot.svg",
    "latency.png",
    "latency.svg",
    "replay/diff.csv",
    "replay/run.mcap",
    "replay/trace.csv",
];

/// The process holding a run directory, as its lock file names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Holder {
    pub pid: u32,
    /// Start time of the process [clock ticks after boot], field 22 of `/proc/<pid>/stat`.
    pub start_ticks: u64,
}

impl Holder {
    fn me() -> Option<Holder> {
        let pid = std::process::id();
        Some(Holder {
            pid,
            start_ticks: start_ticks(pid)?,
        })
    }

    /// The recorded process is still running (not a zombie, and not a later process that got
    /// the same pid).
    pub fn is_running(&self) -> bool {
        start_ticks(self.pid) == Some(self.start_ticks)
    }

    fn parse(text: &str) -> Option<Holder> {
        let field = |key: &str| {
            text.lines()
                .find_map(|line| line.strip_prefix(key)?.trim().parse().ok())
        };
        Some(Holder {
            pid: field("pid ")? as u32,
            start_ticks: field("start_ticks ")?,
        })
    }

    fn text(&self) -> String {
        format!("pid {}\nstart_ticks {}\n", self.pid, self.start_ticks)
    }
}

/// Start time of a live, non-zombie process [clock ticks after boot].
fn start_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name, which may hold spaces: state is field 3, starttime 22.
    let fields: Vec<&str> = stat[stat.rfind(')')? + 1..].split_whitespace().collect();
    match *fields.first()? {
        "Z" | "X" => None,
        _ => fields.get(19)?.parse().ok(),
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error(
        "{} is in use by another run ({}); wait for it to end or choose another --out",
        dir.display(),
        holder.map_or("pid unknown".into(), |h| format!("pid {}", h.pid))
    )]
    Busy {
        dir: PathBuf,
        holder: Option<Holder>,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A locked output directory; dropping it removes the lock.
#[derive(Debug)]
pub struct RunDir {
    dir: PathBuf,
    lock: File,
    /// The earlier run's files now in [`EARLIER_DIR`], relative to `dir`.
    set_aside: Vec<&'static str>,
    /// This run created `dir`; a refused run removes it again.
    created: bool,
}

/// How [`RunDir::claim`] got the directory.
#[derive(Debug, PartialEq, Eq)]
pub enum Claim {
    /// No run held it.
    Free,
    /// A run that ended without releasing it (killed) left its lock file.
    TakenOver { holder: Option<Holder> },
}

impl RunDir {
    /// Creates `dir` if needed and locks it, or says which run holds it.
    pub fn claim(dir: &Path) -> Result<(RunDir, Claim), RunDirError> {
        let created = !dir.is_dir();
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let path = dir.join(LOCK_FILE);
        loop {
            let mut lock = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io_error(&path))?;
            let flocked = match lock.try_lock() {
                Ok(()) => true,
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(RunDirError::Busy {
                        dir: dir.to_path_buf(),
                        holder: read_holder_soon(&path),
                    })
                }
                Err(std::fs::TryLockError::Error(e))
                    if e.kind() == std::io::ErrorKind::Unsupported =>
                {
                    false
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io_error(&path)(e)),
            };
            // The run before us may have removed the file between our open and our lock: then
            // we locked a file nobody else sees, and start over.
            if !same_file(&path, &lock) {
                continue;
            }
            let mut text = String::new();
            lock.read_to_string(&mut text).map_err(io_error(&path))?;
            let recorded = Holder::parse(&text);
            if !flocked && recorded.is_some_and(|h| h.is_running()) {
                return Err(RunDirError::Busy {
                    dir: dir.to_path_buf(),
                    holder: recorded,
                });
            }
            let claim = match text.is_empty() {
                true => Claim::Free,
                false => Claim::TakenOver { holder: recorded },
            };
            lock.set_len(0).map_err(io_error(&path))?;
            let me = Holder::me().map_or_else(String::new, |h| h.text());
            lock.write_all_at(me.as_bytes(), 0)
                .map_err(io_error(&path))?;
            let run_dir = RunDir {
                dir: dir.to_path_buf(),
                lock,
                set_aside: Vec::new(),
                created,
            };
            return Ok((run_dir, claim));
        }
    }

    /// Moves the earlier run's files into `.earlier-run/` (replacing what an earlier killed run
    /// may have left there), so that this run starts in a directory of its own.
    pub fn set_earlier_run_aside(&mut self) -> Result<(), RunDirError> {
        let aside = self.dir.join(EARLIER_DIR);
        for name in RUN_FILES {
            let from = self.dir.join(name);
            let to = aside.join(name);
            if from.is_file() {
                let parent = to.parent().expect("a file in .earlier-run/");
                std::fs::create_dir_all(parent).map_err(io_error(parent))?;
                std::fs::rename(&from, &to).map_err(io_error(&from))?;
                self.set_aside.push(name);
            } else if to.is_file() {
                // Left by a run killed before it removed them: older than the directory's own.
                self.set_aside.push(name);
            }
        }
        remove_empty_dir(&self.dir.join("replay"));
        Ok(())
    }

    /// A run refused before its first tick: remove what it wrote, put the earlier run's files
    /// back (and remove the directory if this run created it).
    pub fn restore_earlier_run(mut self) -> Result<(), RunDirError> {
        let aside = self.dir.join(EARLIER_DIR);
        for name in RUN_FILES {
            let path = self.dir.join(name);
            if path.is_file() {
                std::fs::remove_file(&path).map_err(io_error(&path))?;
            }
        }
        for name in std::mem::take(&mut self.set_aside) {
            let (from, to) = (aside.join(name), self.dir.join(name));
            let parent = to.parent().expect("a file in the run directory");
            std::fs::create_dir_all(parent).map_err(io_error(parent))?;
            std::fs::rename(&from, &to).map_err(io_error(&from))?;
        }
        remove_earlier_dir(&aside);
        if self.created {
            self.remove_lock_file();
            // Fails, as it should, when another run has come in meanwhile.
            remove_empty_dir(&self.dir);
        }
        Ok(())
    }

    /// A run that went ahead: removes the earlier run's files and returns the names of those
    /// this run did not write again (the others it replaced).
    pub fn remove_earlier_run(&mut self) -> Result<Vec<&'static str>, RunDirError> {
        let aside = self.dir.join(EARLIER_DIR);
        let mut not_rewritten = Vec::new();
        for name in std::mem::take(&mut self.set_aside) {
            let path = aside.join(name);
            std::fs::remove_file(&path).map_err(io_error(&path))?;
            if !self.dir.join(name).is_file() {
                not_rewritten.push(name);
            }
        }
        remove_earlier_dir(&aside);
        Ok(not_rewritten)
    }
}

impl RunDir {
    /// Removes the lock file while still holding it, unless it is no longer ours (a run that
    /// came after we removed it has its own).
    fn remove_lock_file(&self) {
        let path = self.dir.join(LOCK_FILE);
        if same_file(&path, &self.lock) {
            let _ = std::fs::remove_file(path);
        }
    }
}

impl Drop for RunDir {
    /// The next run finds a free directory.
    fn drop(&mut self) {
        self.remove_lock_file();
        let _ = self.lock.unlock();
    }
}

/// `path` names the open file `file`.
fn same_file(path: &Path, file: &File) -> bool {
    std::fs::metadata(path)
        .ok()
        .zip(file.metadata().ok())
        .is_some_and(|(named, open)| named.dev() == open.dev() && named.ino() == open.ino())
}

/// The holder recorded in a lock file, which its holder writes right after taking the lock.
fn read_holder_soon(path: &Path) -> Option<Holder> {
    for _ in 0..50 {
        if let Some(holder) = std::fs::read_to_string(path)
            .ok()
            .and_then(|text| Holder::parse(&text))
        {
            return Some(holder);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

fn remove_empty_dir(dir: &Path) {
    // Fails, as it should, when the directory holds anything else.
    let _ = std::fs::remove_dir(dir);
}

fn remove_earlier_dir(aside: &Path) {
    remove_empty_dir(&aside.join("replay"));
    remove_empty_dir(aside);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_claim_is_refused_naming_the_holder_and_the_lock_goes_with_the_first() {
        let dir = tempfile::tempdir().unwrap();
        let (first, claim) = RunDir::claim(dir.path()).unwrap();
        assert_eq!(claim, Claim::Free);
        match RunDir::claim(dir.path()).unwrap_err() {
            RunDirError::Busy { holder, .. } => {
                assert_eq!(holder.map(|h| h.pid), Some(std::process::id()));
                assert!(holder.unwrap().is_running());
            }
            other => panic!("{other}"),
        }
        drop(first);
        assert!(!dir.path().join(LOCK_FILE).exists());
        let (_again, claim) = RunDir::claim(dir.path()).unwrap();
        assert_eq!(claim, Claim::Free);
    }

    #[test]
    fn an_unheld_lock_file_is_taken_over_and_a_recycled_pid_is_not_its_holder() {
        let dir = tempfile::tempdir().unwrap();
        let me = Holder::me().unwrap();
        let recycled = Holder {
            start_ticks: me.start_ticks + 1,
            ..me
        };
        assert!(me.is_running());
        assert!(!recycled.is_running());
        std::fs::write(dir.path().join(LOCK_FILE), recycled.text()).unwrap();
        let (_run, claim) = RunDir::claim(dir.path()).unwrap();
        assert_eq!(
            claim,
            Claim::TakenOver {
                holder: Some(recycled)
            }
        );
    }

    #[test]
    fn earlier_files_are_set_aside_then_restored_or_removed_and_others_never_touched() {
        let dir = tempfile::tempdir().unwrap();
        let path = |name: &str| dir.path().join(name);
        std::fs::create_dir_all(path("replay")).unwrap();
        for name in ["trace.csv", "plot.png", "replay/diff.csv", "notes.txt"] {
            std::fs::write(path(name), "earlier").unwrap();
        }
        let (mut run, _) = RunDir::claim(dir.path()).unwrap();
        run.set_earlier_run_aside().unwrap();
        assert!(!path("trace.csv").exists() && !path("replay").exists());
        std::fs::write(path("trace.csv"), "refused").unwrap();
        run.restore_earlier_run().unwrap();
        for name in ["trace.csv", "plot.png", "replay/diff.csv", "notes.txt"] {
            assert_eq!(std::fs::read_to_string(path(name)).unwrap(), "earlier");
        }
        assert!(!path(EARLIER_DIR).exists());

        let (mut run, _) = RunDir::claim(dir.path()).unwrap();
        run.set_earlier_run_aside().unwrap();
        std::fs::write(path("trace.csv"), "this run").unwrap();
        let removed = run.remove_earlier_run().unwrap();
        assert_eq!(removed, ["plot.png", "replay/diff.csv"]);
        assert_eq!(
            std::fs::read_to_string(path("trace.csv")).unwrap(),
            "this run"
        );
        assert_eq!(
            std::fs::read_to_string(path("notes.txt")).unwrap(),
            "earlier"
        );
        assert!(!path("plot.png").exists() && !path(EARLIER_DIR).exists());
    }
}
