//! A time plot of chosen trace columns, one panel each, for any run: the figure of a system
//! run, whose trace has a column per `participant.port` instead of the IMP loop's channels, and
//! of whatever signals a user picks from a loop's trace.

use super::axis::{draw_mesh, padded_range, panel_chart};
use super::figure::Figure;
use super::run::{read_column_list, read_header, run_title};
use super::style::{self, FONT, TITLE_SIZE};
use super::time_panels::thinned;
use super::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Columns of every trace that are time, not signals.
const TIME_COLUMNS: [&str; 2] = ["tick", "t_s"];
const PANEL_HEIGHT_PX: u32 = 230;
const TITLE_HEIGHT_PX: u32 = 60;

/// Signals of one run over time.
pub(crate) struct SignalPanels {
    title: String,
    t_s: Vec<f64>,
    signals: Vec<(String, Vec<f64>)>,
}

impl SignalPanels {
    /// `signals` of `dir/trace.csv`, in the order given; every signal column when it is empty.
    pub(crate) fn load(dir: &Path, signals: &[String]) -> Result<Self, PlotError> {
        let path = dir.join("trace.csv");
        let header = read_header(&path)?;
        let available: Vec<&str> = header
            .iter()
            .map(String::as_str)
            .filter(|column| !TIME_COLUMNS.contains(column))
            .collect();
        let chosen: Vec<&str> = match signals {
            [] => available.clone(),
            _ => signals.iter().map(String::as_str).collect(),
        };
        if let Some(unknown) = chosen.iter().find(|s| !available.contains(s)) {
            return Err(PlotError::UnknownSignal {
                signal: unknown.to_string(),
                path,
                available: available.join(", "),
            });
        }
        if chosen.is_empty() {
            return Err(PlotError::Empty(format!(
                "{} has no signal columns",
                path.display()
            )));
        }
        let names: Vec<&str> = std::iter::once("t_s")
            .chain(chosen.iter().copied())
            .collect();
        let mut columns = read_column_list(&path, &names)?.into_iter();
        let t_s = columns.next().unwrap_or_default();
        if t_s.is_empty() {
            return Err(PlotError::Empty(format!("{} has no rows", path.display())));
        }
        Ok(SignalPanels {
            title: run_title(dir)?,
            t_s,
            signals: chosen.iter().map(|s| s.to_string()).zip(columns).collect(),
        })
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        index: usize,
        is_bottom: bool,
    ) -> Result<(), PlotError> {
        let (name, values) = &self.signals[index];
        let first = self.t_s[0];
        let last = self.t_s[self.t_s.len() - 1];
        let time_range = if last > first {
            first..last
        } else {
            first..first + 1.0
        };
        // Non-finite values (a participant's NaN) are left out rather than breaking the axis.
        let y_range =
            padded_range(values.iter().copied().filter(|v| v.is_finite())).unwrap_or(-1.0..1.0);
        let mut chart = panel_chart(area, time_range, y_range, is_bottom)?;
        draw_mesh(&mut chart, name, is_bottom.then_some("time t [s]"))?;
        let points = self
            .t_s
            .iter()
            .copied()
            .zip(values.iter().copied())
            .filter(|(_, v)| v.is_finite());
        chart.draw_series(LineSeries::new(
            thinned(points),
            style::series_colour(index).stroke_width(2),
        ))?;
        Ok(())
    }
}

impl Figure for SignalPanels {
    fn size(&self) -> (u32, u32) {
        (
            1000,
            TITLE_HEIGHT_PX + PANEL_HEIGHT_PX * self.signals.len() as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let body = root.titled(&self.title, (FONT, TITLE_SIZE))?;
        let panels = body.split_evenly((self.signals.len(), 1));
        for (index, area) in panels.iter().enumerate() {
            self.draw_panel(area, index, index + 1 == self.signals.len())?;
        }
        Ok(())
    }
}
