//! FMUs as participants (`kind = "fmu"`, docs/fmi.md "Import"), with FMUs built here and
//! nothing downloaded: our own imp_plant.fmu as the plant of scenarios/pi.toml, a PI controller
//! FMU built by pythonfmu (fmu-import/tests/pi_controller.py) as its controller, and every bad
//! FMU refused or stopped with a message that names it.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::support::{
    binaries_dir, columns, exclusive, our_children, python, run_reference, workspace_root,
};
use imp_orchestrator::scenario::Scenario;

#[path = "../../../fmu-import/tests/support/pythonfmu.rs"]
mod pythonfmu;

/// Our plant's FMU of FMI version `version` ("2" or "3"), packed by `plant-fmu` (built with
/// the other binaries).
fn plant_fmu_of_version(dir: &Path, version: &str) -> PathBuf {
    let fmu = dir.join(format!("imp_plant_fmi{version}.fmu"));
    let status = Command::new(binaries_dir().join("plant-fmu"))
        .arg("--out")
        .arg(&fmu)
        .args(["--fmi-version", version])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    fmu
}

/// The FMI 3.0 plant FMU.
fn plant_fmu(dir: &Path) -> PathBuf {
    plant_fmu_of_version(dir, "3")
}

/// scenarios/pi.toml, afap, with `extra` appended (its own `[plant]`/`[controller]` tables
/// replace pi.toml's).
fn pi_with(extra: &str, replace: &[&str]) -> String {
    let pi = std::fs::read_to_string(workspace_root().join("scenarios/pi.toml")).unwrap();
    let mut kept = String::new();
    let mut skipping = false;
    for line in pi.lines() {
        if line.starts_with('[') {
            skipping = replace.iter().any(|table| line == format!("[{table}]"));
        }
        if !skipping {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    format!("{kept}pacing = \"afap\"\n\n{extra}")
}

/// The `[plant]` table that runs imp_plant.fmu as pi.toml's plant: the linear model with the
/// slow valve and pi.toml's disturbance (step 0.75 at 5 τ = 0.3125 s), every output mapped.
fn fmu_plant_table(fmu: &Path) -> String {
    let outputs = imp_participants::fmu::PLANT_OUTPUTS
        .map(|name| format!("{name} = \"{name}\""))
        .join(", ");
    format!(
        "[plant]\nfidelity = \"linear\"\nkind = \"fmu\"\npath = \"{}\"\ninputs = {{ command = \"command\" }}\n\
         outputs = {{ {outputs} }}\n\n[plant.parameters]\n\"plant.fidelity\" = \"linear\"\n\
         \"valve.preset\" = \"slow\"\n\"disturbance.amplitude\" = 0.75\n\"disturbance.start_s\" = 0.3125\n",
        fmu.display()
    )
}

/// The `[controller]` table that runs the PI FMU with pi.toml's gains, the bus step in units of
/// τ and the scenario's command and anti-windup limits (docs/controllers.md; both open for
/// pi.toml, written as TOML's ±inf), plus `extra` keys
/// under `[controller.parameters]`.
fn fmu_controller_table((fmu, libpython): &(PathBuf, PathBuf), extra: &str) -> String {
    let pi = Scenario::load(&workspace_root().join("scenarios/pi.toml")).unwrap();
    let plant = imp_plant::Plant::new(&pi.plant_config(), pi.dt_s()).unwrap();
    let limits = imp_orchestrator::inprocess::command_limits(&pi, &plant);
    let (lo, hi) = limits.range;
    let (aw_lo, aw_hi) = limits.anti_windup();
    let dt_nd = pi.dt_s() / plant.time_constant_s();
    format!(
        "[controller]\nkind = \"fmu\"\npath = \"{}\"\npreload = [\"{}\"]\n\
         inputs = {{ reference = \"reference\", velocity = \"velocity\" }}\noutputs = {{ command = \"command\" }}\n\n\
         [controller.parameters]\nkp = 0.12\nki = 0.8\ndt_nd = {dt_nd:?}\ncommand_min = {lo:?}\ncommand_max = {hi:?}\n\
         anti_windup_min = {:?}\nanti_windup_max = {:?}\n{extra}",
        fmu.display(),
        libpython.display(),
        aw_lo,
        aw_hi,
    )
}

/// `orchestrator run <scenario text> [args]` with the output in `dir/out`.
fn orchestrator_run(dir: &Path, text: &str, args: &[&str]) -> Output {
    let file = dir.join("scenario.toml");
    std::fs::write(&file, text).unwrap();
    Command::new(binaries_dir().join("orchestrator"))
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(dir.join("out"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn succeeded(output: &Output) -> String {
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(output.status.success(), "{stderr}");
    stderr
}

/// The FMU extraction directories in the temporary directory.
fn extracted() -> BTreeSet<PathBuf> {
    std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("imp-fmu-"))
        })
        .collect()
}

/// Fails if FMU extraction directories that were not there `before` stay behind. Tests that
/// open FMUs run beside this one and remove theirs when they finish, so a new directory has a
/// few seconds to go; a left-over one stays.
fn assert_no_extraction_left(before: &BTreeSet<PathBuf>) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        let left: Vec<PathBuf> = extracted().difference(before).cloned().collect();
        if left.is_empty() {
            return;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "extracted FMU files left behind: {left:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// trace.csv of pi.toml with our plant library and PI, in process.
fn native_trace(dir: &Path) -> String {
    let native = dir.join("native");
    std::fs::create_dir_all(&native).unwrap();
    run_reference(
        &Scenario::load(&workspace_root().join("scenarios/pi.toml")).unwrap(),
        &native,
    );
    std::fs::read_to_string(native.join("trace.csv")).unwrap()
}

#[test]
fn our_plant_fmu_as_the_plant_of_pi_gives_the_native_trace_byte_for_byte() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let before = extracted();
    let native = native_trace(dir.path());
    // FMI 3.0 and FMI 2.0 (Real and Integer accessors, enumerations by item name).
    for version in ["3", "2"] {
        let fmu = plant_fmu_of_version(dir.path(), version);
        let text = pi_with(&fmu_plant_table(&fmu), &["plant"]);
        for mode in [&[][..], &["--in-process"][..]] {
            succeeded(&orchestrator_run(dir.path(), &text, mode));
            let trace = std::fs::read_to_string(dir.path().join("out/trace.csv")).unwrap();
            assert!(
                trace == native,
                "FMI {version}, {mode:?}: the FMU plant's trace differs"
            );
        }
    }
    assert_no_extraction_left(&before);
}

#[test]
fn participant_config_of_an_fmu_plant_is_what_fmu_participant_takes() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = plant_fmu(dir.path());
    let file = dir.path().join("scenario.toml");
    std::fs::write(&file, pi_with(&fmu_plant_table(&fmu), &["plant"])).unwrap();
    let config = |role: &str| {
        let output = Command::new(binaries_dir().join("orchestrator"))
            .args(["participant-config", "--role", role])
            .arg(&file)
            .output()
            .unwrap();
        let stderr = succeeded(&output);
        let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        (json, stderr)
    };
    let (plant, stderr) = config("plant");
    assert_eq!(plant["fmu"]["path"], fmu.display().to_string(), "{plant}");
    assert_eq!(plant["fmu"]["inputs"]["command"], "command", "{plant}");
    assert!(plant["reference"].is_object(), "{plant}");
    assert!(
        stderr.contains("`fmu-participant --role plant`"),
        "{stderr}"
    );
    // The controller of the same scenario is pi.toml's own, for the `controller` binary.
    let (controller, stderr) = config("controller");
    assert_eq!(controller["kind"], "pid", "{controller}");
    assert_eq!(controller["kp"], 0.12, "{controller}");
    assert!(stderr.is_empty(), "{stderr}");
}

#[test]
fn the_fmu_of_a_participant_on_another_host_is_not_opened_here() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("on-host-b/imp_plant.fmu");
    let text = pi_with(&fmu_plant_table(&missing), &["plant"]);
    let output = orchestrator_run(dir.path(), &text, &[]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("`plant.path`"), "{stderr}");
    // With the plant on another host the run starts and waits for it; nobody comes. (Plain
    // TCP on loopback: what is checked here is the FMU, not the link's TLS material.)
    let port = 20_000 + std::process::id() % 20_000;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let remote = [
        "--remote",
        "plant",
        "--link-listen",
        &endpoint,
        "--insecure-link",
        "--attach-timeout-s",
        "0.5",
    ];
    let output = orchestrator_run(dir.path(), &text, &remote);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no plant joined"), "{stderr}");
    assert!(!stderr.contains("plant.path"), "{stderr}");
}

#[test]
fn a_pythonfmu_pi_controller_matches_the_built_in_pi() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let text = pi_with(
        &fmu_controller_table(&pythonfmu::pi_fmu(&python(), dir.path()), ""),
        &["controller"],
    );
    let (header, want) = columns(&native_trace(dir.path()));
    for mode in [&[][..], &["--in-process"][..]] {
        succeeded(&orchestrator_run(dir.path(), &text, mode));
        let trace = std::fs::read_to_string(dir.path().join("out/trace.csv")).unwrap();
        let (got_header, got) = columns(&trace);
        assert_eq!(got_header, header);
        assert_eq!(got.len(), want.len(), "{mode:?}: rows");
        let mut worst: f64 = 0.0;
        for (row, expected) in got.iter().zip(&want) {
            for (g, w) in row.iter().zip(expected) {
                assert_eq!(g.is_nan(), w.is_nan(), "{mode:?}: NaN mismatch");
                if !w.is_nan() {
                    worst = worst.max((g - w).abs() / w.abs().max(1.0));
                }
            }
        }
        eprintln!("{mode:?}: largest difference from the built-in PI: {worst:e}");
        assert!(worst <= 1e-12, "{mode:?}: differs by {worst:e}");
    }
}

/// Writes a zip archive with `entries` (name, content) using Python's zipfile.
fn zip(path: &Path, entries: &[(&str, &str)]) {
    let script = "import sys, zipfile\nz = zipfile.ZipFile(sys.argv[1], 'w')\n\
                  for i in range(2, len(sys.argv), 2): z.writestr(sys.argv[i], sys.argv[i + 1])\nz.close()\n";
    let status = Command::new(python())
        .args(["-c", script])
        .arg(path)
        .args(entries.iter().flat_map(|(n, c)| [*n, *c]))
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn bad_fmus_are_refused_at_load_with_exit_2_and_nothing_started() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let before = extracted();
    let plant = plant_fmu(dir.path());
    let not_zip = dir.path().join("not_zip.fmu");
    std::fs::write(&not_zip, "plain text").unwrap();
    let no_description = dir.path().join("no_description.fmu");
    zip(&no_description, &[("readme.txt", "x")]);
    let description = |interface: &str| {
        format!(
            "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"m\" instantiationToken=\"t\">\
             <{interface} modelIdentifier=\"m\"/><ModelVariables/></fmiModelDescription>"
        )
    };
    let model_exchange = dir.path().join("model_exchange.fmu");
    zip(
        &model_exchange,
        &[("modelDescription.xml", &description("ModelExchange"))],
    );
    let no_binary = dir.path().join("no_binary.fmu");
    zip(
        &no_binary,
        &[("modelDescription.xml", &description("CoSimulation"))],
    );
    let cases: [(PathBuf, &str, &str, &str); 8] = [
        (dir.path().join("missing.fmu"), "", "plant.path", "cannot open"),
        (not_zip, "", "plant.path", "not a zip archive"),
        (no_description, "", "plant.path", "no modelDescription.xml"),
        (model_exchange, "", "plant.path", "no co-simulation interface"),
        (
            no_binary,
            "",
            "plant.path",
            "no binary for this platform: binaries/x86_64-linux/m.so",
        ),
        (
            plant.clone(),
            "outputs = { velocity = \"speed\" }\n",
            "plant.outputs.velocity",
            "`speed` is not a variable of the model",
        ),
        (
            plant.clone(),
            "outputs = { velocity = \"command\" }\n",
            "plant.outputs.velocity",
            "`command` has causality input, expected output",
        ),
        (
            plant,
            "outputs = { velocity = \"velocity\" }\n[plant.parameters]\n\"valve.preset\" = \"rusty\"\n",
            "plant.parameters.valve.preset",
            "has no item `rusty`",
        ),
    ];
    for (fmu, mapping, key, message) in cases {
        let mapping = if mapping.is_empty() {
            "outputs = { velocity = \"velocity\" }\n"
        } else {
            mapping
        };
        let table = format!(
            "[plant]\nkind = \"fmu\"\npath = \"{}\"\ninputs = {{ command = \"command\" }}\n{mapping}",
            fmu.display()
        );
        let case_dir = tempfile::tempdir().unwrap();
        let output = orchestrator_run(case_dir.path(), &pi_with(&table, &["plant"]), &[]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{key}: {stderr}");
        assert!(
            stderr.contains(key) && stderr.contains(message),
            "{key}: expected `{message}`: {stderr}"
        );
        assert!(
            stderr.contains(&fmu.display().to_string()),
            "{key}: the FMU is not named: {stderr}"
        );
        assert!(
            !case_dir.path().join("out").exists(),
            "{key}: output written for a refused scenario"
        );
    }
    assert_no_extraction_left(&before);
}

#[test]
fn an_fmu_failing_at_start_or_at_tick_k_stops_the_run_naming_the_call_and_the_tick() {
    let _one_at_a_time = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let fmu = pythonfmu::pi_fmu(&python(), dir.path());
    let before = extracted();
    let tick = 40;
    for (extra, call, when, rows) in [
        (
            format!("fail_at_tick = {tick}\n"),
            "fmi2DoStep",
            format!("at tick {tick}"),
            tick,
        ),
        (
            "fail_at_start = 1\n".to_string(),
            "fmi2ExitInitializationMode",
            "at start".to_string(),
            0,
        ),
    ] {
        let text = pi_with(&fmu_controller_table(&fmu, &extra), &["controller"]);
        for mode in [&[][..], &["--in-process"][..]] {
            let case = tempfile::tempdir().unwrap();
            let output = orchestrator_run(case.path(), &text, mode);
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert_eq!(output.status.code(), Some(1), "{call} {mode:?}: {stderr}");
            let last = stderr
                .lines()
                .rev()
                .find(|l| l.starts_with("error:"))
                .unwrap_or("");
            assert!(
                last.contains(call) && last.contains(&when) && last.contains("PiController.fmu"),
                "{call} {mode:?}: the stop reason does not name the call and the tick: {stderr}"
            );
            let trace = case.path().join("out/trace.csv");
            if rows > 0 {
                let text = std::fs::read_to_string(&trace).unwrap();
                assert_eq!(
                    text.lines().count(),
                    rows + 1,
                    "{call} {mode:?}: trace rows"
                );
            }
            assert!(our_children().is_empty(), "processes left behind");
        }
    }
    assert_no_extraction_left(&before);
}
