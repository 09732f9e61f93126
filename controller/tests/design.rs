//! Gain formulas of §5.4.1.2 (eqs. 5.19-5.22) checked through the closed loop they design.

use approx::assert_relative_eq;
use imp_controller::design::*;

fn fast_valve() -> PlantGroups {
    // Table 5.1: k_v = 3.75e-6 m^2/V, k_s = 0.72, V_r = 3.7 V; A_r = 6.5e-6 m^2 / 0.8.
    PlantGroups {
        valve_gain: valve_static_gain(3.75e-6, 0.72, 3.7, 6.5e-6 / 0.8),
        ..PlantGroups::table_5_1()
    }
}

#[test]
fn kp_gives_the_requested_steady_error() {
    for plant in [PlantGroups::table_5_1(), fast_valve()] {
        let e = 0.01;
        let kp = kp_for_steady_error(e, &plant);
        let (num, [_, _, a0]) = plant.pd_closed_loop(kp, 11.0);
        assert_relative_eq!(num / a0, 1.0 - e, epsilon = 1e-12);
    }
}

/// By hand, Table 5.1: K_p = 0.99 (0.2 + 10) / (0.01 * 10) = 10.098 / 0.1 = 100.98, not the
/// printed 100.76. eta_a = 1.125 reproduces the print: 0.99 * 11.45 / 0.1125 = 100.76.
#[test]
fn kp_table_5_1_by_hand_and_the_printed_value() {
    assert_relative_eq!(
        kp_for_steady_error(0.01, &PlantGroups::table_5_1()),
        100.98,
        epsilon = 1e-9
    );
    let eta_1_125 = PlantGroups {
        force_efficiency: 1.125,
        ..PlantGroups::table_5_1()
    };
    assert_relative_eq!(
        kp_for_steady_error(0.01, &eta_1_125),
        100.76,
        epsilon = 1e-9
    );
}

/// By hand: g = 3.75e-6 * 0.72 * 3.7 / 8.125e-6 = 9.99e-6 / 8.125e-6 = 1.229538...
#[test]
fn fast_valve_static_gain_by_hand() {
    assert_relative_eq!(fast_valve().valve_gain, 9.99e-6 / 8.125e-6, epsilon = 1e-12);
}

#[test]
fn kd_bound_makes_the_poles_of_eq_5_19_coincide() {
    for plant in [PlantGroups::table_5_1(), fast_valve()] {
        let kp = kp_for_steady_error(0.01, &plant);
        let kd = kd_min_real_poles(kp, &plant);
        let (_, [_, a1, a0]) = plant.pd_closed_loop(kp, kd);
        assert_relative_eq!(a1 * a1 - 4.0 * a0, 0.0, epsilon = 1e-9 * a1 * a1);
        // Slightly more derivative gives two distinct real poles, slightly less a complex pair.
        let discriminant = |kd: f64| {
            let (_, [_, a1, a0]) = plant.pd_closed_loop(kp, kd);
            a1 * a1 - 4.0 * a0
        };
        assert!(discriminant(kd * 1.01) > 0.0 && discriminant(kd * 0.99) < 0.0);
    }
}

#[test]
fn kd_bound_is_zero_when_damping_alone_gives_real_poles() {
    let heavily_damped = PlantGroups {
        damping_hat: 50.0,
        ..PlantGroups::table_5_1()
    };
    assert_eq!(kd_min_real_poles(0.0, &heavily_damped), 0.0);
}
