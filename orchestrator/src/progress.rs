//! Progress of a run or a sweep on stderr, counted in bus ticks.
//!
//! Both runners push one trace row per completed tick, so the [`crate::trace::TraceWriter`]
//! advances the bar (see [`crate::trace::TraceWriter::with_progress`]); in-process and
//! multi-process runs, and the parallel runs of a sweep, share this one type. The bar appears
//! only once the work has taken longer than [`SHOW_AFTER`] and only when stderr is a terminal,
//! so short runs, tests and pipes stay quiet; [`Progress::finish`] prints one summary line
//! either way.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

/// Work that finishes sooner than this never draws a bar.
pub const SHOW_AFTER: Duration = Duration::from_secs(1);

/// A shared tick counter with a lazily shown bar; clones count into the same bar.
#[derive(Clone)]
pub struct Progress {
    bar: ProgressBar,
    label: Arc<str>,
    started: Instant,
    /// When the first tick came in. The bar's rate and ETA count from here: before it the
    /// participants start and attach, and a realtime run's rate is then its bus rate.
    first_tick: Arc<OnceLock<Instant>>,
    shown: Arc<AtomicBool>,
}

/// Ticks per second since the first tick, and the time left at that rate.
fn rate_and_eta(ticks: u64, planned: u64, since_first_tick: Duration) -> (f64, Option<Duration>) {
    let elapsed_s = since_first_tick.as_secs_f64();
    if elapsed_s <= 0.0 || ticks == 0 {
        return (0.0, None);
    }
    let rate = ticks as f64 / elapsed_s;
    let left = planned.saturating_sub(ticks) as f64 / rate;
    (rate, Some(Duration::from_secs_f64(left)))
}

/// The `{rate}` and `{eta}` of the bar.
fn write_rate_and_eta(
    state: &ProgressState,
    first_tick: &OnceLock<Instant>,
    w: &mut dyn std::fmt::Write,
) {
    let since = first_tick.get().map_or(Duration::ZERO, Instant::elapsed);
    let (rate, eta) = rate_and_eta(state.pos(), state.len().unwrap_or(0), since);
    let _ = match eta {
        Some(eta) => write!(w, "{rate:.0} ticks/s  ETA {:.0} s", eta.as_secs_f64()),
        None => write!(w, "starting"),
    };
}

impl Progress {
    /// Progress of `total_ticks` ticks, named `label` in the bar and the summary line.
    pub fn new(label: impl Into<String>, total_ticks: u64) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total_ticks), ProgressDrawTarget::hidden());
        let first_tick: Arc<OnceLock<Instant>> = Arc::default();
        let since_first = first_tick.clone();
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} ticks  {rate}  {msg}")
                .expect("valid progress template")
                .with_key(
                    "rate",
                    move |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                        write_rate_and_eta(state, &since_first, w)
                    },
                )
                .progress_chars("=> "),
        );
        let label: Arc<str> = label.into().into();
        bar.set_prefix(label.to_string());
        Self {
            bar,
            label,
            started: Instant::now(),
            first_tick,
            // A bar that can never be drawn counts as shown, so `advance` stops checking.
            shown: Arc::new(AtomicBool::new(!std::io::stderr().is_terminal())),
        }
    }

    /// `ticks` more ticks are done.
    pub fn advance(&self, ticks: u64) {
        self.first_tick.get_or_init(Instant::now);
        self.bar.inc(ticks);
        if !self.shown.load(Ordering::Relaxed)
            && self.started.elapsed() > SHOW_AFTER
            && !self.shown.swap(true, Ordering::Relaxed)
        {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
    }

    /// Free text after the ETA (e.g. how many runs of a sweep are done).
    pub fn set_message(&self, message: impl Into<String>) {
        self.bar.set_message(message.into());
    }

    /// Prints `line` to stderr without tearing the bar.
    pub fn note(&self, line: impl AsRef<str>) {
        self.bar.suspend(|| eprintln!("{}", line.as_ref()));
    }

    /// Removes the bar and prints `<label>: <ticks> ticks in <s> s of wall clock, start-up
    /// included (<rate> ticks/s)` to stderr; `<done> of <planned> ticks` when the work ended
    /// early. (A bus run's own rate, first tick to last, is in its `bus:` line.)
    pub fn finish(&self) {
        eprintln!("{}", self.finish_line());
    }

    /// The summary line, taken before the bar is finished: finishing moves its position to
    /// the planned total, which would report an early end as complete.
    fn finish_line(&self) -> String {
        let line = self.summary_line();
        self.bar.finish_and_clear();
        line
    }

    fn summary_line(&self) -> String {
        let ticks = self.bar.position();
        let planned = self.bar.length().unwrap_or(ticks);
        let elapsed_s = self.started.elapsed().as_secs_f64();
        let done = match ticks < planned {
            true => format!("{ticks} of {planned}"),
            false => ticks.to_string(),
        };
        format!(
            "{}: {done} ticks in {elapsed_s:.2} s of wall clock, start-up included ({:.0} ticks/s)",
            self.label,
            ticks as f64 / elapsed_s.max(1e-9)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clones_count_into_one_total() {
        let progress = Progress::new("sweep", 10);
        let other = progress.clone();
        progress.advance(3);
        other.advance(4);
        let line = progress.summary_line();
        assert!(line.starts_with("sweep: 7 of 10 ticks in "), "{line}");
        assert!(line.ends_with(" ticks/s)"), "{line}");
        let early = Progress::new("run", 10);
        early.advance(4);
        let line = early.finish_line();
        assert!(line.starts_with("run: 4 of 10 ticks in "), "{line}");
        other.advance(3);
        let line = progress.summary_line();
        assert!(line.starts_with("sweep: 10 ticks in "), "{line}");
    }

    #[test]
    fn rate_and_eta_count_from_the_first_tick() {
        // A 1 kHz realtime run, 1 s after its first tick, 4 s to go.
        let (rate, eta) = rate_and_eta(1000, 5000, Duration::from_secs(1));
        assert_eq!(rate, 1000.0);
        assert_eq!(eta, Some(Duration::from_secs(4)));
        assert_eq!(rate_and_eta(0, 5000, Duration::ZERO), (0.0, None));
        let (_, eta) = rate_and_eta(5000, 5000, Duration::from_secs(5));
        assert_eq!(eta, Some(Duration::ZERO));
    }
}
