//! Per-tick loop latency of a multi-process run: histogram and CDF, against the bus period and
//! the valve dead time (the loop is harmless when its latency is far below both).

use super::axis::draw_mesh;
use super::figure::{self, Figure};
use super::run::{read_columns, read_json};
use super::style::{self, FONT, TICK_SIZE, TITLE_SIZE};
use super::PlotError;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Use a log time axis when the drawn range spans more than this ratio.
const LOG_AXIS_RATIO: f64 = 20.0;
const BINS: usize = 40;

/// Latencies [µs] and the marks to compare them with.
struct LatencyFigure {
    latencies_us: Vec<f64>,
    /// (label, position [µs])
    marks: Vec<(String, f64)>,
}

/// Writes the latency histogram and CDF of `latencies_ns` (one per tick) to `out` (`.png` or
/// `.svg`), with the bus period and, when the scenario has a valve, its dead time marked.
pub fn latency_plot(
    latencies_ns: &[u64],
    bus_period_s: f64,
    valve_dead_time_s: Option<f64>,
    out: &Path,
) -> Result<(), PlotError> {
    if latencies_ns.is_empty() {
        return Err(PlotError::Empty("no latency samples".into()));
    }
    let mut marks = vec![(
        format!("bus period {}", format_us(bus_period_s * 1e6)),
        bus_period_s * 1e6,
    )];
    if let Some(dead_time_s) = valve_dead_time_s.filter(|&d| d > 0.0) {
        marks.push((
            format!("valve dead time {}", format_us(dead_time_s * 1e6)),
            dead_time_s * 1e6,
        ));
    }
    let figure = LatencyFigure {
        latencies_us: latencies_ns.iter().map(|&ns| ns as f64 * 1e-3).collect(),
        marks,
    };
    figure::render(&figure, out)
}

/// Plots `run_dir/latency.csv` (column `latency_ns`) as `run_dir/latency.png` and `.svg`. The
/// bus period is `summary.json`'s `dt_s`, the valve dead time its `valve_dead_time_s` (absent or
/// null: no valve). Returns `Ok(false)` when the run has no `latency.csv` (in-process runs).
pub fn latency_plot_from_run(run_dir: &Path) -> Result<bool, PlotError> {
    let path = run_dir.join("latency.csv");
    if !path.exists() {
        return Ok(false);
    }
    let [latencies] = read_columns(&path, &["latency_ns"])?;
    let latencies_ns: Vec<u64> = latencies.iter().map(|&ns| ns.max(0.0) as u64).collect();
    let summary_path = run_dir.join("summary.json");
    let summary = read_json(&summary_path)?;
    let bus_period_s = summary
        .get("dt_s")
        .and_then(|v| v.as_f64())
        .ok_or_else(|| PlotError::Parse {
            path: summary_path,
            line: 0,
            message: "no number `dt_s` (bus period)".into(),
        })?;
    let dead_time_s = summary.get("valve_dead_time_s").and_then(|v| v.as_f64());
    for name in ["latency.png", "latency.svg"] {
        latency_plot(
            &latencies_ns,
            bus_period_s,
            dead_time_s,
            &run_dir.join(name),
        )?;
    }
    Ok(true)
}

/// `1 ms`, `15 ms`, `250 µs`, `12.3 µs`: what the labels print (3 significant digits at most).
fn format_us(us: f64) -> String {
    let (value, unit) = if us >= 1000.0 {
        (us / 1000.0, "ms")
    } else {
        (us, "µs")
    };
    let significant: f64 = format!("{value:.2e}").parse().unwrap_or(value);
    format!("{significant} {unit}")
}

impl LatencyFigure {
    fn x_extent(&self) -> (f64, f64) {
        let values = self
            .latencies_us
            .iter()
            .copied()
            .chain(self.marks.iter().map(|m| m.1))
            .filter(|v| *v > 0.0);
        values.fold((f64::INFINITY, 0.0), |(lo, hi), v| (lo.min(v), hi.max(v)))
    }

    /// Bin edges covering [lo, hi], geometric on a log axis so bins look equally wide.
    fn bin_edges(lo: f64, hi: f64, log: bool) -> Vec<f64> {
        (0..=BINS)
            .map(|i| {
                let f = i as f64 / BINS as f64;
                if log {
                    lo * (hi / lo).powf(f)
                } else {
                    lo + (hi - lo) * f
                }
            })
            .collect()
    }

    fn draw_with_axis<DB, X>(
        &self,
        root: &DrawingArea<DB, Shift>,
        x_axis: impl Fn() -> X,
        edges: &[f64],
    ) -> Result<(), PlotError>
    where
        DB: DrawingBackend,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let mut sorted = self.latencies_us.clone();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len() as f64;
        let title = format!(
            "Loop latency per tick: {} ticks, median {}, max {}",
            sorted.len(),
            format_us(sorted[sorted.len() / 2]),
            format_us(sorted[sorted.len() - 1]),
        );
        let body = root.titled(&title, (FONT, TITLE_SIZE))?;
        let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 / 2);

        let counts = histogram(&self.latencies_us, edges);
        // Shares rather than counts, so runs of any length compare.
        let shares: Vec<f64> = counts.iter().map(|&c| c as f64 / n).collect();
        let share_top = 1.15 * shares.iter().copied().fold(0.0, f64::max);
        let mut hist = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(80)
            .build_cartesian_2d(x_axis(), 0.0..share_top)?;
        draw_mesh(&mut hist, "share of ticks per bin", None)?;
        let bar = style::series_colour(0);
        hist.draw_series(edges.windows(2).zip(&shares).filter(|(_, &s)| s > 0.0).map(
            |(edge, &share)| Rectangle::new([(edge[0], 0.0), (edge[1], share)], bar.filled()),
        ))?;
        self.draw_marks(&mut hist, 0.0..share_top, true)?;

        let mut cdf = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(x_axis(), 0.0..1.05)?;
        draw_mesh(
            &mut cdf,
            "fraction of ticks ≤ latency",
            Some("loop latency [µs]"),
        )?;
        let steps = sorted
            .iter()
            .enumerate()
            .map(|(i, &v)| (v, (i + 1) as f64 / n));
        cdf.draw_series(LineSeries::new(steps, bar.stroke_width(2)))?;
        self.draw_marks(&mut cdf, 0.0..1.05, false)?;
        Ok(())
    }

    /// Dashed vertical lines at the marks, labelled near the top (only in the upper panel).
    fn draw_marks<DB, X>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<X, RangedCoordf64>>,
        y: std::ops::Range<f64>,
        labelled: bool,
    ) -> Result<(), PlotError>
    where
        DB: DrawingBackend,
        X: Ranged<ValueType = f64>,
    {
        for (index, (label, at)) in self.marks.iter().enumerate() {
            let colour = style::series_colour(index + 1);
            chart.draw_series(DashedLineSeries::new(
                [(*at, y.start), (*at, y.end)],
                6,
                4,
                colour.stroke_width(2),
            ))?;
            if labelled {
                let height = y.end - (0.08 + 0.08 * index as f64) * (y.end - y.start);
                chart.draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (*at, height),
                    (FONT, TICK_SIZE)
                        .into_font()
                        .color(&colour)
                        .pos(Pos::new(HPos::Right, VPos::Center)),
                )))?;
            }
        }
        Ok(())
    }
}

/// Number of values in each bin [edges[i], edges[i+1]) (the last bin also takes its upper edge).
fn histogram(values: &[f64], edges: &[f64]) -> Vec<usize> {
    let bins = edges.len() - 1;
    let mut counts = vec![0; bins];
    for &v in values {
        let bin = edges[1..].partition_point(|&edge| edge <= v);
        if v >= edges[0] {
            counts[bin.min(bins - 1)] += 1;
        }
    }
    counts
}

impl Figure for LatencyFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (lo, hi) = self.x_extent();
        let log = hi / lo > LOG_AXIS_RATIO;
        if log {
            let (lo, hi) = (lo / 1.5, hi * 1.5);
            let edges = Self::bin_edges(lo, hi, true);
            self.draw_with_axis(root, || LogCoord::from((lo..hi).log_scale()), &edges)
        } else {
            let margin = 0.05 * (hi - lo).max(hi * 0.1);
            let (lo, hi) = ((lo - margin).max(0.0), hi + margin);
            let edges = Self::bin_edges(lo, hi, false);
            self.draw_with_axis(root, || RangedCoordf64::from(lo..hi), &edges)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_svg_shows, png_size};
    use super::*;

    /// A few microseconds per tick with a rare slow tail, as a loaded machine gives.
    fn latencies() -> Vec<u64> {
        (0..2000u64)
            .map(|i| 8_000 + (i * 7919) % 6_000 + if i % 250 == 0 { 400_000 } else { 0 })
            .collect()
    }

    #[test]
    fn latency_plot_marks_bus_period_and_dead_time() {
        let dir = tempfile::tempdir().unwrap();
        let svg_path = dir.path().join("latency.svg");
        latency_plot(&latencies(), 1e-3, Some(0.015), &svg_path).unwrap();
        assert_svg_shows(&svg_path, &["bus period 1 ms", "valve dead time 15 ms"]);
        let png_path = dir.path().join("latency.png");
        latency_plot(&latencies(), 1e-3, None, &png_path).unwrap();
        assert_eq!(png_size(&png_path), (1000, 800));
    }

    #[test]
    fn latency_plot_from_run_reads_latency_csv_and_skips_runs_without_it() {
        let dir = tempfile::tempdir().unwrap();
        assert!(!latency_plot_from_run(dir.path()).unwrap());
        let mut csv = String::from("tick,latency_ns,jitter_ns\n");
        for (tick, ns) in latencies().iter().enumerate() {
            csv += &format!("{tick},{ns},0\n");
        }
        std::fs::write(dir.path().join("latency.csv"), csv).unwrap();
        let summary = serde_json::json!({ "dt_s": 0.0005, "valve_dead_time_s": 0.015 });
        std::fs::write(dir.path().join("summary.json"), summary.to_string()).unwrap();
        assert!(latency_plot_from_run(dir.path()).unwrap());
        png_size(&dir.path().join("latency.png"));
        assert_svg_shows(&dir.path().join("latency.svg"), &["bus period 500 µs"]);
    }

    #[test]
    fn histogram_counts_every_value_in_range() {
        let edges = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(histogram(&[0.0, 0.5, 1.0, 2.9, 3.0], &edges), vec![2, 1, 2]);
    }

    #[test]
    fn mark_labels_use_readable_units() {
        assert_eq!(format_us(15000.0), "15 ms");
        assert_eq!(format_us(250.0), "250 µs");
        assert_eq!(format_us(12.3456), "12.3 µs");
    }
}
