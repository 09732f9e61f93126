//! `orchestrator system`: the system a scenario means, as it would run.

use crate::error::CliError;
use imp_orchestrator::scenario::ScenarioSource;
use imp_orchestrator::system::describe;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct SystemArgs {
    /// Scenario file (TOML). Default: the built-in scenarios/default.toml.
    pub scenario: Option<PathBuf>,
}

/// Prints the participants with their ports and units, the connections, the master algorithm
/// and the step order; bad input (exit 2) when the system does not fit together.
pub fn system(args: SystemArgs) -> Result<(), CliError> {
    let source =
        ScenarioSource::read_or_default(args.scenario.as_deref()).map_err(CliError::bad_input)?;
    let scenario = source.parse().map_err(CliError::bad_input)?;
    let (system, plan) = source
        .planned_system(&scenario)
        .map_err(CliError::bad_input)?;
    println!("system {} ({})", source.name, source.origin);
    print!("{}", describe(&system, &plan));
    Ok(())
}
