"""The built-in discrete PI (docs/controllers.md, "Exact evaluation order") as an FMI 2.0
co-simulation FMU, built by pythonfmu: each doStep reads reference r and velocity y and sets
command u_k = min(max(I + (kp r + (-kp) y), command_min), command_max), then updates
I <- I + ((ki dt_nd) r + (-(ki dt_nd)) y) unless u_k is beyond the anti-windup limits and the
update pushes it further out.

Fault injection for the import tests: `fail_at_tick` = k >= 0 makes the k-th doStep raise
(pythonfmu returns fmi2Fatal); `fail_at_start` = 1 makes fmi2ExitInitializationMode fail.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class PiController(Fmi2Slave):
    author = "imp-cosim"
    description = "discrete PI with conditional-integration anti-windup"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.kp = 0.12
        self.ki = 0.8
        self.dt_nd = 0.016
        self.command_min = 0.0
        self.command_max = 1.0
        self.anti_windup_min = 0.0
        self.anti_windup_max = 1.0
        self.fail_at_tick = -1
        self.fail_at_start = 0
        self.reference = 0.0
        self.velocity = 0.0
        self.command = 0.0
        self.integral = 0.0
        self.ticks = 0
        for name in ["kp", "ki", "dt_nd", "command_min", "command_max", "anti_windup_min", "anti_windup_max"]:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        for name in ["fail_at_tick", "fail_at_start"]:
            self.register_variable(Integer(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        for name in ["reference", "velocity"]:
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(Real("command", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        if self.fail_at_start:
            raise RuntimeError("fail_at_start is set")

    def do_step(self, current_time, step_size):
        if self.ticks == self.fail_at_tick:
            raise RuntimeError(f"fail_at_tick = {self.ticks}")
        self.ticks += 1
        r, y = self.reference, self.velocity
        u = self.integral + (self.kp * r + (-self.kp) * y)
        gain = self.ki * self.dt_nd
        following = self.integral + (gain * r + (-gain) * y)
        push = following - self.integral
        if not ((u > self.anti_windup_max and push > 0.0) or (u < self.anti_windup_min and push < 0.0)):
            self.integral = following
        self.command = min(max(u, self.command_min), self.command_max)
        return True
