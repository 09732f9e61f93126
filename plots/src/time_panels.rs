//! The stacked time panels of Figs. 6.17-6.27 (velocity against reference, pressure, valve
//! area, command), for one run or several overlaid. The disturbance instant is a dotted
//! vertical line in every panel.

use super::axis::{draw_legend, draw_mesh, padded_range, panel_chart};
use super::figure::Figure;
use super::run::{Fidelity, Run};
use super::style::{self, FONT, TITLE_SIZE};
use super::PlotError;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::ops::Range;

/// At most this many points per drawn line: about two per pixel column keeps every visible
/// feature, and a 125 000-tick run still makes an SVG of a few hundred kB.
const MAX_LINE_POINTS: usize = 2000;

/// `points` thinned by largest-triangle-three-buckets: one point per bucket, the one that spans
/// the largest triangle with its neighbours, so peaks survive. (A min/max envelope would zigzag,
/// and the bitmap backend draws sharp reversals of thick lines as long miter spikes.)
pub(crate) fn thinned(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let points: Vec<(f64, f64)> = points.collect();
    let n = points.len();
    if n <= MAX_LINE_POINTS {
        return points;
    }
    let buckets = MAX_LINE_POINTS - 2;
    let bound = |i: usize| (1 + i * (n - 2) / buckets).min(n - 1);
    let mut kept = vec![points[0]];
    for i in 0..buckets {
        let next = &points[bound(i + 1)..bound(i + 2).max(bound(i + 1) + 1).min(n)];
        let (cx, cy) = next.iter().fold((0.0, 0.0), |(x, y), p| (x + p.0, y + p.1));
        let (cx, cy) = (cx / next.len() as f64, cy / next.len() as f64);
        let (ax, ay) = kept[kept.len() - 1];
        let area = |p: &&(f64, f64)| ((ax - cx) * (p.1 - ay) - (ax - p.0) * (cy - ay)).abs();
        let bucket = &points[bound(i)..bound(i + 1)];
        if let Some(best) = bucket.iter().max_by(|a, b| area(a).total_cmp(&area(b))) {
            kept.push(*best);
        }
    }
    kept.push(points[n - 1]);
    kept
}

/// One plotted trace channel.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Channel {
    Velocity,
    Pressure,
    ValveArea,
    Command,
}

impl Channel {
    const ALL: [Channel; 4] = [
        Channel::Velocity,
        Channel::Pressure,
        Channel::ValveArea,
        Channel::Command,
    ];

    fn values(self, run: &Run) -> &[f64] {
        match self {
            Channel::Velocity => &run.velocity,
            Channel::Pressure => &run.pressure,
            Channel::ValveArea => &run.valve_area,
            Channel::Command => &run.command,
        }
    }

    /// Axis label and the factor from trace units to axis units (MPa and mm² read better than
    /// Pa and m²).
    fn axis(self, fidelity: Fidelity) -> (&'static str, f64) {
        match (self, fidelity) {
            (Channel::Velocity, Fidelity::Linear) => ("velocity v/vᵣ [-]", 1.0),
            (Channel::Velocity, Fidelity::Nonlinear) => ("velocity v [m/s]", 1.0),
            (Channel::Pressure, Fidelity::Linear) => ("pressure P/(25 MPa) [-]", 1.0),
            (Channel::Pressure, Fidelity::Nonlinear) => ("pressure P [MPa]", 1e-6),
            (Channel::ValveArea, Fidelity::Linear) => ("valve area A/Aᵣ [-]", 1.0),
            (Channel::ValveArea, Fidelity::Nonlinear) => ("valve area A [mm²]", 1e6),
            (Channel::Command, _) => ("command u [-]", 1.0),
        }
    }
}

/// `text` followed by how the run was cut short, if it was: a partial run must not pass for a
/// complete one.
fn with_interruption(text: String, run: &Run) -> String {
    match &run.interruption {
        Some(interruption) => format!("{text} — {interruption}"),
        None => text,
    }
}

/// Runs to draw, each with its legend label, under one title.
pub(crate) struct TimePanels<'a> {
    title: String,
    runs: Vec<(&'a Run, String)>,
}

impl<'a> TimePanels<'a> {
    /// One run: the legend says which line is which signal.
    pub(crate) fn single(run: &'a Run) -> Self {
        let title = match &run.controller {
            Some(controller) => format!("{} ({controller})", run.label),
            None => run.label.clone(),
        };
        TimePanels {
            title: with_interruption(title, run),
            runs: vec![(run, "velocity".to_string())],
        }
    }

    /// Several runs: the legend names the runs. Their channels must share units.
    pub(crate) fn overlay(runs: &'a [Run]) -> Result<Self, PlotError> {
        let first = runs
            .first()
            .ok_or_else(|| PlotError::Empty("no runs to overlay".into()))?;
        if let Some(other) = runs.iter().find(|r| r.fidelity != first.fidelity) {
            return Err(PlotError::MixedFidelity(
                first.fidelity.name(),
                other.fidelity.name(),
            ));
        }
        let labels: Vec<&str> = runs.iter().map(|r| r.label.as_str()).collect();
        Ok(TimePanels {
            title: labels.join(" vs "),
            runs: runs
                .iter()
                .map(|r| (r, with_interruption(r.label.clone(), r)))
                .collect(),
        })
    }

    fn fidelity(&self) -> Fidelity {
        self.runs[0].0.fidelity
    }

    fn time_range(&self) -> Range<f64> {
        let times = self.runs.iter().flat_map(|(r, _)| r.t_s.iter().copied());
        let (lo, hi) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
            (lo.min(t), hi.max(t))
        });
        if hi > lo {
            lo..hi
        } else {
            lo..lo + 1.0
        }
    }

    /// Distinct disturbance instants (usually one, shared by all runs).
    fn onsets(&self) -> Vec<f64> {
        let mut onsets: Vec<f64> = self
            .runs
            .iter()
            .filter_map(|(r, _)| r.disturbance_onset_s)
            .collect();
        onsets.sort_by(f64::total_cmp);
        onsets.dedup();
        onsets
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        channel: Channel,
        is_bottom: bool,
    ) -> Result<(), PlotError> {
        let (label, scale) = channel.axis(self.fidelity());
        let mut values: Vec<f64> = self
            .runs
            .iter()
            .flat_map(|(r, _)| channel.values(r).iter().map(|v| v * scale))
            .collect();
        if channel == Channel::Velocity {
            values.extend(
                self.runs
                    .iter()
                    .flat_map(|(r, _)| r.reference.iter().copied()),
            );
        }
        let y_range = padded_range(values).unwrap_or(-1.0..1.0);
        let mut chart = panel_chart(area, self.time_range(), y_range.clone(), is_bottom)?;
        draw_mesh(&mut chart, label, is_bottom.then_some("time t [s]"))?;

        if channel == Channel::Velocity {
            for (index, (run, _)) in self.runs.iter().enumerate() {
                let series = chart.draw_series(DashedLineSeries::new(
                    thinned(run.t_s.iter().copied().zip(run.reference.iter().copied())),
                    8,
                    5,
                    style::REFERENCE.stroke_width(1),
                ))?;
                if index == 0 {
                    series.label("reference").legend(|(x, y)| {
                        DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, style::REFERENCE)
                    });
                }
            }
        }
        for (index, (run, name)) in self.runs.iter().enumerate() {
            let colour = style::series_colour(index);
            let points = run
                .t_s
                .iter()
                .zip(channel.values(run))
                .map(|(&t, &v)| (t, v * scale));
            let series =
                chart.draw_series(LineSeries::new(thinned(points), colour.stroke_width(2)))?;
            if channel == Channel::Velocity {
                series.label(name.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                });
            }
        }
        for (index, &onset) in self.onsets().iter().enumerate() {
            let line = [(onset, y_range.start), (onset, y_range.end)];
            let series = chart.draw_series(DashedLineSeries::new(
                line,
                3,
                4,
                style::MARKER.stroke_width(2),
            ))?;
            if channel == Channel::Velocity && index == 0 {
                series.label("disturbance onset").legend(|(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 3, 4, style::MARKER)
                });
            }
        }
        if channel == Channel::Velocity {
            draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        Ok(())
    }
}

impl Figure for TimePanels<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 1150)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let body = root.titled(&self.title, (FONT, TITLE_SIZE))?;
        let panels = body.split_evenly((Channel::ALL.len(), 1));
        for (index, (area, channel)) in panels.iter().zip(Channel::ALL).enumerate() {
            self.draw_panel(area, channel, index + 1 == Channel::ALL.len())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_short_lines_and_the_peaks_of_long_ones() {
        let short: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 0.0)).collect();
        assert_eq!(thinned(short.iter().copied()), short);
        let spike_at = 77_777;
        let long = (0..125_000).map(|i| (i as f64, if i == spike_at { 5.0 } else { 0.0 }));
        let thin = thinned(long);
        assert!(thin.len() <= MAX_LINE_POINTS);
        assert!(thin.contains(&(spike_at as f64, 5.0)));
        assert!(
            thin.windows(2).all(|w| w[0].0 < w[1].0),
            "time order is kept"
        );
    }
}
