//! Everything that ends one side of a link, each naming the link where it matters.

use imp_bus::BusError;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{0}")]
    BadInput(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("{link}: no message from the {side} side for {silent_ms} ms (process, host or network gone)")]
    Silent {
        link: String,
        side: &'static str,
        silent_ms: u64,
    },
    #[error("{link}: the {side} side's zenoh session ended (process gone or connection closed)")]
    Closed { link: String, side: &'static str },
    #[error("{link}: refused by the {side} side: {why}")]
    Refused {
        link: String,
        side: &'static str,
        why: String,
    },
    #[error("{link}: the far side reports: {why}")]
    RemoteLost { link: String, why: String },
    /// The far side, or the participant it started, refused its own input before joining.
    #[error("{link}: the far side refuses its input: {why}")]
    RemoteBadInput { link: String, why: String },
    #[error("{link}: the near side ended the run: {why}")]
    NearLost { link: String, why: String },
    #[error("{0}")]
    Participant(String),
    #[error("timed out: {0}")]
    Timeout(String),
    #[error("link protocol: {0}")]
    Protocol(String),
    #[error("bus: {0}")]
    Bus(#[from] BusError),
}

impl LinkError {
    /// The process exit code: 2 bad input, 128 + signal after SIGINT/SIGTERM, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            LinkError::BadInput(_)
            | LinkError::RemoteBadInput { .. }
            | LinkError::Bus(BusError::InvalidRunId(_)) => 2,
            LinkError::Bus(BusError::Terminated(signal)) => 128 + signal,
            _ => 1,
        }
    }
}
