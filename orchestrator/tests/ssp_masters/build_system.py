"""Builds the two-FMU SSP system of the independent-master tests into the folder argv[1]:
FirstOrderPlant.fmu and PiSpeedController.fmu with pythonfmu (FMI 2.0 co-simulation), packed
in loop.ssp (SSP 1.0) with libcosim's step-size annotation and a DefaultExperiment.

pythonfmu writes neither units nor output dependencies. This script adds each model file's
UNITS to modelDescription.xml (with their UnitDefinitions) and, unless --undeclared-dependencies
is given, dependencies="" on every output: both models set their outputs only in doStep, so no
output depends on an input of the same instant.

--proportional-gain X binds controller.proportional_gain = X in the SSD (FMPy's runner ignores
bindings; the default binds the FMU's own start value).

Prints two lines: the .ssp's path and the shared libpython the FMU binaries need preloaded."""

import argparse
import importlib.util
import os
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile

from pythonfmu.builder import FmuBuilder

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "..", "examples", "ssp"))
from pack_loop import declare_no_feedthrough  # noqa: E402  (the shipped example's)
STEP_SIZE_S = 0.015625  # 1/64 s: exact in binary and in libcosim's nanoseconds
STOP_TIME_S = 2.0

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"
    version="1.0" name="speed_loop">
  <ssd:System name="speed_loop">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/FirstOrderPlant.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="drive" kind="input"><ssc:Real unit="V"/></ssd:Connector>
          <ssd:Connector name="speed" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="controller" source="resources/PiSpeedController.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="measurement" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="actuation" kind="output"><ssc:Real unit="V"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="tuning">
                <ssv:Parameters>
                  <ssv:Parameter name="proportional_gain"><ssv:Real value="{proportional_gain!r}"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="controller" startConnector="actuation" endElement="plant" endConnector="drive"/>
      <ssd:Connection startElement="plant" startConnector="speed" endElement="controller" endConnector="measurement"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{stop_time!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{step_size!r}"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def units_of(script):
    spec = importlib.util.spec_from_file_location(os.path.basename(script)[:-3], script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.UNITS


def add_units(fmu, units):
    with zipfile.ZipFile(fmu) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    definitions = ET.Element("UnitDefinitions")
    for unit in sorted(set(units.values())):
        ET.SubElement(definitions, "Unit", name=unit)
    after = [child.tag for child in root].index("CoSimulation") + 1
    root.insert(after, definitions)
    for variable in root.find("ModelVariables"):
        if variable.get("name") in units:
            variable.find("Real").set("unit", units[variable.get("name")])
    entries["modelDescription.xml"] = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("out")
    parser.add_argument("--proportional-gain", type=float, default=0.8)
    parser.add_argument("--undeclared-dependencies", action="store_true")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    ssp = os.path.join(args.out, "loop.ssp")
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as archive:
        for model in ["first_order_plant.py", "pi_speed_controller.py"]:
            script = os.path.join(HERE, model)
            fmu = str(FmuBuilder.build_FMU(script, dest=args.out))
            add_units(fmu, units_of(script))
            if not args.undeclared_dependencies:
                declare_no_feedthrough(fmu)
            archive.write(fmu, "resources/" + os.path.basename(fmu))
        ssd = SSD.format(proportional_gain=args.proportional_gain, stop_time=STOP_TIME_S,
                         step_size=STEP_SIZE_S)
        archive.writestr("SystemStructure.ssd", ssd)
    print(ssp)
    print(os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")))


if __name__ == "__main__":
    sys.exit(main())
