"""The per-step fast paths of :class:`fmus._ports.PortSlave` keep every check of the checked paths.

doStep skips its per-input finiteness check while every input is known finite (set_real sums what it writes),
gets remember the last list of value references once past the initial point, and non-Real values are held as
their Python type so that a get converts nothing. These tests drive each path against values computed
independently (the component itself, or plain arithmetic on a toy adapter); none times anything.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
from helpers import STATE, set_ports
from pythonfmu.enums import Fmi2Status

from components.integrators import PlantSimulator
from components.params import HydroParams, vehicle_params
from fmus import _ports
from fmus._ports import INPUT, OUTPUT, PARAMETER, SlaveCallError
from fmus.mpc import MPC
from fmus.observer import Observer
from fmus.plant import UUVPlant

PLANT_INPUTS = [f"omega[{i}]" for i in range(1, 5)] + [f"force[{i}]" for i in range(1, 4)] + \
               [f"torque[{i}]" for i in range(1, 4)]


class Adder(_ports.PortSlave):
    """A toy adapter: output ``total`` = ``gain`` (a + b) after each step, ``steps`` (Integer) counts the steps;
    ``fail_at`` (s): the step starting there raises."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_real("a", INPUT, "1", "First term")
        self.add_real("b", INPUT, "1", "Second term")
        self._total = self.add_real("total", OUTPUT, "1", "gain (a + b) after the last step")
        self.add_other("steps", "Integer", OUTPUT, "Steps made (no unit: Integer)", 0)
        self.add_other("odd", "Boolean", OUTPUT, "Odd number of steps (no unit: Boolean)", False)
        self.add_other("label", "String", PARAMETER, "A label (no unit: String)", "adder")
        self.add_real("gain", PARAMETER, "1", "Gain")
        self.add_real("fail_at", PARAMETER, "s", "Start time of the step that raises", -1.0)
        self.seal_ports()
        self.started_at: list[float] = []

    def initialize(self) -> None:
        self._gain = self.value("gain")

    def step(self, current_time: float, step_size: float) -> None:
        if current_time == self.value("fail_at"):
            raise RuntimeError("asked to fail")
        self.started_at.append(current_time)
        a, b = self.real_values[0:2].tolist()
        self.real_values[self._total] = self._gain * (a + b)  # Python floats: an overflow gives inf, no warning
        n = self._values[self.port["steps"].value_reference] + 1
        self._values[self.port["steps"].value_reference] = n
        self._values[self.port["odd"].value_reference] = n % 2 == 1


def _adder(**values: float) -> Adder:
    slave = Adder(instance_name="unit")
    set_ports(slave, gain=2.0, **values)
    slave.setup_experiment(0.0)
    slave.exit_initialization_mode()
    return slave


def _errors(slave: _ports.PortSlave) -> list[str]:
    return [m.msg for m in slave.log_queue if m.status >= Fmi2Status.error]


def _vr(slave: _ports.PortSlave, *names: str) -> list[int]:
    return [slave.port[n].value_reference for n in names]


def test_a_non_finite_input_after_steady_steps_is_refused_and_the_state_kept() -> None:
    """Steps on the remembered input list, then nan and inf through it and through another list: each refused
    with the checked path's message, the state kept; the trajectory is the simulator's without those steps."""
    plant = UUVPlant(instance_name="unit")
    plant.setup_experiment(0.0)
    plant.exit_initialization_mode()
    sim = PlantSimulator(vehicle_params("table1"), HydroParams(), x0=np.zeros(12), max_step=1e-3)
    vrs, state = _vr(plant, *PLANT_INPUTS), _vr(plant, *STATE)
    rng = np.random.default_rng(7)
    t = 0.0
    for k in range(8):
        u = np.concatenate([rng.uniform(5, 12, 4), rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.03, 0.03, 3)])
        bad = {2: (1, math.nan), 5: (9, math.inf)}.get(k)
        if bad is not None:
            before = plant.get_real(state)
            values = list(u)
            values[bad[0]] = bad[1]
            plant.set_real(vrs, values)
            assert not plant.do_step(t, 0.01)
            assert _errors(plant)[-1] == (f"UUVPlant: input {PLANT_INPUTS[bad[0]]} = {bad[1]!r} at t = {t!r} s "
                                          "is not finite; step refused, state kept")
            assert plant.get_real(state) == before
            continue
        if k == 6:  # another list (the checked path of set_real): a non-finite value refused alike
            plant.set_real(_vr(plant, "force[2]"), [-math.inf])
            assert not plant.do_step(t, 0.01)
            assert "input force[2] = -inf" in _errors(plant)[-1]
        plant.set_real(vrs, list(u))
        assert plant.do_step(t, 0.01)
        sim.t = t
        expected = sim.step(0.01, u[0:4], u[4:7], u[7:10])
        assert plant.get_real(state) == expected.tolist()  # bit for bit
        t += 0.01
    assert len(_errors(plant)) == 3


def test_finite_inputs_whose_sum_overflows_are_not_refused() -> None:
    adder = _adder()
    vrs = _vr(adder, "a", "b")
    for k, (a, b) in enumerate([(1.0, 2.0), (1e308, 1e308), (1e308, 1e308), (-1e308, -1e308), (3.0, -4.0)]):
        adder.set_real(vrs, [a, b])
        assert adder.do_step(0.1 * k, 0.1)
        assert adder.get_real(_vr(adder, "total")) == [2.0 * (a + b)]
    assert _errors(adder) == []
    assert adder.started_at == [0.1 * k for k in range(5)]


def test_a_non_finite_input_set_through_the_tools_own_setter_is_refused() -> None:
    """pythonfmu's variable setters (its FMU-state path) write past set_real: doStep checks again."""
    adder = _adder(a=1.0, b=1.0)
    assert adder.do_step(0.0, 0.1) and adder.do_step(0.1, 0.1)
    adder.vars[adder.port["b"].value_reference].setter(math.nan)
    assert not adder.do_step(0.2, 0.1)
    assert _errors(adder)[-1] == "Adder: input b = nan at t = 0.2 s is not finite; step refused, state kept"
    adder.set_real(_vr(adder, "b"), [5.0])
    assert adder.do_step(0.2, 0.1)
    assert adder.get_real(_vr(adder, "total")) == [12.0]


def test_a_step_that_raises_on_the_fast_path_is_reported_and_the_next_one_runs() -> None:
    adder = _adder(a=1.0, b=2.0, fail_at=0.2)
    for k in range(4):
        assert adder.do_step(0.1 * k, 0.1) is (k != 2)
    assert _errors(adder) == ["Adder: step at t = 0.2 s failed: asked to fail"]
    assert adder.started_at == [0.0, 0.1, 0.30000000000000004]
    assert adder.time == 0.1 * 3 + 0.1


def test_a_failed_second_initialisation_closes_the_fast_path() -> None:
    adder = _adder(a=1.0)
    assert adder.do_step(0.0, 0.1) and adder.do_step(0.1, 0.1)
    adder.real_values[adder.port["gain"].slot] = math.nan  # as if set before a repeated initialisation
    with pytest.raises(SlaveCallError, match="parameter 'gain' must be finite"):
        adder.exit_initialization_mode()
    assert not adder.do_step(0.2, 0.1)
    assert _errors(adder)[-1].startswith("Adder: cannot step, Adder: initialisation failed")


def test_gets_of_integers_booleans_and_strings_follow_the_values_on_every_list() -> None:
    adder = _adder(a=1.0, b=1.0)
    steps, odd, label = _vr(adder, "steps", "odd", "label")
    for k in range(1, 4):
        assert adder.do_step(0.1 * k, 0.1)
        for _ in range(2):  # the list's first read, then the remembered one
            assert adder.get_integer([steps]) == [k]
            assert adder.get_boolean([odd, odd]) == [k % 2 == 1] * 2
            assert adder.get_string([label]) == ["adder"]
            assert adder.get_integer([]) == []
    with pytest.raises(SlaveCallError, match=f"value reference {odd} is not a Integer"):
        adder.get_integer([steps, odd])
    with pytest.raises(SlaveCallError, match="is not a String"):
        adder.get_string(_vr(adder, "a"))


# imported by the test, not at collection: fmus.sensors adds its units to _ports.UNITS when imported, which
# test_fmu_adapters.py's table test (parametrized from UNITS at collection) does not read
ADAPTERS = ["plant.UUVPlant", "observer.Observer", "mpc.MPC", "disturbance.Disturbance", "reference.Reference",
            "pid.PID", "sensors.Sensors"]


@pytest.mark.parametrize("adapter", ADAPTERS)
def test_every_non_real_value_is_read_as_its_python_type(adapter: str) -> None:
    """Held as int, bool, str (gets convert nothing): before initialisation, after it, and after steps."""
    module, name = adapter.split(".")
    slave = getattr(importlib.import_module(f"fmus.{module}"), name)(instance_name="unit")
    kinds = {"Integer": (slave.get_integer, int), "Boolean": (slave.get_boolean, bool),
             "String": (slave.get_string, str)}

    def check() -> None:
        for kind, (get, expected) in kinds.items():
            ports = [p for p in slave.ports if p.kind == kind]
            for values in (get([p.value_reference for p in ports]), get([p.value_reference for p in ports])):
                assert [type(v) for v in values] == [expected] * len(ports), (kind, values)
                assert values == [slave.value(p.name) for p in ports]

    check()
    slave.setup_experiment(0.0)
    slave.exit_initialization_mode()
    check()
    for k in range(6):  # the MPC solves at the first and the sixth call (Ts = 5 h): new Integer outputs
        assert slave.do_step(0.01 * k, 0.01), _errors(slave)
        check()


def test_the_mpcs_integer_outputs_are_those_of_each_solve() -> None:
    mpc = MPC(instance_name="unit")
    mpc.setup_experiment(0.0)
    mpc.exit_initialization_mode()
    vrs = _vr(mpc, "iterations", "status", "solve_count")
    seen = [mpc.get_integer(vrs)]
    for k in range(11):
        assert mpc.do_step(0.01 * k, 0.01)
        seen.append(mpc.get_integer(vrs))
    result = mpc.controller.step(0.01, *mpc._views)  # call 12 of the component: the held result of solve 3
    assert [row[2] for row in seen] == [1] * 5 + [2] * 5 + [3] * 2  # solves at calls 0, 5, 10
    assert seen[-1][0:2] == [int(result.iterations), int(result.status)]


def test_reads_before_the_first_step_follow_the_inputs_on_a_repeated_list() -> None:
    """The observer's xhat[1..6] = y until the first step (direct feedthrough): no remembered read skips it."""
    obs = Observer(instance_name="unit")
    obs.setup_experiment(0.0)
    obs.exit_initialization_mode()
    xhat, x = _vr(obs, *(f"xhat[{i}]" for i in range(1, 4))), _vr(obs, "x")
    for value in (1.0, 2.0, -0.5):
        obs.set_real(x, [value])
        assert obs.get_real(xhat) == [value, 0.0, 0.0]
        assert obs.get_real(xhat) == [value, 0.0, 0.0]
    assert obs.do_step(0.0, 0.01)
    after = obs.get_real(xhat)
    obs.set_real(x, [7.0])  # after the first step the outputs are the estimate of the last step
    assert obs.get_real(xhat) == after
