//! Removes what dead processes left in shared memory (their nodes and, with them, their ports
//! in every service), before a run starts and after one in which a participant died.

use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, SystemTime};

use iceoryx2::prelude::*;

/// How long one cleanup may take. It takes milliseconds; longer means it is stuck (below).
const CLEANUP_DEADLINE: Duration = Duration::from_secs(2);

/// A shared-memory file younger than this may still be in the middle of its creation.
const HALF_MADE_AGE: Duration = Duration::from_secs(1);

/// Removes the stale resources of every dead iceoryx2 node on this machine; returns how many.
///
/// A process killed between creating a connection's shared memory and sizing it leaves an
/// empty, write-only file, and iceoryx2 0.10's cleanup waits for that file to be sized, for
/// ever. So the cleanup runs on a thread of its own; if it is not done by the deadline, the
/// empty connection files older than a second are removed (what iceoryx2 does itself with a
/// connection whose creation never finished) and the cleanup, which then goes on, is waited
/// for once more.
pub fn remove_dead_nodes() -> usize {
    let (done, result) = mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name("imp-cleanup".into())
        .spawn(move || {
            let _ = done.send(remove_dead_nodes_now());
        });
    if spawned.is_err() {
        return 0;
    }
    if let Ok(removed) = result.recv_timeout(CLEANUP_DEADLINE) {
        return removed;
    }
    let files = remove_half_made_connections(Path::new("/dev/shm"));
    eprintln!(
        "warning: cleaning up after dead iceoryx2 nodes took over {CLEANUP_DEADLINE:?}: removed \
         {files} empty connection file(s) a killed process left half made"
    );
    result.recv_timeout(CLEANUP_DEADLINE).unwrap_or(0)
}

fn remove_dead_nodes_now() -> usize {
    let mut removed = 0;
    // A listing failure only means there is nothing we may clean; the run can still go ahead.
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(dead) = state {
            if dead.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        CallbackProgression::Continue
    });
    removed
}

/// Removes the iceoryx2 connection files in `dir` (POSIX shared memory) that are empty and
/// older than [`HALF_MADE_AGE`]; returns how many.
fn remove_half_made_connections(dir: &Path) -> usize {
    let config = Config::global_config();
    let prefix = config.global.prefix.to_string();
    let suffix = config.global.service.connection_suffix.to_string();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|entry| {
            let name = entry.file_name().to_string_lossy().into_owned();
            let half_made = entry.metadata().is_ok_and(|meta| {
                meta.len() == 0
                    && meta.modified().is_ok_and(|at| {
                        SystemTime::now()
                            .duration_since(at)
                            .is_ok_and(|age| age > HALF_MADE_AGE)
                    })
            });
            name.starts_with(&prefix) && name.ends_with(&suffix) && half_made
        })
        .filter(|entry| std::fs::remove_file(entry.path()).is_ok())
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_old_empty_connection_files_of_iceoryx2_are_half_made() {
        let dir = tempfile::tempdir().unwrap();
        let prefix = Config::global_config().global.prefix.to_string();
        let old = SystemTime::now() - Duration::from_secs(5);
        let files = [
            (format!("{prefix}a.connection"), 0, true),  // removed
            (format!("{prefix}b.connection"), 0, false), // young: maybe being created
            (format!("{prefix}c.connection"), 16, true), // sized: a connection in use
            (format!("{prefix}d.dynamic"), 0, true),     // not a connection
            ("other.connection".to_string(), 0, true),   // not iceoryx2's
        ];
        for (name, bytes, aged) in &files {
            let file = std::fs::File::create(dir.path().join(name)).unwrap();
            file.set_len(*bytes).unwrap();
            if *aged {
                file.set_modified(old).unwrap();
            }
        }
        assert_eq!(remove_half_made_connections(dir.path()), 1);
        let left: Vec<bool> = files
            .iter()
            .map(|(name, ..)| dir.path().join(name).exists())
            .collect();
        assert_eq!(left, [false, true, true, true, true]);
    }
}
