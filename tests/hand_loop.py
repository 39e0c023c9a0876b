"""The S1 loop of five FMUs (plant, disturbance, observer, reference, MPC) stepped by hand, for the tests
that compare it with the component loop (``components.closed_loop.simulate``).

:func:`step_by_hand` runs Gauss-Seidel in the order of ``closed_loop.simulate``, per step k
(t_k -> t_k+1): plant (inputs: command and disturbance at t_k), disturbance, observer (inputs: plant
state at t_k+1 and omega_applied over the step), reference, MPC (inputs: estimate and reference at
t_k+1). The orchestrator's Gauss-Seidel master derives the same order from the declared dependencies,
except that it steps the input-less Disturbance first (then the plant sees d(t_k+1) over [t_k, t_k+1]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from helpers import CONTROLLER_INPUTS, DHAT, DISTURBANCE, MEASUREMENT, OMEGA, REF, STATE, XHAT


def close(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| / (1 + |b|)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


@dataclass(frozen=True)
class HandLoop:
    """What :func:`step_by_hand` recorded over n steps."""

    x: np.ndarray         #: (n + 1, 12) plant state at t_k
    estimate: np.ndarray  #: (n + 1, 18) observer outputs xhat, dhat at t_k
    applied: np.ndarray   #: (n, 4) rotor speeds the plant applied over [t_k, t_k+1], rad/s
    command: np.ndarray   #: (n + 1, 4) MPC command at t_k, rad/s


def step_by_hand(plant: Any, dist: Any, obs: Any, ref: Any, mpc: Any, n: int, h: float) -> HandLoop:
    """Step five initialised conftest ``FmuInstance`` s ``n`` times of ``h`` s in the module's order."""
    p_in = plant.vrs([*OMEGA, *DISTURBANCE])
    p_out = plant.vrs([*MEASUREMENT, *(f"omega_applied[{i}]" for i in range(1, 5))])
    p_state, d_out = plant.vrs(STATE), dist.vrs(DISTURBANCE)
    o_in, o_out = obs.vrs(MEASUREMENT + OMEGA), obs.vrs(XHAT + DHAT)
    r_out = ref.vrs(REF)
    m_in, m_out = mpc.vrs(CONTROLLER_INPUTS), mpc.vrs(OMEGA)
    x, est = np.empty((n + 1, 12)), np.empty((n + 1, 18))
    applied, commands = np.empty((n, 4)), np.empty((n + 1, 4))
    x[0], est[0] = plant.fmu.getReal(p_state), obs.fmu.getReal(o_out)
    command, disturbance = mpc.fmu.getReal(m_out), dist.fmu.getReal(d_out)
    commands[0] = command
    for k in range(n):
        t = k * h
        plant.fmu.setReal(p_in, list(command) + list(disturbance))
        plant.fmu.doStep(t, h)
        dist.fmu.doStep(t, h)
        disturbance = dist.fmu.getReal(d_out)
        measured = plant.fmu.getReal(p_out)
        applied[k] = measured[6:10]
        obs.fmu.setReal(o_in, measured)
        obs.fmu.doStep(t, h)
        ref.fmu.doStep(t, h)
        estimate = obs.fmu.getReal(o_out)
        mpc.fmu.setReal(m_in, list(estimate) + list(ref.fmu.getReal(r_out)))
        mpc.fmu.doStep(t, h)
        command = mpc.fmu.getReal(m_out)
        x[k + 1], est[k + 1], commands[k + 1] = plant.fmu.getReal(p_state), estimate, command
    return HandLoop(x, est, applied, commands)
