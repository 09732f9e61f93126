//! IMP plant models: the velocity loop of a hydraulic cylinder fed by an inlet-metered pump.
//!
//! Physics and the decisions behind every parameter: docs/physics.md; pump-coefficient
//! identification from Appendix B: docs/identification.md.

pub mod config;
mod cylinder;
mod delay;
pub mod identification;
mod integrator;
pub mod linear_model;
mod plant;
pub mod pump;
pub mod signal;
pub mod valve;
mod valve_unit;

pub use config::{Fidelity, LinearParams, NonlinearParams, PlantConfig, PlantConfigError};
pub use linear_model::LinearModel;
pub use plant::{Plant, PlantOutput, PlantState, PlantStateError};
pub use signal::Signal;
pub use valve::{ValveConfig, ValvePreset};
pub use valve_unit::StandaloneValve;
