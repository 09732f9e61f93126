"""Runs an .ssp with an independent Jacobi master and writes its trace as JSON to OUT:
{"time_s": [...], "<component>.<variable>": [...], ...} for every output connector, one entry
per communication step, each the value after that step (at time_s = the step's end).

    run_master.py fmpy SSP OUT      FMPy's fmpy.ssp.simulate.simulate_ssp (it records each row at
                                    the step's start time with the values after the step; the
                                    time is shifted here to the step's end)
    run_master.py libcosim SSP OUT  libcosim (libcosimpy) with a last-value observer read after
                                    every single step

libcosim logs to stdout, so the trace goes to a file. Floats are written with repr, so they
are read back exactly."""

import json
import os
import sys

STEP_SIZE_S = 0.015625
STOP_TIME_S = 2.0
OUTPUTS = [("plant", "speed"), ("controller", "actuation")]


def fmpy_trace(ssp):
    from fmpy.ssp.simulation import simulate_ssp

    rows = simulate_ssp(ssp, stop_time=STOP_TIME_S, step_size=STEP_SIZE_S)
    trace = {"time_s": [float(t) + STEP_SIZE_S for t in rows["time"]]}
    for component, variable in OUTPUTS:
        trace[f"{component}.{variable}"] = [float(v) for v in rows[f"{component}.{variable}"]]
    return trace


def libcosim_trace(ssp):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)

    execution = CosimExecution.from_ssp_file(ssp)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    references = []
    for component, variable in OUTPUTS:
        index = execution.slave_index_from_instance_name(component)
        if index is None:
            raise SystemExit(f"libcosim has no slave {component!r}")
        found = [v.reference for v in execution.slave_variables(index) if v.name.decode() == variable]
        if not found:
            raise SystemExit(f"libcosim: slave {component!r} has no variable {variable!r}")
        references.append((index, found[0]))
    trace = {"time_s": []}
    trace.update({f"{c}.{v}": [] for c, v in OUTPUTS})
    steps = round(STOP_TIME_S / STEP_SIZE_S)
    for _ in range(steps):
        if not execution.step():
            raise SystemExit("libcosim: a step failed")
        trace["time_s"].append(execution.status().current_time * 1e-9)
        for (component, variable), (index, reference) in zip(OUTPUTS, references):
            trace[f"{component}.{variable}"].append(observer.last_real_values(index, [reference])[0])
    return trace


def main():
    master, ssp, out = sys.argv[1:4]
    trace = {"fmpy": fmpy_trace, "libcosim": libcosim_trace}[master](ssp)
    with open(out, "w") as file:
        json.dump(trace, file)


if __name__ == "__main__":
    main()
    # A pythonfmu FMU loaded into a Python process finalizes the interpreter again from its
    # library destructor at exit, after the host's own finalization, and corrupts the heap
    # (glibc then aborts at random). The trace is closed above, so the process ends here
    # without running library destructors.
    sys.stdout.flush()
    os._exit(0)
