//! Everything that can end a participant's run early.

use imp_schemas::StopReason;

#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("invalid run id {0:?}: use 1-64 characters from [A-Za-z0-9_-]")]
    InvalidRunId(String),
    /// The run's services exist already: another run uses this id (`pids`: the live processes
    /// attached to its first service, its orchestrator among them).
    #[error(
        "run id {run_id:?} is in use by {}; choose another --run-id or let that run end",
        match pids.as_slice() {
            [] => "another run".to_string(),
            [pid] => format!("pid {pid}"),
            pids => format!("pids {}", pids.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")),
        }
    )]
    RunIdInUse { run_id: String, pids: Vec<u32> },
    /// An iceoryx2 call failed; `what` says which one and on which service.
    #[error("iceoryx2: {what}")]
    Iceoryx { what: String },
    #[error("refused by the orchestrator: {0}")]
    Refused(String),
    #[error("timed out: {0}")]
    Timeout(String),
    #[error("{0}; assuming it is gone")]
    OrchestratorLost(String),
    #[error("the orchestrator stopped the run ({0:?})")]
    Stopped(StopReason),
    #[error("terminated by {}", crate::signals::signal_name(*.0))]
    Terminated(i32),
    #[error("protocol violation: {0}")]
    Protocol(String),
    /// A system participant's model failed (the message names the participant and the tick).
    #[error("{0}")]
    Step(String),
}

impl BusError {
    /// Wraps an iceoryx2 error with what we were doing.
    pub fn iceoryx(context: impl core::fmt::Display, error: impl core::fmt::Debug) -> BusError {
        BusError::Iceoryx {
            what: format!("{context}: {error:?}"),
        }
    }
}
