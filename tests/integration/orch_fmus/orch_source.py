"""Test FMU: signal source ``y = A sin(w t) + c t`` at the communication point.

After a step to ``t + h`` the output is the value at ``t + h``; at initialisation
it is the value at the start time. No inputs.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class OrchSource(Fmi2Slave):
    """Source ``y(t) = amp sin(w t) + slope t`` (no inputs)."""

    description = "Signal source y = amp*sin(w*t) + slope*t"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.amp = 1.0
        self.w = 1.0
        self.slope = 0.0
        self.t = 0.0
        for name, desc in (("amp", "amplitude"), ("w", "angular frequency, rad/s"), ("slope", "slope, 1/s")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=desc))
        # y(t) = amp sin(w t) + slope t
        self.register_variable(Real("y", causality=Fmi2Causality.output, description="signal",
                                    getter=lambda: self.amp * math.sin(self.w * self.t) + self.slope * self.t))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = start_time

    def do_step(self, current_time, step_size):
        self.t = current_time + step_size
        return True

    def to_xml(self, model_options=None):
        """Declare that the output depends on no input (it has none)."""
        root = super().to_xml(model_options or {})
        for unknown in root.iter("Unknown"):
            unknown.set("dependencies", "")
        return root
