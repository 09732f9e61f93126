//! Continuous nondimensional state-space model from valve command to v̂, for controller design
//! and sampling checks: plant of §5.3, valve lag of eq 5.27, dead time as a 1st-order Padé.

use nalgebra::{DMatrix, DVector, RowDVector};

use crate::config::LinearParams;
use crate::valve::Valve;

/// ẋ = A x + B u, v̂ = C x + D u, with time in units of τ (t̂ = t/τ).
///
/// States, in order: P̂_d, v̂, then the valve spool x and its rate dx/dt̂ (if the valve has a lag),
/// then the Padé state (if the dead time is nonzero). Linearised at y = 0, P = 0 (eq 5.5), so the
/// area saturation, the volume change A_A y, k0 and the √P leakage (infinite slope at P = 0)
/// do not appear; the bus transport delay (whole ticks) is not included either.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub c: RowDVector<f64>,
    pub d: f64,
    /// τ [s]: multiply t̂ by it (divide rates by it) to get seconds.
    pub time_constant_s: f64,
    pub state_names: Vec<&'static str>,
}

/// An affine expression c·x + c_u·u over the model's states and its input.
struct Combination {
    states: DVector<f64>,
    input: f64,
}

impl LinearModel {
    pub fn new(groups: &LinearParams, valve: &Valve) -> LinearModel {
        let tau = groups.time_constant_s;
        let dead_time_hat = valve.dead_time_s / tau;
        let mut state_names = vec!["pressure_hat", "velocity_hat"];
        let lag_index = valve.lag.map(|_| {
            state_names.extend(["valve_position", "valve_rate_hat"]);
            state_names.len() - 2
        });
        let pade_index = (dead_time_hat > 0.0).then(|| {
            state_names.push("pade");
            state_names.len() - 1
        });
        let n = state_names.len();
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);

        // Padé: e^{−sT} ≈ (1 − sT/2)/(1 + sT/2) = −1 + 2/(1 + sT/2):
        // ż = (2/T)(u − z), delayed command w = 2z − u.
        let mut delayed = Combination {
            states: DVector::zeros(n),
            input: 1.0,
        };
        if let Some(z) = pade_index {
            a[(z, z)] = -2.0 / dead_time_hat;
            b[z] = 2.0 / dead_time_hat;
            delayed.states[z] = 2.0;
            delayed.input = -1.0;
        }

        // Valve, eq 5.27: x'' = ω̂²(g w − x) − 2ζω̂ x', Â_v = x; without a lag Â_v = g w.
        let area = match (valve.lag, lag_index) {
            (Some(lag), Some(x)) => {
                let w = lag.natural_frequency_rad_s * tau;
                let gain = w * w * valve.static_gain;
                a[(x, x + 1)] = 1.0;
                for j in 0..n {
                    a[(x + 1, j)] += gain * delayed.states[j];
                }
                a[(x + 1, x)] -= w * w;
                a[(x + 1, x + 1)] -= 2.0 * lag.damping_ratio * w;
                b[x + 1] = gain * delayed.input;
                let mut states = DVector::zeros(n);
                states[x] = 1.0;
                Combination { states, input: 0.0 }
            }
            _ => Combination {
                states: delayed.states * valve.static_gain,
                input: delayed.input * valve.static_gain,
            },
        };

        // Plant, eqs 5.9 and 5.11.
        let area_gain = groups.xi_1 * groups.inlet_pressure_hat.sqrt();
        for j in 0..n {
            a[(0, j)] += area_gain * area.states[j];
        }
        b[0] = area_gain * area.input;
        let [[a00, a01], [a10, a11]] = groups.open_loop_matrix();
        a[(0, 0)] += a00;
        a[(0, 1)] += a01;
        a[(1, 0)] = a10;
        a[(1, 1)] = a11;

        let mut c = RowDVector::zeros(n);
        c[1] = 1.0;
        LinearModel {
            a,
            b,
            c,
            d: 0.0,
            time_constant_s: tau,
            state_names,
        }
    }

    /// Steady-state gain −C A⁻¹ B + D (None if A is singular).
    pub fn dc_gain(&self) -> Option<f64> {
        let x = self.a.clone().lu().solve(&self.b)?;
        Some(self.d - (&self.c * x)[0])
    }
}
