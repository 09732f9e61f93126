//! Tustin discretisation against closed forms.

use imp_controller::{Domain, StateSpace, TransferFunction};
use nalgebra::Complex;

fn first_order_lag() -> StateSpace {
    TransferFunction::new(&[1.0], &[1.0, 1.0], ["num", "den"])
        .unwrap()
        .to_state_space()
}

/// Max error of the Tustin step response of 1/(s+1) over t in [0, 5].
///
/// Tustin is the trapezoidal rule, which sees the sampled step (e_k = 1 for k >= 0, e_-1 = 0) as
/// the ramp from 0 at t = -dt to 1 at t = 0. The exact response of 1/(s+1) to that input is
/// y(t) = 1 - (1 - y0) e^-t with y0 = (dt - 1 + e^-dt)/dt. The Tustin response is
/// y_k = 1 - rho^k/(1 + dt/2), rho = (1 - dt/2)/(1 + dt/2); expanding both gives
/// error = (dt^2/12) e^-t (1 - t) + O(dt^3), so |error| <= dt^2/12 (1 + O(dt)).
fn step_error(dt: f64) -> f64 {
    let discrete = first_order_lag().tustin(dt, None).unwrap();
    let y0 = (dt - 1.0 + (-dt).exp()) / dt;
    let mut x = nalgebra::DVector::zeros(discrete.n_states());
    let e = nalgebra::DVector::from_element(1, 1.0);
    let steps = (5.0 / dt).round() as usize;
    (0..=steps)
        .map(|k| {
            let y = (&discrete.c * &x + &discrete.d * &e)[0];
            x = &discrete.a * &x + &discrete.b * &e;
            let exact = 1.0 - (1.0 - y0) * (-(k as f64) * dt).exp();
            (y - exact).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn first_order_step_error_is_within_the_trapezoidal_bound() {
    let dt = 0.01;
    assert!(
        step_error(dt) <= 1.05 * dt * dt / 12.0,
        "{}",
        step_error(dt)
    );
}

#[test]
fn first_order_step_error_converges_at_second_order() {
    let ratio = step_error(0.02) / step_error(0.01);
    assert!((3.8..4.2).contains(&ratio), "ratio {ratio}");
}

#[test]
fn prewarp_matches_the_continuous_response_at_the_prewarp_frequency() {
    let (dt, w) = (0.2, 3.0);
    let continuous = TransferFunction::new(&[2.0, 1.0], &[1.0, 0.6, 4.0], ["num", "den"])
        .unwrap()
        .to_state_space();
    let expected = continuous.transfer_at(Complex::new(0.0, w)).unwrap()[0];
    let on_unit_circle = Complex::new(0.0, w * dt).exp();
    let prewarped = continuous.tustin(dt, Some(w)).unwrap();
    assert_eq!(prewarped.domain, Domain::Discrete { dt_nd: dt });
    let got = prewarped.transfer_at(on_unit_circle).unwrap()[0];
    assert!(
        (got - expected).norm() < 1e-12 * expected.norm(),
        "{got} vs {expected}"
    );
    // Plain Tustin warps the frequency axis (w_d = (2/dt) tan(w dt/2) != w), so it misses.
    let plain = continuous
        .tustin(dt, None)
        .unwrap()
        .transfer_at(on_unit_circle)
        .unwrap()[0];
    assert!((plain - expected).norm() > 1e-3 * expected.norm());
}
