"""Manipulators: scheduled changes of inputs and tunable parameters during a run.

An event ``at t_e set component.variable = value`` takes effect at the first communication
point ``t_k >= t_e`` (``k = ceil((t_e - t0) / h)``, up to 1e-9 of a step): the value is set
before any component steps at ``k``, so a component stepping from ``t_k`` uses it. The
targets are checked at load (:func:`orchestration.system.build_system`): unconnected
inputs or tunable parameters only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from .slave import Slave
from .system import ScheduledSet

__all__ = ["EventSchedule"]


class EventSchedule:
    """Scheduled sets, grouped by base step.

    Parameters
    ----------
    events : sequence of ScheduledSet
    t0, h : float
        Start time and base step, s.
    """

    def __init__(self, events: Sequence[ScheduledSet], t0: float, h: float) -> None:
        self.by_step: dict[int, list[ScheduledSet]] = {}
        for ev in events:
            # k = ceil((t_e - t0) / h), tolerant to the rounding of decimal times
            k = max(0, math.ceil((ev.time - t0) / h - 1e-9))
            self.by_step.setdefault(k, []).append(ev)
        self.steps = frozenset(self.by_step)

    def apply(self, k: int, slaves: Mapping[str, Slave]) -> None:
        """Set every value scheduled for base step ``k``."""
        for ev in self.by_step.get(k, ()):
            slaves[ev.ref.component].set_values([ev.ref.variable], [ev.value])
