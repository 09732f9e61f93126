//! Checks of the coefficients printed in chapter 5 (eqs. 5.37, 5.39-5.41) and the TDOF loop.

mod common;

use approx::assert_relative_eq;
use common::{built, same_limits, sample, UNSATURATED};
use imp_controller::dissertation::*;
use imp_controller::TransferFunction;
use nalgebra::Complex;

fn tf(num: &[f64], den: &[f64]) -> TransferFunction {
    TransferFunction::new(num, den, ["num", "den"]).unwrap()
}

fn multiply(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; p.len() + q.len() - 1];
    for (i, a) in p.iter().enumerate() {
        for (j, b) in q.iter().enumerate() {
            out[i + j] += a * b;
        }
    }
    out
}

#[test]
fn hinf_eq_5_37_is_stable_with_a_slow_lag_near_minus_0_01() {
    let k = tf(&HINF_NUM, &HINF_DEN);
    let poles = k.poles();
    assert_eq!(poles.len(), 6);
    assert!(poles.iter().all(|p| p.re < 0.0), "{poles:?}");
    // The constant term 3.49e4 is tiny next to the s term 3.496e6, so the slowest pole is
    // ~ -3.49e4/3.496e6 (first-order root estimate; the next pole is ~100x faster).
    let slowest = poles.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max);
    assert_relative_eq!(slowest, -3.49e4 / 3.496e6, max_relative = 0.01);
    assert_relative_eq!(k.dc_gain(), 4.41e6 / 3.49e4);
}

#[test]
fn ky_eq_5_39_forms_agree() {
    let printed = tf(&TDOF_KY_NUM, &TDOF_KY_DEN).to_state_space();
    for s in [
        Complex::new(0.3, 1.0),
        Complex::new(-2.0, 5.0),
        Complex::new(0.0, 40.0),
    ] {
        let unsimplified = 0.914 * (s + 1.0) / s * (0.1 * s + 1.0) / (s + 1.0);
        let got = printed.transfer_at(s).unwrap()[0];
        assert!((got - unsimplified).norm() < 1e-12 * unsimplified.norm());
    }
}

#[test]
fn printed_t_ref_eq_5_40_is_unstable_with_dc_gain_minus_one() {
    let den = (0..4).fold(vec![0.1, -1.0], |acc, _| multiply(&acc, &[0.1, -1.0]));
    let t_ref = tf(&[1.0], &den);
    assert_relative_eq!(t_ref.dc_gain(), -1.0, epsilon = 1e-12);
    // A five-fold root at +10; the companion eigenvalues of a repeated root scatter by
    // ~ 10 * eps^(1/5), far less than 1.
    assert!(t_ref.poles().iter().all(|p| (p - 10.0).norm() < 1.0));
}

#[test]
fn kr_eq_5_41_is_stable_with_unit_dc_gain() {
    let den = (0..5).fold(vec![1.0, 10.0], |acc, _| multiply(&acc, &[1.0, 10.0]));
    assert_eq!(den, TDOF_KR_DEN.to_vec(), "denominator is (s + 10)^6");
    let kr = tf(&TDOF_KR_NUM, &TDOF_KR_DEN);
    assert!(kr
        .poles()
        .iter()
        .all(|p| p.re < 0.0 && (p + 10.0).norm() < 1.0));
    assert_eq!(kr.dc_gain(), 1.0);
}

/// Static plant y_{k+1} = g u_k (the tick semantics' one-step hold). K_y has an integrator and
/// K_r unit DC gain, so r - y -> 0. The continuous loop pole is -0.914 g/(1 + 0.0914 g)
/// (~ -1 for g = 1.2), so 200 tau leaves e^-200 of the transient.
#[test]
fn tdof_tracks_a_step_without_steady_error() {
    let (dt, g, r) = (0.01, 1.2, 0.8);
    let mut tdof = built("kind = 'tdof'", dt, UNSATURATED);
    let mut y = 0.0;
    for tick in 0..(200.0 / dt) as u64 {
        y = g * tdof.step(&sample(tick, r, y));
    }
    assert_relative_eq!(y, r, epsilon = 1e-9);
}

#[test]
fn tdof_integrator_does_not_wind_up_against_the_saturation() {
    // Same loop, but the command is limited to [0, 0.5] so y <= 0.6 < r for 50 tau. Unprotected,
    // the K_y integrator (gain 0.914) would gather ~0.914 * 0.2 * 50 ~ 9 and, with e ~ -0.3
    // after the reference drops to 0.3, need ~30 tau to unwind; protected, it leaves the limit
    // within 1 tau.
    let (dt, g) = (0.01, 1.2);
    let mut tdof = built("kind = 'tdof'", dt, same_limits((0.0, 0.5)));
    let mut y = 0.0;
    let drop_tick = (50.0 / dt) as u64;
    for tick in 0..drop_tick {
        y = g * tdof.step(&sample(tick, 0.8, y));
    }
    let recovered = (drop_tick..drop_tick + 100).any(|tick| {
        let u = tdof.step(&sample(tick, 0.3, y));
        y = g * u;
        u < 0.5
    });
    assert!(recovered);
}
