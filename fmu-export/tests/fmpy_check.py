"""Independent check of imp_plant.fmu (FMI 3.0 or 2.0) with FMPy (an FMI implementation that is
not ours).

usage: fmpy_check.py FMU INPUTS_CSV START_VALUES_JSON OUT_DIR

1. fmpy.validation.validate_fmu: every problem is printed, exit 1 if there is any.
2. fmpy.simulate_fmu over the input table (columns time, command, load_force_hat; one row per
   communication point, so FMPy applies each row exactly at its step): OUT_DIR/simulation.csv.
3. FMU state (FMPy's FMU3Slave or FMU2Slave, by the FMU's version): run half the table,
   GetFMUState + SerializeFMUState, run the rest (OUT_DIR/continuation.csv); then in a second
   instance DeserializeFMUState + SetFMUState and run the rest again (OUT_DIR/restored.csv); and
   in the first instance SetFMUState on the state it got, run again (OUT_DIR/rolled_back.csv).
Floats are written with repr (shortest text that parses back bit-exact), NaN as "NaN".
"""

import csv
import json
import math
import sys

import numpy as np
from fmpy import read_model_description, extract, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

OUTPUTS = [
    "velocity",
    "pressure",
    "valve_area",
    "position",
    "disturbance",
    "shaft_torque_nm",
    "hydraulic_power_w",
    "pump_efficiency",
]


def text(value):
    return "NaN" if math.isnan(value) else repr(float(value))


def write(path, rows, columns=OUTPUTS):
    """A CSV file with the header `time` + columns, floats with repr."""
    with open(path, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["time"] + columns)
        for row in rows:
            out.writerow([text(v) for v in row])


def main():
    fmu_path, inputs_path, start_values_json, out_dir = sys.argv[1:5]
    problems = validate_fmu(fmu_path)
    for problem in problems:
        print("validation:", problem)
    if problems:
        return 1

    with open(inputs_path) as f:
        rows = [[float(v) for v in row] for row in list(csv.reader(f))[1:]]
    table = np.array(
        [tuple(r) for r in rows],
        dtype=[("time", np.float64), ("command", np.float64), ("load_force_hat", np.float64)],
    )
    step = table["time"][1] - table["time"][0]
    stop = table["time"][-1]
    start_values = json.loads(start_values_json)

    result = simulate_fmu(
        fmu_path,
        start_time=0.0,
        stop_time=stop,
        output_interval=step,
        input=table,
        start_values=start_values,
        output=OUTPUTS,
    )
    write(f"{out_dir}/simulation.csv", [[r[name] for name in ["time"] + OUTPUTS] for r in result])

    description = read_model_description(fmu_path)
    reference = {v.name: v.valueReference for v in description.modelVariables}
    unzipped = extract(fmu_path)

    fmi2 = description.fmiVersion == "2.0"

    def instance(name):
        fmu = (FMU2Slave if fmi2 else FMU3Slave)(
            guid=description.guid,
            unzipDirectory=unzipped,
            modelIdentifier=description.coSimulation.modelIdentifier,
            instanceName=name,
        )
        fmu.instantiate()
        if fmi2:
            fmu.setupExperiment(startTime=0.0)
        for key, value in start_values.items():
            if description.modelVariables[reference[key]].type == "Enumeration":
                (fmu.setInteger if fmi2 else fmu.setInt64)([reference[key]], [int(value)])
            else:
                (fmu.setReal if fmi2 else fmu.setFloat64)([reference[key]], [float(value)])
        if fmi2:
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        return fmu

    def run(fmu, first, last):
        out = []
        for k in range(first, last):
            t, command, load = rows[k]
            set_real = fmu.setReal if fmi2 else fmu.setFloat64
            get_real = fmu.getReal if fmi2 else fmu.getFloat64
            set_real([reference["command"], reference["load_force_hat"]], [command, load])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=rows[k + 1][0] - t)
            values = get_real([reference[name] for name in OUTPUTS])
            out.append([rows[k + 1][0]] + list(values))
        return out

    half = len(rows) // 2
    first = instance("first")
    run(first, 0, half)
    state = first.getFMUState()
    serialized = first.serializeFMUState(state)
    write(f"{out_dir}/continuation.csv", run(first, half, len(rows) - 1))
    first.setFMUState(state)
    write(f"{out_dir}/rolled_back.csv", run(first, half, len(rows) - 1))
    first.freeFMUState(state)

    second = instance("second")
    restored = second.deserializeFMUState(serialized)
    second.setFMUState(restored)
    write(f"{out_dir}/restored.csv", run(second, half, len(rows) - 1))
    second.freeFMUState(restored)
    for fmu in (first, second):
        fmu.terminate()
        fmu.freeInstance()
    print(f"ok: FMI {description.fmiVersion}, {len(result)} rows, state of {len(serialized)} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
