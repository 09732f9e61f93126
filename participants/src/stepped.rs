//! [`SteppedPlant`]: a plant as both runners drive it, ours or an FMU.

use imp_plant::{Plant, PlantOutput};

use crate::fmu::{FmuPlant, FmuRunError};

/// A plant as the loop drives it: read the outputs of tick k, then apply command k. Only an
/// FMU's calls can fail.
pub trait SteppedPlant {
    /// The outputs at tick `tick` (before its command).
    fn output(&mut self, tick: u64) -> Result<PlantOutput, FmuRunError>;
    /// Applies command `tick` over one bus step.
    fn step(&mut self, tick: u64, command: f64) -> Result<(), FmuRunError>;
}

impl SteppedPlant for Plant {
    fn output(&mut self, _tick: u64) -> Result<PlantOutput, FmuRunError> {
        Ok(Plant::output(self))
    }

    fn step(&mut self, _tick: u64, command: f64) -> Result<(), FmuRunError> {
        Plant::step(self, command);
        Ok(())
    }
}

impl SteppedPlant for FmuPlant<'_> {
    fn output(&mut self, _tick: u64) -> Result<PlantOutput, FmuRunError> {
        FmuPlant::output(self)
    }

    fn step(&mut self, _tick: u64, command: f64) -> Result<(), FmuRunError> {
        FmuPlant::step(self, command)
    }
}
