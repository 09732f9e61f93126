//! `orchestrator system` and `orchestrator run` of an SSP system (docs/ssp.md, "Running an SSP
//! system"): its FMUs as participants, each in its own process on the bus or all in this one.

use crate::error::CliError;
use crate::run::{claim_run_dir, on_bus, write_system_run, RunArgs, SystemRunOutcome};
use crate::system::MasterArg;
use imp_orchestrator::record::system_metadata;
use imp_orchestrator::scenario::Pacing;
use imp_orchestrator::ssp_system::{check_ssp, CheckedSsp, SspOptions};
use imp_orchestrator::summary::Summary;
use imp_orchestrator::system::{describe, run_ticks, BusSchedule};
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

/// How an SSP system on the bus is paced unless `--pacing` says otherwise: as fast as
/// possible, as the in-process run and the independent masters run it.
pub const SSP_PACING: Pacing = Pacing::Afap;

/// `orchestrator run X.ssp`: every tick up to the stop time into trace.csv (a column per
/// output, `participant.port`) and summary.json; each FMU in a process of its own on the bus,
/// or all in this process with `--in-process`.
pub fn run_ssp(args: &RunArgs, path: &Path) -> Result<(), CliError> {
    let not_applicable: Vec<&str> = [
        (args.rate_hz.is_some(), "--rate-hz"),
        (args.trace_every != 1, "--trace-every"),
        (args.external_controller, "--external-controller"),
        (
            args.in_process && args.remote.is_some(),
            "--remote with --in-process",
        ),
        (
            !(args.launch.plant().is_empty() && args.launch.controller().is_empty()),
            "the realtime flags (--realtime-priority, --lock-memory, --plant-cpu, \
             --controller-cpu)",
        ),
        (
            args.in_process && args.pacing.is_some(),
            "--pacing with --in-process",
        ),
        (
            args.in_process && args.attach.is_some(),
            "--attach with --in-process",
        ),
    ]
    .into_iter()
    .filter_map(|(given, flag)| given.then_some(flag))
    .collect();
    if !not_applicable.is_empty() {
        return Err(CliError::bad_input(format!(
            "{}: an SSP system runs at the step size of its file, writing trace.csv and \
             summary.json; {} cannot be used with it",
            path.display(),
            not_applicable.join(", ")
        )));
    }
    let (ssp, plan) = checked(path, args.duration_s, args.master)?;
    if let Some(name) = &args.attach {
        if ssp.system.participant(name).is_none() {
            return Err(CliError::bad_input(format!(
                "{}: --attach {name}: there is no such component ({})",
                path.display(),
                ssp.system.participant_names()
            )));
        }
    }
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(&ssp.name));
    let (name, step_s, ticks) = (ssp.name.clone(), ssp.step_size_s, ssp.ticks());
    let system = ssp.system.clone();
    let summary =
        |mode: &str, last_tick| Summary::of_ssp_system(&name, mode, step_s, ticks, last_tick);
    let pacing = args.pacing.unwrap_or(SSP_PACING);
    let mode = match args.in_process {
        true => "in_process".to_string(),
        false => pacing.to_string(),
    };
    let shown = path.display().to_string();
    let record = (!args.no_record).then(|| system_metadata(&shown, None, &plan, step_s, &mode));
    if !args.in_process {
        let schedule = BusSchedule::of_ssp(&ssp, pacing);
        let participant_args = participant_args(args, path, pacing);
        let run_dir = claim_run_dir(&out_dir)?;
        return write_system_run(
            &out_dir,
            run_dir,
            (&system, &plan),
            (args.plot, record),
            summary,
            |trace| on_bus(args, &schedule, participant_args, (&system, &plan), trace),
        );
    }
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
    let run_dir = claim_run_dir(&out_dir)?;
    write_system_run(
        &out_dir,
        run_dir,
        (&system, &plan),
        (args.plot, record),
        summary,
        |trace| {
            Ok(SystemRunOutcome::in_process(
                instantiated.map_err(|e| e.to_string()).and_then(|run| {
                    let mut executor = Executor::new(&run.system, &plan, run.models);
                    run_ticks(&mut executor, ticks, step_s, |tick, t_s, values| {
                        trace.push(tick, t_s, values)
                    })
                    .map_err(|e| e.to_string())
                }),
            ))
        },
    )
}

/// What each `orchestrator participant` of an SSP system's run gets after its name and run
/// id: the file, the libraries to preload, the stop time, the pacing and the wait settings.
fn participant_args(args: &RunArgs, path: &Path, pacing: Pacing) -> Vec<String> {
    let mut flags = vec!["--ssp".to_string(), path.display().to_string()];
    for library in &args.preload {
        flags.extend(["--preload".to_string(), library.display().to_string()]);
    }
    if let Some(stop_time_s) = args.duration_s {
        flags.extend(["--duration-s".to_string(), format!("{stop_time_s:?}")]);
    }
    flags.extend(["--pacing".to_string(), pacing.to_string()]);
    flags.extend(args.wait_flags());
    flags
}
