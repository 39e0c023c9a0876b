"""Test FMU: Integer and Boolean ports (batched fmi2GetInteger/fmi2GetBoolean paths).

Outputs after each step: ``count`` = number of steps (Integer), ``odd`` = count is odd
(Boolean), ``n_out = n_in + 1`` (Integer) and ``b_out = not b_in`` (Boolean), computed from
the inputs held over the step (no direct feedthrough).
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Integer


class OrchTyped(Fmi2Slave):
    """Counter with Integer/Boolean inputs and outputs."""

    description = "Integer and Boolean ports for orchestration tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.count = 0
        self.odd = False
        self.n_in = 0
        self.b_in = False
        self.n_out = 1
        self.b_out = True
        self.register_variable(Integer("n_in", causality=Fmi2Causality.input, description="integer input"))
        self.register_variable(Boolean("b_in", causality=Fmi2Causality.input, description="boolean input"))
        self.register_variable(Integer("count", causality=Fmi2Causality.output, description="steps"))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output, description="count is odd"))
        self.register_variable(Integer("n_out", causality=Fmi2Causality.output, description="n_in + 1"))
        self.register_variable(Boolean("b_out", causality=Fmi2Causality.output, description="not b_in"))

    def do_step(self, current_time, step_size):
        self.count += 1
        self.odd = self.count % 2 == 1
        # n_out = n_in + 1, b_out = not b_in (inputs held over the step)
        self.n_out = self.n_in + 1
        self.b_out = not self.b_in
        return True

    def to_xml(self, model_options=None):
        """No output depends directly on an input."""
        root = super().to_xml(model_options or {})
        for unknown in root.iter("Unknown"):
            unknown.set("dependencies", "")
        return root
