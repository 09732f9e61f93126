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
    pub fn service_name_text(&self, channel: &str) -> String {
        format!("imp/{}/{channel}", self.0)
    }

    pub fn service_name(&self, channel: &str) -> Result<ServiceName, BusError> {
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

/// The services of a system run's admission (`imp/<run-id>/<channel>`); the loop's are
/// `imp_loop_wire::LoopChannel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Participants of a system -> orchestrator: `SystemJoin`.
    SystemJoin,
    /// Orchestrator -> participants of a system: `Verdict`.
    SystemVerdict,
}

impl Channel {
    pub fn as_str(self) -> &'static str {
        match self {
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
        assert_eq!(
            run.service_name_text(Channel::SystemJoin.as_str()),
            "imp/abc-1/system_join"
        );
        assert_eq!(
            run.seat_service_name_text("sensor", SeatDirection::Outputs),
            "imp/abc-1/system/sensor/outputs"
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
