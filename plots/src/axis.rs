//! Axes shared by every figure: ranges that fit the data, the panel's chart, the mesh and the
//! legend box.

use super::style::{FONT, LABEL_SIZE, TICK_SIZE};
use super::PlotError;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

/// The chart of one panel of a stacked figure: the figures' margins, and room for the x axis's
/// description on the bottom panel only.
pub fn panel_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x_range: Range<f64>,
    y_range: Range<f64>,
    is_bottom: bool,
) -> Result<ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, PlotError> {
    Ok(ChartBuilder::on(area)
        .margin_right(20)
        .margin_left(12)
        .margin_top(8)
        .x_label_area_size(if is_bottom { 48 } else { 28 })
        .y_label_area_size(80)
        .build_cartesian_2d(x_range, y_range)?)
}

/// Range covering the finite `values` plus 5 % on each side; a flat signal gets a band around
/// it so it is still drawn inside the panel. `None` if no value is finite.
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> Option<Range<f64>> {
    let (lo, hi) =
        values
            .into_iter()
            .filter(|v| v.is_finite())
            .fold(None, |acc: Option<(f64, f64)>, v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })?;
    let span = hi - lo;
    let margin = if span > 0.0 {
        0.05 * span
    } else if lo != 0.0 {
        0.1 * lo.abs()
    } else {
        1.0
    };
    Some(lo - margin..hi + margin)
}

/// Light grid, tick labels and axis descriptions (`x_desc` only on a figure's bottom panel).
pub fn draw_mesh<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    y_desc: &str,
    x_desc: Option<&str>,
) -> Result<(), PlotError>
where
    DB: DrawingBackend,
    X: Ranged + ValueFormatter<X::ValueType>,
    Y: Ranged + ValueFormatter<Y::ValueType>,
{
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_desc)
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, LABEL_SIZE))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.12));
    if let Some(x_desc) = x_desc {
        mesh.x_desc(x_desc);
    }
    mesh.draw()?;
    Ok(())
}

/// The legend of the series drawn so far, in a translucent box at `position`.
pub fn draw_legend<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, TICK_SIZE))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_ignores_nan_and_pads() {
        let r = padded_range([0.0, f64::NAN, 10.0]).unwrap();
        assert_eq!(r, -0.5..10.5);
        assert!(padded_range([f64::NAN]).is_none());
        let flat = padded_range([2.0, 2.0]).unwrap();
        assert!(flat.start < 2.0 && flat.end > 2.0);
    }
}
