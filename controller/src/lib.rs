//! Discrete-time controllers for the velocity loop of the inlet-metered-pump (IMP) cylinder
//! drive, after chapter 5 of the dissertation.
//!
//! Everything is nondimensional: time in units of tau (`dt_nd` = bus step / tau), velocity and
//! reference in units of v_r, the command is the nondimensional valve command (valve area A_v
//! without valve dynamics, valve input voltage V_in with them, eq. 5.27).
//!
//! Every feedback law (P, PD, PID, H-infinity, TDOF, general LTI) runs on one discrete
//! state-space block with inputs [r, y] ([`StateSpace`]); continuous transfer functions reach it
//! through the controllable canonical form and Tustin ([`StateSpace::tustin`]).
//! See docs/controllers.md for the design notes and the checks of the printed coefficients.

mod config;
pub mod design;
mod discrete_controller;
pub mod dissertation;
mod error;
mod models;
mod pid;
mod state_space;
mod transfer_function;

pub use config::{
    ControllerConfig, ExternalConfig, HinfConfig, LtiConfig, OpenLoopConfig, PConfig, PdConfig,
    PidConfig, TdofConfig,
};
pub use error::ControllerConfigError;
pub use models::{continuous_model, ContinuousModel};
pub use state_space::{Domain, StateSpace};
pub use transfer_function::TransferFunction;

use config::Law;
use discrete_controller::{DiscreteController, OpenLoop};
use error::{finite, not_nan};

/// One sample of the loop signals at tick k (nondimensional).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub tick: u64,
    pub reference: f64,
    pub velocity: f64,
}

pub trait Controller: Send {
    /// Called once per bus tick with the sample taken at t_k; returns the command held over
    /// [t_k, t_k + dt).
    fn step(&mut self, measurement: &Measurement) -> f64;

    /// The configuration `kind` this controller was built from.
    fn name(&self) -> &str;

    /// The discrete realisation x_{k+1} = Phi x_k + Gamma [r_k, y_k], u_k = H x_k + J [r_k, y_k]
    /// (`a`, `b`, `c`, `d`) that `step` runs while unsaturated; `None` for open loop.
    fn discrete_model(&self) -> Option<&StateSpace> {
        None
    }
}

/// The two command limits of the valve (docs/controllers.md, "Saturation and anti-windup");
/// an infinite end is no limit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CommandLimits {
    /// What the valve driver accepts: every output is clamped to it.
    #[serde(with = "open_ends")]
    pub range: (f64, f64),
    /// Where integrators stop winding up: the commands whose static valve output spans the
    /// area range [0, A_max] ([0, 1/g]) when the scenario asks for anti-windup, (−∞, ∞) else.
    #[serde(with = "open_ends")]
    pub area_limit: (f64, f64),
}

/// A (low, high) limit pair in formats without infinity (JSON): an open end is `null`.
mod open_ends {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(
        &(low, high): &(f64, f64),
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        let end = |x: f64, open: f64| (x != open).then_some(x);
        (end(low, f64::NEG_INFINITY), end(high, f64::INFINITY)).serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<(f64, f64), D::Error> {
        let (low, high) = <(Option<f64>, Option<f64>)>::deserialize(deserializer)?;
        Ok((
            low.unwrap_or(f64::NEG_INFINITY),
            high.unwrap_or(f64::INFINITY),
        ))
    }
}

impl CommandLimits {
    /// Where conditional integration acts: the tighter of the two limits at each end.
    pub fn anti_windup(&self) -> (f64, f64) {
        (
            self.range.0.max(self.area_limit.0),
            self.range.1.min(self.area_limit.1),
        )
    }

    fn validate(&self) -> Result<(), ControllerConfigError> {
        for (key, (low, high)) in [
            ("command_range", self.range),
            ("area_limit_command_range", self.area_limit),
        ] {
            if not_nan(key, low)? >= not_nan(key, high)? {
                return Err(ControllerConfigError::invalid(
                    key,
                    format!("lower limit {low} must be below upper limit {high}"),
                ));
            }
        }
        let (low, high) = self.anti_windup();
        if low >= high {
            return Err(ControllerConfigError::invalid(
                "command_range",
                format!(
                    "does not overlap the area-limit range {:?}",
                    self.area_limit
                ),
            ));
        }
        Ok(())
    }
}

/// Builds the in-process controller. `dt_nd`: bus step in units of tau. Outputs are clamped to
/// `limits.range`; integrators are protected against windup at `limits.anti_windup()`.
pub fn build(
    config: &ControllerConfig,
    dt_nd: f64,
    limits: CommandLimits,
) -> Result<Box<dyn Controller>, ControllerConfigError> {
    if finite("dt_nd", dt_nd)? <= 0.0 {
        return Err(ControllerConfigError::invalid("dt_nd", "must be > 0"));
    }
    limits.validate()?;
    Ok(match config.law()? {
        Law::External => return Err(ControllerConfigError::External),
        Law::OpenLoop(command) => Box::new(OpenLoop {
            command: command.clamp(limits.range.0, limits.range.1),
        }),
        Law::Pid(gains) => {
            let pid = pid::discrete(&gains, dt_nd);
            Box::new(DiscreteController::new(
                config.kind(),
                pid.model,
                limits,
                pid.integrator_state,
                pid.previous_measurement_state,
            ))
        }
        Law::TransferFunctions {
            feedback,
            prefilter,
            prewarp_rad_per_tau,
        } => Box::new(models::transfer_function_controller(
            config,
            &feedback,
            prefilter.as_ref(),
            prewarp_rad_per_tau,
            dt_nd,
            limits,
        )?),
    })
}
