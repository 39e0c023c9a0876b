"""Test FMU: static gain with direct feedthrough, ``y = k * u``.

The output is computed when it is read, so it always reflects the input last set
(FMI 2.0 direct feedthrough). The model structure declares no dependencies, so a
master must assume that ``y`` depends on ``u``.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class OrchGain(Fmi2Slave):
    """Static gain ``y = k u`` (1 input, 1 output, 1 parameter)."""

    description = "Static gain y = k*u with direct feedthrough (orchestration tests)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.u = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable, description="gain"))
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="input"))
        # y = k u, evaluated on every get (direct feedthrough)
        self.register_variable(Real("y", causality=Fmi2Causality.output, description="output",
                                    getter=lambda: self.k * self.u))

    def do_step(self, current_time, step_size):
        return True
