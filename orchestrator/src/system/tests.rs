use super::run::executor;
use crate::inprocess::run_in_process;
use crate::scenario::{Scenario, ScenarioError, ScenarioSource};
use crate::trace::TraceWriter;
use imp_system::PortKind;

fn source(text: &str) -> ScenarioSource {
    ScenarioSource {
        name: "t".into(),
        text: text.into(),
        origin: "t.toml".into(),
    }
}

fn shipped(name: &str) -> ScenarioSource {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    ScenarioSource::read(&path).unwrap()
}

/// The error of planning `text`, as the user sees it.
fn system_error(text: &str) -> String {
    let source = source(text);
    let scenario = source.parse().unwrap();
    source
        .planned_system(&scenario)
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

/// Every value of every output of every tick, and the time of each tick.
fn run_system_in_memory(source: &ScenarioSource) -> (Vec<String>, Vec<Vec<f64>>) {
    let scenario = source.parse().unwrap();
    let (system, plan) = source.planned_system(&scenario).unwrap();
    let mut executor = executor(&scenario, &system, &plan).unwrap();
    let rows = (0..scenario.steps())
        .map(|tick| {
            executor.tick(tick).unwrap();
            executor.outputs().to_vec()
        })
        .collect();
    (system.signal_names(), rows)
}

fn column(names: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let at = names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("{name}"));
    rows.iter().map(|row| row[at]).collect()
}

/// The loop of scenarios/pi.toml with a sensor between plant and controller.
const SENSOR_LOOP: &str = r#"duration_s = 0.625
[plant]
fidelity = "linear"
[valve]
preset = "slow"
[controller]
kind = "pid"
kp = 0.12
ki = 0.8
kd = 0.0
[[participant]]
name = "plant"
kind = "imp-plant"
[[participant]]
name = "sensor"
kind = "sensor"
time_constant_s = 0.002
resolution = 0.001
[[participant]]
name = "controller"
kind = "controller"
[[connection]]
from = "plant.velocity"
to = ["sensor.input"]
[[connection]]
from = "sensor.output"
to = ["controller.velocity"]
[[connection]]
from = "plant.reference"
to = ["controller.reference"]
[[connection]]
from = "controller.command"
to = ["plant.command"]
"#;

#[test]
fn a_loop_scenario_is_the_system_of_plant_and_controller() {
    let source = shipped("nonlinear-pi");
    let scenario = source.parse().unwrap();
    let (system, plan) = source.planned_system(&scenario).unwrap();
    let names: Vec<_> = system
        .participants
        .iter()
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(names, ["plant", "controller"]);
    let plant = &system.participants[0];
    assert_eq!(plant.port("pressure").unwrap().unit.as_deref(), Some("Pa"));
    assert_eq!(
        plant.port("valve_area").unwrap().unit.as_deref(),
        Some("m2")
    );
    assert_eq!(plant.ports_of(PortKind::Output).count(), 9);
    assert!(plant.ports_of(PortKind::Output).all(|p| !p.feedthrough));
    let controller = &system.participants[1];
    assert!(controller.port("command").unwrap().feedthrough);
    assert_eq!(controller.port("law.kp").unwrap().start, [0.12]);
    // Controller first (it answers within the tick), then the plant steps with its command.
    assert_eq!(plan.order, [1, 0]);
    let linear = shipped("pi");
    let (linear, _) = linear.planned_system(&linear.parse().unwrap()).unwrap();
    assert_eq!(linear.participants[0].ports_of(PortKind::Output).count(), 6);
    assert_eq!(
        linear.participants[0]
            .port("pressure")
            .unwrap()
            .unit
            .as_deref(),
        Some("1")
    );
}

/// The executor, stepping the loop's system, computes what the loop runner computes, bit for
/// bit: the loop is the Gauss-Seidel special case.
#[test]
fn the_executor_runs_the_loop_bit_for_bit() {
    for name in [
        "pi",
        "nonlinear-pi",
        "tdof",
        "valve-open-loop",
        "fast-valve-pd",
    ] {
        let source = shipped(name);
        let scenario = source.parse().unwrap();
        let mut trace = TraceWriter::in_memory();
        run_in_process(&scenario, &mut trace).unwrap();
        let (names, rows) = run_system_in_memory(&source);
        assert_eq!(rows.len(), trace.rows().len(), "{name}");
        for (row, expected) in rows.iter().zip(trace.rows()) {
            let tick = expected.output.tick;
            let bits = |v: f64| v.to_bits();
            for (signal, value) in [
                ("plant.velocity", expected.output.velocity),
                ("plant.pressure", expected.output.pressure),
                ("plant.valve_area", expected.output.valve_area),
                ("plant.disturbance", expected.output.disturbance),
                ("controller.command", expected.command),
            ] {
                let at = names.iter().position(|n| n == signal).unwrap();
                assert_eq!(bits(row[at]), bits(value), "{name} {signal} tick {tick}");
            }
        }
    }
}

#[test]
fn the_sensor_sits_between_plant_and_controller() {
    let source = source(SENSOR_LOOP);
    let scenario = source.parse().unwrap();
    let (system, plan) = source.planned_system(&scenario).unwrap();
    let order: Vec<_> = plan
        .order
        .iter()
        .map(|&p| system.participants[p].name.as_str())
        .collect();
    assert_eq!(order, ["sensor", "controller", "plant"]);
    let (names, rows) = run_system_in_memory(&source);
    let velocity = column(&names, &rows, "plant.velocity");
    let measured = column(&names, &rows, "sensor.output");
    // Quantised to 0.001, and filtered: it lags the plant while the velocity rises.
    assert!(measured
        .iter()
        .all(|m| (m * 1000.0 - (m * 1000.0).round()).abs() < 1e-9));
    let rising = velocity.iter().position(|&v| v > 0.5).unwrap();
    assert!(measured[rising] < velocity[rising], "the filter lags");
    // The loop without the sensor, for comparison.
    let mut trace = TraceWriter::in_memory();
    run_in_process(&shipped("pi").parse().unwrap(), &mut trace).unwrap();
    let plain: Vec<f64> = trace.rows().iter().map(|r| r.output.velocity).collect();
    let largest = velocity
        .iter()
        .zip(&plain)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        largest > 1e-4 && largest < 0.05,
        "a small, visible change: {largest}"
    );
    // A sensor that neither filters nor quantises is a wire: the loop, bit for bit.
    let wire = SENSOR_LOOP
        .replace("time_constant_s = 0.002", "time_constant_s = 0.0")
        .replace("resolution = 0.001", "resolution = 0.0");
    let (names, rows) = run_system_in_memory(&self::source(&wire));
    let through = column(&names, &rows, "plant.velocity");
    assert!(through
        .iter()
        .zip(&plain)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn connection_errors_name_the_file_and_line() {
    let two_sources = format!(
        "{SENSOR_LOOP}[[connection]]\nfrom = \"plant.reference\"\nto = [\"sensor.input\"]\n"
    );
    let message = system_error(&two_sources);
    let line = two_sources.lines().count() - 2;
    assert!(
        message.starts_with(&format!(
            "t.toml:{line}: input `sensor.input` has two sources"
        )),
        "{message}"
    );
    let missing = SENSOR_LOOP.replace("to = [\"sensor.input\"]", "to = [\"sensor.inptu\"]");
    let message = system_error(&missing);
    assert!(message.starts_with("t.toml:22:"), "{message}");
    assert!(message.contains("`sensor` has no such port"), "{message}");
    let missing = SENSOR_LOOP.replace("to = [\"sensor.input\"]", "to = [\"filter.input\"]");
    assert!(system_error(&missing).contains("no participant `filter`"));
    let duplicate = SENSOR_LOOP.replace("name = \"sensor\"", "name = \"plant\"");
    assert_eq!(
        system_error(&duplicate).lines().next().unwrap(),
        "t.toml:14: participant `plant` is declared twice (first at t.toml:11)"
    );
}

#[test]
fn array_sensors_check_types_and_lengths() {
    let array = SENSOR_LOOP.replace("resolution = 0.001\n", "resolution = 0.001\nchannels = 2\n");
    let message = system_error(&array);
    assert!(
        message.contains("type mismatch: `plant.velocity` is f64, `sensor.input` is [f64; 2]"),
        "{message}"
    );
}

#[test]
fn a_feedthrough_cycle_is_refused_naming_it() {
    let looped = SENSOR_LOOP.replace(
        "from = \"controller.command\"\nto = [\"plant.command\"]",
        "from = \"controller.command\"\nto = [\"sensor.input\"]",
    );
    let looped = looped.replace(
        "from = \"plant.velocity\"\nto = [\"sensor.input\"]",
        "from = \"plant.velocity\"\nto = [\"plant.command\"]",
    );
    let message = system_error(&looped);
    assert!(message.contains("algebraic loop"), "{message}");
    assert!(
        message.contains("sensor.output -> controller.velocity"),
        "{message}"
    );
    assert!(
        message.contains("controller.command -> sensor.input"),
        "{message}"
    );
    // Jacobi reads last tick's outputs: no loop to solve.
    let jacobi = format!("{looped}[bus]\nmaster = \"jacobi\"\n");
    let source = source(&jacobi);
    source.planned_system(&source.parse().unwrap()).unwrap();
}

#[test]
fn table_errors_name_the_key_and_line() {
    let bad = SENSOR_LOOP.replace("time_constant_s = 0.002", "time_constant_s = -1.0");
    match source(&bad).parse().unwrap_err() {
        ScenarioError::Invalid { key, line, .. } => {
            assert_eq!(
                (key.as_str(), line),
                ("participant.1.time_constant_s", Some(17))
            );
        }
        other => panic!("{other}"),
    }
    let bad = SENSOR_LOOP.replace("to = [\"sensor.input\"]", "to = [\"sensor\"]");
    let source = source(&bad);
    let scenario = source.parse().unwrap();
    match source.planned_system(&scenario).unwrap_err() {
        ScenarioError::Invalid {
            key, line, message, ..
        } => {
            assert_eq!((key.as_str(), line), ("connection.to", Some(22)));
            assert!(message.contains("not `participant.port`"), "{message}");
        }
        other => panic!("{other}"),
    }
    let unknown = SENSOR_LOOP.replace("resolution = 0.001", "resolutoin = 0.001");
    let message = self::source(&unknown).parse().unwrap_err().to_string();
    assert!(message.contains("resolutoin"), "{message}");
}

#[test]
fn a_system_scenario_keeps_the_loop_serialisation() {
    // The loop's scenario serialises as before: no participant, connection or master keys.
    let scenario: Scenario = shipped("pi").parse().unwrap();
    let text = toml::to_string(&scenario).unwrap();
    assert!(
        !text.contains("participant") && !text.contains("master"),
        "{text}"
    );
}

/// The largest |split − whole| of the velocity, over the run, for the shipped split of the loop
/// of `loop_name` at `rate_hz`.
fn split_error(loop_name: &str, split: &str, rate_hz: f64) -> f64 {
    let mut whole = shipped(loop_name).parse().unwrap();
    whole.bus.rate_hz = rate_hz;
    let mut trace = TraceWriter::in_memory();
    run_in_process(&whole, &mut trace).unwrap();
    let text = shipped(split)
        .text
        .replace("rate_hz = 1000.0", &format!("rate_hz = {rate_hz:?}"));
    let (names, rows) = run_system_in_memory(&source(&text));
    let velocity = column(&names, &rows, "plant.velocity");
    trace
        .rows()
        .iter()
        .zip(&velocity)
        .map(|(r, v)| (r.output.velocity - v).abs())
        .fold(0.0, f64::max)
}

/// The split holds the valve opening over each bus step where the whole plant integrates it
/// inside its RK4: a zero-order hold, first order in dt.
#[test]
fn the_valve_split_is_within_its_hold_error() {
    let at_1khz = split_error("pi", "systems/valve-split", 1000.0);
    let at_4khz = split_error("pi", "systems/valve-split", 4000.0);
    eprintln!("split velocity error: {at_1khz:e} at 1 kHz, {at_4khz:e} at 4 kHz");
    assert!(at_1khz > 0.0 && at_1khz < 1e-2, "{at_1khz}");
    let ratio = at_1khz / at_4khz;
    assert!(
        (3.0..5.0).contains(&ratio),
        "first order in dt: ratio {ratio}"
    );
}

#[test]
fn the_loop_runners_refuse_a_system_scenario() {
    let scenario = shipped("systems/sensor").parse().unwrap();
    let mut trace = TraceWriter::in_memory();
    let error = run_in_process(&scenario, &mut trace).unwrap_err();
    assert!(
        matches!(error, crate::inprocess::RunError::SystemScenario),
        "{error}"
    );
    assert!(trace.rows().is_empty());
    assert!(crate::inprocess::build_loop(&scenario).is_err());
}
