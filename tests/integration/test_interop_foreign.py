"""Systems that other tools published run as shipped, under Jacobi, and match libcosim at the same step.

The material is not ours (``tests/data/foreign/``, origin and licence in ``ORIGIN.md`` there):

- ``dp-ship``: the OSP DP-vessel demo as libcosimpy ships it, five FMI 1.0 FMUs (20-sim and
  others) with component names that are not identifiers (``DP Controller``, ``Reference
  Generator``), closed loops through FMUs that cannot declare their output dependencies, as
  ``SystemStructure.ssd`` and as ``OspSystemStructure.xml`` (variable groups from the
  ``*_OspModelDescription.xml`` files);
- ``crane``: libcosim's SSP demo, a knuckle-boom crane and its controller (FMI 2.0, 20-sim,
  ``<Unknown>`` outputs without ``dependencies``), with a parameter set.

Each runs through ``uuv-cosim run`` exactly as shipped (only the stop time is given: neither file
has one), and every recorded output equals libcosim's (libcosimpy, in its own process) at every
communication point: within 1e-9 of the signal's largest magnitude for the DP vessel; for the
crane, 1e-6 (see ``docs/interop.md``: the difference starts at one ulp and grows with the crane's
stiff dynamics).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import read_signals, run_cli

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("libatomic1", "libtbb12")]

ROOT = Path(__file__).resolve().parents[2]
FOREIGN = ROOT / "tests" / "data" / "foreign"
RUNNERS = Path(__file__).resolve().parent / "interop_runners"

# case: (what we run, what libcosim runs, h, stop, tolerance); libcosim (libcosimpy 0.0.6) refuses the
# dp-ship OspSystemStructure.xml as shipped ("Invalid algorithm choice": it has no <Algorithm>), so our
# run of it is compared with libcosim's run of the same system from its SSD
CASES = {
    "dp-ship-ssp": (FOREIGN / "dp-ship" / "SystemStructure.ssd", FOREIGN / "dp-ship" / "SystemStructure.ssd",
                    0.04, 20.0, 1e-9),
    "dp-ship-osp": (FOREIGN / "dp-ship" / "OspSystemStructure.xml", FOREIGN / "dp-ship" / "SystemStructure.ssd",
                    0.04, 20.0, 1e-9),
    "crane-ssp": (FOREIGN / "crane" / "SystemStructure.ssd", FOREIGN / "crane" / "SystemStructure.ssd",
                  1e-4, 0.5, 1e-6),
}


@pytest.fixture(scope="module", params=list(CASES))
def runs(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    config, reference, h, stop, tol = CASES[request.param]
    out = tmp_path_factory.mktemp(request.param)
    ours = run_cli(["run", str(config), "--stop", repr(stop), "--out", str(out / "ours"), "--no-progress"], cwd=out,
                   timeout=600)
    assert ours.returncode == 0, ours.stderr
    mine = read_signals(out / "ours" / "signals.csv")
    names = [n for n in mine if n != "time"]
    theirs = subprocess.run([sys.executable, str(RUNNERS / "run_libcosim.py"), str(reference), repr(h), repr(stop),
                             str(out / "libcosim.csv"), *names], capture_output=True, text=True, cwd=out,
                            timeout=600, check=False)
    assert theirs.returncode == 0, theirs.stderr
    return mine, read_signals(out / "libcosim.csv"), names, h, stop, tol, ours.stdout + ours.stderr


def test_runs_as_shipped_under_jacobi(runs) -> None:
    mine, _, names, h, stop, _, log = runs
    assert "jacobi" in log and "ok" in log
    assert len(mine["time"]) == round(stop / h) + 1
    assert len(names) >= 9 and any(" " in n.partition(".")[0] for n in names) == ("DP Controller.Controlx" in names)


def test_every_output_matches_libcosim_at_the_same_step(runs) -> None:
    mine, theirs, names, _, _, tol, _ = runs
    np.testing.assert_allclose(theirs["time"], mine["time"], rtol=0, atol=1e-12)
    worst = {}
    for n in names:
        scale = max(float(np.max(np.abs(theirs[n]))), 1e-300)
        worst[n] = float(np.max(np.abs(mine[n] - theirs[n]))) / scale
    assert max(worst.values()) <= tol, sorted(worst.items(), key=lambda kv: -kv[1])[:3]
    # the comparison compares something: the loop is closed and the outputs move
    moving = [n for n in names if np.ptp(theirs[n]) > 0]
    assert len(moving) >= len(names) // 2


def test_the_osp_file_and_the_ssd_give_the_same_system() -> None:
    from orchestration.scenario import load_any
    from orchestration.system import build_system

    osp = build_system(load_any(FOREIGN / "dp-ship" / "OspSystemStructure.xml", stop=20.0), emit_warnings=False)
    ssd = build_system(load_any(FOREIGN / "dp-ship" / "SystemStructure.ssd", stop=20.0), emit_warnings=False)
    assert sorted(map(str, osp.connections)) == sorted(map(str, ssd.connections))
    assert len(osp.connections) == 26 and (osp.h, osp.n_steps) == (ssd.h, ssd.n_steps) == (0.04, 500)


def test_gauss_seidel_runs_the_dp_ship_and_approaches_jacobi_as_h_shrinks() -> None:
    """Under Gauss-Seidel the loops through the FMI 1.0 FMUs (no declared dependencies) are broken by the
    documented rule (a warning names the connections) and the run completes; the gap to Jacobi shrinks
    with h (the table in docs/interop.md)."""
    import warnings

    from orchestration import run
    from orchestration.scenario import load_any

    gaps = []
    for h in (0.04, 0.02):
        runs = {}
        for algorithm in ("jacobi", "gauss-seidel"):
            with warnings.catch_warnings(record=True) as rec:
                warnings.simplefilter("always")
                sc = load_any(FOREIGN / "dp-ship" / "SystemStructure.ssd", step=h, stop=20.0, algorithm=algorithm)
                runs[algorithm] = run(sc, raise_on_fault=True)
            loops = [str(w.message) for w in rec if "algebraic loop" in str(w.message)]
            assert bool(loops) == (algorithm == "gauss-seidel")
        gaps.append(float(np.max(np.abs(runs["jacobi"]["Ship.q[1]"] - runs["gauss-seidel"]["Ship.q[1]"]))))
    assert 0 < gaps[1] < gaps[0] < 0.01 * float(np.ptp(runs["jacobi"]["Ship.q[1]"]))
