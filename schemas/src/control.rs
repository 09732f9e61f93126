//! How a run is paced and why it ended: the values both wires carry (the loop's Start and Stop,
//! a system run's seats).

/// How ticks are scheduled. The one pacing type of the project: on the wire as `u32`, in
/// scenario files and on command lines as `realtime` / `afap`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
#[repr(u32)]
pub enum Pacing {
    /// As fast as possible: tick k+1 starts as soon as every participant has answered tick k.
    Afap = 0,
    /// Tick k starts at `epoch_ns + k * dt_ns` on CLOCK_MONOTONIC.
    #[default]
    Realtime = 1,
}

impl Pacing {
    pub const ALL: [Pacing; 2] = [Pacing::Realtime, Pacing::Afap];

    pub fn as_str(self) -> &'static str {
        match self {
            Pacing::Realtime => "realtime",
            Pacing::Afap => "afap",
        }
    }
}

impl core::fmt::Display for Pacing {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::str::FromStr for Pacing {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Pacing::ALL
            .into_iter()
            .find(|p| p.as_str() == text)
            .ok_or_else(|| format!("unknown pacing {text:?}; expected realtime or afap"))
    }
}

/// Why the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum StopReason {
    Completed = 1,
    Interrupted = 2,
    ParticipantLost = 3,
    Stalled = 4,
    Error = 5,
}

impl StopReason {
    pub fn from_wire(value: u32) -> StopReason {
        match value {
            1 => StopReason::Completed,
            2 => StopReason::Interrupted,
            3 => StopReason::ParticipantLost,
            4 => StopReason::Stalled,
            _ => StopReason::Error,
        }
    }
}
