//! State-space forms of the P/PD/PID family with the derivative on the measurement (Fig. 5.4).
//!
//! The discrete form is built directly rather than by Tustin: Tustin maps a fast derivative
//! filter pole to z -> -1 (ringing at the Nyquist rate), while the backward difference keeps it
//! at z = T_f/(T_f + dt) in [0, 1) and degenerates to (y_k - y_{k-1})/dt for an ideal derivative.

use nalgebra::DMatrix;

use crate::config::PidGains;
use crate::state_space::{Domain, StateSpace};

/// Discrete PID with its anti-windup and priming hooks.
pub(crate) struct DiscretePid {
    pub model: StateSpace,
    /// Index of the integrator state (present iff K_i != 0).
    pub integrator_state: Option<usize>,
    /// Index of the state that remembers y_{k-1} (present iff K_d != 0).
    pub previous_measurement_state: Option<usize>,
}

/// States [I, y_{k-1}, d_{k-1}], inputs [r, y], with a = T_f/(T_f+dt), c = 1/(T_f+dt):
/// I_{k+1} = I_k + K_i dt e_k (forward Euler, so u_k does not wait for the update and the
/// update can be withheld under saturation), d_k = a d_{k-1} + c (y_k - y_{k-1}),
/// u_k = K_p e_k + I_k - K_d d_k. States that the gains make irrelevant are removed, so that
/// e.g. a P controller has no states and no spurious pole at z = 1.
pub(crate) fn discrete(g: &PidGains, dt_nd: f64) -> DiscretePid {
    let a = g.filter_tau / (g.filter_tau + dt_nd);
    let c = 1.0 / (g.filter_tau + dt_nd);
    let (kp, ki, kd) = (g.kp, g.ki, g.kd);
    let full = StateSpace {
        #[rustfmt::skip]
        a: DMatrix::from_row_slice(3, 3, &[
            1.0, 0.0, 0.0,
            0.0, 0.0, 0.0,
            0.0, -c, a,
        ]),
        #[rustfmt::skip]
        b: DMatrix::from_row_slice(3, 2, &[
            ki * dt_nd, -ki * dt_nd,
            0.0, 1.0,
            0.0, c,
        ]),
        c: DMatrix::from_row_slice(1, 3, &[1.0, kd * c, -kd * a]),
        d: DMatrix::from_row_slice(1, 2, &[kp, -kp - kd * c]),
        domain: Domain::Discrete { dt_nd },
    };
    let has_integrator = ki != 0.0;
    let has_derivative = kd != 0.0;
    let keep = [
        has_integrator,
        has_derivative,
        has_derivative && g.filter_tau > 0.0,
    ];
    DiscretePid {
        model: full.retain_states(&keep),
        integrator_state: has_integrator.then_some(0),
        previous_measurement_state: has_derivative.then_some(usize::from(has_integrator)),
    }
}

/// Continuous form u = K_p e + K_i x_i - (K_d/T_f)(y - x_f) with x_i' = e,
/// x_f' = (y - x_f)/T_f, inputs [r, y]. For an ideal derivative (T_f = 0) the K_d s term is
/// improper and is returned separately as the gain on dy/dt.
pub(crate) fn continuous(g: &PidGains) -> (StateSpace, f64) {
    let filtered = g.kd != 0.0 && g.filter_tau > 0.0;
    let f = if filtered { g.kd / g.filter_tau } else { 0.0 };
    let inv_tau = if filtered { 1.0 / g.filter_tau } else { 0.0 };
    let full = StateSpace {
        a: DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, -inv_tau]),
        b: DMatrix::from_row_slice(2, 2, &[1.0, -1.0, 0.0, inv_tau]),
        c: DMatrix::from_row_slice(1, 2, &[g.ki, f]),
        d: DMatrix::from_row_slice(1, 2, &[g.kp, -g.kp - f]),
        domain: Domain::Continuous,
    };
    let keep = [g.ki != 0.0, filtered];
    let ideal_derivative_gain = if filtered { 0.0 } else { g.kd };
    (full.retain_states(&keep), ideal_derivative_gain)
}
