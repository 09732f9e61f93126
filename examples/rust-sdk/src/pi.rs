//! The PI of section 5.4.2.2 as a participant, with the Rust SDK: `sdk-pi KP KI TAU_S`
//! (scenarios/systems/rust-pi.toml). Evaluated in the order of docs/controllers.md ("Exact
//! evaluation order"), so its commands equal the built-in `pid` kind's bit for bit.

use imp_sdk::{Participant, Port, SeatEnvironment, StepError};

#[derive(Default)]
struct Pi {
    kp: f64,
    ki: f64,
    tau_s: f64,
    /// Ki · dt_nd: the bus step in units of the plant's time constant.
    ki_dt: f64,
    integral: f64,
}

impl Participant for Pi {
    fn ports(&self) -> Vec<Port> {
        let input = |name| Port::input(name, Some("1"), 0.0);
        let command = Port::feedthrough_output("command", Some("1"));
        vec![input("reference"), input("velocity"), command]
    }

    fn setup(&mut self, run: &SeatEnvironment) -> Result<(), StepError> {
        self.ki_dt = self.ki * (run.step_s / self.tau_s);
        Ok(())
    }

    fn step(&mut self, _t_s: f64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        let (r, y) = (inputs[0], inputs[1]);
        outputs[0] = self.integral + (self.kp * r + (-self.kp) * y);
        self.integral += self.ki_dt * r + (-self.ki_dt) * y;
        Ok(())
    }
}

fn main() -> std::process::ExitCode {
    let args = std::env::args().skip(1);
    let numbers: Vec<f64> = args.map_while(|a| a.parse().ok()).collect();
    let &[kp, ki, tau_s] = numbers.as_slice() else {
        eprintln!("usage: sdk-pi KP KI TAU_S");
        return std::process::ExitCode::from(imp_sdk::EXIT_BAD_INPUT);
    };
    imp_sdk::main(Pi {
        kp,
        ki,
        tau_s,
        ..Pi::default()
    })
}
