"""Linear MPC of the UUV on OSQP (DESIGN.md section 4).

Prediction model: the linearisation of :mod:`components.linearization` at the reference yaw, at hover
or (``operating_point = 'steady'``) at the steady-flight rotor input of the current target (its thrust
on the tilt gain, its rotor speeds in the gyroscopic coupling), discretised with a zero-order hold at
the MPC step Ts::

    x_{k+1} = Ad x_k + Bu u_k + Gd dhat          (u = delta-nu, rad²/s²; Gd dhat only in mode 'model')

QP, set up once per (Ts, linearisation yaw, operating point), cached, and updated each solve (q, l, u
only: one product each with maps made at set-up), warm started:

    min  Σ_{k=0}^{N-1} ½|x_k - xr_k|²_Q + ½|u_k - ur_k|²_R + ½|x_N - xr_N|²_P + Σ (ρ1 s + ½ ρ2 s²)
    s.t. x_0 = xhat,  x_{k+1} = Ad x_k + Bu u_k + c,  u_min <= u_k <= u_max,
         |phi_k| <= tilt_limit + s_k^phi,  |theta_k| <= tilt_limit + s_k^theta,  s >= 0   (k = 1..N)

with P the DARE solution of (Ad, Bu, Q, R) (so that with no active constraint the first move is the
infinite-horizon LQR move -K (x_0 - xr_0)). Rotor limits Ω in [-omega_max, omega_max] are the box
nu in [-omega_max², omega_max²], shifted by nu0.

Decision vector layout (OSQP docs/examples/mpc.rst)::

    z = [x_0, ..., x_N  (12 (N+1)) | w_0, ..., w_{N-1}  (4 N) | s_1^phi, s_1^theta, ..., s_N^theta  (2 N)]

where w_k = u_k / S is the input scaled by S = omega_max² (rad²/s²), so that all decision variables
are of order one (delta-nu is in the hundreds, the states near one): OSQP converges in far fewer
iterations. The QP in z is the QP above with Bu -> Bu S, R -> R S², box -> box / S.

Constraint rows: 12 (N+1) dynamics equalities, 4 N input boxes, then (with a tilt limit) 2 N rows
phi/theta_k - s <= limit, 2 N rows phi/theta_k + s >= -limit, 2 N rows s >= 0.

Reference preview: the reference position, velocity and acceleration at the current time are
extrapolated over the horizon (p + v t + a t²/2, v + a t, a), or an explicit preview is passed, or
(``Mpc(reference=...)`` and ``step(..., t=)``) the trajectory description is evaluated over the horizon.
The stage targets (xr_k, ur_k) are the steady-flight point of the linear model for that acceleration:
tilt from the horizontal rows, delta-nu from the heave and rotational rows (minus dhat in mode
'model', so that the target is offset-free).

Compensation modes: 'model' (dhat in the prediction and the targets), 'feedforward' (the paper's:
nominal MPC, then dnu += -B_m^-1 dhat_m on the matched channels w' p' q' r'; the box is shifted so
that the sum stays within the limits), 'none'.

Failures never raise: on a non-finite input, a solver error, infeasibility, or the iteration or time
limit, the command is the shifted last accepted plan (or hover once it runs out) and the status says so.
"""

from __future__ import annotations

import _imp
import difflib
import importlib.machinery
import importlib.util
import math
import os
import re
import sys
import time
import types
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .errors import InputError, ParameterError
from .linearization import discretize, hover_linearization, operating_point
from .lti_design import dare
from .params import VehicleParams

if TYPE_CHECKING:  # annotations only: the MPC evaluates whatever reference it is given
    import scipy.sparse as sp

    from .reference import Reference

__all__ = ["MODES", "Mpc", "MpcResult", "MpcSettings", "MpcStatus", "QpData"]

Vec = NDArray[np.float64]
MODES = ("model", "feedforward", "none")
OPERATING_POINTS = ("hover", "steady")
_INPUTS = (("xhat", 12), ("dhat", 6), ("ref_pos", 4), ("ref_vel", 4), ("ref_acc", 4))
# layout of the input buffer: [xhat (12), ref_pos, ref_vel, ref_acc (4 each), dhat (6)] (slices in _INPUTS order)
_INPUT_SLICES = (slice(0, 12), slice(24, 30), slice(12, 16), slice(16, 20), slice(20, 24))


class MpcStatus(IntEnum):
    """Status output of the MPC (0 is a normal solve; >= 2 means the safe command was used)."""

    SOLVED = 0
    """OSQP solved to the requested tolerances."""
    SOLVED_INACCURATE = 1
    """OSQP solved to relaxed tolerances; the solution is used."""
    MAX_ITER = 2
    """Iteration limit reached: safe command."""
    TIME_LIMIT = 3
    """Time limit reached: safe command."""
    INFEASIBLE = 4
    """Primal or dual infeasible (should not happen with soft tilt limits): safe command."""
    SOLVER_ERROR = 5
    """OSQP raised or returned a non-finite solution: safe command."""
    BAD_INPUT = 6
    """A non-finite input (xhat, dhat or reference): safe command."""


_STATUS_OF = {
    "OSQP_SOLVED": MpcStatus.SOLVED,
    "OSQP_SOLVED_INACCURATE": MpcStatus.SOLVED_INACCURATE,
    "OSQP_MAX_ITER_REACHED": MpcStatus.MAX_ITER,
    "OSQP_TIME_LIMIT_REACHED": MpcStatus.TIME_LIMIT,
    "OSQP_PRIMAL_INFEASIBLE": MpcStatus.INFEASIBLE,
    "OSQP_PRIMAL_INFEASIBLE_INACCURATE": MpcStatus.INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE": MpcStatus.INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE_INACCURATE": MpcStatus.INFEASIBLE,
}
"""OSQP's status names (its ``osqp_status_type``) -> the MPC's status; any other status is a solver error."""

_OSQP_INFTY = 1e30
"""OSQP's infinity (OSQP_INFTY): bounds beyond it are absent."""


# --------------------------------------------------------------------------- OSQP without its Python interface
# The one workaround of the MPC for a dependency (issue 13): osqp's Python interface imports scipy.sparse and
# jinja2 (~0.14 s of every run's start, scipy.sparse ~0.12 s of it) to hand its compiled module CSC arrays. For
# the osqp versions of _DIRECT_OSQP the MPC drives that compiled module (osqp.ext_builtin) itself, with the same
# arrays and settings as OSQP.setup passes it: the same solver, bit for bit. Any other version, another default
# algebra (OSQP_ALGEBRA_BACKEND, osqp_mkl, osqp_cuda) or a missing module: osqp's interface, as before.

_DIRECT_OSQP = ("1.1.",)
"""Version prefixes of osqp whose compiled module is driven directly: its ``CSC(matrix)`` reads ``shape``,
``indptr``, ``indices``, ``data`` and ``nnz`` and asks ``scipy.sparse.isspmatrix_csc(matrix)`` (osqp-python's
``src/bindings.cpp``); ``OSQPSolver(P, q, A, l, u, m, n, settings)`` and ``update_rho`` are what
``OSQP.setup`` calls."""


class _Csc:
    """A CSC matrix as OSQP takes it (``shape``, ``indptr``, ``indices``, ``data``, ``nnz``), without scipy."""

    def __init__(self, data: Vec, indices: NDArray[np.int32], indptr: NDArray[np.int32],
                 shape: tuple[int, int]) -> None:
        self.data, self.indices, self.indptr, self.shape = data, indices, indptr, shape

    @property
    def nnz(self) -> int:
        return int(self.indptr[-1])

    def copy(self) -> _Csc:
        return _Csc(self.data.copy(), self.indices.copy(), self.indptr.copy(), self.shape)

    def columns(self) -> NDArray[np.int64]:
        """The column of each stored entry."""
        return np.repeat(np.arange(self.shape[1]), np.diff(self.indptr))

    def triu(self) -> _Csc:
        """The upper triangle (row <= column), entries in the same order (``scipy.sparse.triu(.., format='csc')``)."""
        keep = self.indices <= self.columns()
        indptr = np.zeros_like(self.indptr)
        np.cumsum(np.bincount(self.columns()[keep], minlength=self.shape[1]), out=indptr[1:])
        return _Csc(self.data[keep], self.indices[keep], indptr, self.shape)

    def toarray(self) -> Vec:
        dense = np.zeros(self.shape)
        dense[self.indices, self.columns()] = self.data
        return dense

    def scipy(self) -> sp.csc_matrix:
        """The same arrays as a ``scipy.sparse.csc_matrix`` (imports scipy.sparse)."""
        import scipy.sparse as sparse

        return sparse.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)

    @classmethod
    def from_triplets(cls, rows: NDArray[np.int64], cols: NDArray[np.int64], vals: Vec,
                      shape: tuple[int, int]) -> _Csc:
        """What ``scipy.sparse.csc_matrix((vals, (rows, cols)), shape)`` makes of triplets without duplicates:
        entries by column, then row; int32 indices (the matrices of the MPC are far below 2**31 entries)."""
        order = np.lexsort((rows, cols))
        indptr = np.zeros(shape[1] + 1, dtype=np.int32)
        np.cumsum(np.bincount(cols, minlength=shape[1]), out=indptr[1:])
        return cls(np.asarray(vals, dtype=np.float64)[order], rows[order].astype(np.int32), indptr, shape)


def _osqp_version() -> tuple[str | None, str | None]:
    """(osqp's version, its package folder) read from its ``_version.py`` without importing osqp; Nones if absent."""
    spec = importlib.util.find_spec("osqp")
    folders = list(spec.submodule_search_locations or []) if spec is not None else []
    for folder in folders:
        try:
            with open(os.path.join(folder, "_version.py"), encoding="utf-8") as f:
                found = re.search(r"^__version__ = version = '([^']+)'", f.read(), re.MULTILINE)
        except OSError:
            continue
        return (found.group(1) if found else None), folder
    return None, None


def _builtin_module(folder: str) -> Any:
    """osqp's compiled builtin-algebra module, ``osqp.ext_builtin``, loaded from ``folder`` without the package's
    ``__init__`` (registered under its name: a later ``import osqp`` uses this one)."""
    name = "osqp.ext_builtin"
    if name in sys.modules:
        return sys.modules[name]
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = os.path.join(folder, "ext_builtin" + suffix)
        if os.path.exists(path):
            loader = importlib.machinery.ExtensionFileLoader(name, path)
            spec = importlib.util.spec_from_file_location(name, path, loader=loader)
            assert spec is not None
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
            sys.modules[name] = module
            return module
    raise ImportError(f"no osqp.ext_builtin in {folder}")


class _Osqp:
    """How the MPC reaches OSQP: ``ext`` (the compiled module, driven directly) or ``interface`` (osqp's package;
    always with ``direct=False``)."""

    def __init__(self, direct: bool = True) -> None:
        version, folder = _osqp_version()
        self.ext: Any = None
        self.interface: Any = None
        others = os.environ.get("OSQP_ALGEBRA_BACKEND", "builtin") != "builtin" or any(
            importlib.util.find_spec(m) is not None for m in ("osqp_mkl", "osqp_cuda"))
        if direct and version is not None and folder is not None and version.startswith(_DIRECT_OSQP) and not others:
            try:
                self.ext = _builtin_module(folder)
            except ImportError:
                self.ext = None
        if self.ext is None:
            import osqp

            self.interface = osqp
        enum = self.ext.osqp_status_type if self.ext is not None else self.interface.SolverStatus
        self.status = {int(getattr(enum, n)): st for n, st in _STATUS_OF.items()}
        """OSQP's status value -> the MPC's status."""
        self.major = int((version or self.interface.__version__).split(".")[0])

    def matrix(self, m: _Csc) -> Any:
        """``ext.CSC`` of ``m``: scipy.sparse's own matrix when scipy.sparse is imported, else a stand-in
        ``scipy`` / ``scipy.sparse`` in ``sys.modules`` for the constructor's import and its one question."""
        if "scipy.sparse" in sys.modules:
            return self.ext.CSC(m.scipy())
        stub = types.ModuleType("scipy.sparse")
        stub.isspmatrix_csc = lambda a: a is m  # type: ignore[attr-defined]
        _imp.acquire_lock()  # no other thread imports meanwhile (and meets the stand-ins)
        added = [n for n in ("scipy", "scipy.sparse") if n not in sys.modules]
        try:
            for n in added:
                sys.modules[n] = stub if n == "scipy.sparse" else types.ModuleType(n)
            return self.ext.CSC(m)
        finally:
            for n in added:
                sys.modules.pop(n, None)
            _imp.release_lock()

    def setup(self, P: _Csc, q: Vec, A: _Csc, l: Vec, u: Vec, settings: dict[str, Any]) -> tuple[Any, Any]:
        """(osqp.OSQP or None, compiled solver or None) set up on the QP (P: its upper triangle), as ``OSQP.setup``
        does: default settings, then ``settings``, the solver, then ``update_rho(rho)``."""
        if self.ext is None:
            solver = self.interface.OSQP()
            solver.setup(P.scipy(), q, A.scipy(), l, u, **settings)
            return solver, _osqp_core(solver, self.major)
        ext = self.ext
        options = ext.OSQPSettings()
        ext.osqp_set_default_settings(options)
        for key, value in settings.items():
            if not hasattr(options, key):
                raise ValueError(f"Unrecognized settings ['{key}']")
            setattr(options, key, value)
        clip = ext.OSQP_INFTY
        core = ext.OSQPSolver(self.matrix(P), q.astype(np.float64), self.matrix(A),
                              np.maximum(l, -clip).astype(np.float64), np.minimum(u, clip).astype(np.float64),
                              A.shape[0], A.shape[1], options)
        if "rho" in settings:
            core.update_rho(settings["rho"])
        return None, core


_OSQP: _Osqp | None = None


def _osqp() -> _Osqp:
    """The process's way to OSQP (decided once)."""
    global _OSQP
    if _OSQP is None:
        _OSQP = _Osqp()
    return _OSQP


def _osqp_core(solver: Any, major: int) -> Any:
    """The compiled solver behind an ``osqp.OSQP`` (osqp >= 1.0: its ``_solver``), or None.

    Per solve, the Python wrapper of osqp 1.x clips both bound vectors in ``update`` (and keeps copies for
    derivatives), and ``solve`` copies every info field into a new namespace: about a tenth of a 0.4 ms
    solve at N = 30. With the core we pass bounds already within ±OSQP_INFTY and read ``info`` and
    ``solution`` directly. Other osqp versions (None here) go through the public wrapper.
    """
    core = getattr(solver, "_solver", None)
    needed = ("update_data_vec", "warm_start", "solve", "info", "solution")
    if major >= 1 and core is not None and all(hasattr(core, a) for a in needed):
        return core
    return None


@dataclass(frozen=True)
class MpcSettings:
    """Tuning of the MPC (SI units; weights act on SI state and delta-nu in rad²/s²)."""

    Ts: float = 0.05
    """MPC step, s (used by :meth:`Mpc.solve`; :meth:`Mpc.step` uses a multiple of the caller's step)."""
    horizon: int = 30
    """Prediction horizon N, steps."""
    Q: tuple[float, ...] = (4.0, 4.0, 4.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 0.2, 0.2, 0.2)
    """Diagonal state weights, DESIGN state order."""
    R: float | tuple[float, ...] = 2e-4
    """Input weight on delta-nu (scalar or 4 diagonal values), per (rad²/s²)²."""
    tilt_limit: float | None = 0.35
    """Soft limit on |phi| and |theta|, rad (None: no tilt constraint, no slacks)."""
    slack_linear: float = 1e3
    """Linear penalty ρ1 on the tilt slack, per rad."""
    slack_quadratic: float = 1e4
    """Quadratic penalty ρ2 on the tilt slack, per rad²."""
    mode: str = "model"
    """Disturbance compensation: 'model', 'feedforward' or 'none'."""
    eps_abs: float = 1e-3
    """OSQP absolute tolerance (on the scaled QP: inputs w = dnu / omega_max², states in SI). 1e-3 gave
    the same S1/S2 errors as 1e-4 (to 0.1 mm) with 2.5 times fewer worst-case iterations."""
    eps_rel: float = 1e-3
    """OSQP relative tolerance."""
    max_iter: int = 4000
    """OSQP iteration limit (reaching it gives MpcStatus.MAX_ITER and the safe command)."""
    time_limit: float | None = None
    """OSQP time limit, s (None: none; a limit makes results depend on the machine)."""
    polishing: bool = False
    """OSQP solution polishing."""
    rho: float = 0.3
    """OSQP initial ADMM step rho (adapted by OSQP during the solve). OSQP's estimate of the best rho in
    steady tracking is near 0.25; with ``check_termination = 4``, 0.3 gave the fewest iterations of the
    values tried (0.1 to 3) on S1 and S2 (median 12, p99 20), and OSQP's default 0.1 doubled the
    worst-case iterations of the S1 transient."""
    alpha: float = 1.6
    """OSQP relaxation parameter in (0, 2)."""
    adaptive_rho_interval: int = 0
    """OSQP iterations between rho updates (0: OSQP chooses from the set-up time)."""
    check_termination: int = 4
    """OSQP iterations between termination checks (0: check only at max_iter). A check costs about 1.3
    iterations at N = 30; the warm-started solves converge in 8 to 12 iterations, so OSQP's default 25
    doubles the work and a check at every iteration adds more than it saves."""
    check_dualgap: bool = True
    """OSQP >= 1.0: also require a small duality gap to terminate (osqp 0.6 has no such test)."""
    operating_point: str = "hover"
    """Prediction model: 'hover' (linearised at hover) or 'steady' (linearised at the steady-flight rotor
    input the stage-0 target asks for, nu0 + ur_0: its thrust sets the tilt-to-acceleration gain T/m
    and its rotor speeds the gyroscopic coupling Jrw Ω_r (p, q); quantised, one cached QP per value)."""
    operating_point_tau: float = 0.5
    """'steady': time constant of the first-order filter on the steady-flight input, s (the operating point
    follows the disturbance estimate's trend, not its noise: noisy estimates would otherwise make a new
    QP at every solve)."""
    thrust_tolerance: float = 0.05
    """'steady': the QP is re-linearised when the thrust moves by this fraction of the hover thrust."""
    omega_r_tolerance: float = 1.0
    """'steady': the QP is re-linearised when Ω_r = Ω1 - Ω2 + Ω3 - Ω4 moves by this much, rad/s."""
    estimated_channels: int = 4
    """'steady': the lumped-disturbance channels the observer estimates, 4 (w' p' q' r') or 6 (u' .. r').
    The observer's dhat is relative to the hover model; on these channels the MPC re-references it to its
    own model, d = dhat - (A_op - A_hover) xhat, so that what its model now explains (T/m against g_app
    on the tilt, the gyroscopic coupling) is not counted twice."""
    cache_size: int = 64
    """Largest number of QP structures kept (least recently used dropped first)."""
    yaw_tolerance: float = 0.05
    """The QP is re-linearised (a new set-up, cached) when the reference yaw moves by this much, rad."""

    def __post_init__(self) -> None:
        owner = "MpcSettings"
        if not (math.isfinite(self.Ts) and self.Ts > 0):
            raise ParameterError(f"{owner}: parameter 'Ts' must be finite and > 0 (s), got {self.Ts!r}")
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ParameterError(f"{owner}: parameter 'horizon' must be an integer >= 1, got {self.horizon!r}")
        q = tuple(float(v) for v in self.Q)
        if len(q) != 12 or any(not math.isfinite(v) or v < 0 for v in q):
            raise ParameterError(f"{owner}: parameter 'Q' must be 12 finite values >= 0, got {self.Q!r}")
        object.__setattr__(self, "Q", q)
        r = np.broadcast_to(np.asarray(self.R, dtype=float), (4,))
        if not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise ParameterError(f"{owner}: parameter 'R' must be 1 or 4 finite values > 0, got {self.R!r}")
        object.__setattr__(self, "R", tuple(float(v) for v in r))
        if self.tilt_limit is not None and not (math.isfinite(self.tilt_limit) and self.tilt_limit > 0):
            raise ParameterError(f"{owner}: parameter 'tilt_limit' must be > 0 or None, got {self.tilt_limit!r}")
        if self.operating_point not in OPERATING_POINTS:
            near = difflib.get_close_matches(str(self.operating_point), OPERATING_POINTS, n=1)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            raise ParameterError(f"{owner}: parameter 'operating_point' must be one of {OPERATING_POINTS}, "
                                 f"got {self.operating_point!r}{hint}")
        if self.estimated_channels not in (4, 6):
            raise ParameterError(f"{owner}: parameter 'estimated_channels' must be 4 or 6, "
                                 f"got {self.estimated_channels!r}")
        if int(self.cache_size) != self.cache_size or self.cache_size < 1:
            raise ParameterError(f"{owner}: parameter 'cache_size' must be an integer >= 1, got {self.cache_size!r}")
        if not (math.isfinite(self.operating_point_tau) and self.operating_point_tau >= 0):
            raise ParameterError(f"{owner}: parameter 'operating_point_tau' must be finite and >= 0 (s), "
                                 f"got {self.operating_point_tau!r}")
        for name in ("slack_linear", "slack_quadratic", "eps_abs", "eps_rel", "yaw_tolerance", "rho",
                     "thrust_tolerance", "omega_r_tolerance"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{owner}: parameter '{name}' must be finite and > 0, got {v!r}")
        if self.mode not in MODES:
            near = difflib.get_close_matches(str(self.mode), MODES, n=1)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            raise ParameterError(f"{owner}: parameter 'mode' must be one of {MODES}, got {self.mode!r}{hint}")
        if not (0.0 < self.alpha < 2.0):
            raise ParameterError(f"{owner}: parameter 'alpha' must be in (0, 2), got {self.alpha!r}")
        if int(self.adaptive_rho_interval) != self.adaptive_rho_interval or self.adaptive_rho_interval < 0:
            raise ParameterError(
                f"{owner}: parameter 'adaptive_rho_interval' must be an integer >= 0, "
                f"got {self.adaptive_rho_interval!r}"
            )
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ParameterError(f"{owner}: parameter 'max_iter' must be an integer >= 1, got {self.max_iter!r}")
        if self.time_limit is not None and not (math.isfinite(self.time_limit) and self.time_limit > 0):
            raise ParameterError(f"{owner}: parameter 'time_limit' must be > 0 or None, got {self.time_limit!r}")


@dataclass(frozen=True)
class MpcResult:
    """One MPC command and its diagnostics."""

    omega: Vec
    """(4,) rotor speed command, rad/s, within [-omega_max, omega_max]."""
    nu: Vec
    """(4,) commanded nu = Ω|Ω|, rad²/s²."""
    status: MpcStatus
    """Outcome of the solve (see :class:`MpcStatus`)."""
    iterations: int
    """OSQP iterations (0 when no solve was attempted)."""
    solve_time: float
    """OSQP run time (update + solve + polish), s."""
    wall_time: float
    """Wall time of the whole call (targets, update, solve), s."""
    fallback: bool
    """True when the safe command replaced the solution."""
    plan: Vec = field(repr=False)
    """(N, 4) planned delta-nu sequence behind the command (the shifted safe plan on fallback)."""


@dataclass
class QpData:
    """A QP: ½ z^T P z + q^T z, l <= A z <= u (P full symmetric; :meth:`Mpc.qp_data`: scipy CSC matrices)."""

    P: sp.csc_matrix
    q: Vec
    A: sp.csc_matrix
    l: Vec
    u: Vec


@dataclass
class _Qp:
    """The QP one structure holds, as :class:`QpData` with its matrices as :class:`_Csc` (no scipy)."""

    P: _Csc
    q: Vec
    A: _Csc
    l: Vec
    u: Vec


class _Triplets:
    """(row, column, value) triplets of a sparse matrix's non-zeros, appended block by block."""

    def __init__(self) -> None:
        self.rows: list[NDArray[np.int64]] = []
        self.cols: list[NDArray[np.int64]] = []
        self.vals: list[Vec] = []

    def add(self, rows: NDArray[np.int64], cols: NDArray[np.int64], vals: Vec) -> None:
        self.rows.append(np.asarray(rows, dtype=np.int64))
        self.cols.append(np.asarray(cols, dtype=np.int64))
        self.vals.append(np.asarray(vals, dtype=float))

    def diagonal(self, row0: int, values: Vec, col: int | None = None) -> None:
        """The non-zeros of diag(values) placed at (row0, col) (col = row0 by default)."""
        k = np.flatnonzero(values)
        self.add(row0 + k, (row0 if col is None else col) + k, values[k])

    def block(self, row0: int, col0: int, block: Vec) -> None:
        """The non-zeros of the dense ``block`` placed at (row0, col0)."""
        r, c = np.nonzero(block)
        self.add(row0 + r, col0 + c, block[r, c])

    def csc(self, shape: tuple[int, int]) -> _Csc:
        """The CSC matrix of the triplets (no position twice), indices sorted."""
        return _Csc.from_triplets(np.concatenate(self.rows), np.concatenate(self.cols), np.concatenate(self.vals),
                                  shape)


class _Template:
    """P and A of one sparsity pattern, with where Ad, Bu S and the terminal cost sit in their data arrays."""

    def __init__(self, P: _Csc, A: _Csc, N: int, nxv: int, nuv: int) -> None:
        self.P, self.A = P.copy(), A.copy()
        rows, cols = A.indices, A.columns()
        # dynamics rows of stage k >= 1: Ad in the columns of x_{k-1}, Bu S in those of w_{k-1}
        stage = rows // 12
        dyn = (rows < 12 * (N + 1)) & (stage >= 1)
        in_x = dyn & (cols < nxv) & (cols // 12 == stage - 1)
        in_u = dyn & (cols >= nxv) & (cols < nxv + nuv) & ((cols - nxv) // 4 == stage - 1)
        self.a_idx, self.a_r, self.a_c = np.flatnonzero(in_x), rows[in_x] % 12, cols[in_x] % 12
        self.b_idx, self.b_r, self.b_c = np.flatnonzero(in_u), rows[in_u] % 12, (cols[in_u] - nxv) % 4
        prow, pcol = P.indices, P.columns()
        # terminal cost: the block of x_N
        term = (prow >= 12 * N) & (prow < nxv) & (pcol >= 12 * N) & (pcol < nxv)
        self.p_idx, self.p_r, self.p_c = np.flatnonzero(term), prow[term] - 12 * N, pcol[term] - 12 * N

    def fill(self, Ad: Vec, BuS: Vec, P_term: Vec) -> tuple[_Csc, _Csc]:
        """Copies of P and A with these Ad, Bu S and terminal cost (same sparsity as the template's)."""
        P, A = self.P.copy(), self.A.copy()
        A.data[self.a_idx] = Ad[self.a_r, self.a_c]
        A.data[self.b_idx] = BuS[self.b_r, self.b_c]
        P.data[self.p_idx] = P_term[self.p_r, self.p_c]
        return P, A


class _Structure:
    """Everything that depends on (Ts, linearisation yaw, operating point): model, terminal cost, QP, solver."""

    def __init__(self, params: VehicleParams, s: MpcSettings, Ts: float, psi0: float,
                 thrust: float | None = None, omega_r: float = 0.0,
                 templates: dict[tuple[bytes, ...], _Template] | None = None) -> None:
        N = int(s.horizon)
        self.Ts, self.psi0, self.N = Ts, psi0, N
        self.thrust, self.omega_r = thrust, omega_r
        self.key: tuple[float, ...] = ()
        """Cache key of this structure in :class:`Mpc` (set by :meth:`Mpc.structure`)."""
        model = hover_linearization(params, psi0=psi0, channels=6, thrust=thrust, omega_r=omega_r)
        self.model = model
        # A_op - A_hover on the estimated channels' rows: re-references the observer's dhat (hover model)
        rows = [6, 7, 8, 9, 10, 11] if s.estimated_channels == 6 else [8, 9, 10, 11]
        dA = model.A - hover_linearization(params, psi0=psi0, channels=6).A
        self.dA = np.zeros((6, 12))
        self.dA[np.array(rows) - 6] = dA[rows]
        self.rereference = bool(np.any(self.dA))
        Ad, BB = discretize(model.A, np.hstack([model.B, model.Bd]), Ts)
        self.Ad, self.Bu, self.Gd = Ad, BB[:, 0:4], BB[:, 4:10]
        Q = np.diag(s.Q)
        R = np.diag(s.R)
        self.Qd, self.Rd = np.asarray(s.Q), np.asarray(s.R)
        # P = Ad^T P Ad - Ad^T P Bu (R + Bu^T P Bu)^-1 Bu^T P Ad + Q
        Pt, K = dare(Ad, self.Bu, Q, R)
        self.P_term, self.K = np.asarray(Pt), np.asarray(K)

        # target maps: tilt from the horizontal rows, delta-nu from the matched rows (w' p' q' r')
        self.tilt_inv = np.linalg.inv(model.A[6:8, 3:5])
        self.Bm_inv = np.linalg.inv(model.B[8:12, :])
        self.A_m_tilt = model.A[8:12, 3:5]

        # input scaling: u = S w
        S = params.omega_max**2
        self.S = S
        self.Rs = self.Rd * S * S
        self.nxv, self.nuv = 12 * (N + 1), 4 * N
        self.ns = 2 * N if s.tilt_limit is not None else 0
        self.n = self.nxv + self.nuv + self.ns
        self.n_eq = 12 * (N + 1)
        P, A = self._matrices_from(templates, s)
        self.m = A.shape[0]
        q, l, u = self._vectors(params, s)
        self.qp = _Qp(P=P, q=q, A=A, l=l, u=u)
        self._setup_solver(s)
        self.perm_z, self.perm_y = self._shift_permutations()
        self._target_maps(s)
        # primal and dual solution of the last accepted solve, for the shifted warm start
        self.last_z: Vec | None = None
        self.last_y: Vec | None = None

    def _matrices_from(self, templates: dict[tuple[bytes, ...], _Template] | None,
                       s: MpcSettings) -> tuple[_Csc, _Csc]:
        """P and A of :meth:`_matrices`, filled into a cached template of the same sparsity (about 50 times
        faster than building them: the 'steady' operating point makes a QP per quantised point)."""
        if templates is None:
            return self._matrices(s)
        BuS = self.Bu * self.S
        key = ((self.Ad != 0).tobytes(), (BuS != 0).tobytes(), (self.P_term != 0).tobytes())
        tpl = templates.get(key)
        if tpl is None:
            P, A = self._matrices(s)
            templates[key] = _Template(P, A, self.N, self.nxv, self.nuv)
            return P, A
        return tpl.fill(self.Ad, BuS, self.P_term)

    def _matrices(self, s: MpcSettings) -> tuple[_Csc, _Csc]:
        """P (cost, full symmetric) and A (constraint rows of the module docstring), CSC (:class:`_Csc`).

        Built from (row, column, value) triplets of their blocks' non-zeros, then one conversion each
        (~0.5 ms; composing them with kron, block_diag and stacks took ~6 ms of the MPC's set-up, issue 13).
        """
        N, nx, nxv, nuv, ns = self.N, 12, self.nxv, self.nuv, self.ns
        # cost: blockdiag(Q ... Q, P, R ... R, ρ2 I)
        P = _Triplets()
        P.diagonal(0, np.tile(np.asarray(s.Q, dtype=float), N))
        P.block(nx * N, nx * N, self.P_term)
        P.diagonal(nxv, np.tile(np.asarray(self.Rs, dtype=float), N))
        if ns:
            P.diagonal(nxv + nuv, np.full(ns, float(s.slack_quadratic)))

        # dynamics: -x_0 = -xhat;  Ad x_k + (Bu S) w_k - x_{k+1} = -c
        A = _Triplets()
        BuS = self.Bu * self.S
        # only the non-zeros of Bu S: scipy's kron kept a block at least half full whole, and S1's 16 zeros per
        # stage (480 at N = 30, 16 % of A) cost OSQP's factorisation and every iteration 4-6 % of its time
        for k in range(N + 1):
            if k:
                A.block(nx * k, nx * (k - 1), self.Ad)
            A.diagonal(nx * k, np.full(nx, -1.0))
            if k:
                A.block(nx * k, nxv + 4 * (k - 1), BuS)
        # input boxes
        i0 = self.n_eq
        A.diagonal(i0, np.ones(nuv), col=nxv)
        if ns:
            # selector of (phi_k, theta_k), k = 1..N, out of x_0..x_N
            sel = nx * (np.arange(ns) // 2 + 1) + 3 + np.arange(ns) % 2
            i1 = i0 + nuv
            for row0, sign in ((i1, -1.0), (i1 + ns, 1.0)):   # angle - s <= limit; angle + s >= -limit
                A.add(row0 + np.arange(ns), sel, np.ones(ns))
                A.diagonal(row0, np.full(ns, sign), col=nxv + nuv)
            A.diagonal(i1 + 2 * ns, np.ones(ns), col=nxv + nuv)      # s >= 0
        return P.csc((self.n, self.n)), A.csc((i0 + nuv + 3 * ns, self.n))

    def _vectors(self, params: VehicleParams, s: MpcSettings) -> tuple[Vec, Vec, Vec]:
        """q, l, u at set-up (bounds of the boxes, tilt rows and slacks; ±OSQP_INFTY where absent)."""
        nu0, nu_max = params.hover_nu, params.omega_max**2
        self.u_box = (-nu_max - nu0, nu_max - nu0)
        self.u_box_s = (self.u_box[0] / self.S, self.u_box[1] / self.S)
        l = np.full(self.m, -np.inf)
        u = np.full(self.m, np.inf)
        l[: self.n_eq] = 0.0
        u[: self.n_eq] = 0.0
        i0 = self.n_eq
        l[i0 : i0 + self.nuv], u[i0 : i0 + self.nuv] = self.u_box_s
        if self.ns:
            i1 = i0 + self.nuv
            limit = float(s.tilt_limit)  # type: ignore[arg-type]  # ns > 0 only with a tilt limit
            u[i1 : i1 + self.ns] = limit
            l[i1 + self.ns : i1 + 2 * self.ns] = -limit
            l[i1 + 2 * self.ns : i1 + 3 * self.ns] = 0.0
        q = np.zeros(self.n)
        if self.ns:
            q[self.nxv + self.nuv :] = s.slack_linear
        # OSQP takes ±OSQP_INFTY for an absent bound (its wrapper clips each update; we clip once here)
        np.clip(l, -_OSQP_INFTY, _OSQP_INFTY, out=l)
        np.clip(u, -_OSQP_INFTY, _OSQP_INFTY, out=u)
        return q, l, u

    def _setup_solver(self, s: MpcSettings) -> None:
        """OSQP set up once on this QP (upper triangle of P), and its compiled core if available."""
        solver = _osqp()
        settings = dict(
            eps_abs=s.eps_abs, eps_rel=s.eps_rel, max_iter=int(s.max_iter), polishing=bool(s.polishing),
            warm_starting=True, verbose=False, rho=float(s.rho), alpha=float(s.alpha),
            adaptive_rho_interval=int(s.adaptive_rho_interval), check_termination=int(s.check_termination),
        )
        if s.time_limit is not None:
            settings["time_limit"] = float(s.time_limit)
        if solver.major >= 1:
            settings["check_dualgap"] = bool(s.check_dualgap)
        qp = self.qp
        self.solver, self.core = solver.setup(qp.P.triu(), qp.q, qp.A, qp.l, qp.u, settings)

    def _target_maps(self, s: MpcSettings) -> None:
        """Linear maps from the stacked reference r_k = [pos_k, vel_k, acc_k] (12) and dhat to the QP's q.

        xr_k = Tx r_k + Td d and ur_k = Tu r_k + Tud d (the steady-flight targets of the module
        docstring), so q_x,k = -Q xr_k (k < N), q_N = -P xr_N, q_u,k = -(R S) ur_k are one product per solve.
        """
        Tx = np.zeros((12, 12))
        Td = np.zeros((12, 6))
        Tx[0:3, 0:3] = np.eye(3)              # x y z <- pos
        Tx[5, 3] = 1.0                        # psi <- pos psi
        Tx[6:9, 4:7] = np.eye(3)              # u v w <- vel
        Tx[11, 7] = 1.0                       # r ≈ psi' at hover
        # g_app [[sψ0, cψ0], [-cψ0, sψ0]] [phi; theta] = a_xy - d_uv
        Tx[3:5, 8:10] = self.tilt_inv
        Td[3:5, 0:2] = -self.tilt_inv
        # B_m ur = [a_z, 0, 0, psi''] - A_m,tilt [phi; theta] - d_m   (rows w' p' q' r')
        E = np.zeros((4, 12))
        E[0, 10], E[3, 11] = 1.0, 1.0
        Tu = self.Bm_inv @ (E - self.A_m_tilt @ Tx[3:5])
        Tud = self.Bm_inv @ (-self.A_m_tilt @ Td[3:5] - np.hstack([np.zeros((4, 2)), np.eye(4)]))
        self.Tx, self.Td, self.Tu, self.Tud = Tx, Td, Tu, Tud
        N, nq = self.N, self.nxv + self.nuv
        use_d = s.mode == "model"
        Qv, RS = np.asarray(s.Q), self.Rd * self.S
        # transposed, for row-stacked products r (N, 12) @ W (explicit preview)
        self.Wx = (-(Qv[:, None] * Tx)).T
        self.WN = (-(self.P_term @ Tx)).T
        self.Wu = (-(RS[:, None] * Tu)).T
        # q[:nq] = Mq @ [ref_pos, ref_vel, ref_acc, dhat] for the extrapolated reference r_k = K_k [p; v; a]
        Mq = np.zeros((nq, 18))
        Mqd = Mq[:, 12:18]
        for k in range(N + 1):
            t = k * self.Ts
            # p + v t + a t²/2;  v + a t;  a
            K = np.eye(12)
            K[0:4, 4:8], K[0:4, 8:12], K[4:8, 8:12] = t * np.eye(4), 0.5 * t * t * np.eye(4), t * np.eye(4)
            if k < N:
                Mq[12 * k : 12 * k + 12, 0:12] = self.Wx.T @ K
                Mq[self.nxv + 4 * k : self.nxv + 4 * k + 4, 0:12] = self.Wu.T @ K
                if use_d:
                    Mqd[12 * k : 12 * k + 12] = -(Qv[:, None] * Td)
                    Mqd[self.nxv + 4 * k : self.nxv + 4 * k + 4] = -(RS[:, None] * Tud)
            else:
                Mq[12 * N : self.nxv, 0:12] = self.WN.T @ K
                if use_d:
                    Mqd[12 * N : self.nxv] = -(self.P_term @ Td)
        self.Mq, self.Mqd = Mq, np.ascontiguousarray(Mqd)
        # dynamics rows: l = u = Ml @ input buffer = [-x_0, -c, .., -c], c = Gd dhat (mode 'model')
        Ml = np.zeros((self.n_eq, 30))
        Ml[0:12, 0:12] = -np.eye(12)
        if use_d:
            Ml[12:, 24:30] = np.tile(-self.Gd, (N, 1))
        self.Ml = Ml
        q, l, u = self.qp.q, self.qp.l, self.qp.u
        self.q_head = q[0:nq]
        self.q_x = q[0 : 12 * N].reshape(N, 12)
        self.q_N = q[12 * N : self.nxv]
        self.q_u = q[self.nxv : nq].reshape(N, 4)
        self.l_eq, self.u_eq = l[0 : self.n_eq], u[0 : self.n_eq]
        i0 = self.n_eq
        self.l_box, self.u_box_rows = l[i0 : i0 + self.nuv].reshape(N, 4), u[i0 : i0 + self.nuv].reshape(N, 4)
        # stacked reference buffer (explicit preview) and product scratch
        self.r = np.zeros((N + 1, 12))
        self.tmp_x, self.tmp_u = np.zeros((N, 12)), np.zeros((N, 4))
        self.box_shift = np.zeros(4)

    def _shift_permutations(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Index maps new[i] = old[perm[i]] that advance a solution by one stage (the last stage repeats)."""
        N = self.N

        def blocks(start: int, count: int, size: int) -> NDArray[np.int64]:
            k = np.minimum(np.arange(count) + 1, count - 1)
            return (start + k[:, None] * size + np.arange(size)[None, :]).reshape(-1)

        pz = [blocks(0, N + 1, 12), blocks(self.nxv, N, 4)]
        py = [blocks(0, N + 1, 12), blocks(self.n_eq, N, 4)]
        if self.ns:
            pz.append(blocks(self.nxv + self.nuv, N, 2))
            base = self.n_eq + self.nuv
            py += [blocks(base + g * self.ns, N, 2) for g in range(3)]
        return np.concatenate(pz), np.concatenate(py)


class Mpc:
    """Linear MPC on OSQP with a safe command on failure.

    Parameters
    ----------
    params : VehicleParams
        Nominal vehicle model (linearised at hover).
    settings : MpcSettings, optional
        Tuning; keyword overrides of its fields may be given instead.
    reference : Reference, optional
        The trajectory the Reference follows: :meth:`step` given the time ``t`` previews it over the
        horizon (t + k Ts) instead of extrapolating the current reference.
    """

    def __init__(self, params: VehicleParams, settings: MpcSettings | None = None, *,
                 reference: Reference | None = None, **overrides: object) -> None:
        if settings is None:
            valid = list(MpcSettings.__dataclass_fields__)
            for key in overrides:
                if key not in valid:
                    near = difflib.get_close_matches(key, valid, n=2)
                    hint = f"; did you mean {', '.join(near)}?" if near else f"; valid: {', '.join(valid)}"
                    raise ParameterError(f"Mpc: unknown parameter '{key}'{hint}")
            settings = MpcSettings(**overrides)  # type: ignore[arg-type]
        elif overrides:
            raise ParameterError("Mpc: give either 'settings' or keyword overrides, not both")
        self.params = params
        self.settings = settings
        self.reference = reference
        """Trajectory description the MPC evaluates over its horizon (the Reference's own), or None: the
        reference is then extrapolated from its current position, velocity and acceleration."""
        self._cache: dict[tuple[float, ...], _Structure] = {}
        self._templates: dict[tuple[bytes, ...], _Template] = {}
        self._active: _Structure | None = None
        self._nu_op: Vec | None = None       # filtered steady-flight input ('steady')
        self._plan: Vec | None = None        # last accepted plan (N x 4 delta-nu)
        self._plan_age = 0                   # solves since that plan was made
        self._held: MpcResult | None = None
        self._count = 0
        self.last_result: MpcResult | None = None
        # one input buffer (layout of _INPUT_SLICES, filled by _inputs)
        self._in = np.zeros(30)

    # ------------------------------------------------------------------ structure
    def structure(self, Ts: float, psi_ref: float = 0.0, nu: Vec | None = None) -> _Structure:
        """The QP structure for step Ts (s), the reference yaw quantised to ``yaw_tolerance`` and, with
        ``nu`` (4, rad²/s²), the operating point of those rotor inputs quantised to ``thrust_tolerance``
        and ``omega_r_tolerance`` (cached, at most ``cache_size`` structures)."""
        s = self.settings
        tol = s.yaw_tolerance
        psi_q = tol * round(psi_ref / tol)
        psi_q = (psi_q + math.pi) % (2.0 * math.pi) - math.pi
        key: tuple[float, ...] = (round(float(Ts), 12), psi_q)
        thrust, omega_r = None, 0.0
        if nu is not None:
            thrust, omega_r = operating_point(self.params, nu)
            T0 = self.params.hover_thrust
            t_step = s.thrust_tolerance * T0
            # at least half the hover thrust: the tilt must keep its authority over the horizontal channels
            # (at T -> 0 they are uncontrollable and the terminal cost's DARE has no solution)
            thrust = max(thrust, 0.5 * T0)
            act = self._active
            if (act is not None and act.key[:2] == key and act.thrust is not None
                    and abs(thrust - act.thrust) <= t_step and abs(omega_r - act.omega_r) <= s.omega_r_tolerance):
                # hysteresis: keep the QP in use while the operating point stays within one quantum of it
                return act
            thrust = t_step * round(thrust / t_step)
            omega_r = s.omega_r_tolerance * round(omega_r / s.omega_r_tolerance)
            key = (*key, thrust, omega_r)
        st = self._cache.pop(key, None)
        if st is None:
            st = _Structure(self.params, s, float(Ts), psi_q, thrust, omega_r, self._templates)
            st.key = key
            if len(self._cache) >= s.cache_size:
                # least recently used first (dict order: the used one is re-inserted at the end)
                self._cache.pop(next(iter(self._cache)))
        self._cache[key] = st
        return st

    def _steady_input(self, st: _Structure, inp: Vec) -> Vec:
        """nu0 + ur_0: the stage-0 steady-flight rotor input for the current reference and dhat, in the box,
        low-passed with the time constant ``operating_point_tau`` over the solves (Ts apart)."""
        d = inp[24:30] if self.settings.mode == "model" else np.zeros(6)
        ur0 = st.Tu @ inp[12:24] + st.Tud @ d
        nu = np.clip(self.params.hover_nu + ur0, -self.params.omega_max**2, self.params.omega_max**2)
        if self._nu_op is None:
            self._nu_op = nu
        else:
            # nu_op <- nu_op + Ts / (tau + Ts) (nu - nu_op)
            self._nu_op = self._nu_op + st.Ts / (self.settings.operating_point_tau + st.Ts) * (nu - self._nu_op)
        return self._nu_op

    def qp_data(self) -> QpData:
        """Copy of the QP of the last solve (P full symmetric; inputs scaled, u = S w), for oracle tests."""
        if self._active is None:
            raise InputError("Mpc: no QP yet; call solve() first")
        d = self._active.qp
        # absent bounds are ±OSQP_INFTY in the solver's vectors, ±inf here
        l = np.where(d.l <= -_OSQP_INFTY, -np.inf, d.l)
        u = np.where(d.u >= _OSQP_INFTY, np.inf, d.u)
        return QpData(P=d.P.scipy().copy(), q=d.q.copy(), A=d.A.scipy().copy(), l=l, u=u)

    # ------------------------------------------------------------------ targets
    def _fill_qp(self, st: _Structure, inp: Vec, preview: tuple[Vec, Vec, Vec] | None) -> Vec:
        """q, l, u of this solve from the input buffer (and the preview); returns the feedforward (4,).

        q = [-Q xr_0 .. -Q xr_{N-1}, -P xr_N, -(R S) ur_0 .. -(R S) ur_{N-1}, ρ1] with the steady-flight
        targets xr_k = Tx r_k + Td d, ur_k = Tu r_k + Tud d (d = dhat in mode 'model', else 0) of the
        reference r_k = [pos, vel, acc] at t + k Ts: extrapolated (p + v t + a t²/2, v + a t, a: one
        product Mq [p, v, a, d]) or the explicit preview. l = u = [-x_0, -c .. -c] on the dynamics rows,
        c = Gd d; input boxes shifted by the feedforward in mode 'feedforward'.
        """
        if preview is None:
            np.dot(st.Mq, inp[12:30], out=st.q_head)
        else:
            r = st.r
            for j, (name, a) in enumerate(zip(("pos", "vel", "acc"), preview, strict=True)):
                a = np.asarray(a, dtype=float)
                if a.shape != (st.N + 1, 4):
                    raise InputError(f"Mpc: preview '{name}' must have shape ({st.N + 1}, 4), got {a.shape}")
                r[:, 4 * j : 4 * j + 4] = a
            N = st.N
            np.dot(st.Mqd, inp[24:30], out=st.q_head)
            st.q_x += np.matmul(r[:N], st.Wx, out=st.tmp_x)
            st.q_N += r[N] @ st.WN
            st.q_u += np.matmul(r[:N], st.Wu, out=st.tmp_u)
        # [-x_0, -c, .., -c]
        np.dot(st.Ml, inp, out=st.l_eq)
        st.u_eq[:] = st.l_eq
        ff = st.box_shift
        if self.settings.mode == "feedforward":
            # dnu_ff = -B_m^-1 dhat_m  (matched channels w' p' q' r'); the box keeps dnu + ff within the limits
            ff = -st.Bm_inv @ inp[26:30]
            st.l_box[:] = (st.u_box[0] - ff) / st.S
            st.u_box_rows[:] = (st.u_box[1] - ff) / st.S
        return ff

    # ------------------------------------------------------------------ solve
    def _inputs(self, xhat: Vec, dhat: Vec, ref_pos: Vec, ref_vel: Vec, ref_acc: Vec) -> bool:
        """Copy the inputs into the input buffer (layout of ``_INPUT_SLICES``); True if all are finite."""
        buf = self._in
        for (name, n), sl, a in zip(_INPUTS, _INPUT_SLICES, (xhat, dhat, ref_pos, ref_vel, ref_acc), strict=True):
            try:
                if len(a) != n:
                    raise ValueError
                buf[sl] = a
            except (TypeError, ValueError):
                raise InputError(f"Mpc: input '{name}' must have {n} values, got shape {np.shape(a)}") from None
        # a sum is finite only if every term is (inf - inf is nan)
        return math.isfinite(math.fsum(buf.tolist()))

    def solve(
        self,
        xhat: Vec,
        dhat: Vec,
        ref_pos: Vec,
        ref_vel: Vec,
        ref_acc: Vec,
        *,
        Ts: float | None = None,
        preview: tuple[Vec, Vec, Vec] | None = None,
    ) -> MpcResult:
        """Solve the MPC once; never raises on numerical failure (see :class:`MpcStatus`).

        Non-finite values give the safe command with status BAD_INPUT; only arrays of the wrong shape
        (a wiring error, not a run-time condition) raise :class:`InputError`.

        Parameters
        ----------
        xhat : (12,) state estimate, DESIGN state order.
        dhat : (6,) lumped disturbance accelerations on u' v' w' p' q' r' (m/s², rad/s²).
        ref_pos, ref_vel, ref_acc : (4,) reference (x, y, z, psi) and its derivatives at the current time.
        Ts : float, optional
            MPC step, s (default ``settings.Ts``); the QP is cached per value.
        preview : (pos, vel, acc), each (N+1, 4), optional
            Explicit reference over the horizon at t + k Ts, k = 0..N (replaces the extrapolation).
        """
        t_start = time.perf_counter()
        s = self.settings
        Ts = s.Ts if Ts is None else float(Ts)
        finite = self._inputs(xhat, dhat, ref_pos, ref_vel, ref_acc)
        if preview is not None:
            finite = finite and all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in preview)
        if not finite:
            return self._fallback(MpcStatus.BAD_INPUT, 0, 0.0, t_start)
        inp = self._in
        psi_ref = float(inp[15]) if preview is None else float(np.asarray(preview[0])[0, 3])
        st = self.structure(Ts, psi_ref)
        if s.operating_point == "steady":
            hover = st
            try:
                st = self.structure(Ts, psi_ref, self._steady_input(st, inp))
            except (np.linalg.LinAlgError, ValueError):  # no terminal cost at that point: predict with hover's
                st = hover
            if st.rereference and s.mode == "model":
                # d = dhat - (A_op - A_hover) xhat on the estimated channels
                inp[24:30] -= st.dA @ inp[0:12]
        # the shifted warm start needs the previous solve Ts earlier on the same layout (any yaw, operating point)
        prev = self._active
        continuing = prev is not None and prev.Ts == st.Ts and prev.last_z is not None
        if prev is not None and continuing and prev is not st:
            st.last_z, st.last_y = prev.last_z, prev.last_y
        self._active = st
        # bring the yaw estimate within pi of the reference yaw
        inp[5] = psi_ref + math.remainder(inp[5] - psi_ref, 2.0 * math.pi)
        ff = self._fill_qp(st, inp, preview)
        try:
            status, iters, run_time, z, y = self._run_osqp(st, continuing)
        except Exception:  # the co-simulation must survive any solver error
            return self._fallback(MpcStatus.SOLVER_ERROR, 0, 0.0, t_start)
        if status > MpcStatus.SOLVED_INACCURATE or z is None or not math.isfinite(float(z.sum())):
            if status <= MpcStatus.SOLVED_INACCURATE:
                status = MpcStatus.SOLVER_ERROR
            return self._fallback(status, iters, run_time, t_start)
        st.last_z, st.last_y = z, y
        # u = S w (+ feedforward)
        plan = st.S * z[st.nxv : st.nxv + st.nuv].reshape(st.N, 4) + ff
        self._plan, self._plan_age = plan, 0
        return self._command(plan[0], plan, status, iters, run_time, False, t_start)

    def _run_osqp(self, st: _Structure, continuing: bool) -> tuple[MpcStatus, int, float, Vec | None, Vec | None]:
        """Update q, l, u, warm start from the last solution shifted by one stage, solve; (status, iter, time, z, y)."""
        qp, core = st.qp, st.core
        last_z, last_y = st.last_z, st.last_y
        warm = continuing and last_z is not None and last_y is not None
        if core is not None:
            core.update_data_vec(q=qp.q, l=qp.l, u=qp.u)
            if warm:
                # warm start from the last solution advanced by one stage (the solves are Ts apart)
                core.warm_start(last_z[st.perm_z], last_y[st.perm_y])  # type: ignore[index]
            core.solve()
            info = core.info
            sol = core.solution
            z, y = sol.x, sol.y
        else:
            st.solver.update(q=qp.q, l=qp.l, u=qp.u)
            if warm:
                st.solver.warm_start(x=last_z[st.perm_z], y=last_y[st.perm_y])  # type: ignore[index]
            res = st.solver.solve(raise_error=False)
            info = res.info
            z = None if res.x is None else np.array(res.x)
            y = None if res.y is None else np.array(res.y)
        status = _osqp().status.get(int(info.status_val), MpcStatus.SOLVER_ERROR)
        return status, int(info.iter), float(info.run_time), z, y

    def _command(self, dnu: Vec, plan: Vec, status: MpcStatus, iters: int, run_time: float, fallback: bool,
                 t_start: float) -> MpcResult:
        nu_max = self.params.omega_max**2
        # nu = nu0 + dnu, clipped to the rotor box; Ω = sign(nu) sqrt(|nu|) (plant.omega_from_nu's values, without
        # np.clip's and np.sign's per-call overhead: ~4 µs of a solve)
        nu = self.params.hover_nu + dnu
        np.minimum(np.maximum(nu, -nu_max, out=nu), nu_max, out=nu)
        omega = np.abs(nu)
        np.copysign(np.sqrt(omega, out=omega), nu, out=omega)
        result = MpcResult(
            omega=omega, nu=nu, status=status, iterations=iters, solve_time=run_time,
            wall_time=time.perf_counter() - t_start, fallback=fallback, plan=plan,
        )
        self.last_result = result
        return result

    def _fallback(self, status: MpcStatus, iters: int, run_time: float, t_start: float) -> MpcResult:
        """Safe command: the last accepted plan shifted by the solves since, or hover once it runs out."""
        self._plan_age += 1
        if self._plan is not None and self._plan_age < self._plan.shape[0]:
            shifted = np.vstack([self._plan[self._plan_age :], np.zeros((self._plan_age, 4))])
        else:
            shifted = np.zeros((self.settings.horizon, 4))
        return self._command(shifted[0], shifted, status, iters, run_time, True, t_start)

    # ------------------------------------------------------------------ multi-rate
    def step(
        self,
        h: float,
        xhat: Vec,
        dhat: Vec,
        ref_pos: Vec,
        ref_vel: Vec,
        ref_acc: Vec,
        multiple: int | None = None,
        t: float | None = None,
    ) -> MpcResult:
        """Called every master step of length h (s): solves every ``multiple`` calls and holds in between.

        ``multiple`` defaults to max(1, round(settings.Ts / h)); the MPC step is then multiple·h, so the
        QP follows the step the master actually uses (cached per value). With a ``reference`` and the time
        ``t`` (s) of the inputs, the horizon is that trajectory at t + k·multiple·h.
        """
        if not (math.isfinite(h) and h > 0):
            raise InputError(f"Mpc: step 'h' must be finite and > 0 (s), got {h!r}")
        mult = max(1, round(self.settings.Ts / h)) if multiple is None else int(multiple)
        if mult < 1:
            raise InputError(f"Mpc: 'multiple' must be >= 1, got {multiple!r}")
        if self._held is None or self._count % mult == 0:
            preview = None
            if self.reference is not None and t is not None:
                times = t + mult * h * np.arange(self.settings.horizon + 1, dtype=np.float64)
                preview = self.reference.preview(times)
            self._held = self.solve(xhat, dhat, ref_pos, ref_vel, ref_acc, Ts=mult * h, preview=preview)
        self._count += 1
        return self._held

    def reset(self) -> None:
        """Forget the held command, the plan and the step counter (the QP caches stay)."""
        self._plan, self._plan_age, self._held, self._count = None, 0, None, 0
        self._nu_op = None
        self.last_result = None
