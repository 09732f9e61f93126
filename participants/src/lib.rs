//! The plant and controller libraries joined to the bus.
//!
//! * `plant` and `controller` (src/bin/): the participant binaries the orchestrator spawns. Each
//!   joins a run, waits for Start and then exchanges one state and one command sample per tick
//!   (docs/protocol.md).
//! * [`wire`]: the one mapping between plant outputs and state samples, used by the `plant`
//!   binary, the orchestrator's trace collector and the benches.
//! * [`fmu`]: a co-simulation FMU as plant or controller (`kind = "fmu"`).
//! * [`stepped`]: the plant as both runners drive it, ours or an FMU.
//! * `lockstep` (feature `binaries`): the participants' side of the loop, for every plant and
//!   controller.
//! * `args` (feature `binaries`): the command-line flags every participant binary shares.

#[cfg(feature = "binaries")]
pub mod args;
pub mod fmu;
#[cfg(feature = "binaries")]
pub mod lockstep;
pub mod stepped;
pub mod wire;
