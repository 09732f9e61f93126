//! Continuous SISO transfer functions and their controllable-canonical realisation.

use nalgebra::{Complex, DMatrix};

use crate::error::{finite, ControllerConfigError};
use crate::state_space::{Domain, StateSpace};

/// `num(s) / den(s)`, coefficients in descending powers of s, proper and with a nonzero
/// leading denominator coefficient (checked at construction).
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    num: Vec<f64>,
    den: Vec<f64>,
}

impl TransferFunction {
    /// Validates the coefficients; `keys` = the scenario keys of (`num`, `den`) for error messages.
    pub fn new(num: &[f64], den: &[f64], keys: [&str; 2]) -> Result<Self, ControllerConfigError> {
        let [num_key, den_key] = keys;
        for (key, coefficients) in [(num_key, num), (den_key, den)] {
            if coefficients.is_empty() {
                return Err(ControllerConfigError::invalid(
                    key,
                    "needs at least one coefficient",
                ));
            }
            for (i, &c) in coefficients.iter().enumerate() {
                finite(&format!("{key}[{i}]"), c)?;
            }
        }
        if den[0] == 0.0 {
            return Err(ControllerConfigError::invalid(
                den_key,
                "leading (highest-power) coefficient must be nonzero",
            ));
        }
        // Leading zeros of the numerator do not raise its degree.
        let first_nonzero = num.iter().position(|&c| c != 0.0).unwrap_or(num.len() - 1);
        let num = &num[first_nonzero..];
        if num.len() > den.len() {
            return Err(ControllerConfigError::invalid(
                num_key,
                format!(
                    "improper transfer function: numerator degree {} exceeds denominator degree {}",
                    num.len() - 1,
                    den.len() - 1
                ),
            ));
        }
        Ok(Self {
            num: num.to_vec(),
            den: den.to_vec(),
        })
    }

    /// Order n = denominator degree.
    pub fn order(&self) -> usize {
        self.den.len() - 1
    }

    /// Gain at s = 0 (infinite for a pure integrator).
    pub fn dc_gain(&self) -> f64 {
        self.num[self.num.len() - 1] / self.den[self.order()]
    }

    /// Poles = eigenvalues of the companion matrix of `den`.
    pub fn poles(&self) -> Vec<Complex<f64>> {
        self.to_state_space().poles()
    }

    /// Controllable canonical form (first-row companion matrix), single input, single output:
    /// with den = s^n + a1 s^(n-1) + .. + an and num padded to b0 s^n + .. + bn,
    /// A = [-a1 .. -an; I 0], B = e1, C_i = b_i - b0 a_i, D = b0.
    pub fn to_state_space(&self) -> StateSpace {
        let n = self.order();
        let lead = self.den[0];
        let a: Vec<f64> = self.den.iter().map(|c| c / lead).collect();
        let mut b = vec![0.0; n + 1 - self.num.len()];
        b.extend(self.num.iter().map(|c| c / lead));
        let a_matrix = DMatrix::from_fn(n, n, |i, j| {
            if i == 0 {
                -a[j + 1]
            } else if i == j + 1 {
                1.0
            } else {
                0.0
            }
        });
        let b_matrix = DMatrix::from_fn(n, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
        let c_matrix = DMatrix::from_fn(1, n, |_, j| b[j + 1] - b[0] * a[j + 1]);
        StateSpace {
            a: a_matrix,
            b: b_matrix,
            c: c_matrix,
            d: DMatrix::from_element(1, 1, b[0]),
            domain: Domain::Continuous,
        }
    }
}
