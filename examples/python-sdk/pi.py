"""The PI of section 5.4.2.2 as a participant, with the Python SDK: `pi.py KP KI TAU_S`
(scenarios/systems/python-pi.toml). Evaluated in the order of docs/controllers.md ("Exact
evaluation order"), so its commands equal the built-in `pid` kind's bit for bit."""

import sys

import imp_cosim


class PI:
    ports = [
        imp_cosim.input("reference", unit="1"),
        imp_cosim.input("velocity", unit="1"),
        imp_cosim.output("command", unit="1", feedthrough=True),
    ]

    def __init__(self, kp, ki, tau_s):
        self.kp, self.ki, self.tau_s, self.integral = kp, ki, tau_s, 0.0

    def setup(self, run):
        self.ki_dt = self.ki * (run.step_s / self.tau_s)  # Ki * dt_nd, time in units of tau

    def step(self, t, inputs, outputs):
        r, y = float(inputs[0]), float(inputs[1])
        outputs[0] = self.integral + (self.kp * r + (-self.kp) * y)
        self.integral = self.integral + (self.ki_dt * r + (-self.ki_dt) * y)


if __name__ == "__main__":
    imp_cosim.main(PI(*map(float, sys.argv[1:4])))
