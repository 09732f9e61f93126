//! The system model of a co-simulation: what participates, which ports each declares, how they
//! are connected, and how a tick steps them.
//!
//! * [`model`]: participants with named inputs, outputs and parameters (f64 scalars and
//!   fixed-length f64 arrays, units where known, start values, direct feedthrough per output),
//!   and connections from one output to one or more inputs;
//! * [`plan`]: validation (every error names the participant, the port and where it was
//!   declared) and the step order of the master algorithm, Gauss-Seidel or Jacobi;
//! * [`fingerprint`]: a stable hash of a port list, for two sides to agree on it;
//! * [`executor`]: steps a planned system in one process.
//!
//! Nothing here knows what a participant computes: that is the [`executor::Model`] a caller
//! gives each one.

pub mod executor;
pub mod fingerprint;
pub mod model;
pub mod plan;

pub use executor::{Executor, ExecutorError, Model, NonFiniteValue, SeatWiring, StepError, Wiring};
pub use fingerprint::{fingerprint, port_list};
pub use model::{
    Connection, Location, Master, Participant, Port, PortKind, PortRef, PortType, System,
};
pub use plan::{Plan, Source, SystemError};

#[cfg(test)]
mod tests;
