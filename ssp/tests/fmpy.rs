//! The reader against an independent one: FMPy's SSD reader (`fmpy.ssp.ssd.read_ssd`, FMPy from
//! the repo's .venv, installed by scripts/test.sh) reads the same .ssp archives
//! (tests/fmpy_read_ssd.py prints what it read), and the system, components, connectors,
//! connections and parameter values must agree with ours.
//!
//! FMPy validates against the SSP 1.0 schema it ships, so the 2.0 archive is read without
//! validation; FMPy reads no SSP 2.0 parameter types (Float64, UInt8, ...), so for those only
//! the parameter's name is compared.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use imp_ssp::{SspSystem, Value};
use serde_json::Value as Json;

fn python() -> PathBuf {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    assert!(
        venv.is_file(),
        "{} missing: run scripts/test.sh (it installs FMPy from fmu-export/tests/requirements.txt)",
        venv.display()
    );
    venv
}

fn fmpy_read(ssp: &Path, validate: bool) -> Json {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fmpy_read_ssd.py");
    let output = Command::new(python())
        .arg(script)
        .arg(ssp)
        .arg(if validate { "validate" } else { "no-validate" })
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "FMPy could not read {}: {}",
        ssp.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

fn text(json: &Json) -> Option<String> {
    json.as_str().map(str::to_string)
}

fn connectors(json: &Json) -> Vec<(String, String)> {
    json.as_array()
        .unwrap()
        .iter()
        .map(|c| (text(&c["name"]).unwrap(), text(&c["kind"]).unwrap()))
        .collect()
}

fn ours(connectors: &[imp_ssp::Connector]) -> Vec<(String, String)> {
    connectors
        .iter()
        .map(|c| (c.name.clone(), c.kind.as_str().to_string()))
        .collect()
}

/// FMPy's parameter as a value of ours; `None` where FMPy read no type.
fn value(parameter: &Json) -> Option<Value> {
    let raw = text(&parameter["value"]);
    Some(match parameter["type"].as_str()? {
        "Real" => Value::Real(raw?.parse().unwrap()),
        "Integer" => Value::Integer(raw?.parse().unwrap()),
        "Boolean" => Value::Boolean(matches!(raw?.as_str(), "true" | "1")),
        "String" => Value::String(raw?),
        "Enumeration" => Value::Enumeration(raw?),
        other => panic!("FMPy parameter type {other} not in the fixtures"),
    })
}

/// The flattened parameter list FMPy's raw bindings amount to under SSP's rules: prefix, then
/// mapping (with its linear transformation), component bindings before the system's, the
/// later value winning; a system-scope name is a system connector or `component.variable`.
fn fmpy_parameters(fmpy: &Json) -> Vec<(Option<String>, String, Option<Value>)> {
    let system_connectors = connectors(&fmpy["connectors"]);
    let mut raw = Vec::new();
    let scopes = fmpy["components"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (text(&c["name"]), &c["bindings"]))
        .chain([(None, &fmpy["bindings"])]);
    for (component, bindings) in scopes {
        for binding in bindings.as_array().unwrap() {
            let prefix = binding["prefix"].as_str().unwrap();
            for parameter in binding["parameters"].as_array().unwrap() {
                let mut name = format!("{prefix}{}", parameter["name"].as_str().unwrap());
                let mut value = value(parameter);
                let mapping = binding["mapping"].as_array().unwrap();
                if let Some(entry) = mapping.iter().find(|e| e["source"].as_str() == Some(&name)) {
                    name = text(&entry["target"]).unwrap();
                    if let Some(Value::Real(v)) = &mut value {
                        *v = entry["factor"].as_f64().unwrap() * *v
                            + entry["offset"].as_f64().unwrap();
                    }
                }
                let (element, name) = match &component {
                    Some(component) => (Some(component.clone()), name),
                    None if system_connectors.iter().any(|(c, _)| *c == name) => (None, name),
                    None => {
                        let (element, variable) = name.split_once('.').unwrap();
                        (Some(element.to_string()), variable.to_string())
                    }
                };
                raw.push((element, name, value));
            }
        }
    }
    let mut flat: Vec<(Option<String>, String, Option<Value>)> = Vec::new();
    for (element, name, value) in raw {
        match flat
            .iter_mut()
            .find(|(e, n, _)| *e == element && *n == name)
        {
            Some(existing) => existing.2 = value,
            None => flat.push((element, name, value)),
        }
    }
    flat
}

fn compare(fmpy: &Json, system: &SspSystem) {
    assert_eq!(text(&fmpy["name"]).unwrap(), system.description_name);
    assert_eq!(text(&fmpy["system"]).unwrap(), system.name);
    assert_eq!(connectors(&fmpy["connectors"]), ours(&system.connectors));

    let components = fmpy["components"].as_array().unwrap();
    assert_eq!(components.len(), system.components.len());
    for (theirs, mine) in components.iter().zip(&system.components) {
        assert_eq!(text(&theirs["name"]).unwrap(), mine.name);
        assert_eq!(text(&theirs["source"]).unwrap(), mine.source);
        let mime_type = text(&theirs["type"]).unwrap_or("application/x-fmu-sharedlibrary".into());
        assert_eq!(mime_type, mine.mime_type);
        assert_eq!(
            connectors(&theirs["connectors"]),
            ours(&mine.connectors),
            "{}",
            mine.name
        );
    }

    // FMPy keeps start and end as written; ours are oriented, so compare each as a pair.
    let connections = fmpy["connections"].as_array().unwrap();
    assert_eq!(connections.len(), system.connections.len());
    for (theirs, mine) in connections.iter().zip(&system.connections) {
        let start = (
            text(&theirs["startElement"]),
            text(&theirs["startConnector"]).unwrap(),
        );
        let end = (
            text(&theirs["endElement"]),
            text(&theirs["endConnector"]).unwrap(),
        );
        let from = (mine.from.element.clone(), mine.from.connector.clone());
        let to = (mine.to.element.clone(), mine.to.connector.clone());
        assert!(
            (start == from && end == to) || (start == to && end == from),
            "FMPy {start:?} - {end:?}, ours {from:?} -> {to:?}"
        );
    }

    let theirs = fmpy_parameters(fmpy);
    assert_eq!(theirs.len(), system.parameters.len(), "{theirs:?}");
    for ((element, name, value), mine) in theirs.iter().zip(&system.parameters) {
        assert_eq!((element, name), (&mine.element, &mine.name));
        if let Some(value) = value {
            assert_eq!(value, &mine.value, "{element:?}.{name}");
        }
    }
}

/// Packs `ssd` and `resources` into an archive, reads it with both readers and compares.
fn both_read(ssd: &str, resources: &[(&str, &[u8])], validate: bool, version: &str) {
    let dir = tempfile::tempdir().unwrap();
    let ssp = common::archive(dir.path(), "system.ssp", ssd, resources);
    let system = imp_ssp::read(&ssp, &dir.path().join("fmus")).unwrap();
    let fmpy = fmpy_read(&ssp, validate);
    assert_eq!(fmpy["version"], version);
    compare(&fmpy, &system);
}

#[test]
fn fmpy_reads_the_ssp_1_0_archive_as_we_do() {
    both_read(common::SSD_V1, &common::v1_resources(), true, "1.0");
}

#[test]
fn fmpy_reads_the_ssp_2_0_archive_as_we_do() {
    both_read(common::SSD_V2, &common::v2_resources(), false, "2.0");
}
