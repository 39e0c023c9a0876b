"""Test FMU: discrete accumulator without direct feedthrough.

Over a communication step of size ``h`` with the input ``u`` held:

    x(t + h) = a x(t) + b h u(t)

The output ``x`` depends only on the state, and the model description says so
(``dependencies=""``), so a master may break an algebraic loop at this FMU.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class OrchIntegrator(Fmi2Slave):
    """Accumulator ``x <- a x + b h u`` with output ``x`` (no feedthrough)."""

    description = "Discrete accumulator x <- a*x + b*h*u, output x, no feedthrough"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a = 1.0
        self.b = 1.0
        self.x0 = 0.0
        self.u = 0.0
        self.x = 0.0
        self.steps = 0.0
        for name, desc in (("a", "state multiplier"), ("b", "input gain, 1/s"), ("x0", "initial state")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=desc))
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="input"))
        self.register_variable(Real("x", causality=Fmi2Causality.output, description="state"))
        self.register_variable(Real("steps", causality=Fmi2Causality.output,
                                    description="number of do_step calls"))
        self.register_variable(Real("last_h", causality=Fmi2Causality.output,
                                    description="last communication step size, s",
                                    getter=lambda: self._last_h))
        self._last_h = 0.0

    def exit_initialization_mode(self):
        self.x = self.x0

    def do_step(self, current_time, step_size):
        # x(t + h) = a x(t) + b h u(t)
        self.x = self.a * self.x + self.b * step_size * self.u
        self.steps += 1.0
        self._last_h = step_size
        return True

    def to_xml(self, model_options=None):
        """Declare that no output depends directly on an input (``dependencies=""``)."""
        root = super().to_xml(model_options or {})
        for unknown in root.iter("Unknown"):
            unknown.set("dependencies", "")
        return root
