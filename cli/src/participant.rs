//! `orchestrator participant` (hidden): one participant of a system scenario or SSP file in
//! this process, as the orchestrator spawns it for a run on the bus (docs/systems.md, "On the
//! bus"); also started by hand for a run with `--attach NAME`.

use crate::error::CliError;
use crate::run::{positive_number, with_overrides, Overrides};
use crate::ssp::SSP_PACING;
use imp_bus::{BusError, SpinMargin, WaitSettings, WaitStrategy};
use imp_orchestrator::scenario::{Pacing, ScenarioSource};
use imp_orchestrator::ssp_system::SspOptions;
use imp_orchestrator::system::{serve_participant, serve_ssp_participant, ParticipantError};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct ParticipantArgs {
    /// The system scenario (TOML).
    #[arg(long, required_unless_present = "ssp", conflicts_with = "ssp")]
    pub scenario: Option<PathBuf>,
    /// Or the SSP system (.ssp, SystemStructure.ssd or a folder holding one).
    #[arg(long)]
    pub ssp: Option<PathBuf>,
    /// SSP: a library to load (RTLD_GLOBAL) before the FMU (repeatable).
    #[arg(long, value_name = "LIB", requires = "ssp")]
    pub preload: Vec<PathBuf>,
    /// Which of its participants this process is.
    #[arg(long)]
    pub name: String,
    /// The run to join (its services live under imp/<RUN_ID>/).
    #[arg(long)]
    pub run_id: String,
    /// The run's overrides of the scenario, as `orchestrator run` takes them (of an SSP
    /// system: `--pacing`, and `--duration-s` for its stop time).
    #[arg(long, value_enum)]
    pub pacing: Option<Pacing>,
    #[arg(long, allow_negative_numbers = true, value_parser = positive_number)]
    pub rate_hz: Option<f64>,
    #[arg(long, allow_negative_numbers = true, value_parser = positive_number)]
    pub duration_s: Option<f64>,
    /// How to wait for the next inputs [default: sleep-spin for realtime, spin-yield for afap].
    #[arg(long)]
    pub wait: Option<WaitStrategy>,
    #[arg(long, default_value_t = SpinMargin::default())]
    pub spin_margin_us: SpinMargin,
    /// How long to wait for the run to appear and admit this participant [s].
    #[arg(long, default_value_t = 60.0, value_parser = positive_number)]
    pub join_timeout_s: f64,
}

pub fn participant(args: ParticipantArgs) -> Result<(), CliError> {
    let wait = WaitSettings {
        strategy: args.wait,
        spin_margin: args.spin_margin_us,
    };
    let join_timeout = Duration::from_secs_f64(args.join_timeout_s);
    let served = match (&args.ssp, &args.scenario) {
        (Some(ssp), _) => {
            if args.rate_hz.is_some() {
                return Err(CliError::bad_input(
                    "--rate-hz: an SSP system steps at the step size of its file",
                ));
            }
            let options = SspOptions {
                stop_time_s: args.duration_s,
                preload: args.preload.clone(),
            };
            let pacing = args.pacing.unwrap_or(SSP_PACING);
            serve_ssp_participant(
                ssp,
                &options,
                &args.name,
                &args.run_id,
                pacing,
                wait,
                join_timeout,
            )
        }
        (None, Some(scenario)) => {
            let source = ScenarioSource::read(scenario).map_err(CliError::bad_input)?;
            let overrides = Overrides {
                pacing: args.pacing,
                rate_hz: args.rate_hz,
                duration_s: args.duration_s,
            };
            let scenario =
                with_overrides(&source, &overrides, None).map_err(CliError::bad_input)?;
            serve_participant(
                &source,
                &scenario,
                &args.name,
                &args.run_id,
                wait,
                join_timeout,
            )
        }
        (None, None) => return Err(CliError::bad_input("give --scenario FILE or --ssp FILE")),
    };
    served.map_err(|e| match e {
        ParticipantError::BadInput(_) | ParticipantError::Bus(BusError::Refused(_)) => {
            CliError::bad_input(e)
        }
        ParticipantError::Fmu(ref fmu) if fmu.is_bad_input() => CliError::bad_input(format!(
            "{e}; `orchestrator run` preloads such a library with --preload LIB"
        )),
        e => CliError::failed(e),
    })
}
