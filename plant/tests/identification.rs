//! Appendix B extraction and the §6.2 least-squares identification.

use imp_plant::identification::{
    appendix_b, fit_flow, fit_torque, flow_r_squared, identify, torque_r_squared, PumpSample,
    RowSelection,
};
use imp_plant::pump::{
    self, FlowCoefficients, OperatingPoint, ReferenceConditions, TorqueCoefficients,
};

#[test]
fn appendix_b_has_every_row_with_plausible_values() {
    let rows = appendix_b();
    assert_eq!(rows.len(), 280);
    assert_eq!(rows.iter().filter(|r| r.speed_rpm == 1000.0).count(), 140);
    assert_eq!(rows.iter().filter(|r| r.speed_rpm == 1500.0).count(), 140);
    for r in &rows {
        assert!([0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0].contains(&r.voltage_v));
        assert!((0.0..=18.0).contains(&r.q_inlet_l_per_min));
        assert!((0.0..=r.q_inlet_l_per_min).contains(&r.q_discharge_l_per_min));
        assert!((30.0..=400.0).contains(&r.torque_in_lbf));
        assert!((1.9..=4.0).contains(&r.p_inlet_mpa));
        assert!((0.3..=26.0).contains(&r.p_discharge_mpa));
        assert!((25.0..=55.0).contains(&r.temp_in_c) && r.temp_head_c >= r.temp_in_c);
        assert!(r.temp_out_c > 25.0);
    }
    // Sweeps of 7 voltages; the 1500 rpm sweep at P_i ≈ 3.7 MPa is printed twice.
    assert_eq!(rows.iter().filter(|r| r.voltage_v == 0.0).count(), 40);
    assert_eq!(rows[210..217], rows[217..224]);
}

/// Operating points spread like the test matrix (speeds 0.4/0.6, valve-limited and full flow).
fn synthetic_points() -> Vec<OperatingPoint> {
    let mut points = vec![];
    for speed_hat in [0.4, 0.6, 0.8] {
        for area in [0.05, 0.1, 0.2, 0.3, 0.5, 0.9] {
            for pressure in [0.05, 0.2, 0.4, 0.8, 1.0] {
                points.push(OperatingPoint {
                    valve_area_hat: area,
                    inlet_pressure_hat: 1.25,
                    discharge_pressure_hat: pressure,
                    speed_hat,
                });
            }
        }
    }
    points
}

#[test]
fn fitting_synthetic_data_recovers_the_coefficients() {
    let flow = FlowCoefficients {
        k0_hat: 0.03,
        k1_hat: 0.02,
        k2_hat: 0.005,
    };
    let torque = TorqueCoefficients {
        psi_hat: 0.09,
        c_hat: 0.5,
        starting_torque_hat: 0.12,
    };
    let samples: Vec<PumpSample> = synthetic_points()
        .into_iter()
        .map(|point| PumpSample {
            point,
            flow_hat: pump::discharge_flow_hat(&point, &flow),
            torque_hat: pump::shaft_torque_hat(&point, &torque),
        })
        .collect();
    let fitted_flow = fit_flow(&samples).unwrap();
    let fitted_torque = fit_torque(&samples).unwrap();
    for (got, want) in [
        (fitted_flow.k0_hat, flow.k0_hat),
        (fitted_flow.k1_hat, flow.k1_hat),
        (fitted_flow.k2_hat, flow.k2_hat),
        (fitted_torque.psi_hat, torque.psi_hat),
        (fitted_torque.c_hat, torque.c_hat),
        (
            fitted_torque.starting_torque_hat,
            torque.starting_torque_hat,
        ),
    ] {
        assert!((got - want).abs() < 1e-10, "{got} vs {want}");
    }
    assert!((flow_r_squared(&samples, &fitted_flow) - 1.0).abs() < 1e-12);
    assert!((torque_r_squared(&samples, &fitted_torque) - 1.0).abs() < 1e-12);
}

/// Bounds that hold by construction, not by a remembered run: least squares minimises the same
/// residual that R² measures, over a model family that contains both Table 6.1's coefficients
/// and the lossless pump (all coefficients 0, torque = T̂_s-free ideal torque), so the fitted R²
/// can be no lower than either on the same rows. On top, the dissertation reports 0.99 / 0.97
/// for the same model on a subset of these data; allowing for the undocumented C_d and ρ
/// (which rescale Â_v), the fit must reach at least 0.95 on the rows it uses.
#[test]
fn fitted_r_squared_is_bounded_below() {
    let reference = ReferenceConditions::default();
    let rows = appendix_b();
    let zero_flow = FlowCoefficients {
        k0_hat: 0.0,
        k1_hat: 0.0,
        k2_hat: 0.0,
    };
    let zero_torque = TorqueCoefficients {
        psi_hat: 0.0,
        c_hat: 0.0,
        starting_torque_hat: 0.0,
    };
    for fit in identify(&reference).fits {
        let samples = fit.selection.select(&rows, &reference);
        let lossless_flow = flow_r_squared(&samples, &zero_flow);
        let lossless_torque = torque_r_squared(&samples, &zero_torque);
        let slack = 1e-12;
        assert!(fit.flow_r_squared + slack >= fit.table_6_1_flow_r_squared.max(lossless_flow));
        assert!(
            fit.torque_r_squared + slack >= fit.table_6_1_torque_r_squared.max(lossless_torque)
        );
        assert!(
            fit.flow_r_squared > 0.95 && fit.torque_r_squared > 0.95,
            "{fit:?}"
        );
    }
}

#[test]
fn row_selections_pick_the_documented_rows() {
    let reference = ReferenceConditions::default();
    let rows = appendix_b();
    assert_eq!(RowSelection::All.select(&rows, &reference).len(), 280);
    let metering = RowSelection::InletMeteringMode.select(&rows, &reference);
    assert!(metering
        .iter()
        .all(|s| s.point.valve_area_hat > 0.0 && s.point.is_inlet_metering()));
    // Two sweeps per speed sit at P_i ≈ 2.5 MPa, 7 rows each... checked via the mean inlet pressure.
    let subset = RowSelection::InletPressure2p5Mpa.select(&rows, &reference);
    assert_eq!(subset.len() % 7, 0);
    let mean = subset
        .iter()
        .map(|s| s.point.inlet_pressure_hat * 2.0)
        .sum::<f64>()
        / subset.len() as f64;
    assert!((mean - 2.5).abs() < 0.25);
}

#[test]
fn report_prints() {
    let report = identify(&ReferenceConditions::default());
    let text = report.to_string();
    assert!(text.contains("k0_hat") && text.contains("R2 torque"));
    println!("{text}");
}
