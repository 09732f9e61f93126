"""A PI speed controller as an FMI 2.0 co-simulation FMU (built by pythonfmu): each doStep of
length h reads measurement, with e = setpoint - measurement sets
actuation = proportional_gain e + integral and then integral <- integral + integral_gain h e.
actuation changes only in doStep."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

# pythonfmu writes no units; build_system.py adds these to modelDescription.xml.
UNITS = {
    "setpoint": "m/s",
    "proportional_gain": "V.s/m",
    "integral_gain": "V/m",
    "measurement": "m/s",
    "actuation": "V",
    "integral": "V",
}


class PiSpeedController(Fmi2Slave):
    author = "imp-cosim"
    description = "PI speed controller, no limits"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.setpoint = 1.0
        self.proportional_gain = 0.8
        self.integral_gain = 3.0
        self.measurement = 0.0
        self.actuation = 0.0
        self.integral = 0.0
        self.register_variable(Real("setpoint", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("proportional_gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("integral_gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("measurement", causality=Fmi2Causality.input))
        self.register_variable(Real("actuation", causality=Fmi2Causality.output))
        self.register_variable(Real("integral", causality=Fmi2Causality.local))

    def do_step(self, current_time, step_size):
        error = self.setpoint - self.measurement
        self.actuation = self.proportional_gain * error + self.integral
        self.integral += self.integral_gain * step_size * error
        return True
