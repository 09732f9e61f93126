//! `orchestrator plot` and `orchestrator pump-maps`: the command lines of the figures of
//! `imp-plots` and `imp-plant-tools`.

use crate::error::CliError;
use imp_plant::identification::RowSelection;
use imp_plant::pump::ReferenceConditions;
use imp_plots::{latency_plot_from_run, overlay, run_plot, signals_plot, PlotError};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// Run directories (with trace.csv and summary.json, as `orchestrator run` writes them).
    /// One: its velocity, pressure, valve area and command over time, plus the latency
    /// histogram when the run has latency.csv. Several: all on the same panels, one colour per
    /// run (e.g. PI vs H-inf vs TDOF); runs must share the plant fidelity.
    #[arg(required = true, value_name = "RUN_DIR")]
    pub run_dirs: Vec<PathBuf>,
    /// Image to write, .png or .svg [default: one run: RUN_DIR/plot.png and plot.svg; several:
    /// overlay.png next to the first RUN_DIR; --signals: RUN_DIR/signals.png and .svg].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instead, these trace columns of one run over time, one panel each, e.g.
    /// `--signals plant.velocity,controller.command` (a system run's columns are
    /// `participant.port`; a loop run's `velocity`, `command`, ...).
    #[arg(long, value_delimiter = ',', value_name = "COLUMN")]
    pub signals: Vec<String>,
}

/// Which Appendix B rows the fitted curves of the pump maps use (Table 6.1 curves are drawn
/// whatever is chosen).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FitRows {
    /// All 280 rows.
    All,
    /// Rows in inlet-metering mode (valve open, flow limited by the valve).
    InletMetering,
    /// Whole voltage sweeps at an inlet pressure of 2.5 ± 0.25 MPa (the §6.2 subset).
    #[default]
    #[value(name = "inlet-2.5mpa")]
    Inlet2p5Mpa,
}

impl From<FitRows> for RowSelection {
    fn from(rows: FitRows) -> Self {
        match rows {
            FitRows::All => RowSelection::All,
            FitRows::InletMetering => RowSelection::InletMeteringMode,
            FitRows::Inlet2p5Mpa => RowSelection::InletPressure2p5Mpa,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct PumpMapsArgs {
    /// Directory for the imp_*.png and imp_*.svg maps.
    #[arg(long, default_value = "runs/pump-maps")]
    pub out: PathBuf,
    /// Appendix B rows the dashed "our fit" curves are fitted to.
    #[arg(long, value_enum, default_value_t = FitRows::default())]
    pub fit_rows: FitRows,
}

/// Writes `plot.png`/`plot.svg` and, when the run has `latency.csv`, `latency.png`/`.svg` into
/// `run_dir`; returns the files written.
pub fn plot_run(run_dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    run_plot(run_dir)?;
    let mut written = vec![run_dir.join("plot.png"), run_dir.join("plot.svg")];
    if latency_plot_from_run(run_dir)? {
        written.extend([run_dir.join("latency.png"), run_dir.join("latency.svg")]);
    }
    Ok(written)
}

pub fn plot(args: PlotArgs) -> Result<(), CliError> {
    if !args.signals.is_empty() {
        let [run_dir] = &args.run_dirs[..] else {
            return Err(CliError::bad_input(
                "--signals plots the signals of one run: give one RUN_DIR",
            ));
        };
        let outs = match &args.out {
            Some(out) => vec![out.clone()],
            None => vec![run_dir.join("signals.png"), run_dir.join("signals.svg")],
        };
        let written = outs
            .iter()
            .try_for_each(|out| signals_plot(run_dir, &args.signals, out))
            .map(|()| outs.clone());
        return report(written);
    }
    let written = match (&args.run_dirs[..], &args.out) {
        ([run_dir], None) => plot_run(run_dir),
        (run_dirs, out) => {
            let out = out.clone().unwrap_or_else(|| {
                let parent = run_dirs[0].parent().unwrap_or(Path::new("."));
                parent.join("overlay.png")
            });
            overlay(run_dirs, &out).map(|()| vec![out])
        }
    };
    report(written)
}

pub fn pump_maps(args: PumpMapsArgs) -> Result<(), CliError> {
    report(imp_plant_tools::pump_maps(
        &args.out,
        &ReferenceConditions::default(),
        args.fit_rows.into(),
    ))
}

fn report(written: Result<Vec<PathBuf>, PlotError>) -> Result<(), CliError> {
    let written = written.map_err(|e| match e.is_bad_input() {
        true => CliError::bad_input(e),
        false => CliError::failed(e),
    })?;
    for file in written {
        println!("wrote {}", file.display());
    }
    Ok(())
}
