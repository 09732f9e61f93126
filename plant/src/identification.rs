//! Identification of the pump coefficients (§6.2, eqs 6.1-6.3) from the Appendix B
//! measurements in `data/appendix_b.csv`.

use std::fmt;

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use crate::pump::{
    self, FlowCoefficients, OperatingPoint, ReferenceConditions, TorqueCoefficients,
};

/// Appendix B, every row in the order printed (280 rows, one 7-row sweep printed twice).
pub const APPENDIX_B_CSV: &str = include_str!("../../data/appendix_b.csv");

/// 1 in·lbf in N·m.
pub const NM_PER_IN_LBF: f64 = 0.112984829;
/// 1 l/min in m³/s.
pub const M3_S_PER_L_MIN: f64 = 1.0 / 60000.0;

/// One Appendix B row, in the units printed there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub q_inlet_l_per_min: f64,
    pub q_discharge_l_per_min: f64,
    pub torque_in_lbf: f64,
    pub p_inlet_mpa: f64,
    pub p_discharge_mpa: f64,
    pub voltage_v: f64,
    pub temp_in_c: f64,
    pub temp_out_c: f64,
    pub temp_head_c: f64,
    pub speed_rpm: f64,
}

/// A malformed measurement file.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DataError {
    #[error("line {line}: expected 10 comma-separated numbers, got `{text}`")]
    BadRow { line: usize, text: String },
}

/// Parses the CSV (one header line, then 10 numbers per line, in `Measurement` field order).
pub fn parse_measurements(csv: &str) -> Result<Vec<Measurement>, DataError> {
    csv.lines()
        .enumerate()
        .skip(1)
        .filter(|(_, text)| !text.trim().is_empty())
        .map(|(index, text)| {
            let bad = || DataError::BadRow {
                line: index + 1,
                text: text.to_owned(),
            };
            let values: Vec<f64> = text
                .split(',')
                .map(|field| field.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad())?;
            let [q_in, q_d, torque, p_i, p_d, volts, t_in, t_out, t_head, rpm] = values[..] else {
                return Err(bad());
            };
            Ok(Measurement {
                q_inlet_l_per_min: q_in,
                q_discharge_l_per_min: q_d,
                torque_in_lbf: torque,
                p_inlet_mpa: p_i,
                p_discharge_mpa: p_d,
                voltage_v: volts,
                temp_in_c: t_in,
                temp_out_c: t_out,
                temp_head_c: t_head,
                speed_rpm: rpm,
            })
        })
        .collect()
}

/// The embedded Appendix B data.
pub fn appendix_b() -> Vec<Measurement> {
    parse_measurements(APPENDIX_B_CSV).expect("data/appendix_b.csv is checked by the tests")
}

/// A measurement in the §3.2.3 scaling: operating point plus measured Q̂_d and T̂.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PumpSample {
    pub point: OperatingPoint,
    pub flow_hat: f64,
    pub torque_hat: f64,
}

impl Measurement {
    /// Converts units (MPa, l/min, in·lbf, rpm) and scales; the valve area comes from the
    /// voltage through eq 3.10.
    pub fn to_sample(&self, reference: &ReferenceConditions) -> PumpSample {
        PumpSample {
            point: OperatingPoint {
                valve_area_hat: pump::valve_area_from_voltage_m2(self.voltage_v)
                    / reference.area_scale_m2(),
                inlet_pressure_hat: self.p_inlet_mpa * 1e6 / reference.inlet_pressure_pa,
                discharge_pressure_hat: self.p_discharge_mpa * 1e6
                    / reference.discharge_pressure_pa,
                speed_hat: self.speed_rpm / reference.speed_rpm,
            },
            flow_hat: self.q_discharge_l_per_min * M3_S_PER_L_MIN / reference.flow_scale_m3_s(),
            torque_hat: self.torque_in_lbf * NM_PER_IN_LBF / reference.torque_scale_nm(),
        }
    }
}

/// Which Appendix B rows enter a fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowSelection {
    /// All 280 rows (ideal flow capped by eq 3.7 where the pump runs full).
    All,
    /// Valve open and the flow limited by the valve, not the displacement (§6.4.1): the rows
    /// where eq 3.29 without the cap holds, as eq 6.1 is written.
    InletMeteringMode,
    /// Whole voltage sweeps whose mean inlet pressure is 2.5 ± 0.25 MPa (the §6.2 subset).
    InletPressure2p5Mpa,
}

impl RowSelection {
    pub const ALL: [RowSelection; 3] = [
        RowSelection::All,
        RowSelection::InletMeteringMode,
        RowSelection::InletPressure2p5Mpa,
    ];

    fn describe(self) -> &'static str {
        match self {
            RowSelection::All => "all rows",
            RowSelection::InletMeteringMode => "inlet-metering mode (0 < Â_v√P̂_i < ω̂)",
            RowSelection::InletPressure2p5Mpa => "sweeps at P_i ≈ 2.5 MPa",
        }
    }

    /// The selected samples; a sweep starts at each 0 V row.
    pub fn select(self, rows: &[Measurement], reference: &ReferenceConditions) -> Vec<PumpSample> {
        let sweep_starts: Vec<usize> = (0..rows.len())
            .filter(|&i| rows[i].voltage_v == 0.0)
            .chain([rows.len()])
            .collect();
        sweep_starts
            .windows(2)
            .flat_map(|bounds| {
                let sweep = &rows[bounds[0]..bounds[1]];
                let mean_inlet_mpa =
                    sweep.iter().map(|m| m.p_inlet_mpa).sum::<f64>() / sweep.len() as f64;
                sweep.iter().filter(move |m| match self {
                    RowSelection::All => true,
                    RowSelection::InletMeteringMode => {
                        let point = m.to_sample(reference).point;
                        point.valve_area_hat > 0.0 && point.is_inlet_metering()
                    }
                    RowSelection::InletPressure2p5Mpa => (mean_inlet_mpa - 2.5).abs() <= 0.25,
                })
            })
            .map(|m| m.to_sample(reference))
            .collect()
    }
}

/// Least-squares solution of A c ≈ F by SVD. Eq 6.3's (AᵀA)⁻¹AᵀF is the same minimiser, but
/// forming AᵀA squares the condition number (the √P̂ and P̂ columns are nearly collinear).
fn least_squares(a: DMatrix<f64>, f: DVector<f64>) -> Option<DVector<f64>> {
    a.svd(true, true).solve(&f, 1e-12).ok()
}

/// Eq 6.1: rows [P̂_d q̂, P̂_d, √P̂_d] · [k̂0, k̂1, k̂2] = q̂ − Q̂_d, with q̂ the capped ideal flow.
pub fn fit_flow(samples: &[PumpSample]) -> Option<FlowCoefficients> {
    let a = DMatrix::from_fn(samples.len(), 3, |i, j| {
        let p = &samples[i].point;
        let pressure = p.discharge_pressure_hat;
        [
            pressure * p.ideal_flow_hat(),
            pressure,
            pump::signed_sqrt(pressure),
        ][j]
    });
    let f = DVector::from_fn(samples.len(), |i, _| {
        samples[i].point.ideal_flow_hat() - samples[i].flow_hat
    });
    let c = least_squares(a, f)?;
    Some(FlowCoefficients {
        k0_hat: c[0],
        k1_hat: c[1],
        k2_hat: c[2],
    })
}

/// Eq 6.2 without the Â·X column (Â ≈ 0, B̂ not given): rows [ω̂ − q̂, (P̂_d q̂/ω̂) Y, 1] ·
/// [ψ̂, Ĉ, T̂_s] = T̂ − P̂_d q̂/ω̂.
pub fn fit_torque(samples: &[PumpSample]) -> Option<TorqueCoefficients> {
    let a = DMatrix::from_fn(samples.len(), 3, |i, j| {
        let p = &samples[i].point;
        [
            p.speed_hat - p.ideal_flow_hat(),
            p.hydrodynamic_friction_regressor(),
            1.0,
        ][j]
    });
    let f = DVector::from_fn(samples.len(), |i, _| {
        samples[i].torque_hat - samples[i].point.ideal_torque_hat()
    });
    let c = least_squares(a, f)?;
    Some(TorqueCoefficients {
        psi_hat: c[0],
        c_hat: c[1],
        starting_torque_hat: c[2],
    })
}

/// Coefficient of determination 1 − SS_res/SS_tot of `predicted` against `measured`.
pub fn r_squared(measured: &[f64], predicted: &[f64]) -> f64 {
    let mean = measured.iter().sum::<f64>() / measured.len() as f64;
    let residual: f64 = measured
        .iter()
        .zip(predicted)
        .map(|(m, p)| (m - p).powi(2))
        .sum();
    let total: f64 = measured.iter().map(|m| (m - mean).powi(2)).sum();
    1.0 - residual / total
}

/// R² of eq 3.29 for Q̂_d.
pub fn flow_r_squared(samples: &[PumpSample], coefficients: &FlowCoefficients) -> f64 {
    let measured: Vec<f64> = samples.iter().map(|s| s.flow_hat).collect();
    let predicted: Vec<f64> = samples
        .iter()
        .map(|s| pump::discharge_flow_hat(&s.point, coefficients))
        .collect();
    r_squared(&measured, &predicted)
}

/// R² of eq 3.31 for T̂.
pub fn torque_r_squared(samples: &[PumpSample], coefficients: &TorqueCoefficients) -> f64 {
    let measured: Vec<f64> = samples.iter().map(|s| s.torque_hat).collect();
    let predicted: Vec<f64> = samples
        .iter()
        .map(|s| pump::shaft_torque_hat(&s.point, coefficients))
        .collect();
    r_squared(&measured, &predicted)
}

/// Fit and scores for one row selection.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectionFit {
    pub selection: RowSelection,
    pub rows: usize,
    pub flow: FlowCoefficients,
    pub torque: TorqueCoefficients,
    pub flow_r_squared: f64,
    pub torque_r_squared: f64,
    /// R² that Table 6.1's own coefficients reach on the same rows.
    pub table_6_1_flow_r_squared: f64,
    pub table_6_1_torque_r_squared: f64,
}

impl SelectionFit {
    pub fn new(selection: RowSelection, samples: &[PumpSample]) -> Option<SelectionFit> {
        let flow = fit_flow(samples)?;
        let torque = fit_torque(samples)?;
        Some(SelectionFit {
            selection,
            rows: samples.len(),
            flow,
            torque,
            flow_r_squared: flow_r_squared(samples, &flow),
            torque_r_squared: torque_r_squared(samples, &torque),
            table_6_1_flow_r_squared: flow_r_squared(samples, &FlowCoefficients::default()),
            table_6_1_torque_r_squared: torque_r_squared(samples, &TorqueCoefficients::default()),
        })
    }
}

/// Discharge coefficient the data imply for the assumed ρ: least-squares slope (through 0) of
/// the measured Q_d against A_v √(2P_i/ρ) (eqs 3.6, 3.10) over valve-limited rows with
/// P_d < 3 MPa, where leakage and compression are below ~2 % of the flow. Only the product
/// C_d/√ρ is identifiable this way; ρ itself is not in Appendix B.
pub fn implied_discharge_coefficient(rows: &[Measurement], reference: &ReferenceConditions) -> f64 {
    let (mut flow_times_ideal, mut ideal_squared) = (0.0, 0.0);
    for m in rows {
        let point = m.to_sample(reference).point;
        if m.p_discharge_mpa < 3.0 && point.valve_area_hat > 0.0 && point.is_inlet_metering() {
            let ideal_per_cd = pump::valve_area_from_voltage_m2(m.voltage_v)
                * (2.0 * m.p_inlet_mpa * 1e6 / reference.fluid_density_kg_per_m3).sqrt();
            flow_times_ideal += m.q_discharge_l_per_min * M3_S_PER_L_MIN * ideal_per_cd;
            ideal_squared += ideal_per_cd * ideal_per_cd;
        }
    }
    flow_times_ideal / ideal_squared
}

/// Everything `orchestrator identify` prints.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentificationReport {
    pub reference: ReferenceConditions,
    /// See `implied_discharge_coefficient`.
    pub implied_discharge_coefficient: f64,
    pub fits: Vec<SelectionFit>,
}

/// The report for the decided C_d and ρ (`ReferenceConditions::default`).
pub fn report() -> IdentificationReport {
    identify(&ReferenceConditions::default())
}

/// Fits eqs 6.1 and 6.2 to the Appendix B data for every `RowSelection`.
pub fn identify(reference: &ReferenceConditions) -> IdentificationReport {
    let rows = appendix_b();
    IdentificationReport {
        reference: *reference,
        implied_discharge_coefficient: implied_discharge_coefficient(&rows, reference),
        fits: RowSelection::ALL
            .iter()
            .filter_map(|&selection| {
                SelectionFit::new(selection, &selection.select(&rows, reference))
            })
            .collect(),
    }
}

/// A report row: label, Table 6.1 value (if it has one), value of a fit.
type ReportRow = (&'static str, Option<f64>, fn(&SelectionFit) -> f64);

const REPORT_ROWS: [ReportRow; 10] = [
    ("k0_hat", Some(0.0375), |s| s.flow.k0_hat),
    ("k1_hat", Some(0.0119), |s| s.flow.k1_hat),
    ("k2_hat", Some(0.0029), |s| s.flow.k2_hat),
    ("psi_hat", Some(0.0943), |s| s.torque.psi_hat),
    ("C_hat", Some(0.5631), |s| s.torque.c_hat),
    ("Ts_hat", Some(0.1257), |s| s.torque.starting_torque_hat),
    ("R2 flow, fitted (claimed 0.99)", Some(0.99), |s| {
        s.flow_r_squared
    }),
    ("R2 torque, fitted (claimed 0.97)", Some(0.97), |s| {
        s.torque_r_squared
    }),
    ("R2 flow, Table 6.1 coefficients", None, |s| {
        s.table_6_1_flow_r_squared
    }),
    ("R2 torque, Table 6.1 coefficients", None, |s| {
        s.table_6_1_torque_r_squared
    }),
];

impl fmt::Display for IdentificationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.reference;
        writeln!(
            f,
            "Pump coefficients fitted to Appendix B (eqs 6.1, 6.2; C_d = {}, rho = {} kg/m^3, \
             P_dr = {} MPa, P_ir = {} MPa, w_r = {} rpm, V_d = {:e} m^3/rad)",
            r.discharge_coefficient,
            r.fluid_density_kg_per_m3,
            r.discharge_pressure_pa / 1e6,
            r.inlet_pressure_pa / 1e6,
            r.speed_rpm,
            r.displacement_m3_per_rad,
        )?;
        write!(f, "{:<36}{:>10}", "", "Table 6.1")?;
        for (column, _) in self.fits.iter().enumerate() {
            write!(f, "{:>10}", format!("[{}]", column + 1))?;
        }
        writeln!(f)?;
        for (label, table, value) in REPORT_ROWS {
            let table = table.map_or_else(|| "-".to_owned(), |t| format!("{t:.4}"));
            write!(f, "{label:<36}{table:>10}")?;
            for fit in &self.fits {
                write!(f, "{:>10.4}", value(fit))?;
            }
            writeln!(f)?;
        }
        for (column, fit) in self.fits.iter().enumerate() {
            writeln!(
                f,
                "[{}] {}: {} rows",
                column + 1,
                fit.selection.describe(),
                fit.rows
            )?;
        }
        writeln!(
            f,
            "C_d implied by the low-pressure valve-limited rows for rho = {} kg/m^3: {:.3} \
             (assumed {})",
            r.fluid_density_kg_per_m3, self.implied_discharge_coefficient, r.discharge_coefficient
        )
    }
}
