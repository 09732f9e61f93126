//! `orchestrator participant-config`: the `--config` the orchestrator passes to a spawned
//! `plant` or `controller`, for starting that participant on another host behind `imp-link far`
//! (docs/cross-host.md), where no orchestrator spawns it.

use crate::error::CliError;
use imp_orchestrator::cosim::{controller_table, plant_tables};
use imp_orchestrator::scenario::ScenarioSource;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ParticipantConfigArgs {
    /// Scenario file (TOML). Default: the built-in scenarios/default.toml.
    pub scenario: Option<PathBuf>,
    /// Whose `--config` to print.
    #[arg(long, value_enum)]
    pub role: ConfigRole,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy)]
pub enum ConfigRole {
    Plant,
    Controller,
}

/// Prints the JSON on stdout, one line.
pub fn participant_config(args: ParticipantConfigArgs) -> Result<(), CliError> {
    let scenario = ScenarioSource::read_or_default(args.scenario.as_deref())
        .and_then(|source| source.parse())
        .map_err(CliError::bad_input)?;
    println!(
        "{}",
        match args.role {
            ConfigRole::Plant => plant_tables(&scenario),
            ConfigRole::Controller => controller_table(&scenario),
        }
    );
    Ok(())
}
