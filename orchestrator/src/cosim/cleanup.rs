//! Removes what crashed runs left in shared memory, before a new run starts.

use iceoryx2::prelude::*;

/// Removes the stale resources of every dead iceoryx2 node on this machine; returns how many.
pub fn remove_dead_nodes() -> usize {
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
