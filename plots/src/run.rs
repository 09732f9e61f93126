//! One recorded run as the time plots need it: its trace channels and what `summary.json`
//! says about it.

use super::PlotError;
use std::path::{Path, PathBuf};

/// Plant fidelity: it decides the units of the physical channels (README, trace table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Fidelity {
    /// Every channel nondimensional.
    Linear,
    /// Pressure [Pa], valve area [m²], loop signals in m/s.
    Nonlinear,
}

impl Fidelity {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Fidelity::Linear => "linear",
            Fidelity::Nonlinear => "nonlinear",
        }
    }
}

/// The trace columns that are plotted, one `Vec` per column, plus the run's metadata.
#[derive(Debug, Clone)]
pub(crate) struct Run {
    /// Scenario name from `summary.json`, else the run directory's name.
    pub label: String,
    /// Controller kind from `summary.json`, if there is one.
    pub controller: Option<String>,
    pub fidelity: Fidelity,
    /// First instant with a non-zero disturbance (the metrics' definition).
    pub disturbance_onset_s: Option<f64>,
    /// `interrupted at tick k of n`, as `summary.json` says it, for a run that ended early.
    pub interruption: Option<String>,
    pub t_s: Vec<f64>,
    pub reference: Vec<f64>,
    pub velocity: Vec<f64>,
    pub pressure: Vec<f64>,
    pub valve_area: Vec<f64>,
    pub command: Vec<f64>,
}

/// The fields of `summary.json` the plots use; all optional so partial summaries still plot.
#[derive(Debug, Default)]
struct SummaryInfo {
    scenario: Option<String>,
    controller: Option<String>,
    fidelity: Option<Fidelity>,
    disturbance_onset_s: Option<f64>,
    interruption: Option<String>,
}

/// Where a trace keeps the loop's signals: the loop's own columns (`velocity`, ...), or a
/// system's plant participant P (`P.velocity`, `P.pressure`, `P.valve_area`, `P.reference`)
/// and the first output named `command` (`controller.command`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ImpColumns {
    reference: String,
    velocity: String,
    pressure: String,
    valve_area: String,
    command: String,
    disturbance: String,
    /// Absent for a linear plant in a system (its outputs have no torque).
    torque: Option<String>,
}

impl ImpColumns {
    /// The loop's signals in `header`, if it has them all.
    pub(crate) fn find(header: &[String]) -> Option<ImpColumns> {
        let has = |name: &str| header.iter().any(|column| column == name);
        if has("velocity") {
            return Some(ImpColumns {
                reference: "reference".into(),
                velocity: "velocity".into(),
                pressure: "pressure".into(),
                valve_area: "valve_area".into(),
                command: "command".into(),
                disturbance: "disturbance".into(),
                torque: Some("shaft_torque_nm".into()),
            });
        }
        let plant = header.iter().find_map(|column| {
            let plant = column.strip_suffix(".velocity")?;
            ["pressure", "valve_area", "reference", "disturbance"]
                .iter()
                .all(|port| has(&format!("{plant}.{port}")))
                .then_some(plant)
        })?;
        let command = header.iter().find(|column| column.ends_with(".command"))?;
        let torque = format!("{plant}.shaft_torque_nm");
        Some(ImpColumns {
            reference: format!("{plant}.reference"),
            velocity: format!("{plant}.velocity"),
            pressure: format!("{plant}.pressure"),
            valve_area: format!("{plant}.valve_area"),
            command: command.clone(),
            disturbance: format!("{plant}.disturbance"),
            torque: has(&torque).then_some(torque),
        })
    }
}

impl Run {
    /// Reads `dir/trace.csv` (the loop's signals as `columns` finds them) and, if present,
    /// `dir/summary.json`.
    pub(crate) fn load(dir: &Path) -> Result<Run, PlotError> {
        let summary = read_summary(&dir.join("summary.json"))?;
        let trace_path = dir.join("trace.csv");
        let header = read_header(&trace_path)?;
        let names = ImpColumns::find(&header).ok_or_else(|| PlotError::Parse {
            path: trace_path.clone(),
            line: 1,
            message: "no loop signals: neither `velocity` nor a plant's `P.velocity`, \
                      `P.pressure`, `P.valve_area`, `P.reference` and a `*.command`"
                .into(),
        })?;
        let mut wanted = vec![
            "t_s",
            &names.reference,
            &names.velocity,
            &names.pressure,
            &names.valve_area,
            &names.command,
            &names.disturbance,
        ];
        wanted.extend(names.torque.as_deref());
        let mut columns = read_column_list(&trace_path, &wanted)?.into_iter();
        let mut next = || columns.next().unwrap_or_default();
        let (t_s, reference, velocity, pressure, valve_area, command, disturbance, torque) = (
            next(),
            next(),
            next(),
            next(),
            next(),
            next(),
            next(),
            next(),
        );
        if t_s.is_empty() {
            return Err(PlotError::Empty(format!(
                "{} has no rows",
                trace_path.display()
            )));
        }
        let trace_onset = disturbance.iter().position(|&f| f != 0.0).map(|i| t_s[i]);
        // The trace itself tells the fidelity: only the nonlinear plant models the shaft torque.
        let trace_fidelity = if torque.iter().all(|v| v.is_nan()) {
            Fidelity::Linear
        } else {
            Fidelity::Nonlinear
        };
        Ok(Run {
            label: summary.scenario.unwrap_or_else(|| directory_name(dir)),
            controller: summary.controller,
            fidelity: summary.fidelity.unwrap_or(trace_fidelity),
            disturbance_onset_s: summary.disturbance_onset_s.or(trace_onset),
            interruption: summary.interruption,
            t_s,
            reference,
            velocity,
            pressure,
            valve_area,
            command,
        })
    }
}

fn directory_name(dir: &Path) -> String {
    dir.canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .file_name()
        .map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
}

fn read_summary(path: &Path) -> Result<SummaryInfo, PlotError> {
    if !path.exists() {
        return Ok(SummaryInfo::default());
    }
    let value = read_json(path)?;
    let text_field = |key: &str| value.get(key).and_then(|v| v.as_str()).map(str::to_owned);
    Ok(SummaryInfo {
        scenario: text_field("scenario"),
        controller: text_field("controller"),
        fidelity: match text_field("fidelity").as_deref() {
            Some("linear") => Some(Fidelity::Linear),
            Some("nonlinear") => Some(Fidelity::Nonlinear),
            _ => None,
        },
        disturbance_onset_s: value.get("disturbance_onset_s").and_then(|v| v.as_f64()),
        interruption: text_field("interruption"),
    })
}

/// Parses a JSON file (`summary.json`).
pub(crate) fn read_json(path: &Path) -> Result<serde_json::Value, PlotError> {
    let text = read_text(path)?;
    serde_json::from_str(&text).map_err(|e| PlotError::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        message: e.to_string(),
    })
}

/// The title of a figure that names no controller: the run's scenario (or its directory's
/// name) and, for a run that ended early, how.
pub(crate) fn run_title(dir: &Path) -> Result<String, PlotError> {
    let summary = read_summary(&dir.join("summary.json"))?;
    let label = summary.scenario.unwrap_or_else(|| directory_name(dir));
    Ok(match summary.interruption {
        Some(interruption) => format!("{label} — {interruption}"),
        None => label,
    })
}

fn read_text(path: &Path) -> Result<String, PlotError> {
    std::fs::read_to_string(path).map_err(|source| PlotError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// The column names of a CSV file's header row (only that line is read).
pub(crate) fn read_header(path: &Path) -> Result<Vec<String>, PlotError> {
    use std::io::BufRead;
    let read_error = |source| PlotError::Read {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(read_error)?;
    let mut header = String::new();
    std::io::BufReader::new(file)
        .read_line(&mut header)
        .map_err(read_error)?;
    Ok(header.split(',').map(|h| h.trim().to_string()).collect())
}

/// Reads the named columns of a CSV file with a header row, in the order asked for.
/// Columns are found by name, so extra or reordered columns do no harm.
pub(crate) fn read_columns<const N: usize>(
    path: &Path,
    names: &[&str; N],
) -> Result<[Vec<f64>; N], PlotError> {
    let columns = read_column_list(path, names)?;
    Ok(columns
        .try_into()
        .unwrap_or_else(|_| unreachable!("one column per name")))
}

/// [`read_columns`] for a number of names known at run time.
pub(crate) fn read_column_list(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, PlotError> {
    let text = read_text(path)?;
    let parse_error = |line: usize, message: String| PlotError::Parse {
        path: PathBuf::from(path),
        line,
        message,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let indices = names
        .iter()
        .map(|name| {
            header
                .iter()
                .position(|h| h.trim() == *name)
                .ok_or_else(|| parse_error(1, format!("no column `{name}`")))
        })
        .collect::<Result<Vec<usize>, PlotError>>()?;
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (number, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let fields: Vec<&str> = line.split(',').collect();
        for (column, &index) in columns.iter_mut().zip(&indices) {
            let field = fields.get(index).map_or("", |f| f.trim());
            let value = field.parse().map_err(|_| {
                parse_error(
                    number + 2,
                    format!("`{field}` in column {} is not a number", header[index]),
                )
            })?;
            column.push(value);
        }
    }
    Ok(columns)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(columns: &str) -> Vec<String> {
        columns.split(',').map(str::to_string).collect()
    }

    #[test]
    fn the_loop_signals_are_found_in_the_loop_and_in_a_system() {
        let looped = ImpColumns::find(&header("tick,t_s,reference,velocity,command")).unwrap();
        assert_eq!(looped.velocity, "velocity");
        let system = ImpColumns::find(&header(
            "tick,t_s,sensor.output,controller.command,plant.reference,plant.velocity,\
             plant.pressure,plant.valve_area,plant.position,plant.disturbance",
        ))
        .unwrap();
        assert_eq!(
            (system.velocity.as_str(), system.command.as_str()),
            ("plant.velocity", "controller.command")
        );
        assert_eq!(system.torque, None, "a linear plant has no torque output");
        // Without a command, or without the plant's reference (an FMU's outputs): none.
        assert_eq!(
            ImpColumns::find(&header(
                "tick,t_s,plant.reference,plant.velocity,plant.pressure,plant.valve_area,\
                 plant.disturbance"
            )),
            None
        );
        assert_eq!(
            ImpColumns::find(&header(
                "tick,t_s,plant.velocity,plant.pressure,plant.valve_area,plant.disturbance,\
                 controller.command"
            )),
            None
        );
    }
}
