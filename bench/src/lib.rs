//! `orchestrator bench`: the whole latency table of docs/performance.md in one command.
//!
//! 1. floors: the raw iceoryx2 two-process round trip per wait strategy ([`floor`]) and the same
//!    exchange over UDP on loopback (raw, and as a plant/controller lock-step);
//! 2. in-process step costs of every plant and controller ([`steps`]) and of one in-process tick;
//! 3. afap lock-step with three processes (`run_multi_process`), per wait strategy, against the
//!    in-process run of the same scenario;
//! 4. realtime 1 kHz for 60 s and 10 kHz for 10 s, each right after the machine's own floor at
//!    that rate ([`wake_floor`]: one thread waking to the same deadlines as the participants);
//!    misses, p99 and p99.9 are quoted as ratios to it.
//!
//! Repeated measurements are interleaved (floor, then the runs, per repeat), so every figure has
//! a floor measured under the same load next to it; the table shows medians over the repeats and
//! each figure's ratio to the iceoryx2 floor. The criterion benches (`cargo bench -p
//! imp-bench`) drive the same floor and step code.

pub mod floor;
pub mod load;
pub mod steps;
pub mod wake_floor;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::Serialize;

use floor::{Floor, FloorError, FloorStats, Transport};
use imp_orchestrator::cosim::{
    locate_binary, run_multi_process_keeping_figures, BusOptions, BusReport, WaitSettings,
    WaitStrategy,
};
use imp_orchestrator::progress::Progress;
use imp_orchestrator::record::{run_metadata, BusSettings, RecordedScenario};
use imp_orchestrator::scenario::{Pacing, Scenario, ScenarioError, ScenarioSource};
use imp_orchestrator::system::{run_system_on_bus, BusSchedule, SystemBusOptions, SystemTrace};
use imp_orchestrator::trace::TraceWriter;
use imp_participants::args::LaunchArgs;
use imp_recording::{MachineInfo, Recorder};

/// The lock-step scenario unless `--scenario` says otherwise: linear plant, slow valve, PI.
pub const DEFAULT_BENCH_SCENARIO: &str = include_str!("../../scenarios/pi.toml");

#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Where to write the table as JSON.
    #[arg(long, default_value = "bench.json")]
    pub out: PathBuf,
    /// Lock-step scenario [default: scenarios/pi.toml: linear plant, slow valve, PI].
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Repeats of every floor and afap measurement (the table shows medians).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Repeats of each realtime run (60 s + 10 s each).
    #[arg(long, default_value_t = 1)]
    pub realtime_repeats: usize,
    /// Ticks of each afap run (event: a tenth).
    #[arg(long, default_value_t = 200_000)]
    pub afap_ticks: u64,
    /// Rounds of each floor measurement (event and UDP: a tenth).
    #[arg(long, default_value_t = 100_000)]
    pub floor_rounds: u64,
    /// Duration of the 1 kHz realtime run [s].
    #[arg(long, default_value_t = 60.0)]
    pub realtime_1khz_s: f64,
    /// Duration of the 10 kHz realtime run [s].
    #[arg(long, default_value_t = 10.0)]
    pub realtime_10khz_s: f64,
    /// Duration of each run of the realtime-priority study (1 kHz, SCHED_OTHER and SCHED_FIFO,
    /// without and with the bench's own niced load) [s].
    #[arg(long, default_value_t = 10.0)]
    pub priority_study_s: f64,
    /// Skip the realtime runs (and the priority study).
    #[arg(long)]
    pub no_realtime: bool,
    /// Only the system chains on the bus (2 to 5 participants, afap, --afap-ticks / 20 ticks
    /// each), --repeats times.
    #[arg(long)]
    pub systems_only: bool,
    /// Only the machine's wake floor at 1 kHz for --realtime-1khz-s, --repeats times: the
    /// reference for a paced run measured elsewhere (scripts/sdk_bench.py).
    #[arg(long, conflicts_with = "systems_only")]
    pub wake_floor_only: bool,
    /// Abort a lock-step run when no tick completes for this long [s]
    /// [default: max(0.1, 100·dt); docs/reliability.md].
    #[arg(long)]
    pub stall_timeout_s: Option<f64>,
    /// Smoke test: few ticks, one repeat, 1 s realtime runs (numbers are not meaningful).
    #[arg(long)]
    pub quick: bool,
    /// How long before a deadline a sleeping strategy wakes up to spin: whole µs or `auto`
    /// (realtime runs).
    #[arg(long, default_value_t = imp_bus::SpinMargin::default())]
    pub spin_margin_us: imp_bus::SpinMargin,
    #[command(flatten)]
    pub launch: LaunchArgs,
}

/// Why `orchestrator bench` could not finish.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The `--scenario` file: bad input, nothing was measured.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{0}")]
    Measurement(FloorError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl From<FloorError> for BenchError {
    fn from(error: FloorError) -> Self {
        BenchError::Measurement(error)
    }
}

/// Entry point of `orchestrator bench`: prints the table and writes it to `--out`.
pub fn main(args: BenchArgs) -> Result<(), BenchError> {
    let scenario = match &args.scenario {
        Some(path) => {
            let origin = path.display().to_string();
            let scenario = Scenario::load(path)?.loop_only(&origin)?;
            (origin, scenario)
        }
        None => (
            "scenarios/pi.toml (built in)".to_string(),
            Scenario::parse(DEFAULT_BENCH_SCENARIO, "scenarios/pi.toml")?,
        ),
    };
    let report = run(&args, scenario);
    print!("{}", report.table());
    let json = serde_json::to_string_pretty(&report).expect("bench report serialises") + "\n";
    std::fs::write(&args.out, json).map_err(|source| BenchError::Write {
        path: args.out.clone(),
        source,
    })?;
    println!("wrote {}", args.out.display());
    match report.failed {
        Some(why) => Err(BenchError::Measurement(FloorError::from(format!(
            "{why} (the phases before it are in {})",
            args.out.display()
        )))),
        None => Ok(()),
    }
}

/// One figure of the table: median over the repeats, every repeat, and the ratio of the median
/// to the matching iceoryx2 floor (`None` where a ratio means nothing, e.g. counts).
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    pub section: String,
    pub name: String,
    pub unit: String,
    pub median: f64,
    pub runs: Vec<f64>,
    /// `median / floor`; the floor is named in `floor`.
    pub ratio_to_floor: Option<f64>,
    pub floor: Option<String>,
    /// The wait strategy the figure was measured with, when one was set; its floor is the
    /// iceoryx2 round trip with the same strategy.
    pub wait: Option<WaitStrategy>,
}

/// A target of docs/performance.md, measured.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    pub target: String,
    pub measured: String,
    pub met: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub command: String,
    /// The machine the figures were measured on.
    pub machine: MachineInfo,
    pub scenario: String,
    pub repeats: usize,
    pub realtime_repeats: usize,
    pub elapsed_s: f64,
    /// The phase that failed and why; the figures are those measured before it.
    pub failed: Option<String>,
    pub figures: Vec<Figure>,
    pub targets: Vec<Target>,
}

fn median(values: &[f64]) -> f64 {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted.sort_by(f64::total_cmp);
    let mid = sorted.len() / 2;
    match sorted.len() % 2 {
        1 => sorted[mid],
        _ => (sorted[mid - 1] + sorted[mid]) / 2.0,
    }
}

/// Collects repeated figures in insertion order.
#[derive(Default)]
struct Table {
    figures: Vec<Figure>,
}

impl Table {
    fn record(&mut self, section: &str, name: &str, unit: &str, value: f64) {
        self.record_with(section, name, unit, value, None)
    }

    /// Records a figure measured with the wait strategy `wait`.
    fn record_with(
        &mut self,
        section: &str,
        name: &str,
        unit: &str,
        value: f64,
        wait: Option<WaitStrategy>,
    ) {
        match self
            .figures
            .iter_mut()
            .find(|f| f.section == section && f.name == name)
        {
            Some(figure) => figure.runs.push(value),
            None => self.figures.push(Figure {
                section: section.into(),
                name: name.into(),
                unit: unit.into(),
                median: f64::NAN,
                runs: vec![value],
                ratio_to_floor: None,
                floor: None,
                wait,
            }),
        }
    }

    fn median_of(&self, section: &str, name: &str) -> f64 {
        self.figures
            .iter()
            .find(|f| f.section == section && f.name == name)
            .map_or(f64::NAN, |f| median(&f.runs))
    }
}

const FLOOR: &str = "floor";
const STEPS: &str = "in-process";
const AFAP: &str = "afap lock-step (3 processes)";
const REALTIME: &str = "realtime";
const PRIORITY: &str =
    "realtime priority, 1 kHz (each figure against the floor in the same conditions)";
const RECORDING: &str = "recording (run.mcap)";
const FMU: &str = "FMU participant (afap, default wait)";
const SYSTEM_CHAINS: &str = "system chains on the bus (afap, spin-yield)";
/// The machine floor's share of wake-ups later than one period.
const LATE_WAKE_UPS: &str = "wake-ups later than one period";

/// The machine-floor figure a realtime bus figure compares with: deadline misses with late
/// wake-ups, p99 and p99.9 (latency and jitter) with the floor's lateness at the same
/// percentile, at the same rate (`realtime`: `1 kHz floor`) or in the same conditions (the
/// priority study: `<conditions> floor`); `None` for the floor itself and for other figures.
fn machine_floor_of(table: &Table, section: &str, name: &str) -> Option<(f64, String)> {
    let (who, what) = name.split_once(": ")?;
    if who.contains("floor") {
        return None;
    }
    let floor_who = match section {
        REALTIME => format!("{} kHz floor", who.split(" kHz").next()?),
        _ => format!("{who} floor"),
    };
    let floor_what = match what {
        "deadline misses" => LATE_WAKE_UPS,
        "latency p99" => "lateness p99",
        "latency p99.9" | "jitter p99.9" => "lateness p99.9",
        _ => return None,
    };
    let floor = format!("{floor_who}: {floor_what}");
    Some((table.median_of(section, &floor), floor))
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// Where the bench writes (and removes) its recordings.
fn bench_recording_path() -> PathBuf {
    std::env::temp_dir().join(format!("imp-bench-{}.mcap", std::process::id()))
}

/// afap ticks/s of the default wait strategy without and with recording, back to back in the
/// same repeat (which goes first alternates with the repeat), their ratio, and the recording's
/// size per tick.
fn recording_cost_afap(
    table: &mut Table,
    args: &BenchArgs,
    scenario: &Scenario,
    repeat: usize,
) -> Result<(), FloorError> {
    let options = bus_options(args, None, false);
    let recording = bench_recording_path();
    // The orchestrator's (this process's) CPU per tick: what recording adds to the drain.
    let run = |with: bool| {
        let cpu_before = imp_bus::clock::process_cpu_s();
        let (report, _) = multi_process(scenario, &options, with.then_some(recording.as_path()))?;
        let cpu_per_tick_us =
            (imp_bus::clock::process_cpu_s() - cpu_before) / report.ticks as f64 * 1e6;
        Ok::<_, FloorError>((report, cpu_per_tick_us))
    };
    let ((plain, plain_cpu_us), (recorded, recorded_cpu_us)) = match repeat % 2 {
        0 => (run(false)?, run(true)?),
        _ => {
            let recorded = run(true)?;
            (run(false)?, recorded)
        }
    };
    let bytes = std::fs::metadata(&recording)?.len();
    std::fs::remove_file(&recording)?;
    let wait = WaitStrategy::default_for(imp_schemas::Pacing::Afap);
    table.record(
        RECORDING,
        &format!("afap {wait} without recording: rate"),
        "ticks/s",
        plain.ticks_per_s,
    );
    table.record(
        RECORDING,
        &format!("afap {wait} with recording: rate"),
        "ticks/s",
        recorded.ticks_per_s,
    );
    table.record(
        RECORDING,
        "afap rate with / without recording",
        "ratio",
        recorded.ticks_per_s / plain.ticks_per_s,
    );
    table.record(
        RECORDING,
        "afap orchestrator CPU per tick without recording",
        "µs",
        plain_cpu_us,
    );
    table.record(
        RECORDING,
        "afap orchestrator CPU per tick with recording",
        "µs",
        recorded_cpu_us,
    );
    table.record(
        RECORDING,
        "run.mcap size per tick",
        "B",
        bytes as f64 / recorded.ticks as f64,
    );
    Ok(())
}

/// `scenario` with our plant exported as an FMU (`plant-fmu`, at `fmu`) as the plant: the same
/// fidelity, valve preset and disturbance step (the other parameters are the FMU's defaults,
/// the plant library's), every output mapped.
fn with_fmu_plant(scenario: &Scenario, fmu: &Path) -> Result<Scenario, FloorError> {
    use imp_participants::fmu::{FmuConfig, StartValue};
    let tau_s = imp_plant::Plant::new(&scenario.plant_config(), scenario.dt_s())
        .map_err(|e| e.to_string())?
        .time_constant_s();
    let name = |value: serde_json::Value| StartValue::Item(value.as_str().unwrap_or("").into());
    let mut parameters = std::collections::BTreeMap::from([
        (
            "plant.fidelity".to_string(),
            name(serde_json::to_value(scenario.plant.fidelity)?),
        ),
        (
            "valve.preset".to_string(),
            name(serde_json::to_value(scenario.valve.preset)?),
        ),
    ]);
    if let imp_plant::Signal::Step { amplitude, start_s } = scenario.disturbance {
        parameters.insert("disturbance.amplitude".into(), StartValue::Float(amplitude));
        parameters.insert(
            "disturbance.start_s".into(),
            StartValue::Float(start_s.unwrap_or(5.0 * tau_s)),
        );
    }
    let signals = |names: &[&str]| {
        names
            .iter()
            .map(|n| (n.to_string(), n.to_string()))
            .collect()
    };
    let mut with = scenario.clone();
    with.plant.fmu = Some(FmuConfig {
        path: fmu.to_path_buf(),
        preload: Vec::new(),
        inputs: signals(&["command"]),
        outputs: signals(&imp_participants::fmu::PLANT_OUTPUTS),
        parameters,
    });
    Ok(with)
}

/// afap tick of the default wait strategy with our plant library and with the same plant as
/// an FMU in `fmu-participant`, back to back in the same repeat (alternating which goes first),
/// and their ratio.
fn fmu_cost_afap(
    table: &mut Table,
    args: &BenchArgs,
    scenario: &Scenario,
    fmu: &Path,
    repeat: usize,
) -> Result<(), FloorError> {
    let options = bus_options(args, None, false);
    let with_fmu = with_fmu_plant(scenario, fmu)?;
    let run = |s: &Scenario| multi_process(s, &options, None);
    let ((native, _), (imported, _)) = match repeat % 2 {
        0 => (run(scenario)?, run(&with_fmu)?),
        _ => {
            let imported = run(&with_fmu)?;
            (run(scenario)?, imported)
        }
    };
    let (native_ns, fmu_ns) = (1e9 / native.ticks_per_s, 1e9 / imported.ticks_per_s);
    table.record(FMU, "plant library (`plant`): tick", "ns", native_ns);
    table.record(FMU, "imp_plant.fmu (`fmu-participant`): tick", "ns", fmu_ns);
    table.record(
        FMU,
        "FMU tick / plant library tick",
        "ratio",
        fmu_ns / native_ns,
    );
    Ok(())
}

/// Packs our plant as an FMU with `plant-fmu` (next to the other binaries) for the FMU figures.
fn pack_plant_fmu(bin_dir: Option<&Path>) -> Result<PathBuf, FloorError> {
    let packer = locate_binary("plant-fmu", bin_dir)?;
    let fmu = std::env::temp_dir().join(format!("imp-bench-{}.fmu", std::process::id()));
    let status = std::process::Command::new(&packer)
        .arg("--out")
        .arg(&fmu)
        .stdout(std::process::Stdio::null())
        .status()?;
    if !status.success() {
        return Err(format!("{} failed ({status})", packer.display()).into());
    }
    Ok(fmu)
}

/// `realtime`: apply `--realtime-priority`, `--lock-memory`, `--plant-cpu`, `--controller-cpu`
/// (realtime runs only: a SCHED_FIFO participant that spins in afap would starve the
/// orchestrator's drain).
fn bus_options(args: &BenchArgs, strategy: Option<WaitStrategy>, realtime: bool) -> BusOptions {
    let launch = match realtime {
        true => args.launch.clone(),
        false => LaunchArgs {
            plant_cpu: args.launch.plant_cpu,
            controller_cpu: args.launch.controller_cpu,
            bin_dir: args.launch.bin_dir.clone(),
            ..LaunchArgs::default()
        },
    };
    BusOptions {
        wait: WaitSettings {
            strategy,
            spin_margin: args.spin_margin_us,
        },
        bin_dir: launch.bin_dir.clone(),
        stall_timeout: args.stall_timeout_s.map(std::time::Duration::from_secs_f64),
        plant_realtime: launch.plant(),
        controller_realtime: launch.controller(),
        default_priority: realtime && launch.default_priority(),
        ..BusOptions::default()
    }
}

/// One multi-process run; `cores` = CPU of all three processes per second of run. With
/// `recording`, every sample also goes into that run.mcap, as `orchestrator run` records.
fn multi_process(
    scenario: &Scenario,
    options: &BusOptions,
    recording: Option<&Path>,
) -> Result<(BusReport, f64), FloorError> {
    let cpu_before = imp_bus::clock::process_cpu_s();
    let mut trace = TraceWriter::in_memory();
    // A realtime run takes its wall-clock duration: show how far it is (on a terminal).
    let progress = (scenario.bus.pacing == Pacing::Realtime).then(|| {
        let label = format!("bench: realtime {} Hz", scenario.bus.rate_hz);
        Progress::new(label, scenario.steps())
    });
    if let Some(progress) = &progress {
        trace = trace.with_progress(progress.clone());
    }
    let mut recorder = match recording {
        Some(path) => {
            let source = RecordedScenario {
                source: ScenarioSource {
                    name: "bench".into(),
                    text: String::new(),
                    origin: "orchestrator bench".into(),
                },
                overrides: Vec::new(),
            };
            let settings = BusSettings {
                wait: options.wait,
                external_controller: false,
            };
            Some(Recorder::create(
                path,
                &run_metadata(&source, scenario, Some(settings)),
            )?)
        }
        None => None,
    };
    let outcome =
        run_multi_process_keeping_figures(scenario, options, &mut trace, recorder.as_mut());
    if let Some(progress) = &progress {
        progress.finish();
    }
    let report = outcome.map_err(|failure| failure.error)?;
    if let Some(recorder) = recorder {
        recorder.finish(None)?;
    }
    let wall_s = match scenario.bus.pacing {
        Pacing::Realtime => scenario.steps() as f64 * scenario.dt_s(),
        Pacing::Afap => report.ticks as f64 / report.ticks_per_s,
    };
    let cpu = &report.cpu_s;
    let total = cpu.plant.unwrap_or(f64::NAN)
        + cpu.controller.unwrap_or(f64::NAN)
        + (cpu.orchestrator - cpu_before);
    Ok((report, total / wall_s))
}

fn floor_name(transport: Transport, lockstep: bool, wait: WaitStrategy) -> String {
    let what = match (transport, lockstep) {
        (Transport::Iceoryx2, false) => "iceoryx2 round trip",
        (Transport::Iceoryx2, true) => "iceoryx2 2-process lock-step",
        (Transport::Udp, false) => "UDP loopback round trip",
        (Transport::Udp, true) => "UDP loopback lock-step",
    };
    let wait = match (transport, wait) {
        (Transport::Udp, WaitStrategy::Event) => "blocking recv".to_string(),
        (Transport::Udp, w) => format!("non-blocking, {w}"),
        (_, w) => w.to_string(),
    };
    format!("{what} ({wait})")
}

fn record_floor(table: &mut Table, stats: &FloorStats) {
    let wait = Some(stats.wait);
    let name = floor_name(stats.transport, stats.lockstep, stats.wait);
    let p = &stats.round_trip_ns;
    table.record_with(FLOOR, &format!("{name} p50"), "µs", us(p.p50), wait);
    table.record_with(FLOOR, &format!("{name} p99"), "µs", us(p.p99), wait);
    table.record_with(FLOOR, &format!("{name} mean"), "µs", p.mean / 1e3, wait);
    let rate = stats.rounds_per_s;
    table.record_with(FLOOR, &format!("{name} rate"), "rounds/s", rate, wait);
}

/// `scenario`: the lock-step scenario and the name the report gives it. A phase that fails
/// ends the measurement; the report keeps every figure measured before it and names it.
fn run(args: &BenchArgs, scenario: (String, Scenario)) -> BenchReport {
    let began = Instant::now();
    let mut args = args.clone();
    if args.quick {
        args.repeats = 1;
        args.realtime_repeats = 1;
        args.afap_ticks = 20_000;
        args.floor_rounds = 10_000;
        args.realtime_1khz_s = 1.0;
        args.realtime_10khz_s = 1.0;
        args.priority_study_s = 1.0;
    }
    let (scenario_name, base) = scenario;
    let mut table = Table::default();
    let mut phase = String::from("setup");
    let failed = measure(&args, &base, &mut table, &mut phase)
        .err()
        .map(|e| format!("{phase}: {e}"));
    let targets = finish(&mut table, &args);
    BenchReport {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        machine: MachineInfo::this_machine(),
        scenario: scenario_name,
        repeats: args.repeats.max(1),
        realtime_repeats: args.realtime_repeats.max(1),
        elapsed_s: began.elapsed().as_secs_f64(),
        failed,
        figures: table.figures,
        targets,
    }
}

/// Says on stderr which phase starts, and keeps its name for a failure.
fn enter(phase: &mut String, name: String) {
    eprintln!("bench: {name}");
    *phase = name;
}

/// Every phase of the bench in turn, into `table`; `phase` names the one running.
fn measure(
    args: &BenchArgs,
    base: &Scenario,
    table: &mut Table,
    phase: &mut String,
) -> Result<(), FloorError> {
    let repeats = args.repeats.max(1);
    if args.systems_only {
        for repeat in 0..repeats {
            enter(
                phase,
                format!("system chains, repeat {}/{repeats}", repeat + 1),
            );
            system_chains_afap(table, args, args.afap_ticks / 20)?;
        }
        return Ok(());
    }
    if args.wake_floor_only {
        for repeat in 0..repeats {
            enter(
                phase,
                format!("1 kHz wake floor, repeat {}/{repeats}", repeat + 1),
            );
            let machine = wake_floor::measure(1000.0, args.realtime_1khz_s, args.spin_margin_us);
            record_wake_floor(table, REALTIME, "1 kHz floor", &machine);
        }
        return Ok(());
    }
    let peer_exe = locate_binary(floor::PEER_BINARY, args.launch.bin_dir.as_deref())?;
    let plant_fmu = pack_plant_fmu(args.launch.bin_dir.as_deref())?;

    enter(phase, "in-process step costs".into());
    for _ in 0..repeats {
        for (name, fidelity, valve) in steps::PLANT_CASES {
            let mut plant = steps::plant(fidelity, valve);
            let ns = steps::time_ns(20_000, |_| steps::plant_step(&mut plant));
            table.record(STEPS, &format!("plant step {name}"), "ns", ns);
        }
        for (name, config) in steps::CONTROLLER_CASES {
            let mut controller = steps::controller(config);
            let ns = steps::time_ns(200_000, |i| {
                steps::controller_step(controller.as_mut(), i);
            });
            table.record(STEPS, &format!("controller step {name}"), "ns", ns);
        }
    }

    let mut afap = base.clone();
    afap.bus.pacing = Pacing::Afap;
    let afap_for = |ticks: u64| {
        let mut s = afap.clone();
        s.duration_s = ticks as f64 * s.dt_s();
        s
    };
    for repeat in 0..repeats {
        enter(
            phase,
            format!("floors and afap runs, repeat {}/{repeats}", repeat + 1),
        );
        for wait in WaitStrategy::ALL {
            let rounds = match wait {
                WaitStrategy::Event => args.floor_rounds / 10,
                _ => args.floor_rounds,
            };
            let mut floor = Floor::start(&peer_exe, Transport::Iceoryx2, wait, None)?;
            floor.measure(rounds / 10)?; // warm-up
            let stats = floor.measure(rounds)?;
            floor.finish()?;
            record_floor(table, &stats);
        }
        for wait in [WaitStrategy::SpinYield, WaitStrategy::Event] {
            for lockstep in [None, Some(&afap)] {
                let mut floor = Floor::start(&peer_exe, Transport::Udp, wait, lockstep)?;
                floor.measure(args.floor_rounds / 100)?;
                let stats = floor.measure(args.floor_rounds / 10)?;
                floor.finish()?;
                record_floor(table, &stats);
            }
        }
        let ticks = args.afap_ticks;
        let in_process = afap_for(ticks);
        table.record(
            AFAP,
            "in-process tick (same scenario)",
            "ns",
            steps::in_process_tick_ns(&in_process),
        );
        // The four strategies as shipped, then spin-yield with plant and controller pinned to
        // CPUs 0 and 1 (the placement docs/performance.md recommends for spinning waits).
        let pinned = LaunchArgs {
            plant_cpu: Some(0),
            controller_cpu: Some(1),
            ..LaunchArgs::default()
        };
        let cases = WaitStrategy::ALL
            .into_iter()
            .map(|w| (w.to_string(), w, None))
            .chain([(
                "spin-yield pinned 0/1".to_string(),
                WaitStrategy::SpinYield,
                Some(&pinned),
            )]);
        for (label, wait, placement) in cases {
            let ticks = match wait {
                WaitStrategy::Event => ticks / 10,
                _ => ticks,
            };
            let mut options = bus_options(args, Some(wait), false);
            if let Some(placement) = placement {
                options.plant_realtime = placement.plant();
                options.controller_realtime = placement.controller();
            }
            let (report, cores) = multi_process(&afap_for(ticks), &options, None)?;
            let name = |what: &str| format!("{label}: {what}");
            let mut record = |what: &str, unit: &str, value: f64| {
                table.record_with(AFAP, &name(what), unit, value, Some(wait))
            };
            record("rate", "ticks/s", report.ticks_per_s);
            record("tick", "ns", 1e9 / report.ticks_per_s);
            record("latency p50", "µs", us(report.latency_ns.p50));
            record("latency p99.9", "µs", us(report.latency_ns.p999));
            record("CPU", "cores", cores);
        }
        recording_cost_afap(table, args, &afap_for(ticks), repeat)?;
        fmu_cost_afap(table, args, &afap_for(ticks), &plant_fmu, repeat)?;
        system_chains_afap(table, args, ticks / 20)?;
    }
    std::fs::remove_file(&plant_fmu)?;

    if !args.no_realtime {
        for repeat in 0..args.realtime_repeats.max(1) {
            for (rate_hz, duration_s) in [
                (1000.0, args.realtime_1khz_s),
                (10_000.0, args.realtime_10khz_s),
            ] {
                enter(
                    phase,
                    format!(
                        "realtime {rate_hz} Hz for {duration_s} s, repeat {}/{}",
                        repeat + 1,
                        args.realtime_repeats.max(1)
                    ),
                );
                let khz = rate_hz / 1e3;
                let machine = wake_floor::measure(rate_hz, duration_s, args.spin_margin_us);
                record_wake_floor(table, REALTIME, &format!("{khz} kHz floor"), &machine);
                let mut scenario = base.clone();
                scenario.bus.pacing = Pacing::Realtime;
                scenario.bus.rate_hz = rate_hz;
                scenario.duration_s = duration_s;
                let (report, cores) =
                    multi_process(&scenario, &bus_options(args, None, true), None)?;
                let who = format!("{khz} kHz {duration_s} s");
                record_realtime_run(table, REALTIME, &who, &report);
                let cpu = format!("{who}: CPU (3 processes)");
                table.record(REALTIME, &cpu, "cores", cores);
                if rate_hz == 1000.0 {
                    let recording = bench_recording_path();
                    let (_, recorded_cores) =
                        multi_process(&scenario, &bus_options(args, None, true), Some(&recording))?;
                    std::fs::remove_file(&recording)?;
                    table.record(
                        RECORDING,
                        "1 kHz realtime CPU (3 processes) without recording",
                        "cores",
                        cores,
                    );
                    table.record(
                        RECORDING,
                        "1 kHz realtime CPU (3 processes) with recording",
                        "cores",
                        recorded_cores,
                    );
                }
            }
        }
    }

    if !args.no_realtime {
        priority_study(args, base, table, phase)?;
    }
    Ok(())
}

/// A system scenario of `participants` ≥ 2 in a chain: the loop of the default bench
/// scenario (scenarios/pi.toml) with `participants - 2` pass-through sensors (T = 0, q = 0)
/// between the plant's velocity and the controller.
fn chain_scenario(participants: usize) -> String {
    let mut text = format!(
        "{DEFAULT_BENCH_SCENARIO}\n[[participant]]\nname = \"plant\"\nkind = \"imp-plant\"\n"
    );
    let mut source = "plant.velocity".to_string();
    for i in 1..participants - 1 {
        text.push_str(&format!(
            "\n[[participant]]\nname = \"sensor{i}\"\nkind = \"sensor\"\ntime_constant_s = 0.0\n"
        ));
        text.push_str(&format!(
            "\n[[connection]]\nfrom = \"{source}\"\nto = [\"sensor{i}.input\"]\n"
        ));
        source = format!("sensor{i}.output");
    }
    text.push_str("\n[[participant]]\nname = \"controller\"\nkind = \"controller\"\n");
    for (from, to) in [
        (source.as_str(), "controller.velocity"),
        ("plant.reference", "controller.reference"),
        ("controller.command", "plant.command"),
    ] {
        text.push_str(&format!(
            "\n[[connection]]\nfrom = \"{from}\"\nto = [\"{to}\"]\n"
        ));
    }
    text
}

/// Chains of 2 to 5 participants, each its own process, afap: ticks/s and its inverse.
fn system_chains_afap(table: &mut Table, args: &BenchArgs, ticks: u64) -> Result<(), FloorError> {
    let dir = tempfile::tempdir()?;
    for participants in 2..=5 {
        let path = dir.path().join(format!("chain-{participants}.toml"));
        std::fs::write(&path, chain_scenario(participants))?;
        let source = ScenarioSource::read(&path)?;
        let mut scenario = source.parse()?;
        scenario.bus.pacing = Pacing::Afap;
        scenario.duration_s = ticks as f64 * scenario.dt_s();
        let (system, plan) = source.planned_system(&scenario)?;
        let mut trace = SystemTrace::create(&dir.path().join("trace.csv"), &system)?;
        let options = SystemBusOptions {
            wait: imp_bus::WaitSettings {
                strategy: Some(WaitStrategy::SpinYield),
                spin_margin: args.spin_margin_us,
            },
            bin_dir: args.launch.bin_dir.clone(),
            stall_timeout: args.stall_timeout_s.map(Duration::from_secs_f64),
            participant_args: [
                "--scenario",
                &path.display().to_string(),
                "--pacing",
                "afap",
                "--duration-s",
                &format!("{:?}", scenario.duration_s),
                "--wait",
                "spin-yield",
            ]
            .map(String::from)
            .to_vec(),
            ..SystemBusOptions::default()
        };
        let report = run_system_on_bus(
            &BusSchedule::of_scenario(&scenario),
            &system,
            &plan,
            &options,
            &mut trace,
        )
        .map_err(|failure| failure.error)?;
        let name = |what: &str| format!("{participants} participants: {what}");
        table.record(SYSTEM_CHAINS, &name("rate"), "ticks/s", report.ticks_per_s);
        table.record(SYSTEM_CHAINS, &name("tick"), "µs", 1e6 / report.ticks_per_s);
    }
    Ok(())
}

/// The machine's wake floor as `<who>: ...` figures of `section`.
fn record_wake_floor(table: &mut Table, section: &str, who: &str, machine: &wake_floor::WakeFloor) {
    let name = |what: &str| format!("{who}: {what}");
    table.record(section, &name(LATE_WAKE_UPS), "%", machine.late_pct);
    table.record(
        section,
        &name("lateness p99"),
        "µs",
        us(machine.lateness_p99_ns),
    );
    table.record(
        section,
        &name("lateness p99.9"),
        "µs",
        us(machine.lateness_p999_ns),
    );
}

/// Deadline misses, loop latency and tick-start jitter of a realtime run as `<who>: ...`
/// figures of `section`.
fn record_realtime_run(table: &mut Table, section: &str, who: &str, report: &BusReport) {
    let name = |what: &str| format!("{who}: {what}");
    let misses_pct = 100.0 * report.deadline_misses as f64 / report.ticks as f64;
    table.record(section, &name("deadline misses"), "%", misses_pct);
    table.record(
        section,
        &name("latency p50"),
        "µs",
        us(report.latency_ns.p50),
    );
    table.record(
        section,
        &name("latency p99"),
        "µs",
        us(report.latency_ns.p99),
    );
    table.record(
        section,
        &name("latency p99.9"),
        "µs",
        us(report.latency_ns.p999),
    );
    if let Some(jitter) = report.jitter_ns {
        table.record(section, &name("jitter p99.9"), "µs", us(jitter.p999));
    }
}

/// Realtime 1 kHz runs of `base` for `--priority-study-s` each, SCHED_OTHER and SCHED_FIFO
/// (the default priority, where permitted), without and with the bench's own niced load
/// ([`load::Burners`]), each after the machine's wake floor with the same policy under the same
/// load.
fn priority_study(
    args: &BenchArgs,
    base: &Scenario,
    table: &mut Table,
    phase: &mut String,
) -> Result<(), FloorError> {
    use imp_bus::realtime::{permitted_fifo_priority, RealtimeSettings, DEFAULT_REALTIME_PRIORITY};
    let fifo = permitted_fifo_priority(DEFAULT_REALTIME_PRIORITY);
    if let Err(why) = &fifo {
        eprintln!("bench: priority study without SCHED_FIFO: {why}");
    }
    let policies = [Some(None), fifo.ok().map(Some)];
    let mut scenario = base.clone();
    scenario.bus.pacing = Pacing::Realtime;
    scenario.bus.rate_hz = 1000.0;
    scenario.duration_s = args.priority_study_s;
    for loaded in [false, true] {
        let _load = loaded.then(load::Burners::start);
        for priority in policies.into_iter().flatten() {
            let conditions = format!(
                "{}, {}",
                match loaded {
                    true => format!("nice-{} load", load::BURNER_NICE),
                    false => "no load".into(),
                },
                priority.map_or("SCHED_OTHER".into(), |p| format!("SCHED_FIFO {p}"))
            );
            enter(phase, format!("realtime priority study: {conditions}"));
            let (duration_s, spin_margin) = (args.priority_study_s, args.spin_margin_us);
            let machine = std::thread::spawn(move || {
                RealtimeSettings {
                    priority,
                    ..RealtimeSettings::default()
                }
                .apply();
                wake_floor::measure(1000.0, duration_s, spin_margin)
            });
            let machine = machine
                .join()
                .map_err(|_| "the wake floor thread panicked")?;
            record_wake_floor(table, PRIORITY, &format!("{conditions} floor"), &machine);
            let mut options = bus_options(args, None, true);
            options.default_priority = false;
            options.plant_realtime.priority = priority;
            options.controller_realtime.priority = priority;
            let (report, _) = multi_process(&scenario, &options, None)?;
            record_realtime_run(table, PRIORITY, &conditions, &report);
        }
    }
    Ok(())
}

/// Medians, ratios to the matching floor, and the targets.
fn finish(table: &mut Table, args: &BenchArgs) -> Vec<Target> {
    let floor_p50 = |table: &Table, wait: WaitStrategy| {
        let name = floor_name(Transport::Iceoryx2, false, wait);
        (table.median_of(FLOOR, &format!("{name} p50")), name)
    };
    let floor_mean = |table: &Table, wait: WaitStrategy| {
        let name = floor_name(Transport::Iceoryx2, false, wait);
        (table.median_of(FLOOR, &format!("{name} mean")), name)
    };
    let default_afap = WaitStrategy::default_for(imp_schemas::Pacing::Afap);
    let default_realtime_floor = match WaitStrategy::default_for(imp_schemas::Pacing::Realtime) {
        WaitStrategy::SleepSpin => default_afap,
        other => other,
    };
    let ratios: Vec<(f64, Option<(f64, String)>)> = table
        .figures
        .iter()
        .map(|f| {
            let m = median(&f.runs);
            let strategy = f.wait;
            let reference = match (f.section.as_str(), f.unit.as_str()) {
                (REALTIME | PRIORITY, _) if f.name.contains("floor") => None,
                (REALTIME | PRIORITY, "%" | "µs")
                    if machine_floor_of(table, &f.section, &f.name).is_some() =>
                {
                    machine_floor_of(table, &f.section, &f.name)
                }
                (PRIORITY, _) | (SYSTEM_CHAINS, _) => None,
                (_, "%") | (_, "cores") | (RECORDING, _) | (FMU, "ratio") => None,
                (FLOOR, "rounds/s") | (AFAP, "ticks/s") => {
                    let (mean, name) = floor_mean(table, strategy.unwrap_or(default_afap));
                    // A rate compares as (floor rate) / rate = period / floor round trip.
                    Some((1e6 / mean, format!("{name} rate")))
                }
                (FLOOR, "µs") if f.name.contains("mean") => {
                    Some(floor_mean(table, strategy.unwrap_or(default_afap)))
                }
                (FLOOR, "µs") => Some(floor_p50(table, strategy.unwrap_or(default_afap))),
                (AFAP | FMU, "ns") => {
                    let (mean, name) = floor_mean(table, strategy.unwrap_or(default_afap));
                    Some((mean * 1e3, format!("{name} mean")))
                }
                (STEPS, "ns") => {
                    let (p50, name) = floor_p50(table, default_afap);
                    Some((p50 * 1e3, format!("{name} p50")))
                }
                (REALTIME, _) => Some(floor_p50(table, default_realtime_floor)),
                _ => Some(floor_p50(table, strategy.unwrap_or(default_afap))),
            };
            (m, reference)
        })
        .collect();
    for (figure, (m, reference)) in table.figures.iter_mut().zip(ratios) {
        figure.median = m;
        if let Some((value, name)) = reference {
            let rate = figure.unit.ends_with("/s");
            figure.ratio_to_floor = Some(if rate { value / m } else { m / value });
            figure.floor = Some(name);
        }
    }

    if args.systems_only || args.wake_floor_only {
        // The targets are those of the phases left out.
        return Vec::new();
    }
    let get = |name: &str, section: &str| table.median_of(section, name);
    let mut targets = Vec::new();
    let rate = get(&format!("{default_afap}: rate"), AFAP);
    targets.push(Target {
        target: format!("afap lock-step, 3 processes ({default_afap}): ≥ 200,000 ticks/s"),
        measured: format!("{rate:.0} ticks/s"),
        met: rate >= 200_000.0,
    });
    let in_process_ns = get("in-process tick (same scenario)", AFAP);
    let overhead_ns = 1e9 / rate - in_process_ns;
    let (floor_mean_us, _) = floor_mean(table, default_afap);
    targets.push(Target {
        target: "afap per-tick overhead over in-process ≤ 2 × raw iceoryx2 round trip (mean, same strategy)".into(),
        measured: format!(
            "{:.2} µs overhead = {:.2} × floor {:.2} µs",
            overhead_ns / 1e3,
            overhead_ns / 1e3 / floor_mean_us,
            floor_mean_us
        ),
        met: overhead_ns / 1e3 <= 2.0 * floor_mean_us,
    });
    let recording_ratio = get("afap rate with / without recording", RECORDING);
    targets.push(Target {
        target: format!("afap ({default_afap}) with recording ≥ 0.9 × without (same repeat)"),
        measured: format!("{recording_ratio:.3} ×"),
        met: recording_ratio >= 0.9,
    });
    let pinned_rate = get("spin-yield pinned 0/1: rate", AFAP);
    targets.push(Target {
        target:
            "afap lock-step, spin-yield with plant/controller pinned to CPUs 0/1: ≥ 200,000 ticks/s"
                .into(),
        measured: format!("{pinned_rate:.0} ticks/s"),
        met: pinned_rate >= 200_000.0,
    });
    let best_udp = [WaitStrategy::SpinYield, WaitStrategy::Event]
        .into_iter()
        .map(|wait| {
            get(
                &format!("{} rate", floor_name(Transport::Udp, true, wait)),
                FLOOR,
            )
        })
        .fold(f64::NAN, f64::max);
    targets.push(Target {
        target: "afap ≥ 10 × the UDP-loopback lock-step tick rate (best UDP variant)".into(),
        measured: format!(
            "{rate:.0} / {best_udp:.0} ticks/s = {:.1} ×",
            rate / best_udp
        ),
        met: rate >= 10.0 * best_udp,
    });
    if !args.no_realtime {
        for (khz, seconds, misses_max, p999_max, cores_max) in [
            (1.0, args.realtime_1khz_s, 0.0, 50.0, Some(1.0)),
            (10.0, args.realtime_10khz_s, 0.01, 100.0, None),
        ] {
            let name = |what: &str| format!("{khz} kHz {seconds} s: {what}");
            let misses = get(&name("deadline misses"), REALTIME);
            let p999 = get(&name("latency p99.9"), REALTIME);
            targets.push(Target {
                target: format!("realtime {khz} kHz {seconds} s: deadline misses ≤ {misses_max} %"),
                measured: format!("{misses:.4} %"),
                met: misses <= misses_max,
            });
            targets.push(Target {
                target: format!(
                    "realtime {khz} kHz {seconds} s: loop latency p99.9 ≤ {p999_max} µs"
                ),
                measured: format!("{p999:.1} µs"),
                met: p999 <= p999_max,
            });
            if let Some(cores_max) = cores_max {
                let cores = get(&name("CPU (3 processes)"), REALTIME);
                targets.push(Target {
                    target: format!(
                        "realtime {khz} kHz: 3 processes ≤ {cores_max} core on average"
                    ),
                    measured: format!("{cores:.3} cores"),
                    met: cores <= cores_max,
                });
            }
        }
    }
    targets
}

impl BenchReport {
    /// The table as text.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let m = &self.machine;
        let _ = writeln!(
            out,
            "\nbench: {} ({} cores, kernel {}), scenario {}, medians of {} repeats ({} realtime), {:.0} s",
            m.cpu_model, m.cores, m.kernel, self.scenario, self.repeats, self.realtime_repeats, self.elapsed_s
        );
        let mut section = "";
        for f in &self.figures {
            if f.section != section {
                section = &f.section;
                let _ = writeln!(out, "\n{section}");
                let _ = writeln!(
                    out,
                    "  {:<58} {:>12} {:<9} {:>9}  floor",
                    "figure", "median", "unit", "× floor"
                );
            }
            let ratio = f.ratio_to_floor.map_or("".into(), |r| format!("{r:.3}"));
            let _ = writeln!(
                out,
                "  {:<58} {:>12} {:<9} {:>9}  {}",
                f.name,
                format_value(f.median),
                f.unit,
                ratio,
                f.floor.as_deref().unwrap_or("")
            );
        }
        if let Some(why) = &self.failed {
            let _ = writeln!(
                out,
                "\nFAILED in {why}: the figures above were measured before it"
            );
        }
        let _ = writeln!(out, "\ntargets");
        for t in &self.targets {
            let _ = writeln!(
                out,
                "  [{}] {}: {}",
                if t.met { "met   " } else { "MISSED" },
                t.target,
                t.measured
            );
        }
        let _ = writeln!(
            out,
            "\nratios: µs and ns figures / floor round trip (p50, or mean for means and per-tick\ncosts); rates: floor period / period, i.e. how many floor round trips one tick takes."
        );
        out
    }
}

fn format_value(v: f64) -> String {
    if v.abs() >= 1000.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}
