//! SSD fixtures (SSP 1.0 and 2.0) and the archives and folders the tests build from them.

#![allow(dead_code)] // each test binary uses its own part

use std::io::Write;
use std::path::{Path, PathBuf};

/// Stand-in FMU bytes: the reader extracts FMUs, it never opens them.
pub const FMU_BYTES: &[u8] = b"PK\x03\x04 not a real FMU";

/// SSP 1.0: a plant and a controller, system connectors, one connection written end-to-start,
/// an inline binding on the plant, a system binding from an .ssv with a prefix and an .ssm
/// mapping, an inline system binding that overrides the plant's and sets a system connector,
/// libcosim's annotations.
pub const SSD_V1: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"
    version="1.0" name="loop">
  <ssd:System name="plant_and_controller">
    <ssd:Connectors>
      <ssd:Connector name="setpoint" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
      <ssd:Connector name="speed" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/controller.ssv" prefix="controller.">
        <ssd:ParameterMapping source="resources/controller.ssm"/>
      </ssd:ParameterBinding>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="overrides">
            <ssv:Parameters>
              <ssv:Parameter name="plant.mass"><ssv:Real value="3.0" unit="kg"/></ssv:Parameter>
              <ssv:Parameter name="setpoint"><ssv:Real value="0.5" unit="m/s"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/plant.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="command" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="velocity" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="mass" kind="parameter"><ssc:Real unit="kg"/></ssd:Connector>
          <ssd:Connector name="mode" kind="parameter"><ssc:Integer/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="plant_defaults">
                <ssv:Parameters>
                  <ssv:Parameter name="mass"><ssv:Real value="2.5" unit="kg"/></ssv:Parameter>
                  <ssv:Parameter name="mode"><ssv:Integer value="3"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
        <ssd:Annotations>
          <ssc:Annotation type="com.opensimulationplatform"><osp:StepSizeHint value="0.0005"/></ssc:Annotation>
        </ssd:Annotations>
      </ssd:Component>
      <ssd:Component name="controller" source="resources/pi.fmu">
        <ssd:Connectors>
          <ssd:Connector name="reference" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="measurement" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="command" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="gain" kind="parameter"/>
          <ssd:Connector name="enabled" kind="parameter"><ssc:Boolean/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="controller" startConnector="command" endElement="plant" endConnector="command"/>
      <ssd:Connection startElement="controller" startConnector="measurement" endElement="plant" endConnector="velocity"/>
      <ssd:Connection startConnector="setpoint" endElement="controller" endConnector="reference"/>
      <ssd:Connection startElement="plant" startConnector="velocity" endConnector="speed"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="2">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.001"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"#;

/// The controller's parameters, bound at system level with the prefix `controller.`.
pub const CONTROLLER_SSV: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="pi">
  <ssv:Parameters>
    <ssv:Parameter name="k"><ssv:Real value="0.75"/></ssv:Parameter>
    <ssv:Parameter name="enabled"><ssv:Boolean value="true"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"#;

/// Renames the prefixed `k` to the controller's `gain`, doubled on the way.
pub const CONTROLLER_SSM: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">
  <ssm:MappingEntry source="controller.k" target="controller.gain">
    <ssc:LinearTransformation factor="2.0" offset="0.0"/>
  </ssm:MappingEntry>
</ssm:ParameterMapping>
"#;

/// SSP 2.0: sized types, a structural parameter, an enumeration, a transformation on a
/// connection, a system connector reached with `endElement=""` (as OMSimulator writes it),
/// OMSimulator's step-size annotation.
pub const SSD_V2: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
    version="2.0" name="sensor_loop">
  <ssd:System name="root">
    <ssd:Connectors>
      <ssd:Connector name="level" kind="output"><ssc:Float64 unit="m"/></ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="2.0" name="system">
            <ssv:Parameters>
              <ssv:Parameter name="sensor.mode"><ssv:Enumeration value="lowpass"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="tank" source="resources/tank.fmu">
        <ssd:Connectors>
          <ssd:Connector name="inflow" kind="input"><ssc:Float64 unit="m3/s"/></ssd:Connector>
          <ssd:Connector name="level" kind="output"><ssc:Float64 unit="m"/></ssd:Connector>
          <ssd:Connector name="area" kind="structuralParameter"><ssc:Float64 unit="m2"/></ssd:Connector>
          <ssd:Connector name="cells" kind="parameter"><ssc:UInt8/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="2.0" name="tank">
                <ssv:Parameters>
                  <ssv:Parameter name="area"><ssv:Float64 value="0.25" unit="m2"/></ssv:Parameter>
                  <ssv:Parameter name="cells"><ssv:UInt8 value="4"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="sensor" source="resources/sensor.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Float64 unit="m"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Float32 unit="m"/></ssd:Connector>
          <ssd:Connector name="mode" kind="parameter"><ssc:Enumeration name="Filter"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="pump" source="resources/pump.fmu">
        <ssd:Connectors>
          <ssd:Connector name="measured" kind="input"><ssc:Float64 unit="m"/></ssd:Connector>
          <ssd:Connector name="q" kind="output"><ssc:Float64 unit="l/s"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="tank" startConnector="level" endElement="sensor" endConnector="u"/>
      <ssd:Connection startElement="sensor" startConnector="y" endElement="pump" endConnector="measured"/>
      <ssd:Connection startElement="pump" startConnector="q" endElement="tank" endConnector="inflow">
        <ssc:LinearTransformation factor="0.001"/>
      </ssd:Connection>
      <ssd:Connection startElement="sensor" startConnector="y" endElement="" endConnector="level"/>
    </ssd:Connections>
    <ssd:Annotations>
      <ssc:Annotation type="org.openmodelica">
        <oms:Annotations><oms:SimulationInformation>
          <oms:FixedStepMaster description="oms-ma" stepSize="0.01"/>
        </oms:SimulationInformation></oms:Annotations>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="10"/>
</ssd:SystemStructureDescription>
"#;

/// The files of the SSP 1.0 package besides its SSD.
pub fn v1_resources() -> Vec<(&'static str, &'static [u8])> {
    vec![
        ("resources/plant.fmu", FMU_BYTES),
        ("resources/pi.fmu", FMU_BYTES),
        ("resources/controller.ssv", CONTROLLER_SSV.as_bytes()),
        ("resources/controller.ssm", CONTROLLER_SSM.as_bytes()),
    ]
}

pub fn v2_resources() -> Vec<(&'static str, &'static [u8])> {
    vec![
        ("resources/tank.fmu", FMU_BYTES),
        ("resources/sensor.fmu", FMU_BYTES),
        ("resources/pump.fmu", FMU_BYTES),
    ]
}

/// A `.ssp` archive of `ssd` (as SystemStructure.ssd) and `resources`, deflate-compressed.
pub fn archive(dir: &Path, name: &str, ssd: &str, resources: &[(&str, &[u8])]) -> PathBuf {
    let path = dir.join(name);
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    zip.start_file("SystemStructure.ssd", options).unwrap();
    zip.write_all(ssd.as_bytes()).unwrap();
    for (entry, bytes) in resources {
        zip.start_file(*entry, options).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
    path
}

/// A bare `SystemStructure.ssd` in `dir` with `resources` beside it; returns the SSD's path.
pub fn folder(dir: &Path, ssd: &str, resources: &[(&str, &[u8])]) -> PathBuf {
    for (entry, bytes) in resources {
        let path = dir.join(entry);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, bytes).unwrap();
    }
    let path = dir.join("SystemStructure.ssd");
    std::fs::write(&path, ssd).unwrap();
    path
}

/// The 1-based line of the first occurrence of `needle` in `text`.
pub fn line_of(text: &str, needle: &str) -> u32 {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} not in fixture"));
    text[..at].matches('\n').count() as u32 + 1
}
