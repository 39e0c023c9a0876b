"""MPC FMU adapter: :class:`components.mpc.Mpc` behind FMI 2.0 co-simulation (the controller interface).

Interface (DESIGN.md section 5), structured names 1-based:

- inputs ``xhat[1..12]`` (state estimate, order ``x y z phi theta psi u v w p q r``), ``dhat[1..6]``
  (lumped accelerations on u' v' w' p' q' r', m/s² and rad/s²), ``ref_pos[1..4]``, ``ref_vel[1..4]``,
  ``ref_acc[1..4]`` (reference x, y, z, psi and its first two time derivatives);
- output ``omega[1..4]``, the rotor speed command (rad/s, within ±omega_max);
- diagnostics ``solve_time`` (s, OSQP run time of the command in use), ``wall_time`` (s, whole call),
  ``iterations`` (Integer, OSQP iterations), ``status`` (Integer, below) and ``solve_count``
  (Integer, QP solves so far).

``status`` codes (:class:`components.mpc.MpcStatus`): 0 solved; 1 solved to relaxed tolerances (used);
2 iteration limit, 3 time limit, 4 infeasible, 5 solver error or non-finite solution, 6 non-finite input:
for 2-6 the command is the safe one (the last accepted plan shifted by the solves since, hover once it
runs out). A solver failure never fails ``doStep``; -1 only before the end of initialisation.

Parameters: the vehicle parameters of the nominal model (every field of
:class:`components.params.VehicleParams` under its own name, with ``parameter_set``: the rule of the
UUVPlant FMU), ``Ts`` (s, nominal MPC step), ``solve_every`` (Integer), ``horizon`` (Integer),
``Q[1..12]``, ``R[1..4]``, ``tilt_constraint`` (Boolean), ``tilt_limit`` (rad), ``slack_linear``,
``slack_quadratic``, ``mode`` ('model', 'feedforward' or 'none'), ``yaw_tolerance`` (rad),
``operating_point`` ('hover' or 'steady'), ``estimated_channels`` (Integer, 4 or 6), and
the OSQP settings ``osqp_eps_abs``, ``osqp_eps_rel``, ``osqp_max_iter`` (Integer), ``osqp_time_limit``
(s, 0 = none), ``osqp_polishing`` (Boolean), ``osqp_rho``, ``osqp_alpha``, ``osqp_adaptive_rho_interval``
(Integer); meanings and defaults are those of the :class:`components.mpc.MpcSettings` field of the
same name without the ``osqp_`` prefix (which keeps the solver's ``rho`` apart from the water density).

Reference preview: ``preview`` (Boolean, default false) and the trajectory description of the Reference
FMU, declared by the same code (:mod:`fmus._trajectory`: ``kind`` and its parameters, same names, units
and defaults). With ``preview`` false the MPC extrapolates ``ref_pos/vel/acc`` over the horizon (p + v t
+ a t²/2) and the trajectory parameters have no effect (a warning names those the host set). With
``preview`` true it builds the same :mod:`components.reference` trajectory and evaluates it over the
horizon at t + k·n·h, t the time of the inputs (t0 for call 0, t + h in ``doStep(t, h)``): the component
:class:`components.mpc.Mpc` with ``reference=`` and ``step(..., t=)``. Give it the Reference FMU's values
(the scenarios' ``preview`` variants do); at each step until the first mismatch the adapter compares
``ref_pos/vel/acc`` with the description at t and warns once if they differ (other parameters, a Jacobi
master, or a step multiple k > 1, which hands the MPC the inputs of t + h_base, not t + k h_base).

Step size and multi-rate: the QP follows the communication step h given to ``doStep`` (a new step
size builds and caches a new QP). Each ``doStep`` is one call of :meth:`components.mpc.Mpc.step`:
the MPC solves every ``n``-th call and holds its command in between, the MPC step being n·h, with
n = ``solve_every`` when >= 1 and n = max(1, round(Ts / h)) when ``solve_every = 0`` (the default).
So either the master calls the FMU every base step h and it re-solves every n-th step (``Ts`` or
``solve_every``), or the master calls it with a step multiple k (h = k·h_base) and it solves at
every call, discretised at k·h_base (then Ts = k·h_base gives n = 1).

Why this decimation beside the master's ``step_multiple``: it samples the estimate at t_(jn) and applies
the command from that same instant, the zero-delay sampled-data controller of
:func:`components.closed_loop.simulate`; a step multiple k under Gauss-Seidel hands the MPC the estimate
of t_(jk+1), one base step after its nominal sampling instant (below). Both work; the decimation is the
exact scheme for a controller with direct feedthrough and lets a study vary h with Ts fixed
(fmus/README.md, "MPC multi-rate").

Timing (designed for the Gauss-Seidel master; the same as :func:`components.closed_loop.simulate`):

- ``doStep(t, h)`` reads its inputs as the estimate and the reference at the *end* of the step, t + h
  (under Gauss-Seidel the observer and the reference FMU have just stepped to t + h), and outputs the
  command the plant applies from t + h on. Every output therefore depends directly on every input
  (declared in ``ModelStructure/Outputs``): a Gauss-Seidel master orders the MPC after the observer
  and the reference and before the plant's next step, with no delay. Under a Jacobi master the
  inputs are those of t and the command is one step late.
- Initial point: after exitInitializationMode the outputs are the first command (call 0, the QP for
  the nominal ``Ts`` since the step size is not known yet), computed from the inputs present then and,
  until the first ``doStep``, computed afresh (from a new controller, so that the result does not
  depend on how often the host set the inputs) whenever the outputs are read after the inputs changed.
  ``doStep`` number j (0-based) is call j + 1. With ``Ts`` = n·h this is exactly the sequence of calls
  of :func:`components.closed_loop.simulate`; otherwise the first command used the QP for ``Ts`` and a
  warning says so at the first step.
- With a step multiple k under the orchestrator's Gauss-Seidel master, the MPC steps at the base steps
  0, k, 2k, ... with h = k·h_base on the estimate and reference at t_(jk+1) (the observer and the
  reference have just made their base step); each command is applied from the next base step on until
  the next solve's, so the first command (call 0) holds one base step and every later one k base steps
  (tests/integration/test_control_fmus.py pins this against a component loop).
"""

from __future__ import annotations

import numpy as np

from components import errors, mpc, params, reference

from . import _ports, _trajectory, _vehicle
from ._ports import INPUT, OUTPUT, PARAMETER, DefaultExperiment, Status

__all__ = ["MPC"]

OSQP_SETTINGS = ("eps_abs", "eps_rel", "max_iter", "time_limit", "polishing", "rho", "alpha", "adaptive_rho_interval")
"""MpcSettings fields that are FMU parameters ``osqp_<field>``."""
NOT_STARTED = -1
"""``status`` before the end of initialisation (no command computed yet)."""
REFERENCE_TOLERANCE = 1e-9
"""With ``preview``: largest |ref input - description| / (1 + |description|) before a warning (the Reference FMU
evaluates the same description at the same time: they agree exactly)."""


class MPC(_ports.PortSlave):
    """Linear MPC on OSQP as an FMI 2.0 co-simulation slave (see the module docstring)."""

    description = "Linear MPC of the UUV on OSQP, controller interface (uuv-cosim DESIGN.md sections 4-5)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        vehicle = params.VehicleParams()
        s = mpc.MpcSettings()
        self._controller_in, self._omega = _vehicle.declare_controller_ports(self)
        inputs = [p.name for p in self.ports if p.causality == INPUT]
        self._solve_time = self.add_real("solve_time", OUTPUT, "s", "OSQP run time of the command in use")
        self._wall_time = self.add_real("wall_time", OUTPUT, "s", "Wall time of the controller call of the command "
                                        "in use (targets, update, solve)")
        self.add_other("iterations", "Integer", OUTPUT, "OSQP iterations of the command in use (no unit: Integer)", 0)
        self.add_other("status", "Integer", OUTPUT,
                       "Outcome of the solve of the command in use: 0 solved, 1 solved inaccurate, 2 iteration limit, "
                       "3 time limit, 4 infeasible, 5 solver error, 6 non-finite input (2-6: safe command), "
                       "-1 not yet initialised (no unit: Integer)", NOT_STARTED)
        self.add_other("solve_count", "Integer", OUTPUT, "Number of QP solves so far (no unit: Integer)", 0)

        _vehicle.add_vehicle_parameters(self, role="Nominal model: ")
        self.add_real("Ts", PARAMETER, "s", "Nominal MPC step: with solve_every = 0 the MPC solves every "
                      "max(1, round(Ts / h)) calls; the first command uses the QP for Ts", s.Ts)
        self.add_other("solve_every", "Integer", PARAMETER,
                       "Solve every n-th doStep (n >= 1) and hold in between, MPC step n h; 0: n from Ts "
                       "(no unit: Integer)", 0)
        self.add_other("horizon", "Integer", PARAMETER, "Prediction horizon N, MPC steps, >= 1 (no unit: Integer)",
                       s.horizon)
        self._Q = self.add_vector("Q", 12, PARAMETER, "1",
                                  "Weight of state {i} (x y z phi theta psi u v w p q r), per SI unit squared, >= 0",
                                  s.Q)
        self._R = self.add_vector("R", 4, PARAMETER, "1",
                                  "Weight of delta-nu of rotor {i}, per (rad2/s2)2, > 0", s.R)
        self.add_other("tilt_constraint", "Boolean", PARAMETER,
                       "Soft limit |phi|, |theta| <= tilt_limit on (no unit: Boolean)", s.tilt_limit is not None)
        self.add_real("tilt_limit", PARAMETER, "rad", "Soft limit on |phi| and |theta|, > 0", s.tilt_limit or 0.35)
        self.add_real("slack_linear", PARAMETER, "1", "Linear penalty on the tilt slack, per rad, > 0", s.slack_linear)
        self.add_real("slack_quadratic", PARAMETER, "1", "Quadratic penalty on the tilt slack, per rad2, > 0",
                      s.slack_quadratic)
        self.add_other("mode", "String", PARAMETER,
                       "Disturbance compensation: 'model' (dhat in the prediction), 'feedforward' (the paper's: "
                       "-B_m^-1 dhat on w' p' q' r'), 'none' (no unit: String)", s.mode)
        self._declare_osqp_parameters(s)
        self.add_real("yaw_tolerance", PARAMETER, "rad",
                      "The QP is re-linearised when the reference yaw moves by this much, > 0", s.yaw_tolerance)
        self.add_other("operating_point", "String", PARAMETER,
                       "Prediction model: 'hover' or 'steady' (linearised at the steady-flight rotor input: "
                       "thrust on the tilt gain, gyroscopic coupling) (no unit: String)", s.operating_point)
        self.add_other("estimated_channels", "Integer", PARAMETER,
                       "'steady': disturbance channels the observer estimates (4 or 6), re-referenced to the "
                       "MPC's model (no unit: Integer)", s.estimated_channels)
        self._declare_preview_parameters()

        parameters = [p.name for p in self.ports if p.causality == PARAMETER]
        outputs = [p.name for p in self.ports if p.causality == OUTPUT]
        for name in outputs:
            if name == "solve_count":
                self.depends(name, direct=tuple(inputs), initial=())
            else:
                self.depends(name, direct=tuple(inputs), initial=(*inputs, *parameters))
        self.seal_ports()
        r = self.real_values
        r[self._omega] = vehicle.hover_omega
        self._x = r[self._controller_in]
        self._views = (self._x[0:12], self._x[12:18], self._x[18:22], self._x[22:26], self._x[26:30])
        self._out_omega = r[self._omega]
        self._vr = {n: self.port[n].value_reference for n in ("iterations", "status", "solve_count")}
        self._snapshot: np.ndarray | None = None
        self._Ts = s.Ts
        self._solve_every = 0
        self._multiple: int | None = None
        """Mpc.step's ``multiple``: solve_every when >= 1, else None (from Ts), fixed at initialisation."""
        self._solves = 0
        self.settings = None
        self.params = None
        self.controller = None
        self.trajectory: reference.Reference | None = None
        """With ``preview``: the trajectory description evaluated over the horizon (else None)."""
        self._warned_inconsistent = False


    def _declare_preview_parameters(self) -> None:
        """``preview`` and the trajectory description, declared as the Reference FMU declares it."""
        self.add_other("preview", "Boolean", PARAMETER,
                       "Evaluate the trajectory description (kind and its parameters, the Reference FMU's) over "
                       "the horizon instead of extrapolating ref_pos/vel/acc (no unit: Boolean)", False)
        _trajectory.declare_trajectory_parameters(self, role="preview: ")

    def _declare_osqp_parameters(self, s: mpc.MpcSettings) -> None:
        """The OSQP settings as parameters, with the defaults of ``s``."""
        self.add_real("osqp_eps_abs", PARAMETER, "1", "OSQP absolute tolerance (scaled QP), > 0", s.eps_abs)
        self.add_real("osqp_eps_rel", PARAMETER, "1", "OSQP relative tolerance, > 0", s.eps_rel)
        self.add_other("osqp_max_iter", "Integer", PARAMETER,
                       "OSQP iteration limit, >= 1; reaching it gives status 2 (no unit: Integer)", s.max_iter)
        self.add_real("osqp_time_limit", PARAMETER, "s", "OSQP time limit, >= 0 (0: none; a limit makes results "
                      "machine-dependent)", s.time_limit or 0.0)
        self.add_other("osqp_polishing", "Boolean", PARAMETER, "OSQP solution polishing (no unit: Boolean)",
                       s.polishing)
        self.add_real("osqp_rho", PARAMETER, "1", "OSQP initial ADMM step rho, > 0", s.rho)
        self.add_real("osqp_alpha", PARAMETER, "1", "OSQP relaxation parameter, in (0, 2)", s.alpha)
        self.add_other("osqp_adaptive_rho_interval", "Integer", PARAMETER,
                       "OSQP iterations between rho updates, >= 0 (0: automatic) (no unit: Integer)",
                       s.adaptive_rho_interval)

    # ---------------------------------------------------------------- parameters
    def _settings(self) -> object:
        r = self.real_values
        time_limit = float(self.value("osqp_time_limit"))
        if time_limit < 0.0:
            raise errors.ParameterError(owner="MPC", parameter="osqp_time_limit",
                                        problem=f"must be >= 0 (0: none), got {time_limit!r}")
        for name, sl in (("Q", self._Q), ("R", self._R)):
            for i, v in enumerate(r[sl]):
                if (name == "Q" and v < 0.0) or (name == "R" and not v > 0.0):
                    need = ">= 0" if name == "Q" else "> 0"
                    raise errors.ParameterError(owner="MPC", parameter=f"{name}[{i + 1}]",
                                                problem=f"must be {need}, got {float(v)!r}")
        values = dict(
            Ts=float(self.value("Ts")), horizon=int(self.value("horizon")), Q=tuple(r[self._Q]), R=tuple(r[self._R]),
            tilt_limit=float(self.value("tilt_limit")) if self.value("tilt_constraint") else None,
            slack_linear=float(self.value("slack_linear")), slack_quadratic=float(self.value("slack_quadratic")),
            mode=str(self.value("mode")), eps_abs=float(self.value("osqp_eps_abs")),
            eps_rel=float(self.value("osqp_eps_rel")), max_iter=int(self.value("osqp_max_iter")),
            time_limit=time_limit if time_limit > 0.0 else None, polishing=bool(self.value("osqp_polishing")),
            rho=float(self.value("osqp_rho")), alpha=float(self.value("osqp_alpha")),
            adaptive_rho_interval=int(self.value("osqp_adaptive_rho_interval")),
            yaw_tolerance=float(self.value("yaw_tolerance")),
            operating_point=str(self.value("operating_point")),
            estimated_channels=int(self.value("estimated_channels")),
        )
        try:
            return mpc.MpcSettings(**values)
        except errors.ParameterError as exc:
            raise exc.renamed("MPC", {name: f"osqp_{name}" for name in OSQP_SETTINGS}) from exc

    def initialize(self) -> None:
        vehicle = _vehicle.vehicle_params_of(self)
        settings = self._settings()
        solve_every = int(self.value("solve_every"))
        if solve_every < 0:
            raise errors.ParameterError(owner="MPC", parameter="solve_every",
                                        problem=f"must be >= 0 (0: from Ts), got {solve_every}")
        self.params, self.settings, self._solve_every, self._Ts = vehicle, settings, solve_every, settings.Ts
        self._multiple = solve_every if solve_every >= 1 else None
        self._snapshot = None
        self._warned_inconsistent = False
        if self.value("preview"):
            self.trajectory = _trajectory.trajectory_of(self, "MPC")
        else:
            self.trajectory = None
            unused = _trajectory.unused_groups(self, None)
            if unused:
                self.log(f"MPC: preview = false does not use the trajectory parameters {unused} that were set; "
                         "they have no effect (set preview = true to evaluate the trajectory over the horizon)",
                         status=Status.warning)

    def initial_outputs(self) -> None:
        """Call 0 from the current inputs, from a fresh controller unless the inputs are those already used."""
        if self._snapshot is not None and np.array_equal(self._snapshot, self._x, equal_nan=True):
            return
        self.controller = mpc.Mpc(self.params, self.settings, reference=self.trajectory)
        self._solves = 0
        self._snapshot = self._x.copy()
        t = self.start_time if self.trajectory is not None else None
        self._write(self.controller.step(self._Ts, *self._views, multiple=1, t=t))

    # ---------------------------------------------------------------- step
    def _write(self, result: object) -> None:
        if result is self._last_result:
            return  # the held command (a step between solves): the outputs already show it
        self._solves += 1
        self._last_result = result
        self._out_omega[:] = result.omega
        r = self.real_values
        r[self._solve_time] = result.solve_time
        r[self._wall_time] = result.wall_time
        v = self._values
        v[self._vr["iterations"]] = int(result.iterations)
        v[self._vr["status"]] = int(result.status)
        v[self._vr["solve_count"]] = self._solves

    _last_result = None

    def step(self, current_time: float, step_size: float) -> None:
        if not self.stepped:
            self._check_first_step(step_size)
        t = None
        trajectory = self.trajectory
        if trajectory is not None:
            t = current_time + step_size
            if not self._warned_inconsistent:
                self._check_reference_inputs(trajectory, t)
        # multiple and t by position (Mpc.step's last two parameters): no keyword arguments per call; _write
        # returns at once for the held result between solves
        self._write(self.controller.step(step_size, *self._views, self._multiple, t))

    def _check_first_step(self, step_size: float) -> None:
        """Warn if the first command's QP (for Ts) differs from the MPC step of the steps, n·h."""
        n = self._solve_every or max(1, round(self._Ts / step_size))
        if abs(n * step_size - self._Ts) > 1e-12 * max(1.0, self._Ts):
            self.log(f"MPC: the first command used the QP for Ts = {self._Ts!r} s, later ones use the MPC step "
                     f"{n} x {step_size!r} s = {n * step_size!r} s (set Ts = solve_every * h to avoid this)",
                     status=Status.warning)

    def _check_reference_inputs(self, trajectory: reference.Reference, t: float) -> None:
        """Warn once if ref_pos/vel/acc differ from the trajectory description at t (the preview's stage 0)."""
        expected = np.concatenate(trajectory.evaluate(t))
        given = np.concatenate(self._views[2:5])
        worst = int(np.argmax(np.abs(given - expected) / (1.0 + np.abs(expected))))
        if abs(given[worst] - expected[worst]) > REFERENCE_TOLERANCE * (1.0 + abs(expected[worst])):
            self._warned_inconsistent = True
            name = f"ref_{('pos', 'vel', 'acc')[worst // 4]}[{worst % 4 + 1}]"
            self.log(f"MPC: preview = true but the input {name} = {given[worst]!r} at t = {t!r} s differs from the "
                     f"trajectory description's {expected[worst]!r}: give the MPC the Reference's kind and "
                     "parameters (a Gauss-Seidel master at step multiple 1 makes them equal; a Jacobi master or a "
                     "step multiple k > 1 hands the MPC older inputs)", status=Status.warning)
