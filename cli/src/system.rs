//! `orchestrator system`: the system a scenario or an SSP file means, as it would run.

use crate::error::CliError;
use imp_orchestrator::scenario::{Scenario, ScenarioSource};
use imp_orchestrator::ssp_system::is_ssp_path;
use imp_orchestrator::system::describe;
use imp_system::Master;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct SystemArgs {
    /// Scenario file (TOML), or an SSP system: a .ssp archive, a SystemStructure.ssd or a
    /// folder holding one. Default: the built-in scenarios/default.toml.
    pub scenario: Option<PathBuf>,
    /// The master algorithm, instead of the scenario's `[bus] master` (systems only) or an SSP
    /// system's jacobi.
    #[arg(long, value_enum)]
    pub master: Option<MasterArg>,
}

/// `--master`: how the participants of a tick see each other's outputs (docs/systems.md).
#[derive(clap::ValueEnum, Debug, Clone, Copy)]
pub enum MasterArg {
    Jacobi,
    GaussSeidel,
}

impl From<MasterArg> for Master {
    fn from(master: MasterArg) -> Master {
        match master {
            MasterArg::Jacobi => Master::Jacobi,
            MasterArg::GaussSeidel => Master::GaussSeidel,
        }
    }
}

/// `--master` on a scenario: what its `[bus] master` sets, so for a system scenario only (the
/// loop of plant and controller always steps controller, then plant).
pub fn apply_master(
    scenario: &mut Scenario,
    master: Option<MasterArg>,
    origin: &str,
) -> Result<(), CliError> {
    let Some(master) = master else {
        return Ok(());
    };
    if !scenario.is_system() {
        return Err(CliError::bad_input(format!(
            "{origin}: --master applies to systems (scenarios with [[participant]] tables, SSP \
             files); the loop of plant and controller has its own order"
        )));
    }
    scenario.bus.master = Some(master.into());
    Ok(())
}

/// Prints the participants with their ports and units, the connections, the master algorithm
/// and the step order; bad input (exit 2) when the system does not fit together.
pub fn system(args: SystemArgs) -> Result<(), CliError> {
    if let Some(path) = args.scenario.as_deref().filter(|p| is_ssp_path(p)) {
        return crate::ssp::print_system(path, args.master);
    }
    let source =
        ScenarioSource::read_or_default(args.scenario.as_deref()).map_err(CliError::bad_input)?;
    let mut scenario = source.parse().map_err(CliError::bad_input)?;
    apply_master(&mut scenario, args.master, &source.origin)?;
    let (system, plan) = source
        .planned_system(&scenario)
        .map_err(CliError::bad_input)?;
    println!("system {} ({})", source.name, source.origin);
    print!("{}", describe(&system, &plan));
    Ok(())
}
