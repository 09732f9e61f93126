//! `run.mcap`: every sample that crossed the bus during a run, in an MCAP file that Foxglove,
//! PlotJuggler and the `mcap` tools open without this program.
//!
//! One channel per bus service ([`Topic`]), each message the protobuf form of the wire sample
//! ([`proto`]) with its schema embedded as a `FileDescriptorSet`; `sequence` is the tick (mod
//! 2^32) for state and command, a per-channel count for the others; `log_time` is the sample's
//! own publish time. A `run` metadata record ([`RunMetadata`]) written before the first message
//! holds what is needed to re-run; a `summary` record at the end holds the run's summary.
//! Format, channels and the crash-safety bound: docs/recording.md. A system run of any
//! participants is recorded by [`SystemRecorder`] instead: one channel per participant.

mod metadata;
pub mod proto;
mod reader;
mod size;
mod system;
mod writer;

pub use metadata::{MachineInfo, RunMetadata, RunMode, RUN_METADATA, SUMMARY_METADATA};
pub use reader::{ChannelStats, Recording, Stamped};
pub use size::RecordingSize;
pub use system::{RecordedParticipant, RecordedPort, SystemRecorder, SystemRecording, SystemRow};
pub use writer::{Recorder, BATCH_STATES, HAND_OVER_INTERVAL, MAX_BATCH_STATES, MAX_LOST_TICKS};

/// Message and schema encoding of every channel.
pub const ENCODING: &str = "protobuf";

/// The bus services a recording has one channel each for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    State,
    Command,
    Control,
    Hello,
    Verdict,
}

impl Topic {
    pub const ALL: [Topic; 5] = [
        Topic::State,
        Topic::Command,
        Topic::Control,
        Topic::Hello,
        Topic::Verdict,
    ];

    /// Channel topic in the recording.
    pub fn name(self) -> &'static str {
        match self {
            Topic::State => "/imp/state",
            Topic::Command => "/imp/command",
            Topic::Control => "/imp/control",
            Topic::Hello => "/imp/hello",
            Topic::Verdict => "/imp/verdict",
        }
    }

    /// Fully qualified protobuf message name (the channel's schema name).
    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::State => "imp.StateSample",
            Topic::Command => "imp.CommandSample",
            Topic::Control => "imp.ControlSample",
            Topic::Hello => "imp.Hello",
            Topic::Verdict => "imp.Verdict",
        }
    }

    fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|topic| topic.name() == name)
    }
}

/// Why a recording could not be written or read. Reading errors say what is wrong and where.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// Writing failed; `reason` says why and which ticks the file keeps.
    #[error("writing {path}: {reason}")]
    Write { path: String, reason: String },
    #[error("{path}: not a recording of this program: {reason}")]
    Foreign { path: String, reason: String },
    #[error("{path}: recorded with schema version {found}, this program speaks {expected}")]
    SchemaVersion {
        path: String,
        found: u32,
        expected: u32,
    },
    #[error("{path}: {reason}")]
    Corrupt { path: String, reason: String },
    #[error("{path}: truncated: {reason}")]
    Truncated { path: String, reason: String },
    #[error("{0}")]
    Invalid(String),
}

impl RecordingError {
    /// The message without the path, for an error raised again.
    fn reason(&self) -> String {
        match self {
            RecordingError::Write { reason, .. } => reason.clone(),
            other => other.to_string(),
        }
    }
}

#[cfg(test)]
mod tests;
