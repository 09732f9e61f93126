//! `run_scenario`: a run of a scenario or system from Python (a notebook, a sweep written as a
//! loop), by the `orchestrator` binary, its summary and trace returned as Python objects.

use std::path::{Path, PathBuf};
use std::process::Command;

use imp_orchestrator::sweep::{overridden_text, parse_value, Override};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use crate::{Error, RefusedError};

/// A scenario file written beside the original (so that its relative paths, FMUs say, still
/// resolve), removed when the run is over.
struct OverriddenFile(PathBuf);

impl Drop for OverriddenFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// A number, a boolean or a string from Python as the TOML value of an override.
fn toml_value(value: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if value.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(value.extract()?))
    } else if value.is_instance_of::<PyInt>() {
        Ok(toml::Value::Integer(value.extract()?))
    } else if value.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(value.extract()?))
    } else if value.is_instance_of::<PyString>() {
        Ok(toml::Value::String(value.extract()?))
    } else {
        Ok(parse_value(&value.str()?.to_string_lossy()))
    }
}

/// The binary: `orchestrator` as given, `$IMP_ORCHESTRATOR`, `target/release/orchestrator` of
/// the working directory (a checkout), or `orchestrator` on PATH.
fn orchestrator_binary(given: Option<PathBuf>) -> PathBuf {
    given
        .or_else(|| std::env::var_os("IMP_ORCHESTRATOR").map(PathBuf::from))
        .or_else(|| {
            let built = PathBuf::from("target/release/orchestrator");
            built.is_file().then_some(built)
        })
        .unwrap_or_else(|| PathBuf::from("orchestrator"))
}

/// A fresh output directory under the system's temporary directory.
fn fresh_out() -> PathBuf {
    static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    std::env::temp_dir().join(format!("imp-cosim-run-{}-{n}", std::process::id()))
}

/// trace.csv as `{column: numpy array}`, in column order.
fn trace<'py>(py: Python<'py>, path: &Path) -> PyResult<Bound<'py, PyDict>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::new_err(format!("{}: {e}", path.display())))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut columns = vec![Vec::new(); header.len()];
    for (row, line) in lines.enumerate() {
        for (column, cell) in columns.iter_mut().zip(line.split(',')) {
            column.push(cell.parse::<f64>().map_err(|_| {
                Error::new_err(format!(
                    "{}: row {}: `{cell}` is no number",
                    path.display(),
                    row + 1
                ))
            })?);
        }
    }
    let trace = PyDict::new(py);
    for (name, values) in header.into_iter().zip(columns) {
        trace.set_item(name, PyArray1::from_vec(py, values))?;
    }
    Ok(trace)
}

/// Runs `scenario` (a scenario or system file) with `overrides` (`{"controller.kp": 0.13}`,
/// the dotted keys of the scenario format) by `orchestrator run`, on the bus or with
/// `in_process`, `args` added to its command line (`["--pacing", "afap"]`), into `out` (a
/// fresh temporary directory by default). Returns `{"summary": dict, "trace": {column: numpy
/// array}` (a pandas DataFrame when pandas is installed)`, "out": path, "report": what it
/// printed}`. Raises `RefusedError` for bad input (exit 2), `Error` for a run that failed; the
/// files of a failed run stay in `out`.
#[pyfunction]
#[pyo3(signature = (scenario, overrides = None, out = None, in_process = false, args = None, orchestrator = None))]
pub fn run_scenario<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    overrides: Option<Bound<'py, PyDict>>,
    out: Option<PathBuf>,
    in_process: bool,
    args: Option<Vec<String>>,
    orchestrator: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let origin = scenario.display().to_string();
    let overrides: Vec<Override> = match &overrides {
        Some(overrides) => overrides
            .iter()
            .map(|(key, value)| {
                Ok(Override {
                    key: key.str()?.to_string_lossy().into_owned(),
                    value: toml_value(&value)?,
                })
            })
            .collect::<PyResult<_>>()?,
        None => Vec::new(),
    };
    let written = match overrides.is_empty() {
        true => None,
        false => {
            let text = std::fs::read_to_string(&scenario)
                .map_err(|e| RefusedError::new_err(format!("{origin}: {e}")))?;
            let text = overridden_text(&text, &origin, &overrides)
                .map_err(|e| RefusedError::new_err(e.to_string()))?;
            let name = scenario.file_name().map_or_else(
                || "scenario".into(),
                |name| name.to_string_lossy().into_owned(),
            );
            let path = scenario.with_file_name(format!(".{name}.{}.toml", std::process::id()));
            std::fs::write(&path, text)
                .map_err(|e| Error::new_err(format!("{}: {e}", path.display())))?;
            Some(OverriddenFile(path))
        }
    };
    let out = out.unwrap_or_else(fresh_out);
    let mut command = Command::new(orchestrator_binary(orchestrator));
    command
        .arg("run")
        .arg(written.as_ref().map_or(&scenario, |file| &file.0))
        .arg("--out")
        .arg(&out)
        .args(args.unwrap_or_default());
    if in_process {
        command.arg("--in-process");
    }
    let output = py.detach(|| command.output()).map_err(|e| {
        Error::new_err(format!(
            "orchestrator: {e} (give orchestrator=PATH, or set IMP_ORCHESTRATOR)"
        ))
    })?;
    drop(written);
    let stderr = String::from_utf8_lossy(&output.stderr);
    match output.status.code() {
        Some(0) => {}
        Some(2) => return Err(RefusedError::new_err(stderr.trim().to_string())),
        _ => {
            return Err(Error::new_err(format!(
                "{} ({})",
                stderr.trim(),
                output.status
            )))
        }
    }
    let summary_path = out.join("summary.json");
    let summary = std::fs::read_to_string(&summary_path)
        .map_err(|e| Error::new_err(format!("{}: {e}", summary_path.display())))?;
    let result = PyDict::new(py);
    result.set_item(
        "summary",
        py.import("json")?.call_method1("loads", (summary,))?,
    )?;
    let columns = trace(py, &out.join("trace.csv"))?;
    match py.import("pandas") {
        Ok(pandas) => result.set_item("trace", pandas.call_method1("DataFrame", (columns,))?)?,
        Err(_) => result.set_item("trace", columns)?,
    }
    result.set_item("out", out.display().to_string())?;
    result.set_item(
        "report",
        String::from_utf8_lossy(&output.stdout).into_owned(),
    )?;
    Ok(result)
}
