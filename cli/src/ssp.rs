//! `orchestrator system` and `orchestrator run` of an SSP system (docs/ssp.md, "Running an SSP
//! system"): its FMUs as participants, stepped in this process.

use crate::error::CliError;
use crate::run::{claim_run_dir, write_system_run, RunArgs, SystemRunOutcome};
use crate::system::MasterArg;
use imp_orchestrator::ssp_system::{check_ssp, CheckedSsp, SspOptions};
use imp_orchestrator::summary::Summary;
use imp_orchestrator::system::{describe, run_ticks};
use imp_system::{Executor, Plan};
use std::path::Path;

/// The SSP file at `path` read and its FMUs checked, with the stop time and master the command
/// line sets, and planned; every refusal is bad input.
fn checked(
    path: &Path,
    stop_time_s: Option<f64>,
    master: Option<MasterArg>,
) -> Result<(CheckedSsp, Plan), CliError> {
    let options = SspOptions {
        stop_time_s,
        ..SspOptions::default()
    };
    let mut ssp = check_ssp(path, &options).map_err(CliError::bad_input)?;
    if let Some(master) = master {
        ssp.system.master = master.into();
    }
    let plan = ssp.system.plan().map_err(CliError::bad_input)?;
    Ok((ssp, plan))
}

/// `orchestrator system X.ssp`: the system as `describe` prints a scenario's, after a line with
/// its step size and stop time. No FMU is instantiated.
pub fn print_system(path: &Path, master: Option<MasterArg>) -> Result<(), CliError> {
    let (ssp, plan) = checked(path, None, master)?;
    println!(
        "system {} ({}), step {} s, stop time {} s",
        ssp.name,
        path.display(),
        ssp.step_size_s,
        ssp.stop_time_s
    );
    print!("{}", describe(&ssp.system, &plan));
    Ok(())
}

/// `orchestrator run X.ssp`: every tick up to the stop time, in this process, into trace.csv
/// (a column per output, `participant.port`) and summary.json.
pub fn run_ssp(args: &RunArgs, path: &Path) -> Result<(), CliError> {
    let not_applicable: Vec<&str> = [
        (args.pacing.is_some(), "--pacing"),
        (args.rate_hz.is_some(), "--rate-hz"),
        (args.trace_every != 1, "--trace-every"),
        (args.external_controller, "--external-controller"),
        (args.remote.is_some(), "--remote"),
    ]
    .into_iter()
    .filter_map(|(given, flag)| given.then_some(flag))
    .collect();
    if !not_applicable.is_empty() {
        return Err(CliError::bad_input(format!(
            "{}: an SSP system runs in this process at the step size of its file, writing \
             trace.csv and summary.json; {} cannot be used with it",
            path.display(),
            not_applicable.join(", ")
        )));
    }
    let (ssp, plan) = checked(path, args.duration_s, args.master)?;
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(&ssp.name));
    let (name, step_s, ticks) = (ssp.name.clone(), ssp.step_size_s, ssp.ticks());
    let system = ssp.system.clone();
    // Instantiated before the output directory is claimed: a library the FMUs need but were
    // not given is bad input, refused with nothing written.
    let instantiated = ssp.instantiate(&args.preload);
    if let Err(e) = &instantiated {
        if e.is_bad_input() {
            return Err(CliError::bad_input(format!(
                "{e}; `orchestrator run` preloads such a library with --preload LIB"
            )));
        }
    }
    if !args.in_process {
        eprintln!("note: an SSP system runs in this process (it has no multi-process form)");
    }
    let run_dir = claim_run_dir(&out_dir)?;
    write_system_run(
        &out_dir,
        run_dir,
        (&system, &plan),
        args.plot,
        |_, last_tick| Summary::of_ssp_system(&name, step_s, ticks, last_tick),
        |trace| {
            Ok(SystemRunOutcome::in_process(
                instantiated.map_err(|e| e.to_string()).and_then(|run| {
                    let mut executor = Executor::new(&run.system, &plan, run.models);
                    run_ticks(&mut executor, ticks, step_s, trace).map_err(|e| e.to_string())
                }),
            ))
        },
    )
}
