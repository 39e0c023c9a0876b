"""The MPC's QP matrices built from triplets (components.mpc._Structure._matrices) against their composition
with scipy.sparse's kron, block_diag and stacks (the construction they replace, kept here as the oracle), less
the explicit zeros kron keeps in a block at least half full (``eliminate_zeros``): the same CSC arrays, bit for
bit, so that OSQP is set up on the non-zeros of the QP and nothing else."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from components.mpc import Mpc
from components.params import vehicle_params

PARAMS = vehicle_params("table1")


def _composed(st, s) -> tuple[sp.csc_matrix, sp.csc_matrix]:
    """P and A as the module docstring lays them out, composed block by block."""
    N, nx, S = st.N, 12, st.S
    blocks = [sp.kron(sp.eye(N), sp.diags(s.Q)), sp.csc_matrix(st.P_term), sp.kron(sp.eye(N), sp.diags(st.Rs))]
    if st.ns:
        blocks.append(s.slack_quadratic * sp.eye(st.ns))
    P = sp.block_diag(blocks, format="csc")
    Ax = sp.kron(sp.eye(N + 1), -sp.eye(nx)) + sp.kron(sp.eye(N + 1, k=-1), sp.csc_matrix(st.Ad))
    Bx = sp.kron(sp.vstack([sp.csc_matrix((1, N)), sp.eye(N)]), sp.csc_matrix(st.Bu * S))
    rows = [sp.hstack([Ax, Bx, sp.csc_matrix((nx * (N + 1), st.ns))]),
            sp.hstack([sp.csc_matrix((st.nuv, st.nxv)), sp.eye(st.nuv), sp.csc_matrix((st.nuv, st.ns))])]
    if st.ns:
        sel = sp.kron(sp.hstack([sp.csc_matrix((N, 1)), sp.eye(N)]),
                      sp.csc_matrix(([1.0, 1.0], ([0, 1], [3, 4])), shape=(2, nx)))
        zeros_u, eye_s = sp.csc_matrix((st.ns, st.nuv)), sp.eye(st.ns)
        rows += [sp.hstack([sel, zeros_u, -eye_s]), sp.hstack([sel, zeros_u, eye_s]),
                 sp.hstack([sp.csc_matrix((st.ns, st.nxv)), zeros_u, eye_s])]
    A = sp.vstack(rows, format="csc")
    P.eliminate_zeros()
    A.eliminate_zeros()
    return P, A


def _same(a: sp.csc_matrix, b: sp.csc_matrix) -> None:
    assert a.shape == b.shape
    for name in ("indptr", "indices", "data"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name


@pytest.mark.parametrize("settings", [
    {},                                                        # S1's MPC (tilt limit, N = 30)
    {"tilt_limit": None},
    {"horizon": 5, "Ts": 0.1},
    {"Q": (4, 4, 4, 2, 2, 2, 2, 2, 0, 0.2, 0.2, 0.2), "R": (2e-4, 1e-4, 2e-4, 3e-4)},   # Q zeros: no entries
    {"operating_point": "steady"},
])
@pytest.mark.parametrize("psi_ref", [0.0, 0.9])
def test_triplets_equal_the_composition(settings, psi_ref):
    opts = {"horizon": 30, "Ts": 0.05, "tilt_limit": 0.35, **settings}
    mpc = Mpc(PARAMS, **opts)
    nu = PARAMS.hover_nu * np.array([1.3, 1.1, 1.3, 1.1]) if opts.get("operating_point") == "steady" else None
    st = mpc.structure(opts["Ts"], psi_ref=psi_ref, nu=nu)
    P, A = st._matrices(mpc.settings)
    P0, A0 = _composed(st, mpc.settings)
    _same(P, P0)
    _same(A, A0)
    _same(st.qp.P, P0)        # what OSQP was set up with
    _same(st.qp.A, A0)
