//! Step-response metrics of a trace, as reported in `summary.json`.
//!
//! Definitions (docs/validation.md repeats them):
//! * the *reference window* runs from the first tick to the last tick before the disturbance
//!   first becomes non-zero (the whole run when there is no disturbance);
//! * `final value` v_f = velocity at the last tick of that window;
//! * `overshoot_pct` = 100 · max(0, (max v − v_f) / |v_f|) over the window;
//! * `settling_time_s` = time from the start of the run until v stays inside v_f ± 2 %·|v_f|
//!   for the rest of the window; `None` (not settled) when that stay is shorter than
//!   [`MIN_SETTLED_FRACTION`] of the window, since v_f is then no steady state;
//! * `steady_state_error` = (r − v_f) / r at the window's last tick;
//! * `iae` = Σ |r − v| · dt over the whole run [reference units · s].
//!
//! [`MetricsAccumulator`] takes every tick as it happens, so the metrics cover every tick
//! whatever part of them `trace.csv` keeps (`--trace-every`), and no file is read back.

use crate::trace::TraceRow;
use serde::Serialize;

/// Settling band, relative to the final value.
pub const SETTLING_BAND: f64 = 0.02;

/// A response counts as settled only if it stays in the band for this fraction of the window.
pub const MIN_SETTLED_FRACTION: f64 = 0.1;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ResponseMetrics {
    pub overshoot_pct: f64,
    pub settling_time_s: Option<f64>,
    pub steady_state_error: f64,
    pub final_velocity: f64,
    pub peak_velocity: f64,
    pub iae: f64,
    pub steps: u64,
    /// Time of the first tick with a non-zero disturbance; `None` without disturbance.
    pub disturbance_onset_s: Option<f64>,
}

/// Metrics of a trace recorded at bus step `dt_s`. `None` for an empty trace.
pub fn response_metrics(rows: &[TraceRow], dt_s: f64) -> Option<ResponseMetrics> {
    let mut accumulator = MetricsAccumulator::default();
    rows.iter().for_each(|row| accumulator.push(row));
    accumulator.metrics(dt_s)
}

/// A window velocity that may still be the last one outside the settling band: one that is
/// larger (in `maxima`) or smaller (in `minima`) than every later velocity of the window.
#[derive(Debug, Clone, Copy)]
struct Extremum {
    index: usize,
    velocity: f64,
    /// Time of the row after this one (where settling would start); `None` while it is the last.
    next_t_s: Option<f64>,
}

/// The metrics of the rows pushed so far, one row at a time in tick order.
///
/// The final value v_f is known only when the window ends, so the settling time is found from
/// the strict suffix extrema of the window's velocities: the last velocity outside v_f ± band is
/// above (below) every later one, so it is a suffix maximum (minimum). Memory grows with the
/// number of those only (a response settling onto a value keeps few; a long monotone drift
/// keeps one per tick), never with the rows themselves.
#[derive(Debug, Clone, Default)]
pub struct MetricsAccumulator {
    count: usize,
    first_t_s: Option<f64>,
    onset: Option<(usize, f64)>,
    /// Last row of the reference window, and last row of the run.
    end: Option<TraceRow>,
    last: Option<TraceRow>,
    peak_velocity: Option<f64>,
    abs_error_sum: f64,
    maxima: Vec<Extremum>,
    minima: Vec<Extremum>,
}

impl MetricsAccumulator {
    pub fn push(&mut self, row: &TraceRow) {
        let o = &row.output;
        let i = self.count;
        if self.onset.is_none() && o.disturbance != 0.0 {
            self.onset = Some((i, o.t_s));
        }
        if self.onset.is_none() || i == 0 {
            self.end = Some(*row);
            let peak = self.peak_velocity.unwrap_or(f64::NEG_INFINITY);
            self.peak_velocity = Some(peak.max(o.velocity));
            self.first_t_s.get_or_insert(o.t_s);
            self.push_extremum(i, o.velocity, o.t_s);
        }
        self.abs_error_sum += (o.reference - o.velocity).abs();
        self.last = Some(*row);
        self.count += 1;
    }

    fn push_extremum(&mut self, index: usize, velocity: f64, t_s: f64) {
        for stack in [&mut self.maxima, &mut self.minima] {
            if let Some(top) = stack.last_mut().filter(|top| top.index + 1 == index) {
                top.next_t_s = Some(t_s);
            }
        }
        // NaN is never outside the band (the comparison is false), so it is no candidate.
        if velocity.is_nan() {
            return;
        }
        let entry = Extremum {
            index,
            velocity,
            next_t_s: None,
        };
        while self
            .maxima
            .last()
            .is_some_and(|top| top.velocity <= velocity)
        {
            self.maxima.pop();
        }
        self.maxima.push(entry);
        while self
            .minima
            .last()
            .is_some_and(|top| top.velocity >= velocity)
        {
            self.minima.pop();
        }
        self.minima.push(entry);
    }

    /// Metrics of every row pushed so far; `None` before the first.
    pub fn metrics(&self, dt_s: f64) -> Option<ResponseMetrics> {
        let (Some(end), Some(last)) = (self.end, self.last) else {
            return None;
        };
        let window_len = self.onset.map_or(self.count, |(i, _)| i).max(1);
        let v_final = end.output.velocity;
        let band = SETTLING_BAND * v_final.abs();
        let outside = |e: &&Extremum| (e.velocity - v_final).abs() > band;
        // |v − v_f| rounds monotonically in v on either side of v_f, so on each stack (ordered
        // by index, velocities monotone) the latest entry outside the band is the last
        // excursion on that side.
        let above = self
            .maxima
            .iter()
            .rev()
            .filter(|e| e.velocity >= v_final)
            .find(outside);
        let below = self
            .minima
            .iter()
            .rev()
            .filter(|e| e.velocity <= v_final)
            .find(outside);
        let excursion = match (above, below) {
            (Some(a), Some(b)) => Some(if a.index > b.index { a } else { b }),
            (a, b) => a.or(b),
        };
        let settled_from = match excursion {
            Some(e) => (e.index + 1, e.next_t_s),
            None => (0, self.first_t_s),
        };
        let settled_ticks = window_len - settled_from.0;
        let settling_time_s = (settled_ticks as f64 >= MIN_SETTLED_FRACTION * window_len as f64)
            .then_some(settled_from.1)
            .flatten();
        let peak_velocity = self.peak_velocity.unwrap_or(f64::NEG_INFINITY);
        let overshoot_pct = if v_final != 0.0 {
            (100.0 * (peak_velocity - v_final) / v_final.abs()).max(0.0)
        } else {
            0.0
        };
        let reference = end.output.reference;
        let steady_state_error = if reference != 0.0 {
            (reference - v_final) / reference
        } else {
            reference - v_final
        };
        Some(ResponseMetrics {
            overshoot_pct,
            settling_time_s,
            steady_state_error,
            final_velocity: last.output.velocity,
            peak_velocity,
            iae: self.abs_error_sum * dt_s,
            steps: self.count as u64,
            disturbance_onset_s: self.onset.map(|(_, t)| t),
        })
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    fn trace(dt: f64, n: usize, mut f: impl FnMut(f64) -> (f64, f64, f64)) -> Vec<TraceRow> {
        (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                let (reference, velocity, disturbance) = f(t);
                crate::trace::test_row(k as u64, t, reference, velocity, disturbance)
            })
            .collect()
    }

    #[test]
    fn first_order_response_matches_its_closed_form() {
        // v = 0.8 (1 - e^{-t/T}), T = 0.1 s, sampled finely: settles (2 %) at T ln 50,
        // no overshoot, IAE = 0.8 T for a run much longer than T.
        let dt = 1e-5;
        let big_t = 0.1;
        let rows = trace(dt, 200_000, |t| {
            (0.8, 0.8 * (1.0 - (-t / big_t).exp()), 0.0)
        });
        let m = response_metrics(&rows, dt).unwrap();
        let v_end = 0.8 * (1.0 - (-2.0f64 / big_t).exp());
        // band is 2 % of the final value, which is v_end, so solve 0.8 e^{-t/T} = 0.02 v_end + (0.8 - v_end)
        let expected_settle = -big_t * ((0.02 * v_end + (0.8 - v_end)) / 0.8).ln();
        assert!((m.settling_time_s.unwrap() - expected_settle).abs() < 2.0 * dt);
        assert_eq!(m.overshoot_pct, 0.0);
        assert!((m.iae - 0.8 * big_t).abs() < 1e-4);
        assert!(m.disturbance_onset_s.is_none());
    }

    #[test]
    fn window_stops_before_the_disturbance() {
        // Underdamped until 1 s, then a disturbance drags it down: the overshoot and error
        // are those of the reference response only.
        let dt = 1e-3;
        let rows = trace(dt, 2000, |t| {
            if t < 1.0 {
                let zeta: f64 = 0.2;
                let wn = 60.0;
                let wd = wn * (1.0 - zeta * zeta).sqrt();
                let phi = (zeta / (1.0 - zeta * zeta).sqrt()).atan();
                let env = (-zeta * wn * t).exp() / (1.0 - zeta * zeta).sqrt();
                (1.0, 0.9 * (1.0 - env * (wd * t - phi).cos()), 0.0)
            } else {
                (1.0, 0.5, 0.75)
            }
        });
        let m = response_metrics(&rows, dt).unwrap();
        let zeta: f64 = 0.2;
        let expected_os = 100.0 * (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!(
            (m.overshoot_pct - expected_os).abs() < 0.5,
            "{}",
            m.overshoot_pct
        );
        assert!((m.steady_state_error - 0.1).abs() < 1e-3);
        assert_eq!(m.final_velocity, 0.5);
        assert!((m.disturbance_onset_s.unwrap() - 1.0).abs() < 1.5 * dt);
    }

    /// The module's definitions read literally, with the whole window in memory.
    fn by_definition(rows: &[TraceRow], dt: f64) -> Option<ResponseMetrics> {
        let onset = rows.iter().position(|r| r.output.disturbance != 0.0);
        let window = &rows[..onset.unwrap_or(rows.len()).max(1).min(rows.len())];
        let v_final = window.last()?.output.velocity;
        let band = SETTLING_BAND * v_final.abs();
        let settled_from = window
            .iter()
            .rposition(|r| (r.output.velocity - v_final).abs() > band)
            .map_or(0, |i| i + 1);
        let settled =
            (window.len() - settled_from) as f64 >= MIN_SETTLED_FRACTION * window.len() as f64;
        let peak = window
            .iter()
            .fold(f64::NEG_INFINITY, |p, r| p.max(r.output.velocity));
        let reference = window.last()?.output.reference;
        Some(ResponseMetrics {
            overshoot_pct: (100.0 * (peak - v_final) / v_final.abs()).max(0.0),
            settling_time_s: settled
                .then(|| window.get(settled_from).map(|r| r.output.t_s))
                .flatten(),
            steady_state_error: (reference - v_final) / reference,
            final_velocity: rows.last()?.output.velocity,
            peak_velocity: peak,
            iae: rows
                .iter()
                .map(|r| (r.output.reference - r.output.velocity).abs())
                .sum::<f64>()
                * dt,
            steps: rows.len() as u64,
            disturbance_onset_s: onset.map(|i| rows[i].output.t_s),
        })
    }

    #[test]
    fn streamed_metrics_equal_the_definitions_read_literally() {
        // A deterministic pseudo-random ripple, so excursions land anywhere in the window.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut noise = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let dt = 1e-3;
        let mut settled = [0, 0];
        for case in 0..40 {
            let n = 1 + case * 37;
            let onset = match case % 4 {
                0 => None,
                1 => Some(0),
                _ => Some(n * (case % 7) / 7),
            };
            let amplitude = [0.0, 0.005, 0.03, 0.2][case % 4];
            let rows = trace(dt, n, |t| {
                let k = (t / dt).round() as usize;
                let rising = 0.8 * (1.0 - (-t / 0.05).exp());
                let disturbance = if onset.is_some_and(|i| k >= i) {
                    0.5
                } else {
                    0.0
                };
                (0.8, rising + amplitude * noise(), disturbance)
            });
            let streamed = response_metrics(&rows, dt);
            assert_eq!(
                streamed,
                by_definition(&rows, dt),
                "case {case}: {n} rows, onset {onset:?}"
            );
            settled[usize::from(streamed.unwrap().settling_time_s.is_some())] += 1;
        }
        assert!(
            settled[0] > 5 && settled[1] > 5,
            "settled and unsettled cases: {settled:?}"
        );
    }

    #[test]
    fn unsettled_response_has_no_settling_time() {
        let dt = 1e-3;
        let rows = trace(dt, 1000, |t| (1.0, (40.0 * t).sin(), 0.0));
        let m = response_metrics(&rows, dt).unwrap();
        assert!(m.settling_time_s.is_none());
    }
}
