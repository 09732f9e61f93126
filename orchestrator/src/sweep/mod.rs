//! Sweeps: one or more scenarios run over a grid of one or two parameters, each grid point a
//! complete run (multi-process by default, or in-process), reduced to its step-response
//! metrics and a [stability](stability) verdict. Any dotted scenario key can be swept
//! ([`overrides`]); `orchestrator sweep` ([`command`]) writes `sweep.csv` and the sweep plot.

pub mod delay_margin;
mod grid;
mod overrides;
mod stability;
mod table;

pub use grid::{grid, Axis, AxisError};
pub use overrides::{apply_overrides, overridden_text, parse_value, Override, OverrideError};

use overrides::overridden;
pub use stability::is_stable;
pub use table::{tolerances, write_csv, SweepRow, Tolerance, OVERSHOOT_LIMIT_PCT};

use crate::cosim::{run_multi_process, BusOptions};
use crate::inprocess::run_in_process;
use crate::metrics::response_metrics;
use crate::progress::Progress;
use crate::scenario::{Scenario, ScenarioSource};
use crate::system::{
    run_system_on_bus, run_system_rows, BusSchedule, SystemBusOptions, SystemTrace,
};
use crate::trace::TraceRow;
use crate::trace::TraceWriter;
use imp_plant::PlantOutput;
use imp_system::{Plan, PortKind, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct SweepCase {
    pub series: String,
    /// The swept values, in axis order.
    pub values: Vec<f64>,
    pub scenario: Scenario,
    /// A system scenario's system and its plan, where its loop signals are, and its text
    /// with this point's settings (what each participant process of a run on the bus reads).
    pub system: Option<SystemCase>,
}

/// The system of a [`SweepCase`] whose scenario has `[[participant]]` tables.
#[derive(Debug, Clone)]
pub struct SystemCase {
    pub system: System,
    pub plan: Plan,
    pub signals: LoopSignals,
    /// The scenario file with this point's settings.
    pub text: String,
}

/// Where a system's trace row holds what the response metrics need: the first `imp-plant`
/// participant's reference, velocity, pressure, valve area, position and disturbance, and the
/// first output named `command`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopSignals {
    plant: [usize; 6],
    command: usize,
}

impl LoopSignals {
    /// The slots of `system`'s row, or why it has no loop to measure.
    pub fn of(system: &System) -> Result<LoopSignals, String> {
        let mut plant: Option<std::collections::HashMap<&str, usize>> = None;
        let mut command = None;
        let mut at = 0;
        for participant in &system.participants {
            let is_plant = participant.kind == "imp-plant" && plant.is_none();
            let mut ports = std::collections::HashMap::new();
            for port in participant.ports_of(PortKind::Output) {
                ports.insert(port.name.as_str(), at);
                if port.name == "command" {
                    command.get_or_insert(at);
                }
                at += port.ty.len();
            }
            if is_plant {
                plant = Some(ports);
            }
        }
        let Some(plant) = plant else {
            return Err(
                "a sweep measures the step response of an `imp-plant` participant; this system \
                 has none"
                    .into(),
            );
        };
        let command = command
            .ok_or("a sweep measures the loop's command: no participant has an output `command`")?;
        let slot = |port: &str| plant[port];
        Ok(LoopSignals {
            plant: [
                "reference",
                "velocity",
                "pressure",
                "valve_area",
                "position",
                "disturbance",
            ]
            .map(slot),
            command,
        })
    }

    /// The trace row the metrics take, from a system's row at `tick`.
    fn row(&self, tick: u64, t_s: f64, values: &[f64]) -> TraceRow {
        let [reference, velocity, pressure, valve_area, position, disturbance] =
            self.plant.map(|at| values[at]);
        let output = PlantOutput {
            tick,
            t_s,
            reference,
            velocity,
            pressure,
            valve_area,
            position,
            disturbance,
            shaft_torque_nm: f64::NAN,
            hydraulic_power_w: f64::NAN,
            pump_efficiency: f64::NAN,
        };
        TraceRow::new(&output, values[self.command])
    }
}

/// Every run of the sweep, validated before any starts: for each scenario, `fixed` then each
/// grid point of `axes`. With two axes the second value joins the series name.
pub fn plan(
    scenarios: &[ScenarioSource],
    axes: &[Axis],
    fixed: &[Override],
) -> Result<Vec<SweepCase>, OverrideError> {
    grid::check_distinct(axes, fixed)?;
    let points = grid(axes);
    let mut cases = Vec::with_capacity(scenarios.len() * points.len());
    for base in scenarios {
        for point in &points {
            let overrides: Vec<Override> = fixed.iter().chain(point).cloned().collect();
            let (scenario, text) = overridden(&base.text, &base.origin, &overrides)?;
            let system = match scenario.is_system() {
                false => None,
                true => {
                    let source = ScenarioSource {
                        name: base.name.clone(),
                        text: text.clone(),
                        origin: base.origin.clone(),
                    };
                    let (system, plan) = source.planned_system(&scenario)?;
                    let signals =
                        LoopSignals::of(&system).map_err(|message| OverrideError::Invalid {
                            origin: base.origin.clone(),
                            key: "participant".into(),
                            message,
                        })?;
                    Some(SystemCase {
                        system,
                        plan,
                        signals,
                        text,
                    })
                }
            };
            let series = match &point[1..] {
                [] => base.name.clone(),
                rest => format!(
                    "{}, {}",
                    base.name,
                    rest.iter()
                        .map(Override::to_string)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            cases.push(SweepCase {
                series,
                values: point
                    .iter()
                    .filter_map(|o| grid::number(&o.value))
                    .collect(),
                scenario,
                system,
            });
        }
    }
    Ok(cases)
}

/// How each run of a sweep is executed.
#[derive(Debug, Clone)]
pub enum Runner {
    InProcess,
    /// Separate participant processes, a fresh run id each (boxed: the options are large
    /// next to the empty variant).
    MultiProcess(Box<BusOptions>),
}

/// Runs `cases` on `jobs` threads (each multi-process run spawns its own participants) and
/// returns one row per case, in case order. A run that fails is recorded, not fatal.
pub fn run(cases: &[SweepCase], runner: &Runner, jobs: usize) -> Vec<SweepRow> {
    let total_ticks = cases.iter().map(|c| c.scenario.steps()).sum();
    let progress = Progress::new("sweep", total_ticks);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let rows: Mutex<Vec<Option<SweepRow>>> = Mutex::new(vec![None; cases.len()]);
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, cases.len().max(1)) {
            scope.spawn(|| {
                let mut index = next.fetch_add(1, Ordering::Relaxed);
                while let Some(case) = cases.get(index) {
                    let row = run_case(case, runner, &progress);
                    let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
                    progress.set_message(format!("{finished}/{} runs", cases.len()));
                    rows.lock().expect("no worker panicked")[index] = Some(row);
                    index = next.fetch_add(1, Ordering::Relaxed);
                }
            });
        }
    });
    progress.finish();
    rows.into_inner()
        .expect("no worker panicked")
        .into_iter()
        .map(|row| row.expect("every case ran"))
        .collect()
}

fn run_case(case: &SweepCase, runner: &Runner, progress: &Progress) -> SweepRow {
    let mut trace = TraceWriter::in_memory().with_progress(progress.clone());
    let outcome = match (&case.system, runner) {
        (Some(system), Runner::InProcess) => run_system_rows(
            &case.scenario,
            &system.system,
            &system.plan,
            |tick, t_s, values| trace.push(system.signals.row(tick, t_s, values)),
        )
        .map_err(|e| e.to_string()),
        (Some(system), Runner::MultiProcess(options)) => {
            run_system_case_on_bus(&case.scenario, system, options, &mut trace)
        }
        (None, Runner::InProcess) => {
            run_in_process(&case.scenario, &mut trace).map_err(|e| e.to_string())
        }
        (None, Runner::MultiProcess(options)) => {
            run_multi_process(&case.scenario, options, &mut trace)
                .map(drop)
                .map_err(|e| e.to_string())
        }
    };
    if let Err(reason) = &outcome {
        progress.note(format!("{} at {:?}: {reason}", case.series, case.values));
    }
    let metrics = response_metrics(trace.rows(), case.scenario.dt_s());
    SweepRow {
        series: case.series.clone(),
        values: case.values.clone(),
        stable: is_stable(outcome.is_ok(), trace.rows(), metrics.as_ref()),
        metrics,
        failure: outcome.err(),
        // The linear cross-check is the plain loop's: a system has other participants in it.
        margins: match case.system {
            None => delay_margin::loop_margins(&case.scenario),
            Some(_) => None,
        },
    }
}

/// One point of a system's sweep on the bus: each participant its own process, reading this
/// point's scenario file; the rows the master writes are kept for the metrics.
fn run_system_case_on_bus(
    scenario: &Scenario,
    case: &SystemCase,
    options: &BusOptions,
    trace: &mut TraceWriter,
) -> Result<(), String> {
    let dir = tempfile::Builder::new()
        .prefix("imp-sweep-")
        .tempdir()
        .map_err(|e| format!("a folder for the point's files: {e}"))?;
    let scenario_path = dir.path().join("scenario.toml");
    std::fs::write(&scenario_path, &case.text)
        .map_err(|e| format!("{}: {e}", scenario_path.display()))?;
    let trace_path = dir.path().join("trace.csv");
    let mut rows = SystemTrace::create(&trace_path, &case.system)
        .map_err(|e| format!("{}: {e}", trace_path.display()))?;
    rows.keep_rows();
    let bus = SystemBusOptions {
        wait: options.wait,
        bin_dir: options.bin_dir.clone(),
        stall_timeout: options.stall_timeout,
        participant_args: vec!["--scenario".into(), scenario_path.display().to_string()],
        ..SystemBusOptions::default()
    };
    let ran = run_system_on_bus(
        &BusSchedule::of_scenario(scenario),
        &case.system,
        &case.plan,
        &bus,
        &mut rows,
    );
    rows.finish()
        .map_err(|e| format!("{}: {e}", trace_path.display()))?;
    for row in rows.kept_rows() {
        trace
            .push(case.signals.row(row.tick, row.t_s, &row.values))
            .map_err(|e| format!("the point's rows: {e}"))?;
    }
    ran.map(drop).map_err(|failure| failure.error.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    const PI: &str =
        "duration_s = 0.4\n[valve]\npreset = \"slow\"\n[disturbance]\nkind = \"none\"\n\
                      [controller]\nkind = \"pid\"\nkp = 0.12\nki = 0.8\n";

    fn pi() -> ScenarioSource {
        ScenarioSource {
            name: "pi".into(),
            text: PI.into(),
            origin: "pi.toml".into(),
        }
    }

    #[test]
    fn two_axes_put_the_second_value_into_the_series() {
        let axes: Vec<Axis> = ["controller.kp=0.1,0.2,0.3", "bus.rate_hz=500,1000"]
            .iter()
            .map(|t| t.parse().unwrap())
            .collect();
        let cases = plan(&[pi()], &axes, &["bus.pacing=afap".parse().unwrap()]).unwrap();
        assert_eq!(cases.len(), 6);
        assert_eq!(cases[1].series, "pi, bus.rate_hz=1000");
        assert_eq!(cases[1].values, [0.1, 1000.0]);
        assert_eq!(cases[1].scenario.bus.rate_hz, 1000.0);
    }

    #[test]
    fn an_unknown_key_fails_the_plan_before_any_run() {
        let axes = ["controller.kpp=0.1,0.2".parse().unwrap()];
        let error = plan(&[pi()], &axes, &[]).unwrap_err().to_string();
        assert!(error.contains("controller.kpp"), "{error}");
    }

    #[test]
    fn in_process_sweep_returns_one_row_per_case_in_order() {
        let axes = ["bus.transport_delay_ticks=0:20:3".parse().unwrap()];
        let cases = plan(&[pi()], &axes, &[]).unwrap();
        let rows = run(&cases, &Runner::InProcess, 2);
        let delays: Vec<f64> = rows.iter().map(|r| r.values[0]).collect();
        assert_eq!(delays, [0.0, 10.0, 20.0]);
        assert!(rows[0].stable, "{:?}", rows[0]);
        assert!(rows
            .iter()
            .all(|r| r.failure.is_none() && r.metrics.is_some()));
        // More delay, more overshoot: the sweep really changed the runs.
        let overshoot = |i: usize| rows[i].metrics.as_ref().unwrap().overshoot_pct;
        assert!(overshoot(2) > overshoot(0), "{rows:?}");
    }
}
