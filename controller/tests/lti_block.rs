//! The general LTI block (`kind = "lti"`) against closed-form responses.

mod common;

use approx::assert_relative_eq;
use common::{built, sample, UNSATURATED};

#[test]
fn pure_gain_is_memoryless() {
    let mut k = built("kind = 'lti'\nnum = [2.5]\nden = [2.0]", 0.01, UNSATURATED);
    for (tick, e) in [0.3, -1.0, 4.0].into_iter().enumerate() {
        assert_relative_eq!(
            k.step(&sample(tick as u64, e, 0.0)),
            1.25 * e,
            epsilon = 1e-15
        );
    }
}

/// Trapezoidal integration of a constant e = 1 from k = 0 (e_-1 = 0): u_k = dt (k + 1/2).
#[test]
fn integrator_produces_a_ramp() {
    let dt = 0.05;
    let mut k = built(
        "kind = 'lti'\nnum = [1.0]\nden = [1.0, 0.0]",
        dt,
        UNSATURATED,
    );
    for tick in 0..100 {
        let u = k.step(&sample(tick, 1.0, 0.0));
        assert_relative_eq!(u, dt * (tick as f64 + 0.5), epsilon = 1e-12);
    }
}

/// 3 * 4 / (s^2 + 2 s + 4): DC gain 3; Tustin maps s = 0 to z = 1, so the sampled steady
/// state is exactly 3. Poles at -1 +- j sqrt(3): the transient decays as e^-t.
#[test]
fn second_order_settles_at_its_dc_gain() {
    let mut k = built(
        "kind = 'lti'\nnum = [12.0]\nden = [1.0, 2.0, 4.0]",
        0.01,
        UNSATURATED,
    );
    let u = (0..4000)
        .map(|tick| k.step(&sample(tick, 0.0, -1.0)))
        .last();
    assert_relative_eq!(u.unwrap(), 3.0, epsilon = 1e-12);
}
