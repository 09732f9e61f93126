//! The one discrete LTI block behind every feedback law:
//! x_{k+1} = Phi x_k + Gamma w_k, u_k = H x_k + J w_k, w_k = [r_k, y_k], u_k clamped to the
//! driver's command range.

use nalgebra::DVector;

use crate::state_space::StateSpace;
use crate::{CommandLimits, Controller, Measurement};

/// Anti-windup is conditional integration: the designated integrator state keeps its value
/// whenever the unclamped output is beyond an anti-windup limit (where the valve area
/// saturates, [`CommandLimits::anti_windup`]) and the update would push it further out.
/// Chosen over back-calculation because it needs no tracking time constant to tune and leaves
/// the unsaturated loop exactly linear.
pub(crate) struct DiscreteController {
    name: &'static str,
    model: StateSpace,
    state: DVector<f64>,
    range: (f64, f64),
    anti_windup: (f64, f64),
    integrator_state: Option<usize>,
    /// State holding y_{k-1}; set to y_0 on the first sample so the first derivative is 0.
    previous_measurement_state: Option<usize>,
    primed: bool,
}

impl DiscreteController {
    pub(crate) fn new(
        name: &'static str,
        model: StateSpace,
        limits: CommandLimits,
        integrator_state: Option<usize>,
        previous_measurement_state: Option<usize>,
    ) -> Self {
        Self {
            name,
            state: DVector::zeros(model.n_states()),
            model,
            range: limits.range,
            anti_windup: limits.anti_windup(),
            integrator_state,
            previous_measurement_state,
            primed: false,
        }
    }
}

impl Controller for DiscreteController {
    fn step(&mut self, measurement: &Measurement) -> f64 {
        if !self.primed {
            if let Some(i) = self.previous_measurement_state {
                self.state[i] = measurement.velocity;
            }
            self.primed = true;
        }
        let w = DVector::from_column_slice(&[measurement.reference, measurement.velocity]);
        let unclamped = (&self.model.c * &self.state + &self.model.d * &w)[0];
        let mut next = &self.model.a * &self.state + &self.model.b * &w;
        if let Some(i) = self.integrator_state {
            let push = self.model.c[i] * (next[i] - self.state[i]);
            let (low, high) = self.anti_windup;
            if (unclamped > high && push > 0.0) || (unclamped < low && push < 0.0) {
                next[i] = self.state[i];
            }
        }
        self.state = next;
        unclamped.clamp(self.range.0, self.range.1)
    }

    fn name(&self) -> &str {
        self.name
    }

    fn discrete_model(&self) -> Option<&StateSpace> {
        Some(&self.model)
    }
}

/// Constant command, clamped to the command range.
pub(crate) struct OpenLoop {
    pub(crate) command: f64,
}

impl Controller for OpenLoop {
    fn step(&mut self, _measurement: &Measurement) -> f64 {
        self.command
    }

    fn name(&self) -> &str {
        "open_loop"
    }
}
