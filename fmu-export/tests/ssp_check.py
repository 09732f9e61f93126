"""The FMI 2.0 plant in a two-FMU loop read from an .ssp by two masters that are not ours:
FMPy's simulate_ssp and libcosim (libcosimpy). Both are fixed-step Jacobi masters: every FMU
steps from t to t + h with the inputs of t, then the outputs are passed on.

usage: ssp_check.py SSP OUT_DIR STOP_TIME_S STEP_S

Writes OUT_DIR/fmpy.csv and OUT_DIR/libcosim.csv: columns time, then every connector the .ssd
declares as "<component>.<connector>", one row per step, `time` being the time the values
belong to (t + h after the step from t). Floats with repr (fmpy_check.write), so they parse
back bit-exact.

FMPy's simulate_ssp does not apply the .ssd's parameter bindings itself; it takes a parameter
set as argument, so this script passes the bindings FMPy's own read_ssd parsed from the .ssd.

libcosim runs in a child process (this script with --libcosim): it crashes the process on some
bad input (an FMU it cannot load, an .ssd without a step size), which is reported here as such.
"""

import os
import subprocess
import sys

from fmpy_check import write

# Connectors of the loop, in the order the columns are written.
CONNECTORS = ["plant.velocity", "controller.command"]


def fmpy_run(ssp, stop, step):
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd
    from fmpy.ssp.simulation import simulate_ssp

    ssd = read_ssd(ssp)
    parameters = ParameterSet(name="bindings")
    for component in ssd.system.elements:
        for binding in component.parameterBindings:
            for values in binding.parameterValues:
                for p in values.parameters:
                    bound = Parameter(name=f"{component.name}.{p.name}")
                    bound.type, bound.value = p.type, p.value
                    parameters.parameters.append(bound)
    result = simulate_ssp(ssp, stop_time=stop, step_size=step, parameter_set=parameters)
    # A row holds the connector values after the step that starts at its `time`.
    return [[row["time"] + step] + [row[name] for name in CONNECTORS] for row in result]


def libcosim_run(ssp, stop, step):
    from libcosimpy.CosimEnums import CosimExecutionState
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    execution = CosimExecution.from_ssp_file(ssp)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    columns = []
    for name in CONNECTORS:
        instance, variable = name.split(".")
        index = execution.slave_index_from_instance_name(instance)
        assert index is not None, f"libcosim has no instance {instance}"
        references = [
            v.reference for v in execution.slave_variables(index) if v.name.decode() == variable
        ]
        assert len(references) == 1, f"{name}: {references}"
        columns.append((index, references[0]))
    steps = round(stop / step)
    rows = []
    for _ in range(steps):
        assert execution.step(), "libcosim step failed"
        status = execution.status()
        assert status.state != CosimExecutionState.ERROR.value, status
        row = [status.current_time * 1e-9]
        for index, reference in columns:
            row.append(observer.last_real_values(index, [reference])[0])
        rows.append(row)
    return rows


def main():
    if sys.argv[1] == "--libcosim":
        ssp, out_dir, stop, step = sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
        write(f"{out_dir}/libcosim.csv", libcosim_run(ssp, stop, step), CONNECTORS)
        return 0
    ssp, out_dir, stop, step = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    rows = fmpy_run(ssp, stop, step)
    write(f"{out_dir}/fmpy.csv", rows, CONNECTORS)
    print(f"fmpy: {len(rows)} rows")
    child = subprocess.run([sys.executable, __file__, "--libcosim"] + sys.argv[1:])
    if child.returncode < 0:
        print(f"libcosim crashed the process (signal {-child.returncode})", file=sys.stderr)
        return 1
    if child.returncode != 0:
        print(f"libcosim failed (exit status {child.returncode})", file=sys.stderr)
        return 1
    print("libcosim: ok")
    return 0


def exit_now(status):
    """Ends the process without running library destructors. A pythonfmu FMU loaded into a
    Python process finalizes the interpreter again from its library destructor at exit, after
    the host's own finalization, and corrupts the heap (glibc then aborts the process at
    random). Everything this script writes is closed and flushed before this call."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    exit_now(main())
