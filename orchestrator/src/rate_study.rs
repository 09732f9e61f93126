//! Which bus rate reproduces a scenario's continuous-time response?
//!
//! The dissertation's controllers are continuous-time designs; on the bus they are sampled at the
//! bus step. The plant itself is integrated with its own fine internal step whatever the bus rate,
//! so the only thing the rate changes is the controller's sampling. We therefore run the scenario
//! in-process at rates 1 kHz · 2^i and compare each trace, at its own ticks, with the run at a
//! reference rate `2^m` times faster (ticks coincide exactly because the ratio is an integer).
//! Velocity alone is not enough: a sampled loop that chatters between the valve limits can
//! average out to the right velocity, so velocity, pressure and valve area are compared, each
//! relative to its own peak in the reference run (see [`RatePoint::relative_deviation`]). The required rate is the slowest one from
//! which on the largest of these deviations stays within a tolerance.

use crate::inprocess::{run_in_process, RunError};
use crate::scenario::Scenario;
use crate::trace::TraceWriter;

/// Deviation (relative to the reference run's peak |v|) accepted as "reproduced".
pub const REPRODUCTION_TOLERANCE: f64 = 0.01;

/// One rate of a study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RatePoint {
    pub rate_hz: f64,
    /// Largest of max_k |x(t_k) − x_ref(t_k)| / max |x_ref| for velocity and pressure and
    /// mean_k |A(t_k) − A_ref(t_k)| / max |A_ref| for the valve area; infinite if the run diverged.
    pub relative_deviation: f64,
}

/// The compared channels at one tick: velocity, pressure, valve area.
type Channels = [f64; 3];

/// Channels at every tick of `scenario` run at `rate_hz`.
fn channels(scenario: &Scenario, rate_hz: f64) -> Result<Vec<Channels>, RunError> {
    let mut s = scenario.clone();
    s.bus.rate_hz = rate_hz;
    let mut trace = TraceWriter::in_memory();
    run_in_process(&s, &mut trace)?;
    Ok(trace
        .rows()
        .iter()
        .map(|r| [r.output.velocity, r.output.pressure, r.output.valve_area])
        .collect())
}

/// Largest relative deviation of a trace from the reference at the same ticks: max-norm for the
/// states (velocity, pressure), mean absolute for the valve area. The area is the clamped command
/// and may jump within a tick after a step disturbance, so its max-norm stays O(1) however fast
/// the bus; its mean still exposes a loop that chatters between the valve limits.
fn deviation<'a>(
    coarse: &[Channels],
    reference: impl Iterator<Item = &'a Channels>,
    peak: &Channels,
) -> f64 {
    let mut max_state = 0.0f64;
    let mut area_sum = 0.0;
    for (row, row_ref) in coarse.iter().zip(reference) {
        for i in 0..2 {
            max_state = max_state.max((row[i] - row_ref[i]).abs() / peak[i]);
        }
        area_sum += (row[2] - row_ref[2]).abs() / peak[2];
    }
    let area_mean = area_sum / coarse.len() as f64;
    let worst = max_state.max(area_mean);
    if worst.is_nan() {
        f64::INFINITY
    } else {
        worst
    }
}

/// Runs the study over `base_rate_hz · 2^i`, i = 0..count, against `base_rate_hz · 2^(count+extra)`.
pub fn rate_study(
    scenario: &Scenario,
    base_rate_hz: f64,
    count: u32,
    reference_octaves_above: u32,
) -> Result<Vec<RatePoint>, RunError> {
    let reference_exponent = count - 1 + reference_octaves_above;
    let reference = channels(
        scenario,
        base_rate_hz * f64::from(1u32 << reference_exponent),
    )?;
    let mut peak = [0.0f64; 3];
    for row in &reference {
        for (p, x) in peak.iter_mut().zip(row) {
            *p = p.max(x.abs());
        }
    }
    (0..count)
        .map(|i| {
            let rate_hz = base_rate_hz * f64::from(1u32 << i);
            let stride = 1usize << (reference_exponent - i);
            let relative_deviation = match channels(scenario, rate_hz) {
                // A sampled loop that blows up to a non-finite command has not reproduced anything.
                Err(RunError::NonFiniteCommand { .. }) => f64::INFINITY,
                Err(e) => return Err(e),
                Ok(coarse) => deviation(&coarse, reference.iter().step_by(stride), &peak),
            };
            Ok(RatePoint {
                rate_hz,
                relative_deviation,
            })
        })
        .collect()
}

/// Slowest rate from which on every faster rate of the study stays within `tolerance`.
pub fn required_rate(points: &[RatePoint], tolerance: f64) -> Option<f64> {
    let first_bad_from_top = points
        .iter()
        .rposition(|p| p.relative_deviation.is_nan() || p.relative_deviation > tolerance);
    match first_bad_from_top {
        None => points.first().map(|p| p.rate_hz),
        Some(i) => points.get(i + 1).map(|p| p.rate_hz),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(rate_hz: f64, relative_deviation: f64) -> RatePoint {
        RatePoint {
            rate_hz,
            relative_deviation,
        }
    }

    #[test]
    fn required_rate_is_the_start_of_the_last_good_run() {
        let points = [
            point(1e3, 0.5),
            point(2e3, 0.005),
            point(4e3, 0.02),
            point(8e3, 0.004),
            point(16e3, 0.001),
        ];
        assert_eq!(required_rate(&points, 0.01), Some(8e3));
        assert_eq!(required_rate(&points[..1], 0.01), None);
        assert_eq!(required_rate(&[point(1e3, 0.0)], 0.01), Some(1e3));
        assert_eq!(
            required_rate(&[point(1e3, f64::INFINITY), point(2e3, f64::NAN)], 0.01),
            None
        );
    }
}
