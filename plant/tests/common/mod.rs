//! Helpers shared by the integration tests (included with `mod common;`).
#![allow(dead_code)]

use imp_plant::{Plant, PlantConfig, PlantOutput, Signal};

/// A config with no reference and no disturbance (open loop, pure command response).
pub fn quiet(config: PlantConfig) -> PlantConfig {
    PlantConfig {
        reference: Signal::None,
        disturbance: Signal::None,
        ..config
    }
}

/// Outputs y_0 … y_ticks for a constant command.
pub fn run_constant(plant: &mut Plant, command: f64, ticks: usize) -> Vec<PlantOutput> {
    let mut outputs = vec![plant.output()];
    for _ in 0..ticks {
        plant.step(command);
        outputs.push(plant.output());
    }
    outputs
}

/// Step response of v̂/Â_v = K ω_n²/(s² + 2σ s + ω_n²) (eq 5.14, underdamped) at nondimensional
/// time t̂ for a unit area step at t̂ = 0, from the 2×2 state space of §5.3:
/// v̂(t̂) = K (1 − e^{−σt̂}(cos ω_d t̂ + σ/ω_d sin ω_d t̂)).
pub fn open_loop_unit_step_velocity(groups: &imp_plant::LinearParams, t_hat: f64) -> f64 {
    if t_hat <= 0.0 {
        return 0.0;
    }
    let sigma = 0.5 * (groups.damping_hat / groups.mass_hat + 1.0);
    let wn2 = (groups.damping_hat + groups.force_efficiency * groups.xi_2) / groups.mass_hat;
    let wd = (wn2 - sigma * sigma).sqrt();
    groups.dc_gain()
        * (1.0 - (-sigma * t_hat).exp() * ((wd * t_hat).cos() + sigma / wd * (wd * t_hat).sin()))
}

/// max |a − b| / max |b|.
pub fn relative_max_difference(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// RK4 step for comparisons with closed forms. The global RK4 error is ≈ 5e-7 of the amplitude
/// at the default step (5.9e-4 s for Table 5.1) and scales as h⁴, so ≈ 1e-13 at 1e-5 s.
pub const ANALYTIC_STEP_S: f64 = 1e-5;
/// Allowed deviation from a closed form at `ANALYTIC_STEP_S` (velocity amplitude ≈ 1).
pub const ANALYTIC_TOLERANCE: f64 = 1e-10;

/// `quiet` with the fine `ANALYTIC_STEP_S`.
pub fn quiet_fine(config: PlantConfig) -> PlantConfig {
    PlantConfig {
        max_internal_step_s: Some(ANALYTIC_STEP_S),
        ..quiet(config)
    }
}
