#!/usr/bin/env python3
"""A digital velocity sensor as a participant of its own, written with the Python SDK:
first-order filter, then quantisation. The same model as the built-in `sensor` kind and the Rust
SDK's examples/rust-sdk/src/sensor.rs, evaluated operation for operation as they do, so the
three give the same trace bit for bit (scenarios/systems/python-sensor.toml).

    pip install ./python          # the imp_cosim module
    orchestrator run scenarios/systems/python-sensor.toml
"""

import math
import sys

import imp_cosim


class Sensor:
    ports = [
        imp_cosim.input("measured", unit="1"),
        imp_cosim.output("filtered", unit="1", feedthrough=True),
    ]

    def __init__(self, time_constant_s, resolution):
        self.time_constant_s = time_constant_s
        self.resolution = resolution
        self.smoothing = 1.0
        self.filtered = 0.0

    def setup(self, run):
        # alpha = 1 - exp(-step/T): the exact discretisation of T y' + y = u, u held over a step.
        if self.time_constant_s != 0.0:
            self.smoothing = 1.0 - math.exp(-run.step_s / self.time_constant_s)

    def step(self, t, inputs, outputs):
        self.filtered += self.smoothing * (float(inputs[0]) - self.filtered)
        q = self.resolution
        # Python's round() rounds half to even; the Rust models round half away from zero.
        outputs[0] = self.filtered if q == 0.0 else q * round_half_away(self.filtered / q)


def round_half_away(x):
    """Rust's f64::round: to the nearest integer, halves away from zero (exactly: a - floor(a)
    is exact for |x| < 2^52, and larger values are integers already)."""
    if not math.isfinite(x):
        return x
    a = abs(x)
    whole = math.floor(a)
    if a - whole >= 0.5:
        whole += 1.0
    return math.copysign(whole, x)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: sensor.py TIME_CONSTANT_S RESOLUTION")
    imp_cosim.main(Sensor(float(sys.argv[1]), float(sys.argv[2])))
