//! The importer against two FMUs built here: our own imp_plant.fmu (FMI 3.0 and FMI 2.0,
//! `plant-fmu` from target/release, which `cargo build --workspace --release` writes) and a PI
//! controller built by pythonfmu (FMI 2.0, from tests/pi_controller.py; pythonfmu from the
//! repo's .venv, which scripts/test.sh installs from tests/requirements.txt).

use std::path::{Path, PathBuf};
use std::process::Command;

use imp_fmu_import::{Causality, FmiVersion, Fmu, Value, Variable, VariableType};
use imp_plant::{Fidelity, Plant, PlantConfig, Signal, ValveConfig, ValvePreset};

#[path = "support/pythonfmu.rs"]
mod pythonfmu;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A binary of this workspace next to the test executable (target/<profile>/deps/..).
fn workspace_binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let path = exe.parent().unwrap().parent().unwrap().join(name);
    assert!(
        path.is_file(),
        "{} missing: run `cargo build --workspace --release` first",
        path.display()
    );
    path
}

fn python() -> PathBuf {
    let venv = workspace_root().join(".venv/bin/python");
    assert!(
        venv.is_file(),
        "{} missing: run scripts/test.sh (it installs pythonfmu from fmu-import/tests/requirements.txt)",
        venv.display()
    );
    venv
}

/// `plant-fmu --fmi-version <version>`.
fn plant_fmu(dir: &Path, version: FmiVersion) -> PathBuf {
    let number = match version {
        FmiVersion::V2 => "2",
        FmiVersion::V3 => "3",
    };
    let fmu = dir.join(format!("imp_plant_fmi{number}.fmu"));
    let status = Command::new(workspace_binary("plant-fmu"))
        .arg("--out")
        .arg(&fmu)
        .args(["--fmi-version", number])
        .status()
        .unwrap();
    assert!(status.success());
    fmu
}

fn enumeration_value(variable: &Variable, item: &str) -> Value {
    match &variable.variable_type {
        VariableType::Enumeration(items) => Value::Integer(
            items
                .iter()
                .find(|(name, _)| name == item)
                .unwrap_or_else(|| panic!("no item {item} in {items:?}"))
                .1,
        ),
        other => panic!("`{}` is {other}", variable.name),
    }
}

#[test]
fn our_plant_fmu_steps_bit_for_bit_like_the_plant_library() {
    for version in [FmiVersion::V3, FmiVersion::V2] {
        steps_bit_for_bit_like_the_plant_library(version);
    }
}

fn steps_bit_for_bit_like_the_plant_library(version: FmiVersion) {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&plant_fmu(dir.path(), version)).unwrap();
    assert_eq!(fmu.model_description().fmi_version, version);
    let parameter = [Causality::Parameter, Causality::StructuralParameter];
    let fidelity = fmu.variable("plant.fidelity", &parameter).unwrap().clone();
    let preset = fmu.variable("valve.preset", &parameter).unwrap().clone();
    let command = fmu.variable("command", &[Causality::Input]).unwrap();
    let velocity = fmu.variable("velocity", &[Causality::Output]).unwrap();
    let pressure = fmu.variable("pressure", &[Causality::Output]).unwrap();
    let (u, outputs) = (
        [command.value_reference],
        [velocity.value_reference, pressure.value_reference],
    );

    let bus_step_s = 1e-3;
    let ticks = 200;
    let mut instance = fmu.instantiate("plant", &[]).unwrap();
    instance
        .enter_initialization(ticks as f64 * bus_step_s)
        .unwrap();
    instance
        .set(&fidelity, enumeration_value(&fidelity, "nonlinear"))
        .unwrap();
    instance
        .set(&preset, enumeration_value(&preset, "slow"))
        .unwrap();
    instance.exit_initialization().unwrap();

    let config = PlantConfig {
        fidelity: Fidelity::Nonlinear,
        valve: ValveConfig {
            preset: ValvePreset::Slow,
            ..ValveConfig::default()
        },
        reference: Signal::None,
        disturbance: Signal::None,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&config, bus_step_s).unwrap();
    let mut got = [0.0; 2];
    for k in 0..ticks {
        let value = 0.5 + 0.4 * (k as f64 * 0.05).sin();
        instance.set_float64(&u, &[value]).unwrap();
        instance.do_step(k as f64 * bus_step_s, bus_step_s).unwrap();
        plant.step(value);
        instance.get_float64(&outputs, &mut got).unwrap();
        let want = plant.output();
        assert_eq!(
            (got[0].to_bits(), got[1].to_bits()),
            (want.velocity.to_bits(), want.pressure.to_bits()),
            "{version}, tick {k}: FMU {got:?}, plant {} {}",
            want.velocity,
            want.pressure
        );
    }
    assert!(got[0] > 0.1, "the valve opened: velocity {}", got[0]);
    instance.terminate().unwrap();
}

struct Pi<'f> {
    instance: imp_fmu_import::Instance<'f>,
    inputs: [u32; 2],
    command: [u32; 1],
}

/// Instantiates the PI FMU with its parameters set by name.
fn pi<'f>(
    fmu: &'f Fmu,
    libpython: &Path,
    parameters: &[(&str, Value)],
) -> Result<Pi<'f>, imp_fmu_import::FmuError> {
    let mut instance = fmu.instantiate("controller", &[libpython.to_path_buf()])?;
    instance.enter_initialization(1.0)?;
    for (name, value) in parameters {
        let variable = fmu.variable(name, &[Causality::Parameter])?;
        instance.set(variable, *value)?;
    }
    instance.exit_initialization()?;
    let input = |name| {
        fmu.variable(name, &[Causality::Input])
            .unwrap()
            .value_reference
    };
    Ok(Pi {
        inputs: [input("reference"), input("velocity")],
        command: [fmu
            .variable("command", &[Causality::Output])
            .unwrap()
            .value_reference],
        instance,
    })
}

impl Pi<'_> {
    fn step(
        &mut self,
        k: usize,
        reference: f64,
        velocity: f64,
    ) -> Result<f64, imp_fmu_import::FmuError> {
        self.instance
            .set_float64(&self.inputs, &[reference, velocity])?;
        self.instance.do_step(k as f64 * 1e-3, 1e-3)?;
        let mut command = [0.0];
        self.instance.get_float64(&self.command, &mut command)?;
        Ok(command[0])
    }
}

#[test]
fn a_pythonfmu_controller_runs_with_libpython_preloaded_and_its_failures_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (path, libpython) = pythonfmu::pi_fmu(&python(), dir.path());
    let fmu = Fmu::open(&path).unwrap();
    assert_eq!(fmu.model_description().fmi_version, FmiVersion::V2);

    // Loaded privately, the binary misses libpython's symbols: named, with the remedy.
    let error = fmu
        .instantiate("controller", &[])
        .err()
        .unwrap()
        .to_string();
    assert!(
        error.contains(&path.display().to_string())
            && error.contains("PiController.so")
            && error.contains("undefined symbol")
            && error.contains("preload"),
        "{error}"
    );

    // u_k = I_k + Kp e, I_{k+1} = I_k + Ki dt e with r = 0.8, y = 0 (Kp 0.12, Ki 0.8, dt 0.016).
    let mut controller = pi(&fmu, &libpython, &[]).unwrap();
    let commands: Vec<f64> = (0..3)
        .map(|k| controller.step(k, 0.8, 0.0).unwrap())
        .collect();
    let e = 0.8;
    let (kp, gain) = (0.12, 0.8 * 0.016);
    let expected = [kp * e, gain * e + kp * e, (gain * e + gain * e) + kp * e];
    for (got, want) in commands.iter().zip(expected) {
        assert!((got - want).abs() < 1e-15, "{commands:?} vs {expected:?}");
    }
    drop(controller);

    let mut failing = pi(&fmu, &libpython, &[("fail_at_tick", Value::Integer(2))]).unwrap();
    failing.step(0, 0.8, 0.0).unwrap();
    failing.step(1, 0.8, 0.0).unwrap();
    let error = failing.step(2, 0.8, 0.0).unwrap_err().to_string();
    assert!(
        error.contains("fmi2DoStep returned Fatal") && error.contains("fail_at_tick = 2"),
        "{error}"
    );
    drop(failing);

    let error = pi(&fmu, &libpython, &[("fail_at_start", Value::Integer(1))])
        .err()
        .unwrap()
        .to_string();
    assert!(
        error.contains("fmi2ExitInitializationMode returned Fatal")
            && error.contains("fail_at_start is set"),
        "{error}"
    );
    let error = pi(
        &fmu,
        &libpython,
        &[
            ("kp", Value::Integer(1)),
            ("fail_at_tick", Value::Float(0.5)),
        ],
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        error.contains("`fail_at_tick` is of type Int64/Integer"),
        "{error}"
    );

    let extracted = fmu.directory().to_path_buf();
    drop(fmu);
    assert!(!extracted.exists(), "{} left behind", extracted.display());
}
