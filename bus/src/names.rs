//! Service names of one run: `imp/<run-id>/<channel>`.

use iceoryx2::prelude::ServiceName;

use crate::BusError;

/// Identifies one run; every service of the run lives under `imp/<run-id>/`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunId(String);

impl RunId {
    pub fn new(id: &str) -> Result<RunId, BusError> {
        let valid_char = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
        if id.is_empty() || id.len() > 64 || !id.chars().all(valid_char) {
            return Err(BusError::InvalidRunId(id.to_string()));
        }
        Ok(RunId(id.to_string()))
    }

    /// A fresh id, unique on this machine: process id plus the monotonic clock.
    pub fn generate() -> RunId {
        RunId(format!(
            "run-{}-{:x}",
            std::process::id(),
            crate::clock::monotonic_ns()
        ))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// `imp/<run-id>/<channel>`.
    pub fn service_name_text(&self, channel: Channel) -> String {
        format!("imp/{}/{}", self.0, channel.as_str())
    }

    pub fn service_name(&self, channel: Channel) -> Result<ServiceName, BusError> {
        let text = self.service_name_text(channel);
        ServiceName::new(&text).map_err(|e| BusError::iceoryx(format!("service name {text}"), e))
    }
}

impl core::fmt::Display for RunId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

/// One service of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Participants -> orchestrator: `Hello` (frozen layout).
    Hello,
    /// Orchestrator -> participants: `Verdict` (frozen layout).
    Verdict,
    /// Orchestrator -> participants: `ControlSample` (start, stop, heartbeat).
    Control,
    /// Plant -> controller, orchestrator: `StateSample`.
    State,
    /// Controller -> plant, orchestrator: `CommandSample`.
    Command,
    /// Event: "a state sample was published" (for participants that block instead of poll).
    StateReady,
    /// Event: "a command sample was published".
    CommandReady,
}

impl Channel {
    pub fn as_str(self) -> &'static str {
        match self {
            Channel::Hello => "hello",
            Channel::Verdict => "verdict",
            Channel::Control => "control",
            Channel::State => "state",
            Channel::Command => "command",
            Channel::StateReady => "state_ready",
            Channel::CommandReady => "command_ready",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_prefixed_by_the_run() {
        let run = RunId::new("abc-1").unwrap();
        assert_eq!(run.service_name_text(Channel::State), "imp/abc-1/state");
        assert_eq!(
            run.service_name_text(Channel::CommandReady),
            "imp/abc-1/command_ready"
        );
    }

    #[test]
    fn rejects_separators_and_empty_ids() {
        assert!(RunId::new("").is_err());
        assert!(RunId::new("a/b").is_err());
        assert!(RunId::new(&"x".repeat(65)).is_err());
        assert_ne!(RunId::generate(), RunId::generate());
    }
}
