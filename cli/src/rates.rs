//! `orchestrator rates`: the bus rate a scenario needs.

use crate::error::CliError;
use imp_orchestrator::rate_study::{rate_study, required_rate, REPRODUCTION_TOLERANCE};
use imp_orchestrator::scenario::Scenario;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct RatesArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Slowest rate tried [Hz].
    #[arg(long, default_value_t = 1000.0)]
    pub base_hz: f64,
    /// Number of rates tried (each twice the previous).
    #[arg(long, default_value_t = 10)]
    pub count: u32,
    /// The reference run is this many octaves above the fastest rate tried.
    #[arg(long, default_value_t = 2)]
    pub reference_octaves: u32,
}

pub fn rates(args: RatesArgs) -> Result<(), CliError> {
    let scenario = Scenario::load(&args.scenario)
        .and_then(|s| s.loop_only(&args.scenario.display().to_string()))
        .map_err(CliError::bad_input)?;
    let points = rate_study(&scenario, args.base_hz, args.count, args.reference_octaves)
        .map_err(CliError::failed)?;
    println!(
        "{:>12}  {:>30}",
        "rate [Hz]", "max deviation / peak (v, P, A)"
    );
    for p in &points {
        println!("{:>12.0}  {:>30.3e}", p.rate_hz, p.relative_deviation);
    }
    match required_rate(&points, REPRODUCTION_TOLERANCE) {
        Some(rate) => {
            println!("required rate (deviation ≤ {REPRODUCTION_TOLERANCE}): {rate:.0} Hz")
        }
        None => println!("no rate tried reproduces the response within {REPRODUCTION_TOLERANCE}"),
    }
    Ok(())
}
