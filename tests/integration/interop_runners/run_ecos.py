"""Run an SSP in ecos through ecospy and write the trajectory as CSV.

usage: python run_ecos.py SSP STEP STOP PARAMETER_SET OUT.csv comp.var [comp.var ...]

SSP is an ``.ssp`` archive or a folder holding ``SystemStructure.ssd``. ecos applies a named
parameter set only when told to (``init(parameter_set=...)``); pass the name the exporter wrote
(``-`` for none). The named Real (or Integer, Boolean) variables are read after initialisation and after every step
(``ecos_simulation_get_real`` on ``component::variable``); the CSV has a header
``time,comp.var,...`` and one row per communication point, with ``t = k h`` from the step count
(ecos's own clock is a running sum). Exit status 0 on success, 3 when ecos reports a failure.
"""

from __future__ import annotations

import csv
import sys

from _scratch import exit_clean, scratch


def _getter(sim: object, identifier: str) -> object:
    """``sim.get_real`` or, for an Integer or Boolean variable, ``get_integer`` / ``get_bool``."""
    for getter in (sim.get_real, sim.get_integer, sim.get_bool):
        try:
            getter(identifier)
        except Exception:  # ecospy raises plain Exception: "No real property ... found!"
            continue
        return getter
    raise KeyError(f"no Real, Integer or Boolean variable {identifier}")


def main(argv: list[str]) -> int:
    with scratch() as folder:  # ecos's copies of the SSP and its FMUs go there and are removed with it
        try:
            status = run(argv)
        except Exception as exc:  # ecospy raises plain Exception with ecos's last error message
            print(f"ecos failed: {exc}", file=sys.stderr)
            status = 3
        exit_clean(folder, status)
    return status


def run(argv: list[str]) -> int:
    """The run (see the module docstring); returns the exit status."""
    ssp, step, stop, pset, out, names = argv[0], float(argv[1]), float(argv[2]), argv[3], argv[4], argv[5:]
    from ecospy import EcosSimulation
    from ecospy.lib import EcosLib

    EcosLib.set_log_level("warn")
    n_steps = round(stop / step)
    sim = EcosSimulation(step_size=step, ssp_path=ssp)
    ids = [name.replace(".", "::", 1) for name in names]
    sim.init(0, None if pset == "-" else pset)
    getters = [_getter(sim, i) for i in ids]
    rows = [[0.0, *(g(i) for g, i in zip(getters, ids, strict=True))]]
    for k in range(1, n_steps + 1):
        sim.step(1)
        rows.append([k * step, *(g(i) for g, i in zip(getters, ids, strict=True))])
    sim.terminate()
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *names])
        for row in rows:
            w.writerow([repr(x) for x in row])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
