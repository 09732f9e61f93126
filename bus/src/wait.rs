//! How a participant waits: for a tick deadline (realtime pacing) and for its next input sample.
//!
//! Measured on the 2-core build machine (docs/protocol.md, "Waiting"): a blocking iceoryx2 event
//! round trip costs ~75 µs, busy polling ~1.4 µs. Busy waiting is only affordable when it is
//! short, so the defaults sleep whenever the next deadline is known and spin only near it.

use imp_schemas::Pacing;

use crate::clock::{monotonic_ns, process_cpu_s, sleep_until_ns};

/// Waiting strategy of one participant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Poll without pause: lowest latency, burns a whole core.
    Spin,
    /// Poll [`SPIN_POLLS`] times, then `sched_yield` between polls: lets the other processes of
    /// the run share a core, still µs latency. Default for afap.
    SpinYield,
    /// Sleep until [`WaitSettings::spin_margin`] before the next tick deadline, then spin-yield:
    /// µs precision at a small CPU cost. Default for realtime.
    SleepSpin,
    /// Block on the run's iceoryx2 event services: no busy CPU at all, ~75 µs per hop.
    Event,
}

/// Polls before a spin-yield wait starts yielding the core (~10-20 µs of spinning), unless
/// [`Waiter::sharing_cores_with`] says the run has more pollers than cores.
pub const SPIN_POLLS: u32 = 200;

/// Under a realtime policy an input wait sleeps this long between polls once its
/// [`SPIN_POLLS`] are spent: `sched_yield` would give the core to realtime threads only, and a
/// `SCHED_FIFO` poller whose input is late (a stopped or starved peer) would keep every
/// ordinary process off its core until the kernel's realtime throttling steps in.
pub const REALTIME_POLL_SLEEP: std::time::Duration = std::time::Duration::from_micros(20);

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

/// How long before a known deadline a sleeping strategy wakes up to spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpinMargin {
    /// A fixed margin [µs].
    Fixed { us: u64 },
    /// Measured while running: the [`AUTO_MARGIN_PERCENTILE`] of this process's own wake-up
    /// overshoot, at most [`AUTO_MARGIN_MAX_PERIOD_FRACTION`] of the bus step.
    Auto,
}

/// Sleep overshoot on a loaded 2-core machine stays below this with 1 ns timer slack.
pub const DEFAULT_SPIN_MARGIN_US: u64 = 30;

/// The share of wake-ups an auto margin covers: with the margin at the 99th percentile of the
/// overshoot, 1 wake-up in 100 still ends after the deadline it spins for.
pub const AUTO_MARGIN_PERCENTILE: f64 = 0.99;

/// An auto margin never exceeds this fraction of the bus step, so spinning costs at most this
/// share of a core however badly the machine wakes sleepers.
pub const AUTO_MARGIN_MAX_PERIOD_FRACTION: f64 = 0.25;

/// Wake-ups measured before an auto margin leaves its start value [`DEFAULT_SPIN_MARGIN_US`].
pub const AUTO_MARGIN_WARM_UP: u64 = 32;

impl Default for SpinMargin {
    fn default() -> Self {
        SpinMargin::Fixed {
            us: DEFAULT_SPIN_MARGIN_US,
        }
    }
}

impl core::fmt::Display for SpinMargin {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SpinMargin::Fixed { us } => write!(f, "{us}"),
            SpinMargin::Auto => f.write_str("auto"),
        }
    }
}

impl core::str::FromStr for SpinMargin {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "auto" => Ok(SpinMargin::Auto),
            number => number
                .parse()
                .map(|us| SpinMargin::Fixed { us })
                .map_err(|_| format!("spin margin {text:?}: expected `auto` or whole µs")),
        }
    }
}

/// The most a sleeping strategy spins before a deadline: [`AUTO_MARGIN_MAX_PERIOD_FRACTION`] of
/// the bus step `period_ns` [µs].
fn max_margin_us(period_ns: u64) -> u64 {
    (period_ns as f64 * AUTO_MARGIN_MAX_PERIOD_FRACTION / 1000.0).floor() as u64
}

/// A participant's waiting setting, before the run's pacing is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WaitSettings {
    /// `None` = [`WaitStrategy::default_for`] the pacing announced at Start.
    pub strategy: Option<WaitStrategy>,
    /// How long before a deadline a sleeping strategy wakes up to spin.
    pub spin_margin: SpinMargin,
}

/// The auto margin's record of this process's wake-up overshoot: 1 µs bins from 0 to the bound,
/// the last bin holding everything later.
#[derive(Debug, Clone)]
struct OvershootHistogram {
    bins_us: Vec<u64>,
    wake_ups: u64,
}

impl OvershootHistogram {
    fn new(bound_us: u64) -> Self {
        OvershootHistogram {
            bins_us: vec![0; bound_us as usize + 1],
            wake_ups: 0,
        }
    }

    fn record(&mut self, overshoot_ns: u64) {
        let last = self.bins_us.len() - 1;
        self.bins_us[((overshoot_ns / 1000) as usize).min(last)] += 1;
        self.wake_ups += 1;
    }

    /// Upper edge of the bin holding the `quantile` [µs] (the bound if it is beyond it).
    fn quantile_us(&self, quantile: f64) -> u64 {
        let rank = (quantile * self.wake_ups as f64).ceil() as u64;
        let mut seen = 0;
        for (us, count) in self.bins_us.iter().enumerate() {
            seen += count;
            if seen >= rank.max(1) {
                return (us as u64 + 1).min(self.bins_us.len() as u64 - 1);
            }
        }
        self.bins_us.len() as u64 - 1
    }
}

/// What an auto margin settled on, for the participant's end-of-run line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoMarginReport {
    pub margin_us: u64,
    pub bound_us: u64,
    pub wake_ups: u64,
    pub overshoot_p50_us: u64,
    pub overshoot_p99_us: u64,
    /// CPU time of this process since Start [s].
    pub cpu_s: f64,
}

impl core::fmt::Display for AutoMarginReport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        // A percentile at the bound lies in the top bins, which hold everything later: say so.
        let overshoot = |us: u64| match us >= self.bound_us {
            true => format!("≥ {} µs", self.bound_us.saturating_sub(1)),
            false => format!("{us} µs"),
        };
        write!(
            f,
            "spin margin auto settled at {} µs (bound {} µs) over {} wake-ups, overshoot p50 {} \
             p99 {}; CPU {:.3} s",
            self.margin_us,
            self.bound_us,
            self.wake_ups,
            overshoot(self.overshoot_p50_us),
            overshoot(self.overshoot_p99_us),
            self.cpu_s
        )
    }
}

/// A resolved [`WaitSettings`].
#[derive(Debug, Clone)]
pub struct Waiter {
    pub strategy: WaitStrategy,
    /// The thread that waits runs under `SCHED_FIFO` or `SCHED_RR` (see [`Waiter::backoff`]).
    realtime_policy: bool,
    spin_margin_ns: u64,
    /// Present for [`SpinMargin::Auto`].
    auto: Option<OvershootHistogram>,
    cpu_at_start_s: f64,
    /// Unsuccessful polls of one wait that spin before [`Waiter::backoff`] yields or sleeps.
    spin_polls: u32,
}

impl Waiter {
    /// `period_ns`: the bus step, which bounds an auto margin (and, for a thread under a
    /// realtime policy, every margin: such a spin keeps ordinary processes off the core).
    pub fn new(settings: WaitSettings, pacing: Pacing, period_ns: u64) -> Waiter {
        let realtime_policy = crate::realtime::runs_realtime();
        let (spin_margin_us, auto) = match settings.spin_margin {
            SpinMargin::Fixed { us } if realtime_policy && period_ns > 0 => {
                (us.min(max_margin_us(period_ns)), None)
            }
            SpinMargin::Fixed { us } => (us, None),
            SpinMargin::Auto => {
                let bound_us = max_margin_us(period_ns);
                (
                    DEFAULT_SPIN_MARGIN_US.min(bound_us),
                    Some(OvershootHistogram::new(bound_us)),
                )
            }
        };
        Waiter {
            strategy: settings
                .strategy
                .unwrap_or_else(|| WaitStrategy::default_for(pacing)),
            realtime_policy,
            spin_margin_ns: spin_margin_us * 1000,
            auto,
            cpu_at_start_s: process_cpu_s(),
            spin_polls: SPIN_POLLS,
        }
    }

    /// Returns at `deadline_ns` (never earlier).
    pub fn until(&mut self, deadline_ns: u64) {
        match self.strategy {
            WaitStrategy::Event => sleep_until_ns(deadline_ns),
            // The nap leaves at most the margin, which a realtime thread spins through: a
            // sleep between polls would overshoot the deadline.
            WaitStrategy::SleepSpin if self.realtime_policy => {
                self.nap_before(deadline_ns);
                while monotonic_ns() < deadline_ns {
                    core::hint::spin_loop();
                }
            }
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
    /// spinning strategies return at once. An auto margin learns from how late the sleep ended.
    pub fn nap_before(&mut self, expected_ns: u64) {
        let sleeps = matches!(self.strategy, WaitStrategy::SleepSpin | WaitStrategy::Event);
        let wake_ns = expected_ns.saturating_sub(self.spin_margin_ns);
        if sleeps && monotonic_ns() < wake_ns {
            sleep_until_ns(wake_ns);
            self.learn(monotonic_ns().saturating_sub(wake_ns));
        }
    }

    /// An auto margin records one wake-up `overshoot_ns` late and moves to the new percentile.
    fn learn(&mut self, overshoot_ns: u64) {
        if let Some(histogram) = &mut self.auto {
            histogram.record(overshoot_ns);
            if histogram.wake_ups >= AUTO_MARGIN_WARM_UP {
                self.spin_margin_ns = histogram.quantile_us(AUTO_MARGIN_PERCENTILE) * 1000;
            }
        }
    }

    /// One pause between two unsuccessful polls; `polls` counts them in the current wait.
    /// After the wait's spin polls ([`SPIN_POLLS`], none once [`Waiter::sharing_cores_with`]
    /// found more pollers than cores): `sched_yield`, or under a realtime policy a
    /// [`REALTIME_POLL_SLEEP`], so that the spin of a realtime thread stays bounded. `spin`
    /// spins on, as asked (a realtime priority is never its default).
    pub fn backoff(&self, polls: u32) {
        match self.strategy {
            WaitStrategy::Spin => core::hint::spin_loop(),
            _ if polls < self.spin_polls => core::hint::spin_loop(),
            _ if self.realtime_policy => std::thread::sleep(REALTIME_POLL_SLEEP),
            _ => std::thread::yield_now(),
        }
    }

    /// For a wait among `processes` that poll at the same time, e.g. a system run's
    /// participants and its orchestrator: where they outnumber the cores, a wait yields at its
    /// first unsuccessful poll instead of spinning first. A spinner then holds a core that the
    /// process with the run's next move is queued for; `sched_yield` hands it over at once.
    /// Measured on 2 cores (docs/performance.md, "Systems on the bus"): a system of two
    /// participants went from ~55 to ~10 µs a tick, while the loop (two pollers, the
    /// orchestrator asleep) keeps spinning first, which is 20-30 % faster there. Under a realtime
    /// policy the spin stays: a yield would hand the core to realtime threads only.
    pub fn sharing_cores_with(mut self, processes: usize) -> Waiter {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if processes > cores && !self.realtime_policy {
            self.spin_polls = 0;
        }
        self
    }

    /// The margin in force [µs].
    pub fn spin_margin_us(&self) -> u64 {
        self.spin_margin_ns / 1000
    }

    /// What an auto margin settled on (`None` for a fixed margin).
    pub fn auto_margin_report(&self) -> Option<AutoMarginReport> {
        self.auto.as_ref().map(|histogram| AutoMarginReport {
            margin_us: self.spin_margin_us(),
            bound_us: histogram.bins_us.len() as u64 - 1,
            wake_ups: histogram.wake_ups,
            overshoot_p50_us: histogram.quantile_us(0.5),
            overshoot_p99_us: histogram.quantile_us(0.99),
            cpu_s: process_cpu_s() - self.cpu_at_start_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wait_among_more_pollers_than_cores_yields_at_its_first_miss() {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let waiter = || Waiter::new(WaitSettings::default(), Pacing::Afap, 0);
        assert_eq!(waiter().spin_polls, SPIN_POLLS);
        assert_eq!(waiter().sharing_cores_with(cores).spin_polls, SPIN_POLLS);
        assert_eq!(waiter().sharing_cores_with(cores + 1).spin_polls, 0);
    }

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
            let mut waiter = Waiter::new(settings, Pacing::Realtime, 1_000_000);
            let deadline = monotonic_ns() + 1_000_000;
            waiter.until(deadline);
            assert!(monotonic_ns() >= deadline, "{strategy}");
        }
    }

    #[test]
    fn under_sched_fifo_a_margin_is_capped_and_a_late_input_is_waited_for_asleep() {
        let permitted = crate::realtime::permitted_fifo_priority(1);
        let Ok(priority) = permitted else {
            eprintln!("SCHED_FIFO not permitted here, nothing to check: {permitted:?}");
            return;
        };
        std::thread::spawn(move || {
            let applied = crate::realtime::RealtimeSettings {
                priority: Some(priority),
                ..Default::default()
            }
            .apply();
            assert!(applied[0].result.is_ok(), "{}", applied[0]);
            let settings = WaitSettings {
                strategy: Some(WaitStrategy::SleepSpin),
                spin_margin: SpinMargin::Fixed { us: 60 },
            };
            // 10 kHz: a quarter of the 100 µs step.
            let mut waiter = Waiter::new(settings, Pacing::Realtime, 100_000);
            assert_eq!(waiter.spin_margin_us(), 25);
            let deadline = monotonic_ns() + 1_000_000;
            waiter.until(deadline);
            assert!(monotonic_ns() >= deadline);
            // An input that never comes: after its spin, every poll sleeps at least
            // REALTIME_POLL_SLEEP, so 50 ms hold at most that many polls (a spin or a yield
            // would poll millions of times). A sleep only grows under load, so the bound holds
            // on a busy machine too.
            let began = monotonic_ns();
            let mut polls: u32 = 0;
            while monotonic_ns() < began + 50_000_000 {
                waiter.backoff(polls);
                polls += 1;
            }
            let sleeping = (50_000_000 / REALTIME_POLL_SLEEP.as_nanos()) as u32 + 1;
            assert!(
                polls <= SPIN_POLLS + sleeping,
                "{polls} polls in 50 ms: the wait spun instead of sleeping"
            );
        })
        .join()
        .unwrap();
    }

    #[test]
    fn spin_margin_parses_auto_and_whole_microseconds() {
        assert_eq!("auto".parse(), Ok(SpinMargin::Auto));
        assert_eq!("120".parse(), Ok(SpinMargin::Fixed { us: 120 }));
        assert!("1.5".parse::<SpinMargin>().is_err());
        assert_eq!(SpinMargin::Auto.to_string(), "auto");
    }

    #[test]
    fn histogram_quantiles_are_bin_upper_edges_capped_at_the_bound() {
        let mut histogram = OvershootHistogram::new(250);
        // 98 wake-ups 40.x µs late, 2 beyond the bound: p50 in the 40 µs bin, p99 at the bound.
        for _ in 0..98 {
            histogram.record(40_300);
        }
        histogram.record(2_000_000);
        histogram.record(900_000);
        assert_eq!(histogram.quantile_us(0.5), 41);
        assert_eq!(histogram.quantile_us(0.98), 41);
        assert_eq!(histogram.quantile_us(0.99), 250);
    }

    #[test]
    fn an_auto_margin_moves_to_the_overshoot_percentile_after_the_warm_up() {
        let settings = WaitSettings {
            strategy: Some(WaitStrategy::SleepSpin),
            spin_margin: SpinMargin::Auto,
        };
        // Bound: a quarter of a 1 ms step.
        let mut waiter = Waiter::new(settings, Pacing::Realtime, 1_000_000);
        assert_eq!(waiter.spin_margin_us(), DEFAULT_SPIN_MARGIN_US);
        // 100 µs late on every wake-up, one in 50 even 180 µs: p99 is in the 180 µs bin.
        for wake_up in 0..AUTO_MARGIN_WARM_UP - 1 {
            waiter.learn(if wake_up % 50 == 49 { 180_500 } else { 100_200 });
            assert_eq!(waiter.spin_margin_us(), DEFAULT_SPIN_MARGIN_US);
        }
        for wake_up in AUTO_MARGIN_WARM_UP - 1..200 {
            waiter.learn(if wake_up % 50 == 49 { 180_500 } else { 100_200 });
        }
        let report = waiter.auto_margin_report().unwrap();
        assert_eq!(report.margin_us, 181);
        assert_eq!((report.overshoot_p50_us, report.bound_us), (101, 250));
        assert!(
            report
                .to_string()
                .contains("overshoot p50 101 µs p99 181 µs"),
            "{report}"
        );
        // Wake-ups later than the bound hold the margin at the bound.
        for _ in 0..100 {
            waiter.learn(5_000_000);
        }
        assert_eq!(waiter.spin_margin_us(), 250);
        let report = waiter.auto_margin_report().unwrap();
        assert!(report.to_string().contains("p99 ≥ 249 µs"), "{report}");
        let fixed = Waiter::new(WaitSettings::default(), Pacing::Realtime, 1_000_000);
        assert!(fixed.auto_margin_report().is_none());
    }

    #[test]
    fn an_auto_margin_still_waits_until_the_deadline() {
        let settings = WaitSettings {
            strategy: Some(WaitStrategy::SleepSpin),
            spin_margin: SpinMargin::Auto,
        };
        let mut waiter = Waiter::new(settings, Pacing::Realtime, 1_000_000);
        let mut deadline = monotonic_ns() + 1_000_000;
        for _ in 0..2 * AUTO_MARGIN_WARM_UP {
            waiter.until(deadline);
            assert!(monotonic_ns() >= deadline);
            deadline += 1_000_000;
        }
        assert!(waiter.spin_margin_us() <= 250);
    }
}
