//! `orchestrator sweep`: the command line of a sweep and its outputs.

use crate::error::CliError;
use imp_orchestrator::cosim::BusOptions;
use imp_orchestrator::scenario::ScenarioSource;
use imp_orchestrator::sweep::{
    delay_margin::MARGIN_FOR_10_PCT_DEG, plan, tolerances, write_csv, Axis, Override, Runner,
    SweepRow, OVERSHOOT_LIMIT_PCT,
};
use imp_participants::args::LaunchArgs;
use imp_plots::{sweep_plot, SweepPoint};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Scenario files (TOML); each is one series, named after its file (e.g. pi.toml, hinf.toml
    /// to compare controllers).
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    /// Swept parameter, once or twice (a two-parameter grid; the second value joins the series
    /// name): KEY=START:STOP:N (N evenly spaced values, ends included; integers stay integers)
    /// or KEY=V1,V2,... . KEY is any dotted scenario key, e.g. bus.transport_delay_s [s],
    /// bus.transport_delay_ticks [ticks], valve.dead_time_s [s], controller.kp [-],
    /// bus.rate_hz [Hz]; of a system, PARTICIPANT.KEY sets a key of the participant table of
    /// that name (sensor.time_constant_s [s], plant.parameters.VARIABLE of an FMU).
    #[arg(long = "param", value_name = "KEY=START:STOP:N", required = true)]
    pub params: Vec<Axis>,
    /// Fixed setting for every run, applied before the swept ones, repeatable: KEY=VALUE with
    /// a TOML value or a bare word (e.g. bus.pacing=afap, duration_s=1.25, disturbance.kind=none).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Override>,
    /// Output directory for sweep.csv, sweep.png and sweep.svg [default: runs/sweep-<first
    /// scenario's name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run each point in this process instead of as separate participant processes.
    #[arg(long)]
    pub in_process: bool,
    /// Runs at a time [default: 1 multi-process (each run already uses 2-3 processes), the
    /// number of cores in-process].
    #[arg(long)]
    pub jobs: Option<usize>,
    #[command(flatten)]
    pub launch: LaunchArgs,
}

/// Plans, runs and reports a sweep.
pub fn sweep(args: SweepArgs) -> Result<(), CliError> {
    if args.params.len() > 2 {
        return Err(CliError::bad_input(format!(
            "a sweep takes one or two --param, got {}",
            args.params.len()
        )));
    }
    let scenarios = args
        .scenarios
        .iter()
        .map(|p| ScenarioSource::read(p))
        .collect::<Result<Vec<_>, _>>()
        .map_err(CliError::bad_input)?;
    for source in &scenarios {
        source.parse().map_err(CliError::bad_input)?;
    }
    let cases = plan(&scenarios, &args.params, &args.set).map_err(CliError::bad_input)?;
    let (runner, default_jobs) = if args.in_process {
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        (Runner::InProcess, cores)
    } else {
        let options = BusOptions {
            bin_dir: args.launch.bin_dir.clone(),
            plant_realtime: args.launch.plant(),
            controller_realtime: args.launch.controller(),
            default_priority: args.launch.default_priority(),
            ..BusOptions::default()
        };
        (Runner::MultiProcess(Box::new(options)), 1)
    };
    let rows = imp_orchestrator::sweep::run(&cases, &runner, args.jobs.unwrap_or(default_jobs));
    let out_dir = args.out.clone().unwrap_or_else(|| {
        let first = args.scenarios[0].file_stem().unwrap_or_default();
        Path::new("runs").join(format!("sweep-{}", first.to_string_lossy()))
    });
    let keys: Vec<String> = args.params.iter().map(|a| a.key.clone()).collect();
    write_outputs(&out_dir, &keys, &rows).map_err(CliError::Failed)?;
    print_table(&keys, &rows);
    print_tolerances(&keys[0], &rows);
    println!(
        "  wrote {}/sweep.csv, sweep.png and sweep.svg",
        out_dir.display()
    );
    Ok(())
}

fn write_outputs(out_dir: &Path, keys: &[String], rows: &[SweepRow]) -> Result<(), String> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    let csv = out_dir.join("sweep.csv");
    write_csv(&csv, keys, rows).map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    let points = plot_points(rows);
    for name in ["sweep.png", "sweep.svg"] {
        sweep_plot(&points, &keys[0], &out_dir.join(name)).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The rows with metrics, against the first swept value, one series per label.
pub fn plot_points(rows: &[SweepRow]) -> Vec<SweepPoint> {
    rows.iter()
        .filter_map(|row| {
            let m = row.metrics.as_ref()?;
            Some(SweepPoint {
                value: row.values[0],
                label: row.series.clone(),
                overshoot_pct: m.overshoot_pct,
                // An unstable run's "settling" is no settling: break the line there.
                settling_time_s: m.settling_time_s.filter(|_| row.stable),
                iae: m.iae,
                stable: row.stable,
            })
        })
        .collect()
}

fn print_table(keys: &[String], rows: &[SweepRow]) {
    let width = rows
        .iter()
        .map(|r| r.series.len())
        .max()
        .unwrap_or(6)
        .max(6);
    let column = keys.iter().map(String::len).max().unwrap_or(0).max(10);
    let header: Vec<String> = keys.iter().map(|k| format!("{k:>column$}")).collect();
    println!(
        "{:<width$}  {}  {:>10}  {:>10}  {:>9}  {:>8}  stable",
        "series",
        header.join("  "),
        "overshoot%",
        "settling s",
        "IAE",
        "v_final"
    );
    for row in rows {
        let values: Vec<String> = row.values.iter().map(|v| format!("{v:>column$}")).collect();
        let (overshoot, settling, iae, v_final) = match &row.metrics {
            Some(m) => (
                format!("{:.2}", m.overshoot_pct),
                m.settling_time_s.map_or("-".into(), |t| format!("{t:.4}")),
                format!("{:.5}", m.iae),
                format!("{:.4}", m.final_velocity),
            ),
            None => Default::default(),
        };
        println!(
            "{:<width$}  {}  {overshoot:>10}  {settling:>10}  {iae:>9}  {v_final:>8}  {}{}",
            row.series,
            values.join("  "),
            row.stable,
            row.failure
                .as_ref()
                .map_or(String::new(), |f| format!(" ({f})")),
        );
    }
}

fn print_tolerances(key: &str, rows: &[SweepRow]) {
    let show = |v: Option<f64>| v.map_or("none in the sweep".to_string(), |v| v.to_string());
    for t in tolerances(rows) {
        println!(
            "  {}: last {key} stable with overshoot ≤ {} %: {}; first overshoot > {} %: {}; first unstable: {}",
            t.series,
            OVERSHOOT_LIMIT_PCT,
            show(t.last_good),
            OVERSHOOT_LIMIT_PCT,
            show(t.first_overshoot),
            show(t.first_unstable),
        );
        let first = rows
            .iter()
            .filter(|r| r.series == t.series)
            .min_by(|a, b| a.values[0].total_cmp(&b.values[0]));
        if let Some(m) = first.and_then(|r| r.margins) {
            println!(
                "    linear, at {key} = {}: phase margin {:.1}° at {:.1} rad/s => {:.2} ms more delay to instability, {:.2} ms to PM {}° (≈ 10 % overshoot)",
                first.map_or(0.0, |r| r.values[0]),
                m.phase_margin_deg,
                m.crossover_rad_s,
                m.delay_margin_s * 1e3,
                m.delay_to_10_pct_s * 1e3,
                MARGIN_FOR_10_PCT_DEG,
            );
        }
    }
}
