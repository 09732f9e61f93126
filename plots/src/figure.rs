//! Renders a figure to PNG or SVG, chosen by the output file's extension.

use super::{style, PlotError};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A figure that draws itself on any plotters backend, so PNG and SVG share one drawing code.
pub trait Figure {
    /// Canvas size [px].
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError>;
}

/// Draws `figure` into `out` (`.png` or `.svg`).
pub fn render(figure: &impl Figure, out: &Path) -> Result<(), PlotError> {
    style::register_fonts();
    let extension = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("png") => draw_on(
            figure,
            BitMapBackend::new(out, figure.size()).into_drawing_area(),
        ),
        Some("svg") => draw_on(
            figure,
            SVGBackend::new(out, figure.size()).into_drawing_area(),
        ),
        _ => Err(PlotError::UnsupportedFormat(out.to_path_buf())),
    }
}

fn draw_on<DB: DrawingBackend>(
    figure: &impl Figure,
    root: DrawingArea<DB, Shift>,
) -> Result<(), PlotError> {
    root.fill(&WHITE)?;
    figure.draw(&root)?;
    root.present()?;
    Ok(())
}
