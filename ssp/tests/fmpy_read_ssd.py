"""Prints what FMPy's SSD reader (fmpy.ssp.ssd.read_ssd) reads from a .ssp, as JSON: the
system, its components, connectors, connections and parameter bindings (raw, as written).

usage: fmpy_read_ssd.py SYSTEM.ssp validate|no-validate
"""

import json
import sys

from fmpy.ssp.ssd import Component, read_ssd


def connectors(element):
    return [{"name": c.name, "kind": c.kind} for c in element.connectors]


def bindings(element):
    out = []
    for binding in element.parameterBindings:
        mapping = [
            {
                "source": entry.source,
                "target": entry.target,
                "factor": float(entry.transformation.factor) if entry.transformation else 1.0,
                "offset": float(entry.transformation.offset) if entry.transformation else 0.0,
            }
            for m in binding.parameterMapping
            for entry in m.mappingEntries
        ]
        parameters = [
            {"name": p.name, "type": p.type, "value": p.value, "unit": p.unit}
            for s in binding.parameterValues
            for p in s.parameters
        ]
        out.append({"prefix": binding.prefix or "", "parameters": parameters, "mapping": mapping})
    return out


path, mode = sys.argv[1], sys.argv[2]
ssd = read_ssd(path, validate=(mode == "validate"))
system = ssd.system
print(json.dumps({
    "name": ssd.name,
    "version": ssd.version,
    "system": system.name,
    "connectors": connectors(system),
    "bindings": bindings(system),
    "components": [
        {
            "name": c.name,
            "source": c.source,
            "type": c.type,
            "connectors": connectors(c),
            "bindings": bindings(c),
        }
        for c in system.elements
        if isinstance(c, Component)
    ],
    "connections": [
        {
            "startElement": c.startElement or None,
            "startConnector": c.startConnector,
            "endElement": c.endElement or None,
            "endConnector": c.endConnector,
        }
        for c in system.connections
    ],
}))
