"""Design-time algorithms for linear time-invariant models, on numpy and scipy only.

The three operations the observer and the MPC need at set-up, written so that no run pays for
importing python-control (which imports matplotlib, scipy.signal and scipy.stats). python-control stays
the test oracle: ``tests/unit/test_lti_design.py`` compares each function with its python-control
counterpart (``control.c2d``, ``control.acker``, ``control.dare``).

- :func:`zoh`: zero-order-hold discretisation, the exponential of the augmented matrix
  [[A, B], [0, 0]] Ts (the method of ``scipy.signal.cont2discrete``, which ``control.c2d`` calls).
- :func:`acker`: single-input pole placement by Ackermann's formula (the formula of
  ``control.acker``), for repeated poles too.
- :func:`dare`: stabilising solution of the discrete algebraic Riccati equation and its LQR gain
  (``scipy.linalg.solve_discrete_are``, which ``control.dare`` calls when slycot is absent).

The results of :func:`zoh` and :func:`dare` are kept on disk by :mod:`components.design_cache` (keyed on
their inputs and this file), and scipy.linalg is imported only to compute one that is not there: a run whose
designs were computed before imports no scipy.linalg (issue 13: command to first step).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .design_cache import memoised
from .errors import ParameterError

__all__ = ["acker", "dare", "zoh"]


def zoh(A: ArrayLike, B: ArrayLike, Ts: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Zero-order-hold discretisation of x' = A x + B u at step ``Ts`` (s).

    x_{k+1} = Ad x_k + Bd u_k with Ad = exp(A Ts) and Bd = ∫_0^Ts exp(A s) ds B, both read off
    exp([[A, B], [0, 0]] Ts) = [[Ad, Bd], [0, I]].

    Parameters
    ----------
    A : (n, n) state matrix, B : (n, m) input matrix (continuous time, SI units per second).
    Ts : float
        Step, s (finite, > 0).

    Returns
    -------
    (Ad (n, n), Bd (n, m))
    """
    if not (math.isfinite(Ts) and Ts > 0.0):
        raise ParameterError(f"zoh: step 'Ts' must be finite and > 0, got {Ts!r}")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    if A.shape != (n, n):
        raise ParameterError(f"zoh: 'A' must be ({n}, {n}) to match 'B' {B.shape}, got {A.shape}")
    Ts = float(Ts)

    def compute() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        import scipy.linalg

        M = np.zeros((n + m, n + m))
        M[:n, :n] = A
        M[:n, n:] = B
        E = scipy.linalg.expm(M * Ts)
        return E[:n, :n].copy(), E[:n, n:].copy()

    Ad, Bd = memoised("zoh", __file__, (A, B, np.float64(Ts)), compute)
    return Ad, Bd


def acker(A: ArrayLike, b: ArrayLike, poles: ArrayLike) -> NDArray[np.float64]:
    """Gain k (n,) such that A - b k^T has the eigenvalues ``poles`` (single input, Ackermann).

    k^T = e_n^T W^-1 p(A), with W = [b, A b, ..., A^(n-1) b] the controllability matrix and
    p(s) = Π (s - pole) the desired characteristic polynomial (real coefficients: complex poles in
    conjugate pairs). Repeated poles are allowed. For an observer gain apply it to the dual pair
    (A^T, c^T): eig(A - l c) = eig(A^T - c^T l^T).

    Parameters
    ----------
    A : (n, n) state matrix, b : (n,) or (n, 1) input vector, poles : (n,) desired eigenvalues.

    Raises
    ------
    ParameterError
        If (A, b) is not controllable or the shapes disagree.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float).reshape(-1)
    n = b.size
    poles = np.asarray(poles).reshape(-1)
    if A.shape != (n, n) or poles.size != n:
        raise ParameterError(f"acker: need A ({n}, {n}) and {n} poles, got A {A.shape} and {poles.size} poles")
    # W = [b, A b, ..., A^(n-1) b]
    W = np.empty((n, n))
    col = b
    for j in range(n):
        W[:, j] = col
        col = A @ col
    if np.linalg.matrix_rank(W) != n:
        raise ParameterError("acker: the pair (A, b) is not controllable; pole placement is impossible")
    # p(A) = Σ_i p_i A^(n-i), coefficients of p(s) = s^n + p_1 s^(n-1) + ... + p_n
    p = np.real(np.poly(poles))
    pA = p[n] * np.eye(n)
    Ai = np.eye(n)
    for i in range(1, n + 1):
        Ai = Ai @ A
        pA = pA + p[n - i] * Ai
    # k^T = e_n^T W^-1 p(A)
    return np.linalg.solve(W, pA)[-1, :]


def dare(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Stabilising solution X of the DARE and the gain G of the discrete LQR u = -G x.

    X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q;   G = (R + B^T X B)^-1 B^T X A.

    Parameters
    ----------
    A : (n, n), B : (n, m), Q : (n, n) symmetric >= 0, R : (m, m) symmetric > 0.

    Returns
    -------
    (X (n, n), G (m, n))
    """
    A, B, Q, R = (np.asarray(M, dtype=float) for M in (A, B, Q, R))

    def compute() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        import scipy.linalg

        X = scipy.linalg.solve_discrete_are(A, B, Q, R)
        G = np.linalg.solve(B.T @ X @ B + R, B.T @ X @ A)
        return X, G

    X, G = memoised("dare", __file__, (A, B, Q, R), compute)
    return X, G
