"""The PI of tests/fmu-src/pi_controller.c as a pythonfmu FMU (FMI 2.0 co-simulation),
for gradbed's tests: `python3 -m pythonfmu build -f speed_pi.py` packs it as
SpeedPI.fmu. Its variables are named as gradbed's quantities, so it needs no mapping
file: inputs speed_mps and reference_mps, outputs pedal and brake. The same operations
in the same order as the C (and the tests' Rust twin), so its trace is theirs, bit for
bit."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class SpeedPI(Fmi2Slave):
    """e = reference - speed; integral = integral + e h; u = kp e + ki integral;
    pedal = min(u, 1) if u > 0 else 0; brake = min(-u, 1) if u < 0 else 0."""

    author = "gradbed"
    description = "PI speed controller (gradbed test)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.speed_mps = 0.0
        self.reference_mps = 0.0
        self.kp = 0.5
        self.ki = 0.1
        self.integral = 0.0
        self.pedal = 0.0
        self.brake = 0.0
        self.register_variable(Real("speed_mps", causality=Fmi2Causality.input))
        self.register_variable(Real("reference_mps", causality=Fmi2Causality.input))
        self.register_variable(Real("kp", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("ki", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("pedal", causality=Fmi2Causality.output))
        self.register_variable(Real("brake", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        e = self.reference_mps - self.speed_mps
        self.integral = self.integral + e * step_size
        u = self.kp * e + self.ki * self.integral
        self.pedal = (u if u < 1.0 else 1.0) if u > 0.0 else 0.0
        self.brake = (-u if -u < 1.0 else 1.0) if u < 0.0 else 0.0
        return True
