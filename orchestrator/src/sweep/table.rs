//! The results of a sweep: `sweep.csv` (one row per grid point and series), the points of
//! `plot::sweep_plot`, and the first swept value at which a series overshoots or goes unstable.

use super::delay_margin::LoopMargins;
use crate::metrics::ResponseMetrics;
use std::fmt::Write as _;
use std::path::Path;

/// Overshoot [%] the delay-tolerance question draws the line at.
pub const OVERSHOOT_LIMIT_PCT: f64 = 10.0;

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct SweepRow {
    /// The scenario (and, for two-parameter sweeps, the second value) this row belongs to.
    pub series: String,
    /// The swept values, in `--param` order.
    pub values: Vec<f64>,
    /// Metrics of the (possibly partial) trace; `None` when not a single tick ran.
    pub metrics: Option<ResponseMetrics>,
    /// See [`super::stability`].
    pub stable: bool,
    /// Why the run stopped early (`None` when it completed).
    pub failure: Option<String>,
    /// Margins of this point's loop linearised at rest (the linear cross-check).
    pub margins: Option<LoopMargins>,
}

/// Writes `sweep.csv`: `series`, one column per swept key, the metrics (empty when missing;
/// `settling_time_s` empty = not settled), `stable`, `status`, and the linear phase margin and
/// delay margin of the point (see [`super::delay_margin`]).
pub fn write_csv(path: &Path, keys: &[String], rows: &[SweepRow]) -> std::io::Result<()> {
    let mut text = format!(
        "series,{},overshoot_pct,settling_time_s,steady_state_error,iae,final_velocity,stable,status,\
         linear_phase_margin_deg,linear_delay_margin_s\n",
        keys.join(",")
    );
    let cell = |value: Option<f64>| value.map_or(String::new(), |v| v.to_string());
    for row in rows {
        let m = row.metrics.as_ref();
        let values: Vec<String> = row.values.iter().map(f64::to_string).collect();
        writeln!(
            text,
            "{},{},{},{},{},{},{},{},{},{},{}",
            row.series,
            values.join(","),
            cell(m.map(|m| m.overshoot_pct)),
            cell(m.and_then(|m| m.settling_time_s)),
            cell(m.map(|m| m.steady_state_error)),
            cell(m.map(|m| m.iae)),
            cell(m.map(|m| m.final_velocity)),
            row.stable,
            if row.failure.is_some() {
                "failed"
            } else {
                "completed"
            },
            cell(row.margins.map(|m| m.phase_margin_deg)),
            cell(row.margins.map(|m| m.delay_margin_s)),
        )
        .expect("writing to a String");
    }
    std::fs::write(path, text)
}

/// Per series, along the first swept value (in increasing order): the last value that is
/// stable with overshoot ≤ [`OVERSHOOT_LIMIT_PCT`], and the first values that break each limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    pub series: String,
    pub last_good: Option<f64>,
    pub first_overshoot: Option<f64>,
    pub first_unstable: Option<f64>,
}

pub fn tolerances(rows: &[SweepRow]) -> Vec<Tolerance> {
    let mut series: Vec<&str> = Vec::new();
    for row in rows {
        if !series.contains(&row.series.as_str()) {
            series.push(&row.series);
        }
    }
    series
        .into_iter()
        .map(|name| {
            let mut points: Vec<&SweepRow> = rows.iter().filter(|r| r.series == name).collect();
            points.sort_by(|a, b| a.values[0].total_cmp(&b.values[0]));
            let overshoots = |r: &SweepRow| {
                r.metrics
                    .as_ref()
                    .is_none_or(|m| m.overshoot_pct > OVERSHOOT_LIMIT_PCT)
            };
            let first = |bad: &dyn Fn(&SweepRow) -> bool| {
                points.iter().find(|r| bad(r)).map(|r| r.values[0])
            };
            let first_bad = first(&|r| !r.stable || overshoots(r));
            Tolerance {
                series: name.to_string(),
                last_good: points
                    .iter()
                    .take_while(|r| Some(r.values[0]) != first_bad)
                    .last()
                    .map(|r| r.values[0]),
                first_overshoot: first(&overshoots),
                first_unstable: first(&|r| !r.stable),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(value: f64, overshoot_pct: f64, stable: bool) -> SweepRow {
        SweepRow {
            series: "pi".into(),
            values: vec![value],
            metrics: Some(ResponseMetrics {
                overshoot_pct,
                settling_time_s: stable.then_some(0.1),
                steady_state_error: 0.0,
                final_velocity: 0.8,
                peak_velocity: 0.8,
                iae: 0.01,
                steps: 100,
                disturbance_onset_s: None,
            }),
            stable,
            failure: None,
            margins: None,
        }
    }

    #[test]
    fn tolerance_finds_the_first_values_past_each_limit() {
        let rows = [
            row(0.03, 40.0, false),
            row(0.0, 2.0, true),
            row(0.01, 8.0, true),
            row(0.02, 15.0, true),
        ];
        let t = &tolerances(&rows)[0];
        assert_eq!(t.last_good, Some(0.01));
        assert_eq!(t.first_overshoot, Some(0.02));
        assert_eq!(t.first_unstable, Some(0.03));
    }

    #[test]
    fn csv_has_one_row_per_point_and_empty_cells_for_missing_values() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sweep.csv");
        write_csv(
            &path,
            &["bus.transport_delay_s".into()],
            &[row(0.0, 2.0, true), row(0.03, 40.0, false)],
        )
        .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "series,bus.transport_delay_s,overshoot_pct,settling_time_s,steady_state_error,iae,final_velocity,stable,status,linear_phase_margin_deg,linear_delay_margin_s"
        );
        assert_eq!(lines[1], "pi,0,2,0.1,0,0.01,0.8,true,completed,,");
        assert_eq!(lines[2], "pi,0.03,40,,0,0.01,0.8,false,completed,,");
    }
}
