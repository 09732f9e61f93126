//! Table 5.1 groups from the SI defaults, and the numeric evidence for η_a = 1 and the valve gain.

use imp_plant::valve::DISSERTATION_VALVE_GAIN;
use imp_plant::{LinearParams, NonlinearParams};

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn si_defaults_reproduce_table_5_1_groups() {
    let groups = NonlinearParams::default().nondimensional_groups();
    assert!(
        relative(groups.time_constant_s, 0.0625) < 1e-12,
        "τ = V_o/(β k1)"
    );
    assert!(relative(groups.xi_1, 10.0) < 1e-4, "ξ1 = {}", groups.xi_1);
    assert!(relative(groups.xi_2, 10.0) < 1e-12, "ξ2 = {}", groups.xi_2);
    // m̂ = 50 · 1 / (25e6 · 3.5e-4 · 0.0625) = 50/546.875; Table 5.1 rounds it to 0.09.
    assert!(relative(groups.mass_hat, 50.0 / 546.875) < 1e-12);
    assert!(relative(groups.mass_hat, 0.09) < 0.016 + 1e-3);
    assert!(relative(groups.damping_hat, 0.2) < 1e-12);
    assert_eq!(groups.inlet_pressure_hat, 1.0);
    // F̂ = 0.75 ↔ 6562.5 N.
    assert!(relative(0.75 * NonlinearParams::default().force_scale_n(), 6562.5) < 1e-12);
}

#[test]
fn flow_cap_coincides_with_unit_area() {
    let params = NonlinearParams::default();
    let reference = params.pump_reference();
    // V_d ω_r = A_A v_r to 0.05 %, and the chapter-3 area scale is A_r to the same precision.
    assert!(relative(reference.flow_scale_m3_s(), params.piston_area_m2) < 5e-4);
    assert!(relative(reference.area_scale_m2(), params.max_valve_area_m2) < 5e-4);
    // The lumped k1 of Table 5.1 is Q_max/(10 P_max) (§5.2): k̂1 = 0.1.
    assert!(relative(params.flow_coefficients().k1_hat, 0.1) < 5e-4);
}

/// Eq 5.21 with e = 0.01.
fn proportional_gain(groups: &LinearParams) -> f64 {
    let e = 0.01;
    (1.0 - e) * (groups.damping_hat + groups.force_efficiency * groups.xi_2)
        / (e * groups.force_efficiency * groups.xi_1)
}

#[test]
fn eta_a_of_one_reproduces_the_stated_proportional_gains() {
    let groups = LinearParams::default();
    let kp = proportional_gain(&groups);
    // 0.99 · 10.2 / 0.1 = 100.98, vs 100.76 stated in §5.4.1.2 (0.22 %).
    assert!((kp - 100.98).abs() < 1e-9);
    assert!(relative(kp, 100.76) < 0.0022);
    // Solving eq 5.21 for η_a with K_p = 100.76: η_a = 0.99 b̂ / (0.1 K_p − 0.99 ξ2) = 1.125 > 1.
    let eta_for_stated: f64 = 0.99 * 0.2 / (0.1 * 100.76 - 0.99 * 10.0);
    assert!((eta_for_stated - 1.125).abs() < 1e-9);
    // Fast-valve PD of §5.4.2.2: K_p = 83 ≈ eq 5.21 / g (82.1), not eq 5.21 / k_s (140).
    assert!((kp / DISSERTATION_VALVE_GAIN - 82.13).abs() < 0.01);
    assert!((kp / 0.72 - 140.25).abs() < 0.01);
}
