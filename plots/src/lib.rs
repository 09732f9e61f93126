//! Figures of runs, sweeps and bus latency (dissertation Figs. 6.17-6.27), read from the run
//! directories that `orchestrator run` writes. [`axis`], [`figure`] and [`style`] are the
//! drawing toolkit other figure crates share (the pump maps of `imp-plant-tools`). Every figure draws through one code path for PNG and SVG (chosen by the output
//! file's extension) and renders its text from an embedded DejaVu Sans, so plots look the same
//! on any machine, with or without system fonts.

pub mod axis;
pub mod figure;
mod latency;
mod run;
mod signals;
pub mod style;
mod sweep;
mod time_panels;

/// Synthetic runs and image checks for figure tests (here and in other figure crates).
#[cfg(any(test, feature = "test-support"))]
pub mod test_support;

pub use latency::{latency_plot, latency_plot_from_run};
pub use sweep::{sweep_plot, SweepPoint};

use plotters::drawing::DrawingAreaErrorKind;
use run::{ImpColumns, Run};
use signals::SignalPanels;
use std::path::{Path, PathBuf};
use time_panels::TimePanels;

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// An input (trace.csv, summary.json) that cannot be read: a run directory that is empty
    /// or is none.
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{0}: unsupported image format (use .png or .svg)")]
    UnsupportedFormat(PathBuf),
    #[error("nothing to plot: {0}")]
    Empty(String),
    #[error("{path} has no signal `{signal}`; its signals: {available}")]
    UnknownSignal {
        signal: String,
        path: PathBuf,
        available: String,
    },
    #[error("cannot overlay a {0} run with a {1} run: their channels have different units")]
    MixedFidelity(&'static str, &'static str),
    #[error("drawing failed: {0}")]
    Draw(String),
}

impl PlotError {
    /// The inputs or the requested output were wrong (exit code 2), as opposed to a figure that
    /// failed while it was drawn or written.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            PlotError::Read { .. }
                | PlotError::Parse { .. }
                | PlotError::UnsupportedFormat(_)
                | PlotError::Empty(_)
                | PlotError::UnknownSignal { .. }
                | PlotError::MixedFidelity(..)
        )
    }
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(error: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Draw(error.to_string())
    }
}

/// Writes `plot.png` and `plot.svg` into `run_dir`, read from its `trace.csv` and
/// `summary.json`: where the trace has the IMP loop's signals (the loop's own columns, or a
/// system's plant participant and a `command` output, [`ImpColumns`]), velocity against
/// reference, pressure, valve area and command over time (Figs. 6.17-6.27); otherwise every
/// signal over time, one panel each.
pub fn run_plot(run_dir: &Path) -> Result<(), PlotError> {
    let header = run::read_header(&run_dir.join("trace.csv"))?;
    if ImpColumns::find(&header).is_none() {
        let figure = SignalPanels::load(run_dir, &[])?;
        figure::render(&figure, &run_dir.join("plot.png"))?;
        return figure::render(&figure, &run_dir.join("plot.svg"));
    }
    let run = Run::load(run_dir)?;
    let figure = TimePanels::single(&run);
    figure::render(&figure, &run_dir.join("plot.png"))?;
    figure::render(&figure, &run_dir.join("plot.svg"))
}

/// Writes `out` (.png or .svg): the `signals` of `run_dir/trace.csv` (its column names, e.g.
/// `plant.velocity`; every signal when empty) over time, one panel each.
pub fn signals_plot(run_dir: &Path, signals: &[String], out: &Path) -> Result<(), PlotError> {
    figure::render(&SignalPanels::load(run_dir, signals)?, out)
}

/// Overlays several runs on the same panels, one colour per run named in the legend (e.g. PI vs
/// H-inf vs TDOF, Figs. 6.26-6.27). Writes `out` as PNG or SVG according to its extension.
pub fn overlay(run_dirs: &[PathBuf], out: &Path) -> Result<(), PlotError> {
    let runs = run_dirs
        .iter()
        .map(|dir| Run::load(dir))
        .collect::<Result<Vec<_>, _>>()?;
    let figure = TimePanels::overlay(&runs)?;
    figure::render(&figure, out)
}

#[cfg(test)]
mod tests {
    use super::test_support::{assert_svg_shows, png_size, write_run};
    use super::*;

    #[test]
    fn run_plot_writes_png_and_svg_titled_by_scenario_and_controller() {
        let dir = tempfile::tempdir().unwrap();
        let run = write_run(dir.path(), "pi", "pid", 1.0);
        run_plot(&run).unwrap();
        assert_eq!(png_size(&run.join("plot.png")), (1000, 1150));
        assert_svg_shows(
            &run.join("plot.svg"),
            &[
                "pi (pid)",
                "reference",
                "velocity",
                "disturbance onset",
                "time t [s]",
            ],
        );
    }

    #[test]
    fn an_interrupted_run_says_so_in_its_title() {
        let dir = tempfile::tempdir().unwrap();
        let run = write_run(dir.path(), "pi", "pid", 1.0);
        let summary = serde_json::json!({
            "scenario": "pi",
            "controller": "pid",
            "status": "failed",
            "interruption": "interrupted at tick 600 of 3000",
        });
        std::fs::write(run.join("summary.json"), summary.to_string()).unwrap();
        run_plot(&run).unwrap();
        assert_svg_shows(
            &run.join("plot.svg"),
            &["pi (pid) — interrupted at tick 600 of 3000"],
        );
    }

    #[test]
    fn a_run_without_summary_is_named_after_its_directory() {
        let dir = tempfile::tempdir().unwrap();
        let run = write_run(dir.path(), "bare-run", "pid", 1.0);
        std::fs::remove_file(run.join("summary.json")).unwrap();
        run_plot(&run).unwrap();
        // The onset comes from the trace itself when no summary says it.
        assert_svg_shows(&run.join("plot.svg"), &["bare-run", "disturbance onset"]);
    }

    #[test]
    fn overlay_names_every_run_in_the_legend() {
        let dir = tempfile::tempdir().unwrap();
        let runs: Vec<PathBuf> = [("pi", 0.5), ("hinf", 1.0), ("tdof", 1.5)]
            .iter()
            .map(|(name, speed)| write_run(dir.path(), name, name, *speed))
            .collect();
        let svg_path = dir.path().join("overlay.svg");
        overlay(&runs, &svg_path).unwrap();
        assert_svg_shows(&svg_path, &["pi vs hinf vs tdof", "pi", "hinf", "tdof"]);
        let png_path = dir.path().join("overlay.png");
        overlay(&runs, &png_path).unwrap();
        assert_eq!(png_size(&png_path), (1000, 1150));
    }

    #[test]
    fn overlay_refuses_runs_whose_units_differ() {
        let dir = tempfile::tempdir().unwrap();
        let linear = write_run(dir.path(), "linear", "pid", 1.0);
        let nonlinear = write_run(dir.path(), "nonlinear", "pid", 1.0);
        let summary = serde_json::json!({ "scenario": "nonlinear", "fidelity": "nonlinear" });
        std::fs::write(nonlinear.join("summary.json"), summary.to_string()).unwrap();
        let error = overlay(&[linear, nonlinear], &dir.path().join("x.png")).unwrap_err();
        assert!(matches!(
            error,
            PlotError::MixedFidelity("linear", "nonlinear")
        ));
    }

    /// A system run's trace: `participant.port` columns, one with a NaN.
    fn write_system_run(dir: &Path) -> PathBuf {
        let run = dir.join("sensor-run");
        std::fs::create_dir_all(&run).unwrap();
        let mut csv = String::from("tick,t_s,plant.velocity,sensor.measured,controller.command\n");
        for tick in 0..400 {
            let t = tick as f64 * 1e-3;
            let command = if tick == 7 { f64::NAN } else { 0.5 };
            csv += &format!("{tick},{t},{},{},{command}\n", t.sin(), (t * 2.0).sin());
        }
        std::fs::write(run.join("trace.csv"), csv).unwrap();
        let summary = serde_json::json!({ "scenario": "sensor", "status": "completed" });
        std::fs::write(run.join("summary.json"), summary.to_string()).unwrap();
        run
    }

    #[test]
    fn a_system_run_plots_every_signal_in_a_panel_of_its_own() {
        let dir = tempfile::tempdir().unwrap();
        let run = write_system_run(dir.path());
        run_plot(&run).unwrap();
        assert_svg_shows(
            &run.join("plot.svg"),
            &[
                "sensor",
                "plant.velocity",
                "sensor.measured",
                "controller.command",
                "time t [s]",
            ],
        );
        assert_eq!(png_size(&run.join("plot.png")), (1000, 60 + 3 * 230));
    }

    #[test]
    fn chosen_signals_are_plotted_in_their_order_and_unknown_ones_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let run = write_system_run(dir.path());
        let chosen = [
            "controller.command".to_string(),
            "plant.velocity".to_string(),
        ];
        let png = dir.path().join("chosen.png");
        signals_plot(&run, &chosen, &png).unwrap();
        assert_eq!(png_size(&png), (1000, 60 + 2 * 230));
        let svg = dir.path().join("chosen.svg");
        signals_plot(&run, &chosen, &svg).unwrap();
        let texts = test_support::svg_texts(&svg);
        assert!(!texts.iter().any(|t| t == "sensor.measured"), "{texts:?}");
        let at = |name: &str| texts.iter().position(|t| t == name).unwrap();
        assert!(at("controller.command") < at("plant.velocity"), "{texts:?}");

        let error = signals_plot(&run, &["plant.speed".to_string()], &svg).unwrap_err();
        assert!(error.is_bad_input());
        let message = error.to_string();
        assert!(
            message.contains("no signal `plant.speed`")
                && message.contains("plant.velocity, sensor.measured, controller.command"),
            "{message}"
        );
    }

    #[test]
    fn unknown_extensions_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let run = write_run(dir.path(), "pi", "pid", 1.0);
        let error = overlay(&[run], &dir.path().join("plot.jpg")).unwrap_err();
        assert!(matches!(error, PlotError::UnsupportedFormat(_)));
    }
}
