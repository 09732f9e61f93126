//! A digital velocity sensor as a participant of its own: first-order filter, then
//! quantisation. `sdk-sensor TIME_CONSTANT_S RESOLUTION`; the orchestrator starts it
//! (scenarios/systems/rust-sensor.toml).

use imp_sdk::{Participant, Port, SeatEnvironment, StepError};

struct Sensor {
    time_constant_s: f64,
    resolution: f64,
    /// α = 1 − exp(−step/T): the exact discretisation of T ẏ + y = u with u held over a step.
    smoothing: f64,
    filtered: f64,
}

impl Participant for Sensor {
    fn ports(&self) -> Vec<Port> {
        vec![
            Port::input("measured", Some("1"), 0.0),
            Port::feedthrough_output("filtered", Some("1")),
        ]
    }

    fn setup(&mut self, run: &SeatEnvironment) -> Result<(), StepError> {
        self.smoothing = match self.time_constant_s {
            0.0 => 1.0,
            t => 1.0 - (-run.step_s / t).exp(),
        };
        Ok(())
    }

    fn step(&mut self, _t_s: f64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        self.filtered += self.smoothing * (inputs[0] - self.filtered);
        outputs[0] = match self.resolution {
            0.0 => self.filtered,
            q => q * (self.filtered / q).round(),
        };
        Ok(())
    }
}

fn main() -> std::process::ExitCode {
    let number = |text: Option<String>| text.and_then(|t| t.parse::<f64>().ok());
    let mut args = std::env::args().skip(1);
    let (Some(time_constant_s), Some(resolution)) = (number(args.next()), number(args.next()))
    else {
        eprintln!("usage: sdk-sensor TIME_CONSTANT_S RESOLUTION");
        return std::process::ExitCode::from(imp_sdk::EXIT_BAD_INPUT);
    };
    imp_sdk::main(Sensor {
        time_constant_s,
        resolution,
        smoothing: 1.0,
        filtered: 0.0,
    })
}
