//! The machine's own floor for realtime pacing: one thread sleeping to absolute deadlines and
//! spinning the rest, exactly as a participant waits ([`Waiter`] with sleep-spin). Its share of
//! wake-ups later than one period is the least deadline-miss rate any process can reach on this
//! machine; the bus needs two processes to wake per tick, so about twice that is at the limit.

use imp_bus::clock::monotonic_ns;
use imp_bus::wait::{SpinMargin, WaitSettings, WaitStrategy, Waiter};
use imp_schemas::Pacing;

/// One floor measurement at one rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WakeFloor {
    /// Wake-ups that ended more than one period after their deadline [%].
    pub late_pct: f64,
    /// Lateness of the wake-up after its deadline [ns].
    pub lateness_p99_ns: u64,
    pub lateness_p999_ns: u64,
}

/// Sleeps to `rate_hz` deadlines for `duration_s` with the participants' waiting.
pub fn measure(rate_hz: f64, duration_s: f64, spin_margin: SpinMargin) -> WakeFloor {
    let period_ns = (1e9 / rate_hz).round() as u64;
    let ticks = (duration_s * rate_hz).round().max(1.0) as u64;
    let settings = WaitSettings {
        strategy: Some(WaitStrategy::SleepSpin),
        spin_margin,
    };
    let mut waiter = Waiter::new(settings, Pacing::Realtime, period_ns);
    let epoch_ns = monotonic_ns() + period_ns;
    let mut lateness_ns: Vec<u64> = (0..ticks)
        .map(|tick| {
            let deadline_ns = epoch_ns + tick * period_ns;
            waiter.until(deadline_ns);
            monotonic_ns() - deadline_ns
        })
        .collect();
    let late = lateness_ns.iter().filter(|&&ns| ns > period_ns).count();
    lateness_ns.sort_unstable();
    let quantile = |q: f64| lateness_ns[((q * ticks as f64) as usize).min(ticks as usize - 1)];
    WakeFloor {
        late_pct: 100.0 * late as f64 / ticks as f64,
        lateness_p99_ns: quantile(0.99),
        lateness_p999_ns: quantile(0.999),
    }
}
