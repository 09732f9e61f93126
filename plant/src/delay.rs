//! Exact delays of the piecewise-constant bus command: the whole-tick transport FIFO and the
//! valve dead time, both built on one ring buffer of past commands.

use serde::{Deserialize, Serialize};

/// The most recent bus commands, newest first; zeros before the first push (valve closed
/// before t = 0). Fixed capacity, so pushing never allocates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DelayLine {
    history: Vec<f64>,
    newest: usize,
}

impl DelayLine {
    /// Holds the current command and `max_lag_ticks` older ones.
    pub fn new(max_lag_ticks: usize) -> DelayLine {
        DelayLine {
            history: vec![0.0; max_lag_ticks + 1],
            newest: 0,
        }
    }

    pub fn push(&mut self, command: f64) {
        self.newest = (self.newest + 1) % self.history.len();
        self.history[self.newest] = command;
    }

    /// How many commands the line holds (the lag it was built for, plus one).
    pub fn capacity(&self) -> usize {
        self.history.len()
    }

    /// The command pushed `lag_ticks` pushes ago (0 = the latest).
    pub fn lagged(&self, lag_ticks: usize) -> f64 {
        let len = self.history.len();
        self.history[(self.newest + len - lag_ticks) % len]
    }
}

/// A dead time t_d = (N + f)·dt on a command held constant over each bus step.
///
/// Over bus step [t_k, t_k + dt) the delayed command is u_{k−N−1} on [t_k, t_k + f·dt) and
/// u_{k−N} on [t_k + f·dt, t_{k+1}): two constant segments, integrated separately, so the delay
/// is exact (no interpolation) for any t_d.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeadTime {
    line: DelayLine,
    whole_ticks: usize,
    fraction: f64,
}

/// A command held over a fraction of a bus step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldSegment {
    pub step_fraction: f64,
    pub command: f64,
}

impl DeadTime {
    pub fn new(dead_time_s: f64, bus_step_s: f64) -> DeadTime {
        let (whole_ticks, fraction) = split_into_ticks(dead_time_s, bus_step_s);
        DeadTime {
            line: DelayLine::new(whole_ticks + 1),
            whole_ticks,
            fraction,
        }
    }

    /// Whether `other` delays by the same amount (and so may take over its history).
    pub fn same_delay(&self, other: &DeadTime) -> bool {
        self.whole_ticks == other.whole_ticks
            && self.fraction.to_bits() == other.fraction.to_bits()
            && self.line.capacity() == other.line.capacity()
    }

    /// Records this tick's command and returns the delayed command over the step as two
    /// consecutive segments (the first has zero length when t_d is a whole number of steps).
    pub fn push(&mut self, command: f64) -> [HeldSegment; 2] {
        self.line.push(command);
        [
            HeldSegment {
                step_fraction: self.fraction,
                command: self.line.lagged(self.whole_ticks + 1),
            },
            HeldSegment {
                step_fraction: 1.0 - self.fraction,
                command: self.line.lagged(self.whole_ticks),
            },
        ]
    }
}

/// t_d/dt = N + f with integer N and 0 ≤ f < 1; ratios within 1e-9 of an integer snap to it so
/// that e.g. 15 ms / 1 ms is exactly 15 steps despite rounding in the division.
fn split_into_ticks(dead_time_s: f64, bus_step_s: f64) -> (usize, f64) {
    let ratio = dead_time_s / bus_step_s;
    let nearest = ratio.round();
    if (ratio - nearest).abs() <= 1e-9 * nearest.max(1.0) {
        (nearest as usize, 0.0)
    } else {
        let whole = ratio.floor();
        (whole as usize, ratio - whole)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_returns_zeros_then_history() {
        let mut line = DelayLine::new(2);
        line.push(1.0);
        assert_eq!(
            (line.lagged(0), line.lagged(1), line.lagged(2)),
            (1.0, 0.0, 0.0)
        );
        line.push(2.0);
        line.push(3.0);
        line.push(4.0);
        assert_eq!(
            (line.lagged(0), line.lagged(1), line.lagged(2)),
            (4.0, 3.0, 2.0)
        );
    }

    #[test]
    fn dead_time_splits_into_whole_and_fractional_steps() {
        assert_eq!(split_into_ticks(0.015, 0.001), (15, 0.0));
        let (whole, fraction) = split_into_ticks(0.000625, 0.0005);
        assert_eq!(whole, 1);
        assert!((fraction - 0.25).abs() < 1e-12);
    }

    #[test]
    fn fractional_dead_time_segments() {
        let mut dead = DeadTime::new(1.5, 1.0);
        assert_eq!(dead.push(1.0).map(|s| s.command), [0.0, 0.0]);
        assert_eq!(dead.push(2.0).map(|s| s.command), [0.0, 1.0]);
        let segments = dead.push(3.0);
        assert_eq!(segments.map(|s| s.command), [1.0, 2.0]);
        assert_eq!(segments.map(|s| s.step_fraction), [0.5, 0.5]);
    }
}
