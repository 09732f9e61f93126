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
    let rows = || rows.iter().map(|r| Ok::<_, std::convert::Infallible>(*r));
    match streamed_metrics(rows, dt_s) {
        Ok(metrics) => metrics,
        Err(never) => match never {},
    }
}

/// [`response_metrics`] over a trace that is read twice in order (e.g. from `trace.csv`), so a
/// long run's metrics need no more memory than a row.
pub fn streamed_metrics<E, I>(rows: impl Fn() -> I, dt_s: f64) -> Result<Option<ResponseMetrics>, E>
where
    I: Iterator<Item = Result<TraceRow, E>>,
{
    // Pass 1: onset, the window's end and peak, the whole run's IAE and last row.
    let mut count = 0usize;
    let mut onset: Option<(usize, f64)> = None;
    let mut end: Option<TraceRow> = None;
    let mut last: Option<TraceRow> = None;
    let mut peak_velocity = f64::NEG_INFINITY;
    let mut abs_error_sum = 0.0;
    for (i, row) in rows().enumerate() {
        let row = row?;
        let o = &row.output;
        if onset.is_none() && o.disturbance != 0.0 {
            onset = Some((i, o.t_s));
        }
        if onset.is_none() || i == 0 {
            end = Some(row);
            peak_velocity = peak_velocity.max(o.velocity);
        }
        abs_error_sum += (o.reference - o.velocity).abs();
        last = Some(row);
        count += 1;
    }
    let (Some(end), Some(last)) = (end, last) else {
        return Ok(None);
    };
    let window_len = onset.map_or(count, |(i, _)| i).max(1);
    let v_final = end.output.velocity;
    // Pass 2: the first tick after the window's last excursion from the settling band.
    let band = SETTLING_BAND * v_final.abs();
    let mut settled_from = (0usize, None::<f64>);
    let mut outside = false;
    for (i, row) in rows().take(window_len).enumerate() {
        let o = row?.output;
        if outside || i == 0 {
            settled_from = (i, Some(o.t_s));
        }
        outside = (o.velocity - v_final).abs() > band;
    }
    if outside {
        settled_from = (window_len, None);
    }
    let settled_ticks = window_len - settled_from.0;
    let settling_time_s = (settled_ticks as f64 >= MIN_SETTLED_FRACTION * window_len as f64)
        .then_some(settled_from.1)
        .flatten();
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
    Ok(Some(ResponseMetrics {
        overshoot_pct,
        settling_time_s,
        steady_state_error,
        final_velocity: last.output.velocity,
        peak_velocity,
        iae: abs_error_sum * dt_s,
        steps: count as u64,
        disturbance_onset_s: onset.map(|(_, t)| t),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(dt: f64, n: usize, f: impl Fn(f64) -> (f64, f64, f64)) -> Vec<TraceRow> {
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

    #[test]
    fn unsettled_response_has_no_settling_time() {
        let dt = 1e-3;
        let rows = trace(dt, 1000, |t| (1.0, (40.0 * t).sin(), 0.0));
        let m = response_metrics(&rows, dt).unwrap();
        assert!(m.settling_time_s.is_none());
    }
}
