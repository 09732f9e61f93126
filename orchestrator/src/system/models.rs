//! The built-in participants as [`imp_system::Model`]s: the IMP plant, the valve, a control
//! law, and a sensor.

use imp_controller::{Controller, Measurement};
use imp_plant::{Plant, StandaloneValve};
use imp_system::{Model, StepError};

/// The plant library: outputs = [`super::PLANT_OUTPUTS`] of its fidelity, the state at t_k;
/// input = the command (or, without its valve, the opening) held over the step.
pub struct PlantModel(pub Plant);

impl Model for PlantModel {
    fn publish(&mut self, _tick: u64, outputs: &mut [f64]) -> Result<(), StepError> {
        // channels()[0] is t_s, which the trace has already.
        let channels = self.0.output().channels();
        for (slot, (_, value)) in outputs.iter_mut().zip(&channels[1..]) {
            *slot = *value;
        }
        Ok(())
    }

    fn step(&mut self, _tick: u64, inputs: &[f64], _outputs: &mut [f64]) -> Result<(), StepError> {
        self.0.step(inputs[0]);
        Ok(())
    }
}

/// A control law: inputs (reference, velocity), output the command, answered within the tick.
pub struct ControllerModel(pub Box<dyn Controller>);

impl Model for ControllerModel {
    fn publish(&mut self, _tick: u64, _outputs: &mut [f64]) -> Result<(), StepError> {
        Ok(())
    }

    fn step(&mut self, tick: u64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        let command = self.0.step(&Measurement {
            tick,
            reference: inputs[0],
            velocity: inputs[1],
        });
        if !command.is_finite() {
            return Err(format!("the controller returned a non-finite command {command}").into());
        }
        outputs[0] = command;
        Ok(())
    }
}

/// The valve: input the command, output the opening (at t_k, or with feedthrough after this
/// tick's command).
pub struct ValveModel(pub StandaloneValve);

impl Model for ValveModel {
    fn publish(&mut self, _tick: u64, outputs: &mut [f64]) -> Result<(), StepError> {
        if !self.0.has_feedthrough() {
            outputs[0] = self.0.opening();
        }
        Ok(())
    }

    fn step(&mut self, _tick: u64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        self.0.step(inputs[0]);
        if self.0.has_feedthrough() {
            outputs[0] = self.0.opening();
        }
        Ok(())
    }
}

/// A digital sensor: per channel the first-order filter y_k = y_{k-1} + α (u_k − y_{k-1}),
/// α = 1 − exp(−dt/T) (the exact discretisation of T ẏ + y = u with u held over the step),
/// read out quantised to `resolution`: q·round(y/q). Its output answers the same tick's input.
pub struct SensorModel {
    smoothing: f64,
    resolution: f64,
    filtered: Vec<f64>,
}

impl SensorModel {
    pub fn new(
        time_constant_s: f64,
        resolution: f64,
        start: f64,
        channels: usize,
        bus_step_s: f64,
    ) -> Self {
        let smoothing = match time_constant_s {
            0.0 => 1.0,
            t => 1.0 - (-bus_step_s / t).exp(),
        };
        SensorModel {
            smoothing,
            resolution,
            filtered: vec![start; channels],
        }
    }
}

impl Model for SensorModel {
    fn publish(&mut self, _tick: u64, _outputs: &mut [f64]) -> Result<(), StepError> {
        Ok(())
    }

    fn step(&mut self, _tick: u64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        for ((filtered, input), output) in self.filtered.iter_mut().zip(inputs).zip(outputs) {
            *filtered += self.smoothing * (input - *filtered);
            *output = match self.resolution {
                0.0 => *filtered,
                q => q * (*filtered / q).round(),
            };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_filters_then_quantises() {
        let dt = 1e-3;
        let mut sensor = SensorModel::new(0.01, 0.05, 0.0, 1, dt);
        let mut out = [0.0];
        let alpha = 1.0 - (-0.1f64).exp();
        sensor.step(0, &[1.0], &mut out).unwrap();
        // y_0 = α = 0.0952 → 0.1 on the 0.05 grid.
        assert!((sensor.filtered[0] - alpha).abs() < 1e-15);
        assert_eq!(out[0], 0.1);
        for tick in 1..200 {
            sensor.step(tick, &[1.0], &mut out).unwrap();
        }
        assert_eq!(out[0], 1.0, "settles on the step");
        let mut pass = SensorModel::new(0.0, 0.0, 0.0, 1, dt);
        pass.step(0, &[0.123], &mut out).unwrap();
        assert_eq!(out[0], 0.123);
    }
}
