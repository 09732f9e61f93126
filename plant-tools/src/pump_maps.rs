//! Steady-state pump maps of Figs. 6.7-6.16: discharge flow, shaft torque and overall efficiency
//! against the nondimensional valve opening, one curve per speed or pressure level. Each curve
//! is the model (eqs 3.29-3.32) at the mean conditions of one Appendix B sweep, with Table 6.1
//! coefficients (solid) and with coefficients fitted here (dashed); the sweep's measurements
//! are the markers. Appendix B has 1000 and 1500 rpm only, so a caption's 2500 rpm is matched
//! by the nearest sweeps, and the legend gives the conditions actually drawn.

use crate::pump_sweeps::{pick, Condition, Sweep, Targets};
use imp_plant::identification::{appendix_b, Measurement, PumpSample, RowSelection, SelectionFit};
use imp_plant::pump::{
    self, FlowCoefficients, OperatingPoint, ReferenceConditions, TorqueCoefficients,
};
use imp_plots::axis::{draw_legend, draw_mesh, padded_range};
use imp_plots::figure::{self, Figure};
use imp_plots::style::{self, FONT, TITLE_SIZE};
use imp_plots::PlotError;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Model points per curve.
const CURVE_POINTS: usize = 120;
/// Fraction of the data's span left free above it, where the legend goes.
const LEGEND_HEADROOM: f64 = 0.45;
/// The eq 3.10 valve spans 0-5 V in Appendix B.
const MAX_VOLTAGE_V: f64 = 5.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Quantity {
    Flow,
    Torque,
    Efficiency,
}

impl Quantity {
    fn name(self) -> &'static str {
        match self {
            Quantity::Flow => "discharge flow",
            Quantity::Torque => "shaft torque",
            Quantity::Efficiency => "overall efficiency",
        }
    }

    fn axis(self) -> &'static str {
        match self {
            Quantity::Flow => "discharge flow Qd/(Vd·ωᵣ) [-]",
            Quantity::Torque => "shaft torque T/(Pdᵣ·Vd) [-]",
            Quantity::Efficiency => "overall efficiency η [-]",
        }
    }

    fn model(self, point: &OperatingPoint, coefficients: &Coefficients) -> f64 {
        let flow = pump::discharge_flow_hat(point, &coefficients.0);
        let torque = pump::shaft_torque_hat(point, &coefficients.1);
        match self {
            Quantity::Flow => flow,
            Quantity::Torque => torque,
            Quantity::Efficiency => pump::overall_efficiency(point, flow, torque),
        }
    }

    fn measured(self, sample: &PumpSample) -> f64 {
        match self {
            Quantity::Flow => sample.flow_hat,
            Quantity::Torque => sample.torque_hat,
            Quantity::Efficiency => {
                pump::overall_efficiency(&sample.point, sample.flow_hat, sample.torque_hat)
            }
        }
    }
}

type Coefficients = (FlowCoefficients, TorqueCoefficients);

/// One dissertation figure: what is plotted, what varies between curves, and the conditions
/// its caption holds fixed (rpm, MPa).
struct MapSpec {
    figure: &'static str,
    file_stem: &'static str,
    quantity: Quantity,
    varied: Condition,
    targets: Targets,
}

const MAPS: [MapSpec; 8] = [
    MapSpec {
        figure: "Fig. 6.7",
        file_stem: "imp_flow_by_speed",
        quantity: Quantity::Flow,
        varied: Condition::Speed,
        targets: [
            (Condition::InletPressure, 2.0),
            (Condition::DischargePressure, 25.0),
        ],
    },
    MapSpec {
        figure: "Fig. 6.9",
        file_stem: "imp_flow_by_discharge_pressure",
        quantity: Quantity::Flow,
        varied: Condition::DischargePressure,
        targets: [(Condition::InletPressure, 2.0), (Condition::Speed, 2500.0)],
    },
    MapSpec {
        figure: "Fig. 6.10",
        file_stem: "imp_flow_by_inlet_pressure",
        quantity: Quantity::Flow,
        varied: Condition::InletPressure,
        targets: [
            (Condition::DischargePressure, 25.0),
            (Condition::Speed, 1000.0),
        ],
    },
    MapSpec {
        figure: "Figs. 6.11-6.12",
        file_stem: "imp_torque_by_speed",
        quantity: Quantity::Torque,
        varied: Condition::Speed,
        targets: [
            (Condition::InletPressure, 2.0),
            (Condition::DischargePressure, 25.0),
        ],
    },
    MapSpec {
        figure: "Fig. 6.13",
        file_stem: "imp_torque_by_discharge_pressure",
        quantity: Quantity::Torque,
        varied: Condition::DischargePressure,
        targets: [(Condition::InletPressure, 2.0), (Condition::Speed, 2500.0)],
    },
    MapSpec {
        figure: "Fig. 6.14",
        file_stem: "imp_efficiency_by_discharge_pressure",
        quantity: Quantity::Efficiency,
        varied: Condition::DischargePressure,
        targets: [(Condition::InletPressure, 2.0), (Condition::Speed, 2500.0)],
    },
    MapSpec {
        figure: "Fig. 6.15",
        file_stem: "imp_efficiency_by_speed",
        quantity: Quantity::Efficiency,
        varied: Condition::Speed,
        targets: [
            (Condition::InletPressure, 2.0),
            (Condition::DischargePressure, 25.0),
        ],
    },
    MapSpec {
        figure: "Fig. 6.16",
        file_stem: "imp_efficiency_by_inlet_pressure",
        quantity: Quantity::Efficiency,
        varied: Condition::InletPressure,
        targets: [
            (Condition::DischargePressure, 25.0),
            (Condition::Speed, 1000.0),
        ],
    },
];

/// Writes the pump maps of Figs. 6.7-6.16 (except 6.8, flow against speed, for which Appendix B
/// has only two speeds) as `imp_*.png` and `imp_*.svg` into `out_dir`, with the fitted curves
/// from the Appendix B rows in `fit_rows`. Returns the files written.
pub fn pump_maps(
    out_dir: &Path,
    reference: &ReferenceConditions,
    fit_rows: RowSelection,
) -> Result<Vec<PathBuf>, PlotError> {
    let rows = appendix_b();
    let fit = SelectionFit::new(fit_rows, &fit_rows.select(&rows, reference))
        .ok_or_else(|| PlotError::Empty(format!("no least-squares fit for {fit_rows:?}")))?;
    let sweeps = Sweep::split(&rows);
    std::fs::create_dir_all(out_dir).map_err(|source| PlotError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    for spec in &MAPS {
        let map = PumpMap {
            spec,
            sweeps: pick(&sweeps, spec.varied, &spec.targets),
            reference,
            table_6_1: (FlowCoefficients::default(), TorqueCoefficients::default()),
            fitted: (fit.flow, fit.torque),
        };
        for extension in ["png", "svg"] {
            let path = out_dir.join(format!("{}.{extension}", spec.file_stem));
            figure::render(&map, &path)?;
            written.push(path);
        }
    }
    Ok(written)
}

struct PumpMap<'a> {
    spec: &'a MapSpec,
    sweeps: Vec<Sweep<'a>>,
    reference: &'a ReferenceConditions,
    table_6_1: Coefficients,
    fitted: Coefficients,
}

impl PumpMap<'_> {
    /// The model along the valve's voltage range at the sweep's mean conditions: a measurement
    /// row with those conditions is scaled by the plant's own §3.2.3 helpers.
    fn curve(&self, sweep: &Sweep, coefficients: &Coefficients) -> Vec<(f64, f64)> {
        let at = Measurement {
            speed_rpm: sweep.mean(Condition::Speed),
            p_discharge_mpa: sweep.mean(Condition::DischargePressure),
            p_inlet_mpa: sweep.mean(Condition::InletPressure),
            ..sweep.rows[0]
        };
        (0..=CURVE_POINTS)
            .map(|i| {
                let voltage_v = MAX_VOLTAGE_V * i as f64 / CURVE_POINTS as f64;
                let point = Measurement { voltage_v, ..at }
                    .to_sample(self.reference)
                    .point;
                (
                    point.valve_area_hat,
                    self.spec.quantity.model(&point, coefficients),
                )
            })
            .collect()
    }

    fn data(&self, sweep: &Sweep) -> Vec<(f64, f64)> {
        sweep
            .rows
            .iter()
            .map(|m| {
                let sample = m.to_sample(self.reference);
                (
                    sample.point.valve_area_hat,
                    self.spec.quantity.measured(&sample),
                )
            })
            .collect()
    }

    fn label(&self, sweep: &Sweep) -> String {
        let fixed: Vec<String> = self
            .spec
            .targets
            .iter()
            .map(|&(c, _)| c.describe(sweep.mean(c)))
            .collect();
        let varied = self.spec.varied.describe(sweep.mean(self.spec.varied));
        format!("{varied} ({})", fixed.join(", "))
    }

    fn title(&self) -> String {
        let caption: Vec<String> = self
            .spec
            .targets
            .iter()
            .map(|&(c, value)| c.describe(value))
            .collect();
        format!(
            "{}: {} vs valve opening, data nearest {}",
            self.spec.figure,
            self.spec.quantity.name(),
            caption.join(", ")
        )
    }
}

impl Figure for PumpMap<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let curves: Vec<[Vec<(f64, f64)>; 3]> = self
            .sweeps
            .iter()
            .map(|s| {
                [
                    self.curve(s, &self.table_6_1),
                    self.curve(s, &self.fitted),
                    self.data(s),
                ]
            })
            .collect();
        let all = || curves.iter().flatten().flatten();
        let x_range = 0.0..padded_range(all().map(|p| p.0)).map_or(1.0, |r| r.end);
        let mut y_range = padded_range(all().map(|p| p.1)).unwrap_or(0.0..1.0);
        if self.spec.quantity == Quantity::Efficiency {
            // Below zero the leakage exceeds the metered flow: no operating point of interest.
            y_range.start = 0.0;
        }
        // Headroom above the curves' plateaus for the legend.
        y_range.end += LEGEND_HEADROOM * (y_range.end - y_range.start);
        let body = root.titled(&self.title(), (FONT, TITLE_SIZE - 4))?;
        let mut chart = ChartBuilder::on(&body)
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range, y_range)?;
        draw_mesh(
            &mut chart,
            self.spec.quantity.axis(),
            Some("valve opening Âv [-]"),
        )?;
        for (index, (sweep, [table, fitted, data])) in self.sweeps.iter().zip(&curves).enumerate() {
            let colour = style::series_colour(index);
            chart
                .draw_series(LineSeries::new(
                    table.iter().copied(),
                    colour.stroke_width(2),
                ))?
                .label(self.label(sweep))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
                });
            chart.draw_series(DashedLineSeries::new(
                fitted.iter().copied(),
                8,
                5,
                colour.stroke_width(2),
            ))?;
            chart.draw_series(
                data.iter()
                    .map(|&xy| Circle::new(xy, 5, colour.mix(0.8).stroke_width(2))),
            )?;
        }
        let key = style::MARKER;
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("model, Table 6.1 coefficients")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], key.stroke_width(2)));
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("model, coefficients fitted to Appendix B")
            .legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, key.stroke_width(2))
            });
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("Appendix B measurements")
            .legend(move |(x, y)| Circle::new((x + 12, y), 5, key.stroke_width(2)));
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use imp_plots::test_support::{png_size, svg_texts};

    #[test]
    fn pump_maps_draw_every_figure_with_model_and_data() {
        let dir = tempfile::tempdir().unwrap();
        let written = pump_maps(
            dir.path(),
            &ReferenceConditions::default(),
            RowSelection::InletPressure2p5Mpa,
        )
        .unwrap();
        assert_eq!(written.len(), 2 * MAPS.len());
        for path in written.iter().filter(|p| p.extension().unwrap() == "png") {
            assert_eq!(png_size(path), (1000, 700));
        }
        let texts = svg_texts(&dir.path().join("imp_flow_by_speed.svg"));
        assert!(texts[0].starts_with("Fig. 6.7: discharge flow"));
        let curves: Vec<&String> = texts.iter().filter(|t| t.contains(" rpm (Pi ")).collect();
        assert_eq!(
            curves.len(),
            2,
            "one curve per Appendix B speed: {curves:?}"
        );
        assert!(texts.iter().any(|t| t == "Appendix B measurements"));
    }
}
