//! Continuous and discrete models of each configured law, for building the controller and for
//! the caller's sampled-loop analysis.

use std::f64::consts::PI;

use crate::config::{ControllerConfig, Law};
use crate::discrete_controller::DiscreteController;
use crate::error::ControllerConfigError;
use crate::pid;
use crate::state_space::StateSpace;
use crate::transfer_function::TransferFunction;
use crate::CommandLimits;

/// Continuous form of a controller:
/// u = state_space([r, y]) - measurement_derivative_gain * dy/dt.
/// The second term carries the ideal (improper) derivative of PD/PID without a filter; a loop
/// analysis closes it through the plant, where dy/dt = C A x when C B = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousModel {
    pub state_space: StateSpace,
    pub measurement_derivative_gain: f64,
}

impl ContinuousModel {
    /// True when the whole law is in `state_space` (no ideal derivative).
    pub fn is_proper(&self) -> bool {
        self.measurement_derivative_gain == 0.0
    }
}

/// Continuous model of `config` (inputs [r, y]); `None` for `open_loop` (no feedback, a constant)
/// and `external` (unknown here).
pub fn continuous_model(
    config: &ControllerConfig,
) -> Result<Option<ContinuousModel>, ControllerConfigError> {
    Ok(match config.law()? {
        Law::OpenLoop(_) | Law::External => None,
        Law::Pid(gains) => {
            let (state_space, measurement_derivative_gain) = pid::continuous(&gains);
            Some(ContinuousModel {
                state_space,
                measurement_derivative_gain,
            })
        }
        Law::TransferFunctions {
            feedback,
            prefilter,
            ..
        } => Some(ContinuousModel {
            state_space: transfer_function_model(&feedback, prefilter.as_ref()),
            measurement_derivative_gain: 0.0,
        }),
    })
}

/// u = K_y(K_r r - y), or u = K(r - y) without a pre-filter.
fn transfer_function_model(
    feedback: &TransferFunction,
    prefilter: Option<&TransferFunction>,
) -> StateSpace {
    let feedback = feedback.to_state_space();
    match prefilter {
        Some(prefilter) => {
            StateSpace::two_degree_of_freedom(&prefilter.to_state_space(), &feedback)
        }
        None => feedback.error_driven(),
    }
}

/// Tustin-discretised transfer-function law. A first-order feedback part with a pole at the
/// origin (K_y of eq. 5.39, PI-like `lti`) is an integrator and gets the anti-windup.
pub(crate) fn transfer_function_controller(
    config: &ControllerConfig,
    feedback: &TransferFunction,
    prefilter: Option<&TransferFunction>,
    prewarp_rad_per_tau: Option<f64>,
    dt_nd: f64,
    limits: CommandLimits,
) -> Result<DiscreteController, ControllerConfigError> {
    if let Some(w) = prewarp_rad_per_tau {
        if w * dt_nd >= PI {
            return Err(ControllerConfigError::invalid(
                "prewarp_rad_per_tau",
                format!(
                    "must be below the Nyquist frequency pi/dt_nd = {}",
                    PI / dt_nd
                ),
            ));
        }
    }
    let model = transfer_function_model(feedback, prefilter)
        .tustin(dt_nd, prewarp_rad_per_tau)
        .ok_or_else(|| {
            ControllerConfigError::invalid(
                "dt_nd",
                "a controller pole sits where the Tustin map is singular; change dt_nd or prewarp",
            )
        })?;
    let integrator_state = (feedback.order() == 1 && feedback.dc_gain().is_infinite())
        .then(|| prefilter.map_or(0, TransferFunction::order));
    Ok(DiscreteController::new(
        config.kind(),
        model,
        limits,
        integrator_state,
        None,
    ))
}
