//! `orchestrator participant-config`: the `--config` the orchestrator passes to a spawned
//! participant, for starting it on another host behind `imp-link far` (docs/cross-host.md),
//! where no orchestrator spawns it.

use crate::error::CliError;
use imp_orchestrator::cosim::{participant_launch, Role};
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

/// Prints the JSON on stdout, one line; on stderr which binary takes it when that is not the
/// role's own (`fmu-participant --role ROLE` for an FMU).
pub fn participant_config(args: ParticipantConfigArgs) -> Result<(), CliError> {
    let scenario = ScenarioSource::read_or_default(args.scenario.as_deref())
        .and_then(|source| source.parse()?.loop_only(&source.origin))
        .map_err(CliError::bad_input)?;
    let role = match args.role {
        ConfigRole::Plant => Role::Plant,
        ConfigRole::Controller => Role::Controller,
    };
    let launch = participant_launch(&scenario, role);
    if launch.binary != role.as_str() {
        eprintln!(
            "orchestrator: the {} of this scenario runs in `{} {}`",
            role.as_str(),
            launch.binary,
            launch.role_args.join(" ")
        );
    }
    println!("{}", launch.config_json);
    Ok(())
}
