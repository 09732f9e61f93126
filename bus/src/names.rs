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
        service_name(self.service_name_text(channel))
    }

    /// `imp/<run-id>/system/<participant>/<direction>`: one system participant's inputs or
    /// outputs.
    pub fn seat_service_name_text(&self, participant: &str, direction: SeatDirection) -> String {
        format!("imp/{}/system/{participant}/{}", self.0, direction.as_str())
    }

    pub fn seat_service_name(
        &self,
        participant: &str,
        direction: SeatDirection,
    ) -> Result<ServiceName, BusError> {
        service_name(self.seat_service_name_text(participant, direction))
    }
}

fn service_name(text: String) -> Result<ServiceName, BusError> {
    ServiceName::new(&text).map_err(|e| BusError::iceoryx(format!("service name {text}"), e))
}

/// The two services of one system participant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeatDirection {
    /// Orchestrator -> participant: its input values, with the step order.
    Inputs,
    /// Participant -> orchestrator: its output values.
    Outputs,
}

impl SeatDirection {
    pub fn as_str(self) -> &'static str {
        match self {
            SeatDirection::Inputs => "inputs",
            SeatDirection::Outputs => "outputs",
        }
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
    /// Participants of a system -> orchestrator: `SystemJoin`.
    SystemJoin,
    /// Orchestrator -> participants of a system: `Verdict`.
    SystemVerdict,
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
            Channel::SystemJoin => "system_join",
            Channel::SystemVerdict => "system_verdict",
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
        assert_eq!(
            run.seat_service_name_text("valve", SeatDirection::Outputs),
            "imp/abc-1/system/valve/outputs"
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
