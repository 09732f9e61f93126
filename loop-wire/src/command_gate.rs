//! What the plant does with the command samples it receives: the policy for bad commands of a
//! (possibly external, possibly broken) controller. Nothing a gate rejects reaches the physics.
//!
//! The plant and the orchestrator's trace collector run one gate each over the same lossless,
//! ordered command stream, so they take identical decisions: the trace shows the command the
//! plant applied, and the orchestrator counts what the plant saw.
//!
//! | command sample | decision |
//! |---|---|
//! | for the expected tick, finite, within the saturation | applied as is |
//! | for the expected tick, outside the saturation | clamped to it, applied, counted `out_of_range` |
//! | for the expected tick, NaN or ±inf | the last applied command is held, counted `non_finite`; [`NON_FINITE_STREAK_LIMIT`] in a row end the run |
//! | for the previous tick | dropped, counted `duplicate` |
//! | for an older tick | dropped, counted `stale` |
//! | for a later tick | protocol error, the run ends (`future` is counted) |
//!
//! A well-behaved controller (finite, in range, one command per tick: every built-in one) passes
//! unchanged, bit for bit, which keeps bus traces identical to in-process ones.

use crate::CommandSample;

/// Consecutive non-finite commands that end the run: a short burst (one bad division) is
/// bridged by holding the last command, a longer one means the controller is broken.
pub const NON_FINITE_STREAK_LIMIT: u32 = 10;

/// How many command samples of each kind of bad the gate saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct BadCommandCounts {
    pub non_finite: u64,
    pub out_of_range: u64,
    pub stale: u64,
    pub duplicate: u64,
    pub future: u64,
}

impl BadCommandCounts {
    pub fn total(&self) -> u64 {
        self.non_finite + self.out_of_range + self.stale + self.duplicate + self.future
    }
}

/// A command that ends the run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandRejected {
    #[error("the controller sent a command for tick {got} while tick {expected} was due")]
    Future { expected: u64, got: u64 },
    #[error(
        "the controller sent {NON_FINITE_STREAK_LIMIT} non-finite commands in a row (last at tick {tick})"
    )]
    NonFiniteStreak { tick: u64 },
}

/// The gate of one run; see the module docs for the policy.
#[derive(Debug, Clone)]
pub struct CommandGate {
    saturation: (f64, f64),
    expected_tick: u64,
    last_applied: f64,
    non_finite_streak: u32,
    counts: BadCommandCounts,
}

impl CommandGate {
    /// `saturation`: the run's command range (Start's `command_min`, `command_max`).
    pub fn new(saturation: (f64, f64)) -> CommandGate {
        CommandGate {
            saturation,
            expected_tick: 0,
            // Before the first valid command the plant holds 0, as it does under a transport delay.
            last_applied: 0.0_f64.clamp(saturation.0, saturation.1),
            non_finite_streak: 0,
            counts: BadCommandCounts::default(),
        }
    }

    /// `Some(command to apply)` for the expected tick (which then advances), `None` for a sample
    /// to drop while waiting on.
    pub fn admit(&mut self, sample: &CommandSample) -> Result<Option<f64>, CommandRejected> {
        let expected = self.expected_tick;
        if sample.tick > expected {
            self.counts.future += 1;
            return Err(CommandRejected::Future {
                expected,
                got: sample.tick,
            });
        }
        if sample.tick < expected {
            match sample.tick + 1 == expected {
                true => self.counts.duplicate += 1,
                false => self.counts.stale += 1,
            }
            return Ok(None);
        }
        self.expected_tick += 1;
        if !sample.command.is_finite() {
            self.counts.non_finite += 1;
            self.non_finite_streak += 1;
            if self.non_finite_streak >= NON_FINITE_STREAK_LIMIT {
                return Err(CommandRejected::NonFiniteStreak { tick: sample.tick });
            }
            return Ok(Some(self.last_applied));
        }
        self.non_finite_streak = 0;
        let (low, high) = self.saturation;
        if !(low..=high).contains(&sample.command) {
            self.counts.out_of_range += 1;
        }
        self.last_applied = sample.command.clamp(low, high);
        Ok(Some(self.last_applied))
    }

    pub fn counts(&self) -> BadCommandCounts {
        self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(tick: u64, command: f64) -> CommandSample {
        CommandSample::new(tick, command, 0)
    }

    #[test]
    fn good_commands_pass_bit_for_bit() {
        let mut gate = CommandGate::new((-0.5, 2.0));
        for (tick, command) in [(0, 0.1), (1, -0.5), (2, 2.0), (3, 1e-300)] {
            let applied = gate.admit(&sample(tick, command)).unwrap().unwrap();
            assert_eq!(applied.to_bits(), command.to_bits());
        }
        assert_eq!(gate.counts(), BadCommandCounts::default());
    }

    #[test]
    fn non_finite_holds_the_last_command_until_the_streak_limit() {
        let mut gate = CommandGate::new((0.0, 1.0));
        assert_eq!(gate.admit(&sample(0, f64::NAN)), Ok(Some(0.0)));
        assert_eq!(gate.admit(&sample(1, 0.25)), Ok(Some(0.25)));
        assert_eq!(gate.admit(&sample(2, f64::INFINITY)), Ok(Some(0.25)));
        assert_eq!(gate.admit(&sample(3, f64::NEG_INFINITY)), Ok(Some(0.25)));
        let mut tick = 4;
        for _ in 2..NON_FINITE_STREAK_LIMIT - 1 {
            assert!(gate.admit(&sample(tick, f64::NAN)).unwrap().is_some());
            tick += 1;
        }
        assert_eq!(
            gate.admit(&sample(tick, f64::NAN)),
            Err(CommandRejected::NonFiniteStreak { tick })
        );
        assert_eq!(
            gate.counts().non_finite,
            u64::from(NON_FINITE_STREAK_LIMIT) + 1
        );
    }

    #[test]
    fn out_of_range_is_clamped_and_counted() {
        let mut gate = CommandGate::new((0.0, 1.0));
        assert_eq!(gate.admit(&sample(0, 7.0)), Ok(Some(1.0)));
        assert_eq!(gate.admit(&sample(1, -7.0)), Ok(Some(0.0)));
        assert_eq!(gate.counts().out_of_range, 2);
    }

    #[test]
    fn old_ticks_are_dropped_and_later_ones_refused() {
        let mut gate = CommandGate::new((0.0, 1.0));
        for tick in 0..3 {
            gate.admit(&sample(tick, 0.5)).unwrap();
        }
        assert_eq!(gate.admit(&sample(2, 0.5)), Ok(None));
        assert_eq!(gate.admit(&sample(0, 0.5)), Ok(None));
        assert_eq!(
            gate.admit(&sample(4, 0.5)),
            Err(CommandRejected::Future {
                expected: 3,
                got: 4
            })
        );
        let counts = gate.counts();
        assert_eq!((counts.duplicate, counts.stale, counts.future), (1, 1, 1));
        assert_eq!(counts.total(), 3);
    }
}
