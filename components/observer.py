"""Extended-state observer (ESO) of the UUV, discrete, in current-estimator form (DESIGN.md section 4).

Model: the hover linearisation of :mod:`components.linearization` extended with k = 4 (w', p', q', r')
or k = 6 (u', v', w', p', q', r') constant lumped disturbance accelerations, z = [x (12); d (k)],
d' = 0 (or, with ``disturbance_order = 2``, ramps: z = [x; d; d'], d'' = 0), discretised with a
zero-order hold at the step h the caller actually uses. Each step, with the
rotor speeds Ω applied during the step that just ended and the new measurement y = [x y z phi theta psi]::

    dnu = Ω|Ω| - nu0                       (applied input, rad²/s²)
    z⁻  = Ad z + Bu dnu                    (predict)
    z   = z⁻ + L (y - C z⁻)                (correct: current estimator)

so that the estimation error obeys e_k = (I - L C) Ad e_{k-1}; its eigenvalues are those of Ad - L C Ad.
The two lines run as one product z <- [(I - L C) Ad, (I - L C) Bu, L] [z; dnu; y] (about 6 us a step).

Gains:
- ``method = "bandwidth"``: one pole cluster per chain. A chain is (position, velocity[, disturbance])
  for x, y, z and (angle, rate[, disturbance]) for phi, theta, psi, the disturbance state belonging to
  the chain when that channel is estimated. The hover model couples the chains one way only (attitude
  -> translation through the tilt block, roll/pitch -> yaw through the buoyancy moment), so with an
  ordering phi, theta, psi, x, y, z the matrix Ad is block lower-triangular. A block-diagonal gain
  (each chain corrected by its own measurement only) keeps (I - L C) Ad block-triangular, whose
  eigenvalues are those of the diagonal blocks: each chain's gain is placed exactly on its own
  single-output pair (Ad_ii, c Ad_ii) with Ackermann's formula (:func:`components.lti_design.acker`), which accepts
  repeated poles (the multi-output :func:`control.place` refuses a pole repeated more than
  rank(C) times and iterates slowly). Continuous poles -ω (1 + spread·j), j centred on 0 (spread = 0:
  (s + ω)^n, the classic bandwidth parameterisation), are mapped to z = exp(-λ h).
- ``method = "kalman"``: steady-state Kalman gain of the current estimator, L = P C^T (C P C^T + R)^-1
  with P the a-priori covariance from :func:`components.lti_design.dare`, process noise Qd = diag(q) h.

``extended = False`` is the baseline: the same observer without disturbance states (dhat = 0).
Gains are cached per (h, linearisation yaw); the yaw follows the measured yaw in steps of
``yaw_tolerance`` when ``track_yaw`` is set.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from .errors import InputError, ParameterError
from .linearization import DISTURBANCE_ROWS, HoverModel, discretize, extended_model, hover_linearization
from .lti_design import acker, dare
from .params import VehicleParams

__all__ = ["MEASURED", "ExtendedStateObserver", "ObserverGains", "measurement_noise_from_sensors"]

MEASURED = ("x", "y", "z", "phi", "theta", "psi")
"""The measured channels, in the order of the observer's input y."""

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class ObserverGains:
    """Discrete observer matrices for one step size and linearisation yaw."""

    h: float
    """Observer step, s."""
    psi0: float
    """Yaw of the linearisation, rad."""
    Ad: NDArray[np.float64]
    """(n, n) ZOH state matrix of the (extended) model, n = 12 + k (12 for the baseline)."""
    Bu: NDArray[np.float64]
    """(n, 4) ZOH input matrix for delta-nu."""
    C: NDArray[np.float64]
    """(6, n) measurement matrix."""
    L: NDArray[np.float64]
    """(n, 6) current-estimator gain."""
    poles: NDArray[np.complex128]
    """Discrete poles asked for (bandwidth method, chain by chain) or obtained (Kalman method)."""
    model: HoverModel
    """The continuous hover model the matrices come from."""
    M: NDArray[np.float64]
    """(n, n + 10) fused update [(I - L C) Ad, (I - L C) Bu, L] acting on [z; dnu; y] (see :meth:`step`)."""


def measurement_noise_from_sensors(suite: Mapping[str, object], h: float, floor: float = 1e-12) -> NDArray[np.float64]:
    """Equivalent white-noise variances (6,) of x y z phi theta psi at the observer step ``h`` (s), m² and rad².

    ``suite`` maps channel names to error models with the fields of :class:`components.sensors.SensorChannel`
    (``variance`` = sigma² + delta²/12, ``period`` P, ``noise_tau`` tau); a channel not listed is exact. A
    sample error is seen by the observer for about max(P, 2 tau, h) / h steps (held between samples, or
    correlated as Gauss-Markov noise), so the white sequence at step h with the same low-frequency power
    (2 sigma² tau, or sigma² P) has variance R = sigma² max(P, 2 tau, h) / h. Biases and delays are not
    noise: no observer removes them, and they are left out. ``floor`` keeps R > 0 for exact channels.
    """
    if not (math.isfinite(h) and h > 0.0):
        raise ParameterError(f"measurement_noise_from_sensors: step 'h' must be finite and > 0, got {h!r}")
    unknown = sorted(set(suite) - set(MEASURED) - {"u", "v", "w", "p", "q", "r"})
    if unknown:
        raise ParameterError(f"measurement_noise_from_sensors: unknown channels {unknown} (valid: {MEASURED})")
    out = np.full(6, float(floor))
    for i, name in enumerate(MEASURED):
        spec = suite.get(name)
        if spec is None:
            continue
        var = float(spec.variance)  # type: ignore[attr-defined]
        held = max(float(spec.period), 2.0 * float(spec.noise_tau), h)  # type: ignore[attr-defined]
        out[i] = max(var * held / h, floor)
    return out


def _as3(owner: str, name: str, value: float | NDArray) -> NDArray[np.float64]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ParameterError(f"{owner}: parameter '{name}' must be 1 or 3 finite values > 0 (rad/s), got {value!r}")
    return arr


def _cluster(omega: float, n: int, spread: float) -> list[float]:
    """n continuous pole magnitudes around omega: omega (1 + spread (j - (n-1)/2)), j = 0..n-1."""
    return [omega * (1.0 + spread * (j - 0.5 * (n - 1))) for j in range(n)]


class ExtendedStateObserver:
    """Discrete extended-state observer (or the baseline Luenberger observer with ``extended=False``).

    Parameters
    ----------
    params : VehicleParams
        Nominal vehicle model.
    channels : int
        4 (w', p', q', r') or 6 (u', v', w', p', q', r') disturbance channels.
    extended : bool
        False for the baseline observer without disturbance states.
    method : str
        "bandwidth" (pole placement, one cluster per chain) or "kalman" (steady-state Kalman gain).
    bandwidth_position, bandwidth_attitude : float or (3,)
        Observer bandwidths ω_o of the x, y, z and phi, theta, psi chains, rad/s (defaults 6 and 18,
        DESIGN.md's prototype). With 6 channels, the MPC in mode 'model' and the rigid body (no
        hydrodynamic damping), 6/18 let a slow oscillation grow in S2 once the held yaw disturbance makes
        the rotor gyroscopic coupling Jrw Ω_r (p, q) large (limit cycle near 8 cm after 60 s); 8/20 grew
        more slowly; 10/20 stayed at 0.3 mm for 160 s. With 4 channels, or with hydrodynamics on, 6/18
        stayed stable. Prefer 10/20 for the 6-channel ESO.
    disturbance_order : int
        1: each lumped disturbance is a constant (d' = 0, the paper's ESO); 2: a ramp (d'' = 0, one more
        state per channel, its rate): no steady lag on ramps and less lag on slow sines at the same
        bandwidth, at the price of a fourth pole per chain (more noise passed). ``dhat_rate`` gives d'.
    spread : float
        Relative spread of the poles within a cluster (default 0: all poles of a chain at -ω).
    process_noise : (n,) or None
        Kalman method: continuous process-noise intensities per extended state (defaults given below).
    measurement_noise : (6,) or None
        Kalman method: measurement variances of x y z (m²) and phi theta psi (rad²); for a sensor suite use
        :func:`measurement_noise_from_sensors` (the equivalent white noise at the observer step).
    psi0 : float
        Initial linearisation yaw, rad.
    track_yaw : bool
        Re-linearise at the measured yaw, quantised to ``yaw_tolerance`` (rad).
    """

    def __init__(
        self,
        params: VehicleParams,
        *,
        channels: int = 4,
        extended: bool = True,
        method: str = "bandwidth",
        bandwidth_position: float | NDArray = 6.0,
        bandwidth_attitude: float | NDArray = 18.0,
        spread: float = 0.0,
        disturbance_order: int = 1,
        process_noise: NDArray | None = None,
        measurement_noise: NDArray | None = None,
        psi0: float = 0.0,
        track_yaw: bool = True,
        yaw_tolerance: float = 0.05,
    ) -> None:
        owner = "ExtendedStateObserver"
        if channels not in DISTURBANCE_ROWS:
            raise ParameterError(f"{owner}: parameter 'channels' must be 4 or 6, got {channels!r}")
        if method not in ("bandwidth", "kalman"):
            import difflib

            near = difflib.get_close_matches(str(method), ["bandwidth", "kalman"], n=1)
            raise ParameterError(f"{owner}: parameter 'method' must be 'bandwidth' or 'kalman', got {method!r}"
                                 + (f"; did you mean '{near[0]}'?" if near else ""))
        if disturbance_order not in (1, 2):
            raise ParameterError(f"{owner}: parameter 'disturbance_order' must be 1 or 2, got {disturbance_order!r}")
        if not (math.isfinite(spread) and 0.0 <= spread < 0.5):
            raise ParameterError(f"{owner}: parameter 'spread' must be in [0, 0.5), got {spread!r}")
        if not (math.isfinite(yaw_tolerance) and yaw_tolerance > 0.0):
            raise ParameterError(f"{owner}: parameter 'yaw_tolerance' must be > 0, got {yaw_tolerance!r}")
        self.params = params
        self._nu0 = float(params.hover_nu)  # per-rotor nu0 at hover, rad²/s² (params is frozen: read once)
        self.channels = int(channels)
        self.extended = bool(extended)
        self.method = method
        self.bandwidth_position = _as3(owner, "bandwidth_position", bandwidth_position)
        self.bandwidth_attitude = _as3(owner, "bandwidth_attitude", bandwidth_attitude)
        self.spread = float(spread)
        self.order = int(disturbance_order)
        self.n = 12 + (self.order * self.channels if self.extended else 0)
        self.process_noise = (
            self._default_process_noise() if process_noise is None else np.asarray(process_noise, float)
        )
        self.measurement_noise = (
            np.array([1e-6] * 3 + [1e-6] * 3) if measurement_noise is None else np.asarray(measurement_noise, float)
        )
        if self.process_noise.shape != (self.n,) or np.any(self.process_noise < 0):
            raise ParameterError(f"{owner}: parameter 'process_noise' must be {self.n} values >= 0")
        if self.measurement_noise.shape != (6,) or np.any(self.measurement_noise <= 0):
            raise ParameterError(f"{owner}: parameter 'measurement_noise' must be 6 values > 0")
        self.psi0 = float(psi0)
        self.track_yaw = bool(track_yaw)
        self.yaw_tolerance = float(yaw_tolerance)
        self._cache: dict[tuple[float, float], ObserverGains] = {}
        rows = DISTURBANCE_ROWS[self.channels]
        # dhat[rows] = z[12:]; the rows are contiguous (w' p' q' r' or u' .. r')
        self._dslice = slice(rows[0] - 6, rows[-1] - 6 + 1)
        # work vector v = [z (n); dnu (4); y (6)]: the fused update is z <- M v
        self._v = np.zeros(self.n + 10)
        self._z = self._v[: self.n]
        self._z_new = np.zeros(self.n)
        self._dnu = self._v[self.n : self.n + 4]  # views of v written by step: rotor speeds, then dnu
        self._y = self._v[self.n + 4 :]
        self._recent: dict[tuple[float, float], ObserverGains] = {}
        """(h, yaw key) as passed -> gains: a master's step sizes t_(k+1) - t_k differ from h by an ulp from
        step to step; one dictionary look-up finds the gains of each (:meth:`gains` rounds h to 12 digits)."""
        self._initialized = False
        self.linearization_yaw = self.psi0
        """Yaw (rad) of the model used by the last step."""

    # ------------------------------------------------------------------ gains
    def _default_process_noise(self) -> NDArray[np.float64]:
        # intensities: small on kinematics, larger on accelerations, largest on the disturbances
        q = np.array([1e-8] * 6 + [1e-4] * 3 + [1e-3] * 3)
        if not self.extended:
            return q
        if self.order == 2:
            # the disturbance driven by its rate, the rate by white noise
            return np.concatenate([q, np.full(self.channels, 1e-2), np.full(self.channels, 1.0)])
        return np.concatenate([q, np.full(self.channels, 1.0)])

    def _yaw_key(self, psi: float) -> float:
        if not self.track_yaw:
            return self.psi0
        # quantise to the tolerance and wrap to [-pi, pi): the model depends on sin/cos of psi0 only
        q = self.yaw_tolerance * round(psi / self.yaw_tolerance)
        return (q + math.pi) % (2.0 * math.pi) - math.pi

    def gains(self, h: float, psi0: float | None = None) -> ObserverGains:
        """Observer matrices for step ``h`` (s) and linearisation yaw ``psi0`` (rad), cached."""
        if not (math.isfinite(h) and h > 0.0):
            raise InputError(f"ExtendedStateObserver: step 'h' must be finite and > 0, got {h!r}")
        psi = self.psi0 if psi0 is None else float(psi0)
        key = (round(float(h), 12), psi)
        cached = self._cache.get(key)
        if cached is None:
            cached = self._compute_gains(float(h), psi)
            self._cache[key] = cached
        return cached

    def _chains(self) -> list[tuple[int, list[int], float]]:
        """(measured index, state indices, bandwidth) of each chain, in the order phi, theta, psi, x, y, z."""
        rows = list(DISTURBANCE_ROWS[self.channels]) if self.extended else []
        k = self.channels

        def dist(row: int) -> list[int]:
            # the chain's disturbance state (and its rate, order 2), if that channel is estimated
            if row not in rows:
                return []
            j = 12 + rows.index(row)
            return [j, j + k] if self.order == 2 else [j]

        chains = []
        for axis in range(3):
            chains.append((3 + axis, [3 + axis, 9 + axis, *dist(9 + axis)], float(self.bandwidth_attitude[axis])))
        for axis in range(3):
            chains.append((axis, [axis, 6 + axis, *dist(6 + axis)], float(self.bandwidth_position[axis])))
        return chains

    def _compute_gains(self, h: float, psi0: float) -> ObserverGains:
        model = hover_linearization(self.params, psi0=psi0, channels=self.channels)
        Ae, Be, Ce = extended_model(model, extended=self.extended, order=self.order)
        Ad, Bu = discretize(Ae, Be, h)
        CAd = Ce @ Ad
        if self.method == "bandwidth":
            L = np.zeros((self.n, 6))
            poles_list: list[complex] = []
            for meas, idx, omega_o in self._chains():
                lam = _cluster(omega_o, len(idx), self.spread)
                # continuous pole -λ  ->  discrete pole exp(-λ h)
                chain_poles = np.exp(-np.array(lam) * h)
                Aii = Ad[np.ix_(idx, idx)]
                # single output: the chain's first state (its measured position or angle)
                cA = Aii[0:1, :]
                # eig(Aii^T - (c Aii)^T l^T) = poles  <=>  eig(Aii - l c Aii) = poles
                li = acker(Aii.T, cA.T, chain_poles)
                L[idx, meas] = li
                poles_list += list(chain_poles)
            poles = np.array(poles_list)
        else:
            Qd = np.diag(self.process_noise) * h
            Rm = np.diag(self.measurement_noise)
            # P = Ad P Ad^T - Ad P C^T (C P C^T + R)^-1 C P Ad^T + Qd  (a-priori covariance)
            P, _ = dare(Ad.T, Ce.T, Qd, Rm)
            # L = P C^T (C P C^T + R)^-1
            L = np.linalg.solve(Ce @ P @ Ce.T + Rm, Ce @ P).T
            poles = np.linalg.eigvals(Ad - L @ CAd)
        # z = z⁻ + L (y - C z⁻) with z⁻ = Ad z + Bu dnu  <=>  z = (I - L C) Ad z + (I - L C) Bu dnu + L y
        ILC = np.eye(self.n) - L @ Ce
        M = np.ascontiguousarray(np.hstack([ILC @ Ad, ILC @ Bu, L]))
        return ObserverGains(h=h, psi0=psi0, Ad=Ad, Bu=Bu, C=Ce, L=L, poles=np.asarray(poles), model=model, M=M)

    # ------------------------------------------------------------------ state
    def reset(self, y: Vec | None = None, xhat: Vec | None = None) -> None:
        """Forget the estimate; the next :meth:`step` initialises it from its measurement (or from ``xhat``)."""
        self._z[:] = 0.0
        self._initialized = False
        if xhat is not None:
            self._z[0:12] = np.asarray(xhat, dtype=float)
            self._initialized = True
        elif y is not None:
            self._z[0:6] = np.asarray(y, dtype=float)
            self._initialized = True

    @property
    def xhat(self) -> Vec:
        """(12,) state estimate, DESIGN.md state order."""
        return self._z[0:12].copy()

    @property
    def dhat(self) -> Vec:
        """(6,) lumped disturbance estimate on u' v' w' p' q' r' (m/s², rad/s²); 0 where not estimated."""
        out = np.zeros(6)
        if self.extended:
            out[self._dslice] = self._z[12 : 12 + self.channels]
        return out

    @property
    def dhat_rate(self) -> Vec:
        """(6,) rate of the lumped disturbance estimate (m/s³, rad/s³); 0 unless ``disturbance_order = 2``."""
        out = np.zeros(6)
        if self.extended and self.order == 2:
            out[self._dslice] = self._z[12 + self.channels :]
        return out

    def step(self, y: Vec, omega: Vec, h: float) -> tuple[Vec, Vec]:
        """One observer update; returns (xhat (12,), dhat (6,)), new arrays.

        Parameters
        ----------
        y : (6,) measured x, y, z (m) and phi, theta, psi (rad).
        omega : (4,) rotor speeds applied during the step that just ended, rad/s.
        h : float
            Length of that step, s (the gains follow it; cached per value).

        The update is the fused z <- M [z; dnu; y] of :class:`ObserverGains` (one matrix-vector product).
        The measured yaw is first brought within π of the estimate's yaw, which makes the yaw innovation
        the wrapped one (the prediction moves the yaw by far less than π in a step).
        """
        v, yv, dnu = self._v, self._y, self._dnu
        try:
            if len(y) != 6 or len(omega) != 4:
                raise ValueError
            yv[:] = y
            dnu[:] = omega
        except (TypeError, ValueError):
            self._bad_shape(y, omega)
        # a sum is finite only if every term is (inf - inf is nan); finite values whose sum overflows are
        # checked one by one (math.fsum raised OverflowError on them)
        if not math.isfinite(sum(v[self.n :].tolist())):
            self._bad_input(y, omega)
        if not self._initialized:
            self._z[:] = 0.0
            self._z[0:6] = yv
            self._initialized = True
            return self.xhat, self.dhat
        key = (h, self._yaw_key(float(yv[5])))
        g = self._recent.get(key)
        if g is None:
            g = self.gains(h, key[1])
            if len(self._recent) >= 64:
                self._recent.clear()  # ever new step sizes or yaws: bounded memory
            self._recent[key] = g
        self.linearization_yaw = g.psi0
        # dnu = Ω|Ω| - nu0, on Python floats (the same IEEE products and differences as numpy's ufuncs, in a
        # third of their per-call time for 4 values)
        nu0 = self._nu0
        a, b, c, d = dnu.tolist()
        dnu[:] = (a * abs(a) - nu0, b * abs(b) - nu0, c * abs(c) - nu0, d * abs(d) - nu0)
        # yaw measurement within π of the estimate: y - C z⁻ then is the wrapped innovation
        dpsi = yv[5] - v[5]
        if abs(dpsi) > math.pi:
            yv[5] = v[5] + math.remainder(dpsi, 2.0 * math.pi)
        # z = (I - L C) Ad z + (I - L C) Bu dnu + L y
        np.dot(g.M, v, out=self._z_new)
        self._z[:] = self._z_new
        return self.xhat, self.dhat

    def _bad_shape(self, y: Vec, omega: Vec) -> NoReturn:
        """Raise the InputError that names the input with the wrong number of values (y first, then omega)."""
        for name, a, size, what in (("y", y, 6, "x y z phi theta psi"), ("omega", omega, 4, "rotor speeds, rad/s")):
            try:
                ok = len(a) == size
                np.asarray(a, dtype=float).reshape(size)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise InputError(f"ExtendedStateObserver: input '{name}' must have {size} values ({what}), "
                                 f"got shape {np.shape(a)}") from None
        raise InputError("ExtendedStateObserver: inputs 'y' and 'omega' must be 6 and 4 numbers")

    def _bad_input(self, y: Vec, omega: Vec) -> None:
        """Raise the InputError that names the non-finite input (none when every value is finite)."""
        if not np.all(np.isfinite(np.asarray(y, dtype=float))):
            raise InputError(f"ExtendedStateObserver: input 'y' (x y z phi theta psi) must be 6 finite values, got {y}")
        if np.all(np.isfinite(np.asarray(omega, dtype=float))):
            return
        raise InputError(f"ExtendedStateObserver: input 'omega' must be 4 finite rotor speeds (rad/s), got {omega}")
