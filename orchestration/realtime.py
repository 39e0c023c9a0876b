"""Real-time pacing of the master: base step k ends no earlier than its wall-clock deadline.

A :class:`RealTimePacer` is a step observer: the execution calls :meth:`~RealTimePacer.start` just
before the first base step and :meth:`~RealTimePacer.after_step` after each step ``k`` (its outputs
recorded, before the next one). With base step ``h`` (s of simulated time), real-time factor ``F``
(``F = 10``: ten times faster than real time) and ``T0`` the ``time.perf_counter()`` reading at the
start, the deadline of step ``k`` (``k = 0..N-1``) is

    d_k = T0 + (k + 1) h / F

a monotonic schedule computed from the integer step count, so sleeping late never drifts the ones that
follow: a late step eats into the slack of the next ones and the run catches up when it can. Its
**lateness** is ``l_k = c_k - d_k``, ``c_k`` the time at which step ``k`` finished its work (before any
sleep; negative = slack); step ``k`` **overruns** when ``l_k > 0``. After the work, the pacer sleeps
until ``d_k`` (``time.sleep``, whose wake-up is late by the OS timer slack, typically 0.05-0.1 ms on
Linux, never early), so the stepping phase of a run that keeps up lasts ``N h / F`` plus one wake-up.

:meth:`~RealTimePacer.summary` gives the statistics the manifest stores under ``"real_time"``: factor,
period ``h / F``, wall time of the stepping phase, median, 99th percentile and maximum lateness, the
number and fraction of overruns. Overruns alone are not failure: an MPC that re-solves every fifth
step may take longer than one period on those steps and win the time back on the others (soft real
time). The run **did not keep up** when it fell more than ``warn_behind`` seconds (default 0.5 s)
behind its schedule at some step (the last one included); :meth:`~RealTimePacer.warnings` then
gives one line to warn with (:class:`RealTimeWarning`), and a :class:`RealTimeWarning` is also issued
while running, once, the first time a step ends more than ``warn_behind`` after its deadline.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
import warnings
from collections.abc import Iterator
from typing import Any

import numpy as np

from .checks import is_positive_number

__all__ = ["RealTimePacer", "RealTimeWarning", "factor_argument", "warnings_as_lines"]


class RealTimeWarning(UserWarning):
    """The master could not keep up with the wall-clock schedule of ``--real-time``."""


class RealTimePacer:
    """Paces base steps to wall-clock deadlines ``T0 + (k + 1) h / factor`` and records their lateness.

    Parameters
    ----------
    factor : float
        Simulated seconds per wall-clock second (> 0): 1 = real time, 10 = ten times faster.
    warn_behind : float
        s: a step that ends later than this after its deadline means the run did not keep up (one
        :class:`RealTimeWarning` at once, one at the end).
    clock, sleep : callables, optional
        ``time.perf_counter`` and ``time.sleep`` (tests inject fakes).
    """

    def __init__(self, factor: float = 1.0, *, warn_behind: float = 0.5, clock: Any = None,
                 sleep: Any = None) -> None:
        factor = float(factor)
        if not is_positive_number(factor):
            raise ValueError(f"real-time factor must be a finite number > 0, got {factor!r}")
        self.factor = factor
        self.warn_behind = float(warn_behind)
        self._clock = clock or time.perf_counter
        self._sleep = sleep or time.sleep
        self.period = math.nan
        self.t_wall0 = math.nan
        self.t_end = math.nan
        self.lateness = np.empty(0)
        self.steps = 0
        self._warned = False

    def start(self, h: float, n_steps: int) -> None:
        """Begin the schedule now: ``h`` base step (s simulated), ``n_steps`` steps planned."""
        self.period = float(h) / self.factor
        self.lateness = np.full(int(n_steps), np.nan)
        self.steps = 0
        self._warned = False
        self.t_wall0 = self.t_end = self._clock()

    def after_step(self, k: int) -> None:
        """Step ``k`` finished its work: record its lateness, then sleep until its deadline."""
        # d_k = T0 + (k + 1) h / F, from the step count (no accumulated sum)
        deadline = self.t_wall0 + (k + 1) * self.period
        now = self._clock()
        late = now - deadline
        self.lateness[k] = late
        self.steps = k + 1
        if late < 0.0:
            self._sleep(-late)
            now = self._clock()
        elif not self._warned and late > self.warn_behind:
            self._warned = True
            warnings.warn(f"real-time x{self.factor:g}: step {k} ended {late:.3g} s after its deadline "
                          f"({late / self.period:.3g} periods of {self.period * 1e3:.3g} ms); the run is falling "
                          "behind", RealTimeWarning, stacklevel=2)
        self.t_end = now

    def summary(self) -> dict[str, Any]:
        """Statistics of the steps done (s): the manifest's ``"real_time"`` entry."""
        done = self.lateness[:self.steps]
        n = int(done.size)
        overruns = int(np.count_nonzero(done > 0.0))
        stat = (lambda f: float(f(done))) if n else (lambda f: math.nan)
        return {
            "factor": self.factor,
            "period_s": self.period,
            "steps": n,
            "stepping_wall_time_s": float(self.t_end - self.t_wall0) if n else 0.0,
            "scheduled_wall_time_s": n * self.period if n else 0.0,
            "lateness_median_s": stat(np.median),
            "lateness_p99_s": stat(lambda a: np.percentile(a, 99)),
            "lateness_max_s": stat(np.max),
            "overruns": overruns,
            "overrun_fraction": overruns / n if n else 0.0,
            "kept_up": not self.warnings(),
        }

    def finish(self, manifest: dict[str, Any]) -> None:
        """Store :meth:`summary` in ``manifest["real_time"]``; warn (and list in the manifest) if not kept up."""
        manifest["real_time"] = self.summary()
        lines = self.warnings()
        if lines:
            manifest["warnings"] = [*manifest.get("warnings", []), *lines]
        for line in lines:
            warnings.warn(line, RealTimeWarning, stacklevel=3)

    def warnings(self) -> list[str]:
        """One line when the run could not keep up with the schedule, else none."""
        n = self.steps
        if not n:
            return []
        worst = float(np.max(self.lateness[:n]))
        if worst <= self.warn_behind:
            return []
        overruns = int(np.count_nonzero(self.lateness[:n] > 0.0))
        took, due = self.t_end - self.t_wall0, n * self.period
        whole = (f"the stepping took {took:.3f} s instead of {due:.3f} s" if took - due > 5e-4 else
                 f"the stepping as a whole kept to its {due:.3f} s (the late steps caught up)")
        return [f"real-time x{self.factor:g} not kept up: {overruns} of {n} steps overran their deadline "
                f"(worst {worst:.3g} s late, period {self.period * 1e3:.3g} ms); {whole}"]


MIN_FACTOR = 1e-6
"""The slowest pace ``--real-time`` takes (a million times slower than real time: a 10 ms step every 2.8 h); a
factor of 1e-300 would ask for sleeps beyond what the clock can count."""


def factor_argument(text: str) -> float:
    """argparse type of ``--real-time FACTOR``: a finite number >= :data:`MIN_FACTOR`."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not is_positive_number(value) or value < MIN_FACTOR:
        raise argparse.ArgumentTypeError(f"the real-time factor must be a number >= {MIN_FACTOR:g} (10 = ten times "
                                         f"faster than real time, 0.1 ten times slower), got {text!r}")
    return value


@contextlib.contextmanager
def warnings_as_lines() -> Iterator[None]:
    """Within: each :class:`RealTimeWarning` and :class:`~orchestration.errors.ScenarioWarning` is printed
    at once to stderr as one ``warning: ...`` line (the command line's form; no source line of ours)."""
    from .errors import ScenarioWarning, printable

    previous = warnings.showwarning

    def show(message: Any, category: type[Warning], filename: str, lineno: int, file: Any = None,
             line: Any = None) -> None:
        if issubclass(category, RealTimeWarning | ScenarioWarning):
            print(f"warning: {printable(str(message))}", file=sys.stderr, flush=True)
        else:
            previous(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.simplefilter("always", RealTimeWarning)
        warnings.showwarning = show
        yield
