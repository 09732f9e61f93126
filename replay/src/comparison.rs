//! Tick-by-tick comparison of recorded and replayed values.

use std::io::Write;
use std::path::Path;

/// One value that differs.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    pub tick: u64,
    /// Trace column name (`command`, `velocity`, a system's `participant.port`, ...).
    pub channel: String,
    pub recorded: f64,
    pub replayed: f64,
}

impl Divergence {
    /// |replayed - recorded|; infinite when exactly one of them is NaN or they are opposite
    /// infinities, so a NaN never hides inside a tolerance.
    pub fn abs_delta(&self) -> f64 {
        let delta = (self.replayed - self.recorded).abs();
        if delta.is_nan() {
            f64::INFINITY
        } else {
            delta
        }
    }
}

/// Result of a replay.
#[derive(Debug, Clone, Default)]
pub struct Comparison {
    /// Ticks compared.
    pub ticks: u64,
    /// Every value that differs in its bits, in tick order.
    pub divergences: Vec<Divergence>,
}

impl Comparison {
    /// Compares the `(channel, recorded, replayed)` values of one tick.
    pub fn tick(&mut self, tick: u64, values: &[(&str, f64, f64)]) {
        self.ticks += 1;
        for &(channel, recorded, replayed) in values {
            if recorded.to_bits() != replayed.to_bits() {
                self.divergences.push(Divergence {
                    tick,
                    channel: channel.to_string(),
                    recorded,
                    replayed,
                });
            }
        }
    }

    pub fn identical(&self) -> bool {
        self.divergences.is_empty()
    }

    pub fn first_divergence(&self) -> Option<&Divergence> {
        self.divergences.first()
    }

    /// Largest |Δ| over all values (0 when identical).
    pub fn max_abs_delta(&self) -> f64 {
        self.divergences
            .iter()
            .map(Divergence::abs_delta)
            .fold(0.0, f64::max)
    }

    /// Ticks with at least one differing value.
    pub fn divergent_ticks(&self) -> u64 {
        let mut ticks: Vec<u64> = self.divergences.iter().map(|d| d.tick).collect();
        ticks.dedup();
        ticks.len() as u64
    }

    /// Every value within `tolerance` (absolute).
    pub fn within(&self, tolerance: f64) -> bool {
        self.max_abs_delta() <= tolerance
    }

    /// `tick,channel,recorded,replayed,delta`, one row per differing value (header only when
    /// identical); floats in shortest round-trip form, as in trace.csv.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "tick,channel,recorded,replayed,delta")?;
        for d in &self.divergences {
            writeln!(
                out,
                "{},{},{},{},{}",
                d.tick,
                d.channel,
                d.recorded,
                d.replayed,
                d.replayed - d.recorded
            )?;
        }
        out.flush()
    }

    /// One line: identical, or where and by how much it diverges.
    pub fn verdict(&self) -> String {
        match self.first_divergence() {
            None => format!("identical: {} ticks, every value bit for bit", self.ticks),
            Some(first) => format!(
                "diverges at tick {} ({}: recorded {:?}, replayed {:?}); {} of {} ticks differ, max |Δ| = {:e}",
                first.tick,
                first.channel,
                first.recorded,
                first.replayed,
                self.divergent_ticks(),
                self.ticks,
                self.max_abs_delta()
            ),
        }
    }
}
