//! How a participant waits: for a tick deadline (realtime pacing) and for its next input sample.
//!
//! Measured on the 2-core build machine (docs/protocol.md, "Waiting"): a blocking iceoryx2 event
//! round trip costs ~75 µs, busy polling ~1.4 µs. Busy waiting is only affordable when it is
//! short, so the defaults sleep whenever the next deadline is known and spin only near it.

use imp_schemas::Pacing;

use crate::clock::{monotonic_ns, sleep_until_ns};

/// Waiting strategy of one participant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Poll without pause: lowest latency, burns a whole core.
    Spin,
    /// Poll [`SPIN_POLLS`] times, then `sched_yield` between polls: lets the other processes of
    /// the run share a core, still µs latency. Default for afap.
    SpinYield,
    /// Sleep until [`WaitSettings::spin_margin_us`] before the next tick deadline, then spin-yield:
    /// µs precision at a small CPU cost. Default for realtime.
    SleepSpin,
    /// Block on the run's iceoryx2 event services: no busy CPU at all, ~75 µs per hop.
    Event,
}

/// Polls before a spin-yield wait starts yielding the core (~10-20 µs of spinning).
pub const SPIN_POLLS: u32 = 200;

impl WaitStrategy {
    pub const ALL: [WaitStrategy; 4] = [
        WaitStrategy::Spin,
        WaitStrategy::SpinYield,
        WaitStrategy::SleepSpin,
        WaitStrategy::Event,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            WaitStrategy::Spin => "spin",
            WaitStrategy::SpinYield => "spin-yield",
            WaitStrategy::SleepSpin => "sleep-spin",
            WaitStrategy::Event => "event",
        }
    }

    /// The default for a pacing mode (see the type's variants for why).
    pub fn default_for(pacing: Pacing) -> WaitStrategy {
        match pacing {
            Pacing::Realtime => WaitStrategy::SleepSpin,
            Pacing::Afap => WaitStrategy::SpinYield,
        }
    }
}

impl core::fmt::Display for WaitStrategy {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::str::FromStr for WaitStrategy {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        WaitStrategy::ALL
            .into_iter()
            .find(|s| s.as_str() == text)
            .ok_or_else(|| {
                let names: Vec<&str> = WaitStrategy::ALL.iter().map(|s| s.as_str()).collect();
                format!("unknown wait strategy {text:?}; expected one of {names:?}")
            })
    }
}

/// A command-line wait choice: `auto` (`None`: [`WaitStrategy::default_for`] the pacing) or a
/// strategy name.
pub fn parse_wait_choice(text: &str) -> Result<Option<WaitStrategy>, String> {
    match text {
        "auto" => Ok(None),
        other => other.parse().map(Some),
    }
}

/// A participant's waiting setting, before the run's pacing is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaitSettings {
    /// `None` = [`WaitStrategy::default_for`] the pacing announced at Start.
    pub strategy: Option<WaitStrategy>,
    /// How long before a deadline a sleeping strategy wakes up to spin [µs].
    pub spin_margin_us: u64,
}

/// Sleep overshoot on a loaded 2-core machine stays below this with 1 ns timer slack.
pub const DEFAULT_SPIN_MARGIN_US: u64 = 30;

impl Default for WaitSettings {
    fn default() -> Self {
        WaitSettings {
            strategy: None,
            spin_margin_us: DEFAULT_SPIN_MARGIN_US,
        }
    }
}

/// A resolved [`WaitSettings`].
#[derive(Debug, Clone, Copy)]
pub struct Waiter {
    pub strategy: WaitStrategy,
    spin_margin_ns: u64,
}

impl Waiter {
    pub fn new(settings: WaitSettings, pacing: Pacing) -> Waiter {
        Waiter {
            strategy: settings
                .strategy
                .unwrap_or_else(|| WaitStrategy::default_for(pacing)),
            spin_margin_ns: settings.spin_margin_us * 1000,
        }
    }

    /// Returns at `deadline_ns` (never earlier).
    pub fn until(&self, deadline_ns: u64) {
        match self.strategy {
            WaitStrategy::Event => sleep_until_ns(deadline_ns),
            WaitStrategy::Spin | WaitStrategy::SpinYield | WaitStrategy::SleepSpin => {
                self.nap_before(deadline_ns);
                let mut polls = 0;
                while monotonic_ns() < deadline_ns {
                    self.backoff(polls);
                    polls += 1;
                }
            }
        }
    }

    /// Sleeping strategies sleep until just before `expected_ns`, when the next input is due;
    /// spinning strategies return at once.
    pub fn nap_before(&self, expected_ns: u64) {
        let sleeps = matches!(self.strategy, WaitStrategy::SleepSpin | WaitStrategy::Event);
        let wake_ns = expected_ns.saturating_sub(self.spin_margin_ns);
        if sleeps && monotonic_ns() < wake_ns {
            sleep_until_ns(wake_ns);
        }
    }

    /// One pause between two unsuccessful polls; `polls` counts them in the current wait.
    pub fn backoff(&self, polls: u32) {
        if self.strategy == WaitStrategy::Spin || polls < SPIN_POLLS {
            core::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for s in WaitStrategy::ALL {
            assert_eq!(s.as_str().parse::<WaitStrategy>(), Ok(s));
        }
        assert!("busy".parse::<WaitStrategy>().is_err());
    }

    #[test]
    fn every_strategy_waits_until_the_deadline() {
        for strategy in WaitStrategy::ALL {
            let settings = WaitSettings {
                strategy: Some(strategy),
                ..WaitSettings::default()
            };
            let waiter = Waiter::new(settings, Pacing::Realtime);
            let deadline = monotonic_ns() + 1_000_000;
            waiter.until(deadline);
            assert!(monotonic_ns() >= deadline, "{strategy}");
        }
    }
}
