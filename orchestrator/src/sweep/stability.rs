//! When does a sweep point count as stable? A run is *stable* when
//! 1. it completed and every recorded velocity is finite, and
//! 2. its reference response settled: it stayed inside the 2 % band around its final value for
//!    at least the last 10 % of the reference window (the `settling_time_s` of
//!    [`crate::metrics`] exists), and
//! 3. so did the command: over that last 10 % of the window it swings by at most
//!    [`COMMAND_SWING`] of its largest magnitude there. A fast loop can chatter between the
//!    valve's saturation limits while the heavy cylinder filters the velocity ripple to well
//!    inside the band (the PD loop with a few ticks of delay does); that is a limit cycle, not
//!    a steady state.
//!
//! So a growing oscillation, a saturation limit cycle and a response too slow to settle within
//! the run all count as unstable:
//! the sweep cannot tell a slowly decaying oscillation from a sustained one, and says so by
//! calling it not settled. Make the run long enough for the question asked (`--set
//! duration_s=...`).

use crate::metrics::{ResponseMetrics, MIN_SETTLED_FRACTION};
use crate::trace::TraceRow;

/// Largest command swing (max − min) in the settled tail, relative to its largest |command|.
pub const COMMAND_SWING: f64 = 0.1;

pub fn is_stable(completed: bool, rows: &[TraceRow], metrics: Option<&ResponseMetrics>) -> bool {
    completed
        && rows.iter().all(|r| r.output.velocity.is_finite())
        && metrics.is_some_and(|m| m.settling_time_s.is_some())
        && command_settles(rows, metrics.and_then(|m| m.disturbance_onset_s))
}

/// The command's swing over the last [`MIN_SETTLED_FRACTION`] of the reference window.
fn command_settles(rows: &[TraceRow], disturbance_onset_s: Option<f64>) -> bool {
    let window_end = disturbance_onset_s.map_or(rows.len(), |onset| {
        rows.partition_point(|r| r.output.t_s < onset)
    });
    let tail_len = (MIN_SETTLED_FRACTION * window_end as f64).ceil() as usize;
    let tail = &rows[window_end.saturating_sub(tail_len)..window_end];
    let (lo, hi) = tail
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
            (lo.min(r.command), hi.max(r.command))
        });
    let largest = lo.abs().max(hi.abs());
    tail.is_empty() || hi - lo <= COMMAND_SWING * largest
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::response_metrics;

    fn rows(velocity: impl Fn(f64) -> f64) -> Vec<TraceRow> {
        (0..1000)
            .map(|k| {
                let t_s = k as f64 * 1e-3;
                crate::trace::test_row(k, t_s, 0.8, velocity(t_s), 0.0)
            })
            .collect()
    }

    fn stable(rows: &[TraceRow]) -> bool {
        is_stable(true, rows, response_metrics(rows, 1e-3).as_ref())
    }

    #[test]
    fn decaying_response_is_stable_and_limit_cycle_is_not() {
        let decaying = rows(|t| 0.8 * (1.0 - (-20.0 * t).exp() * (60.0 * t).cos()));
        assert!(stable(&decaying));
        let limit_cycle = rows(|t| 0.8 + 0.1 * (60.0 * t).sin().signum());
        assert!(!stable(&limit_cycle));
        let growing = rows(|t| 0.8 + 0.01 * (3.0 * t).exp() * (60.0 * t).sin());
        assert!(!stable(&growing));
    }

    #[test]
    fn a_chattering_command_under_a_settled_velocity_is_a_limit_cycle() {
        let mut chatter = rows(|_| 0.8);
        for (k, row) in chatter.iter_mut().enumerate() {
            row.command = if (k / 6) % 2 == 0 { 1.0 } else { 0.2 };
        }
        assert!(!stable(&chatter));
        let mut steady = rows(|_| 0.8);
        steady.iter_mut().for_each(|r| r.command = 0.88);
        assert!(stable(&steady));
    }

    #[test]
    fn failed_or_diverged_runs_are_unstable() {
        let settled = rows(|_| 0.8);
        assert!(!is_stable(
            false,
            &settled,
            response_metrics(&settled, 1e-3).as_ref()
        ));
        let mut diverged = settled.clone();
        diverged[10].output.velocity = f64::NAN;
        assert!(!stable(&diverged));
    }
}
