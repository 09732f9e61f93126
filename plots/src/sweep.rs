//! Step-response metrics against a swept parameter: overshoot, settling time and IAE, one
//! series per label (e.g. per controller).

use super::axis::{draw_legend, draw_mesh, padded_range, panel_chart};
use super::figure::{self, Figure};
use super::style::{self, FONT, TITLE_SIZE};
use super::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The metrics of one run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// Value of the swept parameter.
    pub value: f64,
    /// Series the point belongs to (e.g. the controller).
    pub label: String,
    pub overshoot_pct: f64,
    /// `None` when the response never settled (the line breaks there).
    pub settling_time_s: Option<f64>,
    pub iae: f64,
    /// The run settled (the sweep's stability criterion); unstable points are drawn as crosses,
    /// so their overshoot and IAE do not pass for those of a settled response.
    pub stable: bool,
}

type Metric = (&'static str, fn(&SweepPoint) -> Option<f64>);

/// Half-size of the cross that marks an unstable point [px].
const UNSTABLE_MARK: i32 = 6;

const METRICS: [Metric; 3] = [
    ("overshoot [%]", |p| Some(p.overshoot_pct)),
    ("settling time [s]", |p| p.settling_time_s),
    ("IAE ∫|r − v| dt [s]", |p| Some(p.iae)),
];

struct SweepFigure<'a> {
    param_name: &'a str,
    /// Points of each label, sorted by the swept value, labels in order of first appearance.
    series: Vec<(&'a str, Vec<&'a SweepPoint>)>,
}

/// Writes the three metric panels against `param_name` to `out` (`.png` or `.svg`).
pub fn sweep_plot(rows: &[SweepPoint], param_name: &str, out: &Path) -> Result<(), PlotError> {
    if rows.is_empty() {
        return Err(PlotError::Empty("no sweep points".into()));
    }
    let mut series: Vec<(&str, Vec<&SweepPoint>)> = Vec::new();
    for row in rows {
        match series.iter_mut().find(|(label, _)| *label == row.label) {
            Some((_, points)) => points.push(row),
            None => series.push((&row.label, vec![row])),
        }
    }
    for (_, points) in &mut series {
        points.sort_by(|a, b| a.value.total_cmp(&b.value));
    }
    figure::render(&SweepFigure { param_name, series }, out)
}

impl SweepFigure<'_> {
    fn draw_metric<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        (name, metric): Metric,
        is_top: bool,
        is_bottom: bool,
    ) -> Result<(), PlotError> {
        let all = self.series.iter().flat_map(|(_, points)| points.iter());
        let x_range = padded_range(all.clone().map(|p| p.value)).unwrap_or(0.0..1.0);
        let y_range = padded_range(all.filter_map(|p| metric(p))).unwrap_or(0.0..1.0);
        let mut chart = panel_chart(area, x_range, y_range, is_bottom)?;
        draw_mesh(&mut chart, name, is_bottom.then_some(self.param_name))?;
        for (index, (label, points)) in self.series.iter().enumerate() {
            let colour = style::series_colour(index);
            // Unsettled points split the line: a segment never bridges a missing value.
            for segment in points.split(|p| metric(p).is_none()) {
                let xy = segment.iter().filter_map(|p| Some((p.value, metric(p)?)));
                chart.draw_series(LineSeries::new(xy, colour.stroke_width(2)))?;
            }
            let markers = |stable: bool| {
                points
                    .iter()
                    .filter(move |p| p.stable == stable)
                    .filter_map(|p| Some((p.value, metric(p)?)))
            };
            let series =
                chart.draw_series(markers(true).map(|xy| Circle::new(xy, 4, colour.filled())))?;
            if is_top {
                series
                    .label(*label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
            }
            chart.draw_series(
                markers(false).map(|xy| Cross::new(xy, UNSTABLE_MARK, colour.stroke_width(3))),
            )?;
        }
        let any_unstable = self.series.iter().flat_map(|(_, p)| p).any(|p| !p.stable);
        if is_top && any_unstable {
            // An empty series whose only job is the legend entry of the mark.
            chart
                .draw_series(std::iter::empty::<Cross<(f64, f64), i32>>())?
                .label("× unstable (not settled)")
                .legend(|(x, y)| Cross::new((x + 10, y), UNSTABLE_MARK, BLACK.stroke_width(3)));
        }
        if is_top {
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

impl Figure for SweepFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 1000)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let title = format!("Step response against {}", self.param_name);
        let body = root.titled(&title, (FONT, TITLE_SIZE))?;
        let panels = body.split_evenly((METRICS.len(), 1));
        for (index, (area, metric)) in panels.iter().zip(METRICS).enumerate() {
            self.draw_metric(area, metric, index == 0, index + 1 == METRICS.len())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_svg_shows, png_size};
    use super::*;

    #[test]
    fn sweep_plot_draws_one_series_per_label() {
        let rows: Vec<SweepPoint> = ["pid", "hinf"]
            .iter()
            .enumerate()
            .flat_map(|(i, label)| {
                (1..=5).map(move |k| SweepPoint {
                    value: k as f64 * 2.0,
                    label: label.to_string(),
                    overshoot_pct: 5.0 * k as f64 + i as f64,
                    settling_time_s: (k != 3).then_some(0.1 * k as f64),
                    iae: 0.02 / k as f64,
                    stable: k != 5,
                })
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let svg_path = dir.path().join("sweep.svg");
        sweep_plot(&rows, "transport delay [ticks]", &svg_path).unwrap();
        assert_svg_shows(
            &svg_path,
            &[
                "pid",
                "hinf",
                "transport delay [ticks]",
                "settling time [s]",
                "× unstable (not settled)",
            ],
        );
        let png_path = dir.path().join("sweep.png");
        sweep_plot(&rows, "transport delay [ticks]", &png_path).unwrap();
        assert_eq!(png_size(&png_path), (900, 1000));
    }
}
