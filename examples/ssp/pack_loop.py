"""Packs the SSP example: builds the PI controller FMU with pythonfmu, declares its output free
of direct feedthrough, and zips SystemStructure.ssd (beside this script) with the plant FMU and
the controller FMU under resources/ into OUT_DIR/loop.ssp.

usage: pack_loop.py PLANT_FMU OUT_DIR

PLANT_FMU is the FMI 2.0 plant, `plant-fmu --fmi-version 2` (build.sh builds it). Prints two
lines: the .ssp's path and the shared libpython the controller's binary needs preloaded
(`orchestrator run loop.ssp --preload LIB`).

pythonfmu writes no `dependencies` in ModelStructure, which an importer must read as "each
output depends on every input". The PI sets its command only in doStep, so the command does
not depend on the inputs of the same instant: `dependencies=""` says so, and a master that
reads feedthrough (ours) then passes it on as libcosim and FMPy do (docs/ssp.md)."""

import os
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile

from pythonfmu.builder import FmuBuilder

HERE = os.path.dirname(os.path.abspath(__file__))
CONTROLLER = os.path.join(HERE, "..", "..", "fmu-import", "tests", "pi_controller.py")


def declare_no_feedthrough(fmu):
    """Rewrites `fmu` with dependencies="" on every output in ModelStructure."""
    with zipfile.ZipFile(fmu) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    for unknown in root.find("ModelStructure").find("Outputs"):
        unknown.set("dependencies", "")
    entries["modelDescription.xml"] = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


def main():
    plant, out = sys.argv[1:3]
    os.makedirs(out, exist_ok=True)
    controller = str(FmuBuilder.build_FMU(CONTROLLER, dest=out))
    declare_no_feedthrough(controller)
    ssp = os.path.join(out, "loop.ssp")
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.write(os.path.join(HERE, "SystemStructure.ssd"), "SystemStructure.ssd")
        archive.write(plant, "resources/imp_plant.fmu")
        archive.write(controller, "resources/PiController.fmu")
    print(ssp)
    print(os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")))


if __name__ == "__main__":
    sys.exit(main())
