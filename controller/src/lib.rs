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
use error::finite;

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

/// Builds the in-process controller. `dt_nd`: bus step in units of tau. `saturation`: command
/// range that maps onto the valve area [0, A_max]; outputs are clamped to it and integrators
/// are protected against windup.
pub fn build(
    config: &ControllerConfig,
    dt_nd: f64,
    saturation: (f64, f64),
) -> Result<Box<dyn Controller>, ControllerConfigError> {
    if finite("dt_nd", dt_nd)? <= 0.0 {
        return Err(ControllerConfigError::invalid("dt_nd", "must be > 0"));
    }
    let (low, high) = (
        finite("saturation", saturation.0)?,
        finite("saturation", saturation.1)?,
    );
    if low >= high {
        return Err(ControllerConfigError::invalid(
            "saturation",
            format!("lower limit {low} must be below upper limit {high}"),
        ));
    }
    Ok(match config.law()? {
        Law::External => return Err(ControllerConfigError::External),
        Law::OpenLoop(command) => Box::new(OpenLoop {
            command: command.clamp(low, high),
        }),
        Law::Pid(gains) => {
            let pid = pid::discrete(&gains, dt_nd);
            Box::new(DiscreteController::new(
                config.kind(),
                pid.model,
                saturation,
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
            saturation,
        )?),
    })
}
