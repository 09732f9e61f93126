"""A first-order lag as an FMI 2.0 co-simulation FMU (built by pythonfmu): each doStep of
length h advances speed <- speed + h (gain drive - speed) / time_constant with the drive set
before the step (explicit Euler over the communication step). speed is a state: it changes
only in doStep."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

# pythonfmu writes no units; build_system.py adds these to modelDescription.xml.
UNITS = {"gain": "m/(s.V)", "time_constant": "s", "drive": "V", "speed": "m/s"}


class FirstOrderPlant(Fmi2Slave):
    author = "imp-cosim"
    description = "first-order lag, explicit Euler over the communication step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 2.0
        self.time_constant = 0.25
        self.drive = 0.0
        self.speed = 0.0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("time_constant", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("drive", causality=Fmi2Causality.input))
        self.register_variable(Real("speed", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.speed += step_size * (self.gain * self.drive - self.speed) / self.time_constant
        return True
