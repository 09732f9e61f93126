//! The reader on SSP 1.0 and 2.0 fixtures, as a .ssp archive and as a bare SSD, and every
//! refusal with its message.

mod common;

use common::{archive, folder, line_of, v1_resources, v2_resources, SSD_V1, SSD_V2};
use imp_ssp::{
    ConnectorKind, Endpoint, LinearTransformation, SspError, SspVersion, StepSizeAnnotation, Value,
    ValueType,
};

fn at(element: Option<&str>, connector: &str) -> Endpoint {
    Endpoint {
        element: element.map(str::to_string),
        connector: connector.to_string(),
    }
}

#[test]
fn reads_an_ssp_1_0_archive() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = archive(dir.path(), "loop.ssp", SSD_V1, &v1_resources());
    let extract = dir.path().join("fmus");
    let system = imp_ssp::read(&ssp, &extract).unwrap();

    assert_eq!(system.version, SspVersion::V1_0);
    assert_eq!(system.description_name, "loop");
    assert_eq!(system.name, "plant_and_controller");
    assert_eq!(
        system.ssd_file,
        format!("{}:SystemStructure.ssd", ssp.display())
    );
    assert_eq!(system.experiment.start_time_s, Some(0.0));
    assert_eq!(system.experiment.stop_time_s, Some(2.0));
    let step = system.experiment.step_size.as_ref().unwrap();
    assert_eq!(step.step_size_s, 0.001);
    assert_eq!(step.annotation, StepSizeAnnotation::OpenSimulationPlatform);

    let names: Vec<_> = system.connectors.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["setpoint", "speed"]);
    assert_eq!(system.connectors[1].kind, ConnectorKind::Output);
    assert_eq!(system.connectors[1].unit.as_deref(), Some("m/s"));

    let plant = system.component("plant").unwrap();
    assert_eq!(plant.source, "resources/plant.fmu");
    assert_eq!(plant.mime_type, "application/x-fmu-sharedlibrary");
    assert_eq!(plant.implementation, "CoSimulation");
    assert_eq!(plant.fmu_path, extract.join("resources/plant.fmu"));
    assert_eq!(std::fs::read(&plant.fmu_path).unwrap(), common::FMU_BYTES);
    assert_eq!(plant.step_size_hint_s, Some(0.0005));
    assert_eq!(
        plant.line,
        line_of(SSD_V1, r#"<ssd:Component name="plant""#)
    );
    let velocity = &plant.connectors[1];
    assert_eq!(
        (
            velocity.name.as_str(),
            velocity.kind,
            &velocity.value_type,
            velocity.unit.as_deref()
        ),
        (
            "velocity",
            ConnectorKind::Output,
            &Some(ValueType::Real),
            Some("m/s")
        )
    );
    let controller = system.component("controller").unwrap();
    assert_eq!(controller.implementation, "any");
    assert_eq!(
        controller.connectors[3].value_type, None,
        "gain has no declared type"
    );
    assert_eq!(
        controller.connectors[4].value_type,
        Some(ValueType::Boolean)
    );

    let flows: Vec<_> = system
        .connections
        .iter()
        .map(|c| (c.from.clone(), c.to.clone()))
        .collect();
    assert_eq!(
        flows,
        [
            (
                at(Some("controller"), "command"),
                at(Some("plant"), "command")
            ),
            // Written controller.measurement -> plant.velocity: the kinds turn it round.
            (
                at(Some("plant"), "velocity"),
                at(Some("controller"), "measurement")
            ),
            (at(None, "setpoint"), at(Some("controller"), "reference")),
            (at(Some("plant"), "velocity"), at(None, "speed")),
        ]
    );
    assert_eq!(
        system.connections[1].line,
        line_of(SSD_V1, r#"startConnector="measurement""#)
    );

    let parameters: Vec<_> = system
        .parameters
        .iter()
        .map(|p| {
            (
                p.element.as_deref(),
                p.name.as_str(),
                &p.value,
                p.unit.as_deref(),
            )
        })
        .collect();
    assert_eq!(
        parameters,
        [
            // The system's inline binding overrides the plant's own 2.5.
            (Some("plant"), "mass", &Value::Real(3.0), Some("kg")),
            (Some("plant"), "mode", &Value::Integer(3), None),
            // controller.ssv's `k`, prefixed and mapped by controller.ssm (factor 2).
            (Some("controller"), "gain", &Value::Real(1.5), None),
            (Some("controller"), "enabled", &Value::Boolean(true), None),
            // A system connector's value.
            (None, "setpoint", &Value::Real(0.5), Some("m/s")),
        ]
    );
    assert_eq!(
        system.parameters[2].origin,
        format!(
            "{}:resources/controller.ssv:{}",
            ssp.display(),
            line_of(common::CONTROLLER_SSV, r#"name="k""#)
        )
    );
}

#[test]
fn reads_a_bare_ssp_2_0_ssd_and_leaves_its_fmus_in_place() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = folder(dir.path(), SSD_V2, &v2_resources());
    let extract = dir.path().join("unused");
    let system = imp_ssp::read(&ssd, &extract).unwrap();
    assert!(!extract.exists(), "a bare SSD extracts nothing");
    // The folder itself names the same system.
    assert_eq!(imp_ssp::read(dir.path(), &extract).unwrap(), system);

    assert_eq!(system.version, SspVersion::V2_0);
    assert_eq!(system.name, "root");
    let step = system.experiment.step_size.as_ref().unwrap();
    assert_eq!(
        (step.step_size_s, step.annotation),
        (0.01, StepSizeAnnotation::OpenModelica)
    );
    assert_eq!(system.experiment.stop_time_s, Some(10.0));

    let tank = system.component("tank").unwrap();
    assert_eq!(tank.fmu_path, dir.path().join("resources/tank.fmu"));
    let kinds: Vec<_> = tank
        .connectors
        .iter()
        .map(|c| (c.kind, c.value_type.clone()))
        .collect();
    assert_eq!(
        kinds,
        [
            (ConnectorKind::Input, Some(ValueType::Float64)),
            (ConnectorKind::Output, Some(ValueType::Float64)),
            (ConnectorKind::StructuralParameter, Some(ValueType::Float64)),
            (ConnectorKind::Parameter, Some(ValueType::UInt8)),
        ]
    );
    let sensor = system.component("sensor").unwrap();
    assert_eq!(sensor.connectors[1].value_type, Some(ValueType::Float32));
    assert_eq!(
        sensor.connectors[2].value_type,
        Some(ValueType::Enumeration("Filter".into()))
    );

    let pump_to_tank = &system.connections[2];
    assert_eq!(
        (&pump_to_tank.from, &pump_to_tank.to),
        (&at(Some("pump"), "q"), &at(Some("tank"), "inflow"))
    );
    assert_eq!(
        pump_to_tank.linear_transformation,
        Some(LinearTransformation {
            factor: 0.001,
            offset: 0.0
        })
    );
    assert_eq!(system.connections[3].to, at(None, "level"));

    let parameters: Vec<_> = system
        .parameters
        .iter()
        .map(|p| (p.element.as_deref().unwrap(), p.name.as_str(), &p.value))
        .collect();
    assert_eq!(
        parameters,
        [
            ("tank", "area", &Value::Real(0.25)),
            ("tank", "cells", &Value::Integer(4)),
            ("sensor", "mode", &Value::Enumeration("lowpass".into())),
        ]
    );
}

#[test]
fn parameter_names_are_checked_against_the_variables_the_caller_knows() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = archive(dir.path(), "loop.ssp", SSD_V1, &v1_resources());
    let system = imp_ssp::read(&ssp, &dir.path().join("fmus")).unwrap();
    system
        .check_parameter_names("controller", ["gain", "enabled", "other"])
        .unwrap();
    let error = system
        .check_parameter_names("controller", ["k", "enabled"])
        .unwrap_err();
    let line = line_of(common::CONTROLLER_SSV, r#"name="k""#);
    assert_eq!(
        error.to_string(),
        format!(
            "{}:resources/controller.ssv:{line}: parameter \"gain\" names no variable of component \"controller\"",
            ssp.display()
        )
    );
}

/// Reads `ssd` (the SSP 1.0 fixture edited) as a bare SSD with the 1.0 resources beside it.
fn refusal(ssd: &str) -> (String, SspError) {
    let dir = tempfile::tempdir().unwrap();
    let path = folder(dir.path(), ssd, &v1_resources());
    let error = imp_ssp::read(&path, &dir.path().join("fmus")).unwrap_err();
    (format!("{}", path.display()), error)
}

fn edited(from: &str, to: &str) -> String {
    assert!(SSD_V1.contains(from), "{from:?} not in the fixture");
    SSD_V1.replacen(from, to, 1)
}

/// Asserts that the message is `<file>:<line of needle>: <element>: ...` and contains `text`.
fn assert_refused(ssd: &str, needle: &str, element: &str, text: &str) {
    let (file, error) = refusal(ssd);
    let message = error.to_string();
    let place = format!("{file}:{}: <{element}>: ", line_of(ssd, needle));
    assert!(
        message.starts_with(&place) && message.contains(text),
        "expected {place:?} ... {text:?}, got {message:?}"
    );
}

/// One edit of the SSP 1.0 fixture and the refusal it must give: at the line of `at`, on
/// `element`, saying `says`.
struct Edit {
    from: &'static str,
    to: &'static str,
    at: &'static str,
    element: &'static str,
    says: &'static str,
}

fn assert_edits_refused(edits: &[Edit]) {
    for edit in edits {
        assert_refused(
            &edited(edit.from, edit.to),
            edit.at,
            edit.element,
            edit.says,
        );
    }
}

#[test]
fn refuses_what_is_not_an_ssd() {
    let (file, error) = refusal("<ssd:SystemStructureDescription");
    assert!(matches!(error, SspError::Xml { .. }));
    assert!(error
        .to_string()
        .starts_with(&format!("{file}: not well-formed XML")));

    let wrong_namespace = SSD_V1.replace("SSP1/SystemStructureDescription", "SSP1/Other");
    assert_refused(
        &wrong_namespace,
        "<ssd:SystemStructureDescription",
        "SystemStructureDescription",
        "not valid SSD: the root element is \"SystemStructureDescription\" in namespace \"http://ssp-standard.org/SSP1/Other\"",
    );
    let parameter_set_as_root = common::CONTROLLER_SSV;
    assert_refused(
        parameter_set_as_root,
        "<ssv:ParameterSet",
        "ParameterSet",
        "expected \"SystemStructureDescription\"",
    );
    assert_edits_refused(&[
        Edit {
            from: r#"version="1.0" name="loop""#,
            to: r#"version="3.0" name="loop""#,
            at: "<ssd:SystemStructureDescription",
            element: "SystemStructureDescription",
            says: "version=\"3.0\" is neither 1.0 nor 2.0",
        },
        Edit {
            from: r#"version="1.0" name="loop""#,
            to: r#"name="loop""#,
            at: "<ssd:SystemStructureDescription",
            element: "SystemStructureDescription",
            says: "missing required attribute \"version\"",
        },
        Edit {
            from: r#"name="speed" kind="output""#,
            to: r#"name="speed""#,
            at: r#"name="speed""#,
            element: "Connector",
            says: "missing required attribute \"kind\"",
        },
        Edit {
            from: r#"startConnector="command""#,
            to: "",
            at: r#"<ssd:Connection startElement="controller""#,
            element: "Connection",
            says: "missing required attribute \"startConnector\"",
        },
        Edit {
            from: r#"name="mode" kind="parameter""#,
            to: r#"name="mode" kind="structuralParameter""#,
            at: r#"name="mode" kind="#,
            element: "Connector",
            says: "kind=\"structuralParameter\" is SSP 2.0; this file is version 1.0",
        },
        Edit {
            from: "<ssc:Integer/>",
            to: "<ssc:Int32/>",
            at: "<ssc:Int32/>",
            element: "Int32",
            says: "type Int32 is SSP 2.0; this file is version 1.0",
        },
        Edit {
            from: r#"stopTime="2""#,
            to: r#"stopTime="two""#,
            at: "<ssd:DefaultExperiment",
            element: "DefaultExperiment",
            says: "attribute stopTime=\"two\" is not a number",
        },
        Edit {
            from: r#"baseStepSize="0.001""#,
            to: r#"baseStepSize="0""#,
            at: "<osp:FixedStepAlgorithm",
            element: "FixedStepAlgorithm",
            says: "baseStepSize=\"0\" is not a positive step size",
        },
        Edit {
            from: r#"<ssv:Integer value="3"/>"#,
            to: r#"<ssv:Integer value="3.5"/>"#,
            at: r#"<ssv:Integer value="3.5"/>"#,
            element: "Integer",
            says: "not valid SSD: value=\"3.5\" is not a 64-bit signed integer",
        },
    ]);
}

#[test]
fn refuses_a_component_without_its_fmu() {
    assert_edits_refused(&[
        Edit {
            from: "resources/pi.fmu",
            to: "resources/missing.fmu",
            at: r#"<ssd:Component name="controller""#,
            element: "Component",
            says: "component \"controller\": FMU \"resources/missing.fmu\" not found (",
        },
        Edit {
            from: r#" source="resources/pi.fmu""#,
            to: "",
            at: r#"<ssd:Component name="controller""#,
            element: "Component",
            says: "not valid SSD: missing required attribute \"source\"",
        },
    ]);
    // SSP 2.0 allows a component without a source; it cannot run.
    let dir = tempfile::tempdir().unwrap();
    let ssd = SSD_V2.replacen(r#" source="resources/pump.fmu""#, "", 1);
    let path = folder(dir.path(), &ssd, &v2_resources());
    let message = imp_ssp::read(&path, dir.path()).unwrap_err().to_string();
    let line = line_of(&ssd, r#"<ssd:Component name="pump""#);
    assert_eq!(
        message,
        format!(
            "{}:{line}: <Component>: component \"pump\" has no source: an FMU is needed to run it",
            path.display()
        )
    );
    // Inside an archive, the entry is named.
    let resources: Vec<_> = v1_resources()
        .into_iter()
        .filter(|(name, _)| *name != "resources/plant.fmu")
        .collect();
    let ssp = archive(dir.path(), "loop.ssp", SSD_V1, &resources);
    let message = imp_ssp::read(&ssp, dir.path()).unwrap_err().to_string();
    assert!(
        message.contains(&format!(
            "FMU \"resources/plant.fmu\" not found ({}:resources/plant.fmu)",
            ssp.display()
        )),
        "{message}"
    );
}

#[test]
fn refuses_connections_to_what_is_not_there() {
    let to_plant_command = r#"endElement="plant" endConnector="command""#;
    assert_edits_refused(&[
        Edit {
            from: to_plant_command,
            to: r#"endElement="valve" endConnector="command""#,
            at: r#"endElement="valve""#,
            element: "Connection",
            says: "no component named \"valve\" in system \"plant_and_controller\"",
        },
        Edit {
            from: to_plant_command,
            to: r#"endElement="plant" endConnector="force""#,
            at: r#"endConnector="force""#,
            element: "Connection",
            says: "component \"plant\" has no connector named \"force\" (it has: command, velocity, mass, mode)",
        },
        Edit {
            from: r#"startConnector="setpoint""#,
            to: r#"startConnector="target""#,
            at: r#"startConnector="target""#,
            element: "Connection",
            says: "system \"plant_and_controller\" has no connector named \"target\" (it has: setpoint, speed)",
        },
        Edit {
            from: to_plant_command,
            to: r#"endElement="plant" endConnector="velocity""#,
            at: r#"endConnector="velocity"/>"#,
            element: "Connection",
            says: "connects controller.command (output) and plant.velocity (output): both provide a value",
        },
    ]);
}

#[test]
fn refuses_an_input_with_two_sources() {
    let second = r#"      <ssd:Connection startConnector="setpoint" endElement="plant" endConnector="command"/>
    </ssd:Connections>"#;
    let ssd = edited("    </ssd:Connections>", second);
    let first_line = line_of(
        &ssd,
        r#"startElement="controller" startConnector="command""#,
    );
    assert_refused(
        &ssd,
        r#"<ssd:Connection startConnector="setpoint" endElement="plant""#,
        "Connection",
        &format!(
            "input plant.command has two sources: setpoint (system connector) here and controller.command on line {first_line}"
        ),
    );
}

#[test]
fn refuses_duplicate_names() {
    let ssd = edited(
        r#"<ssd:Component name="controller""#,
        r#"<ssd:Component name="plant""#,
    );
    let first_line = line_of(&ssd, r#"<ssd:Component name="plant""#);
    let second = r#"<ssd:Component name="plant" source="resources/pi.fmu""#;
    assert_refused(
        &ssd,
        second,
        "Component",
        &format!("two elements named \"plant\" (the first on line {first_line})"),
    );
    let ssd = edited(
        r#"name="mode" kind="parameter""#,
        r#"name="mass" kind="parameter""#,
    );
    assert_refused(
        &ssd,
        r#"<ssd:Connector name="mass" kind="parameter"><ssc:Integer/>"#,
        "Connector",
        "component \"plant\" has two connectors named \"mass\"",
    );
}

#[test]
fn refuses_a_parameter_that_names_no_connector_or_component() {
    let ssd = edited(r#"name="plant.mass""#, r#"name="plants.mass""#);
    assert_refused(
        &ssd,
        r#"<ssv:Parameter name="plants.mass""#,
        "Parameter",
        "parameter \"plants.mass\" names neither a connector of system \"plant_and_controller\" nor a component in it",
    );
    // The prefix is part of the name: without it, `k` names nothing at system level.
    let dir = tempfile::tempdir().unwrap();
    let ssd = edited(r#" prefix="controller.""#, "");
    let path = folder(dir.path(), &ssd, &v1_resources());
    let message = imp_ssp::read(&path, dir.path()).unwrap_err().to_string();
    let ssv = dir.path().join("resources/controller.ssv");
    assert_eq!(
        message,
        format!(
            "{}:{}: <Parameter>: parameter \"k\" names neither a connector of system \"plant_and_controller\" nor a component in it",
            ssv.display(),
            line_of(common::CONTROLLER_SSV, r#"name="k""#)
        )
    );
}

#[test]
fn refuses_a_missing_parameter_file() {
    assert_refused(
        &edited("resources/controller.ssv", "resources/gains.ssv"),
        r#"<ssd:ParameterBinding source="resources/gains.ssv""#,
        "ParameterBinding",
        "\"resources/gains.ssv\" not found (",
    );
}

#[test]
fn refuses_what_it_does_not_read_by_name() {
    assert_refused(
        &edited(
            "    </ssd:Elements>",
            "      <ssd:System name=\"inner\"/>\n    </ssd:Elements>",
        ),
        r#"<ssd:System name="inner""#,
        "System",
        "a nested <ssd:System> is not supported",
    );
    assert_edits_refused(&[
        Edit {
            from: r#"<ssd:ParameterMapping source="resources/controller.ssm"/>"#,
            to: r#"<ssd:ParameterMapping source="controller.ssm" sourceBase="component"/>"#,
            at: r#"sourceBase="component""#,
            element: "ParameterMapping",
            says: "a parameter mapping with sourceBase=\"component\" (a source inside the FMU) is not supported",
        },
        Edit {
            from: r#"source="resources/pi.fmu">"#,
            to: r#"source="resources/pi.ssp" type="application/x-ssp-package">"#,
            at: r#"<ssd:Component name="controller""#,
            element: "Component",
            says: "component \"controller\" of type \"application/x-ssp-package\" (only FMUs, \"application/x-fmu-sharedlibrary\") is not supported",
        },
    ]);
    let v2_refusal = |ssd: &str| {
        let dir = tempfile::tempdir().unwrap();
        let path = folder(dir.path(), ssd, &v2_resources());
        imp_ssp::read(&path, dir.path()).unwrap_err().to_string()
    };
    let array_connector = SSD_V2.replacen(
        r#"<ssc:UInt8/>"#,
        r#"<ssc:UInt8/><ssc:Dimension size="3"/>"#,
        1,
    );
    let message = v2_refusal(&array_connector);
    assert!(
        message.ends_with("<Dimension>: an array connector (\"cells\") is not supported"),
        "{message}"
    );
    let indexed = SSD_V2.replacen(
        r#"endConnector="u"/>"#,
        r#"endConnector="u" endIndices="1"/>"#,
        1,
    );
    let message = v2_refusal(&indexed);
    let line = line_of(&indexed, r#"endIndices="1""#);
    assert!(
        message.ends_with(&format!(":{line}: <Connection>: a connection of array elements (startIndices, endIndices) is not supported")),
        "{message}"
    );
    let ssd = SSD_V2.replacen(r#"value="0.25""#, r#"value="0.25 0.5""#, 1);
    let dir = tempfile::tempdir().unwrap();
    let path = folder(dir.path(), &ssd, &v2_resources());
    let message = imp_ssp::read(&path, dir.path()).unwrap_err().to_string();
    assert!(
        message.ends_with("<Float64>: an array parameter value is not supported"),
        "{message}"
    );
}

#[test]
fn refuses_an_archive_without_an_ssd_and_a_file_that_is_neither() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.ssp");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    zip.start_file("resources/a.fmu", zip::write::SimpleFileOptions::default())
        .unwrap();
    zip.finish().unwrap();
    let message = imp_ssp::read(&path, dir.path()).unwrap_err().to_string();
    assert_eq!(
        message,
        format!(
            "{}: no SystemStructure.ssd at the archive's root",
            path.display()
        )
    );

    let truncated = dir.path().join("truncated.ssp");
    std::fs::write(&truncated, b"PK\x03\x04 and nothing else").unwrap();
    let message = imp_ssp::read(&truncated, dir.path())
        .unwrap_err()
        .to_string();
    assert!(
        message.starts_with(&format!("{}: not a zip archive", truncated.display())),
        "{message}"
    );

    let missing = dir.path().join("missing.ssp");
    assert!(matches!(
        imp_ssp::read(&missing, dir.path()),
        Err(SspError::Io { .. })
    ));
}

#[test]
fn no_prefix_of_a_valid_ssd_panics() {
    let dir = tempfile::tempdir().unwrap();
    folder(dir.path(), SSD_V1, &v1_resources());
    let path = dir.path().join("SystemStructure.ssd");
    let boundaries = (0..SSD_V1.len()).filter(|&i| SSD_V1.is_char_boundary(i));
    let mut refused = 0;
    for end in boundaries.step_by(7) {
        std::fs::write(&path, &SSD_V1[..end]).unwrap();
        refused += usize::from(imp_ssp::read(&path, &dir.path().join("fmus")).is_err());
    }
    assert!(refused > 0);
}
