"""The MPC drives osqp's compiled module without osqp's Python interface (components.mpc._Osqp, issue 13: no
scipy.sparse and no jinja2 on a run's path): the same solves, bit for bit, as through ``osqp.OSQP`` with scipy's
CSC matrices, and the MPC's CSC arrays equal scipy's for the same triplets."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from components import mpc as mpc_module
from components.mpc import Mpc, _Csc
from components.params import vehicle_params

ROOT = Path(__file__).resolve().parents[2]

# a closed loop of 60 solves (a crude double integrator of the commanded rotor input), hashed: commands, plans,
# statuses and iteration counts
SOLVES = """
import hashlib, sys
import numpy as np
from components.mpc import Mpc
from components.params import vehicle_params

def digest(settings):
    mpc = Mpc(vehicle_params("table1"), **settings)
    h, x = hashlib.sha256(), np.zeros(12)
    for k in range(60):
        r = mpc.solve(x, np.full(6, 0.01 * (k % 7)), np.array([1.0, 0.5, -0.5, 0.2]), np.zeros(4), np.zeros(4))
        for part in (r.nu, r.plan, np.array([int(r.status), r.iterations], dtype=np.int64)):
            h.update(np.ascontiguousarray(part).tobytes())
        x = x + 0.05 * np.r_[np.zeros(6), (r.nu[:3] - r.nu[3]) / 2e3, np.zeros(3)]
    return h.hexdigest()
"""
CASES = [{"horizon": 30, "Ts": 0.05, "tilt_limit": 0.35}, {"horizon": 8, "Ts": 0.1, "tilt_limit": None},
         {"horizon": 10, "operating_point": "steady"}]


def _digests(prelude: str) -> list[str]:
    """The digests of CASES in a fresh process (its BLAS and design state as any run's, whatever this process's
    earlier tests did: the designs' last bits depend on the BLAS threads), after ``prelude``; then its answers
    on what it imported and on the path taken."""
    probe = prelude + SOLVES + (f"print(*[digest(c) for c in {CASES!r}])\n"
                                "print(sorted(set(sys.modules) & {'scipy.sparse', 'jinja2', 'osqp.interface'}))\n"
                                "from components import mpc; print(mpc._osqp().ext is not None)\n")
    # the design cache off: the designs computed (scipy.linalg imported), whatever earlier runs left
    env = {**os.environ, "UUV_COSIM_DESIGN_CACHE": "off"}
    proc = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.splitlines()


def test_solves_without_scipy_equal_those_through_osqps_interface() -> None:
    digests, modules, direct = _digests("")
    assert modules == "[]"          # neither scipy.sparse nor jinja2 imported by the MPC's set-up and solves
    assert direct == "True"
    interface = "from components import mpc as m; m._OSQP = m._Osqp(direct=False)\n"  # osqp.OSQP().setup, scipy CSC
    oracle, _, direct = _digests(interface)
    assert direct == "False" and digests.split() == oracle.split()
    sparse = "import scipy.sparse\n"  # direct, with scipy.sparse imported (its own CSC matrices handed over)
    again, modules, direct = _digests(sparse)
    assert "scipy.sparse" in modules and direct == "True" and again.split() == oracle.split()


def test_interface_path_is_osqps_own(monkeypatch: pytest.MonkeyPatch) -> None:
    """direct=False: the structure's solver is an osqp.OSQP (the oracle above is not the direct path again)."""
    import osqp

    monkeypatch.setattr(mpc_module, "_OSQP", mpc_module._Osqp(direct=False))
    st = Mpc(vehicle_params("table1"), horizon=5).structure(0.05, psi_ref=0.0)
    assert isinstance(st.solver, osqp.OSQP) and st.core is st.solver._solver
    monkeypatch.setattr(mpc_module, "_OSQP", mpc_module._Osqp(direct=True))
    st = Mpc(vehicle_params("table1"), horizon=5).structure(0.05, psi_ref=0.0)
    assert st.solver is None and st.core is not None


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_csc_arrays_equal_scipys(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (37, 29)
    flat = rng.choice(shape[0] * shape[1], size=300, replace=False)   # no position twice
    rows, cols = (flat // shape[1]).astype(np.int64), (flat % shape[1]).astype(np.int64)
    vals = np.where(rng.random(300) < 0.2, 0.0, rng.standard_normal(300))   # explicit zeros kept
    ours = _Csc.from_triplets(rows, cols, vals, shape)
    ref = sp.csc_matrix((vals, (rows, cols)), shape=shape)
    assert ours.shape == ref.shape and ours.nnz == ref.nnz
    for name in ("indptr", "indices", "data"):
        x, y = getattr(ours, name), getattr(ref, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name
    np.testing.assert_array_equal(ours.toarray(), ref.toarray())
    assert ours.scipy().nnz == ref.nnz and (ours.scipy() != ref).nnz == 0


def test_triu_of_a_symmetric_matrix_equals_scipys() -> None:
    rng = np.random.default_rng(5)
    dense = rng.standard_normal((20, 20)) * (rng.random((20, 20)) < 0.3)
    dense = dense + dense.T
    r, c = np.nonzero(dense)
    ours = _Csc.from_triplets(r.astype(np.int64), c.astype(np.int64), dense[r, c], dense.shape).triu()
    want = sp.triu(sp.csc_matrix(dense), format="csc")
    for name in ("indptr", "indices", "data"):
        assert getattr(ours, name).tobytes() == getattr(want, name).tobytes(), name
    np.testing.assert_array_equal(ours.toarray(), np.triu(dense))
