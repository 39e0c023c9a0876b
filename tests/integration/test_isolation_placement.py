"""Where isolated FMUs run (orchestration.placement; forked workers of orchestration.isolation): no result changes.

The placement policy: from the first step of a run the master and every worker run on one CPU,
the master's, of those in its affinity mask; the master's mask is restored when the last isolated
slave closes; ``UUV_COSIM_PLACEMENT=off`` leaves the masks alone. Workers are forked from the
master (no new interpreter), or started as a new interpreter with ``UUV_COSIM_WORKER_START=exec``.
Each property is read from the operating system (``os.sched_getaffinity(pid)``, ``/proc/PID/cmdline``),
and the results of every variant are compared bit for bit with in-process hosting.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import assert_same_fault, differing_signals, error_lines, run_cli

from orchestration import load_scenario, placement, run
from orchestration.isolation import PLACEMENT_VARIABLE, WORKER_START_VARIABLE, isolating_factory, live_workers
from orchestration.isolation_worker import PROBE_STEPS
from orchestration.process_exit import temporary_folder

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="CPU affinity is a Linux interface")]

STOP = 1.0  # s of S1: 100 steps


def _s1(s1_file: Path, algorithm: str) -> Any:
    sc = load_scenario(s1_file, algorithm=algorithm)
    sc.simulation.stop = STOP
    sc.metrics = []
    return sc


class _Watch:
    """A proxy of an isolated slave noting, at each get after a step, its worker's CPU mask, the master's, and the
    worker's command line."""

    def __init__(self, slave: Any, seen: dict[str, list]) -> None:
        self._slave = slave
        self._seen = seen.setdefault(slave.name, [])

    def __getattr__(self, name: str) -> Any:
        return getattr(self._slave, name)

    def get(self) -> None:
        self._slave.get()
        if self._slave.time > 0.0:  # after the first step, when the policy has placed the run
            pid = self._slave.pid
            self._seen.append((pid, os.sched_getaffinity(pid), os.sched_getaffinity(0),
                               Path(f"/proc/{pid}/cmdline").read_bytes()))


def _watched_run(s1_file: Path, algorithm: str) -> tuple[Any, dict[str, list]]:
    seen: dict[str, list] = {}
    iso = isolating_factory("all")
    result = run(_s1(s1_file, algorithm), slave_factory=lambda n, i, f: _Watch(iso(n, i, f), seen))
    return result, seen


def _assert_equal(a: Any, b: Any, stop: float = STOP) -> None:
    assert a.ok and b.ok, (a.fault, b.fault)
    assert a.steps_done == b.steps_done == round(stop / 0.01)
    np.testing.assert_array_equal(a.time, b.time)
    assert len(a.signals) > 40 and differing_signals(a, b) == []
    assert abs(a["plant.z"][-1]) > 1e-3  # the vehicle moved: the comparison is not one of constants


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_placement_puts_master_and_workers_on_one_cpu_and_restores_the_mask(s1_file: Path, algorithm: str) -> None:
    mask = os.sched_getaffinity(0)
    if len(mask) < 2:
        pytest.skip("one CPU: the policy does nothing (tested below)")
    inproc = run(_s1(s1_file, algorithm))
    isolated, seen = _watched_run(s1_file, algorithm)
    _assert_equal(inproc, isolated)
    assert set(seen) == {"plant", "disturbance", "observer", "reference", "controller"}
    masks = {frozenset(m) for rows in seen.values() for _, worker, master, _ in rows for m in (worker, master)}
    assert len(masks) == 1, masks  # every worker and the master, at every step: one and the same mask
    (one,) = masks
    assert len(one) == 1 and one <= mask  # one CPU, of those the master was allowed
    assert len({pid for rows in seen.values() for pid, *_ in rows}) == 5  # five worker processes
    assert os.sched_getaffinity(0) == mask  # restored after the run
    assert live_workers() == []


def test_placement_off_and_a_one_cpu_mask_leave_every_mask_alone(s1_file: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    mask = os.sched_getaffinity(0)
    if len(mask) < 2:
        pytest.skip("needs two CPUs to tell 'left alone' from 'placed'")
    monkeypatch.setenv(PLACEMENT_VARIABLE, "off")
    r, seen = _watched_run(s1_file, "gauss-seidel")
    assert r.ok and seen
    assert all(m == mask and master == mask for rows in seen.values() for _, m, master, _ in rows)
    monkeypatch.delenv(PLACEMENT_VARIABLE)
    cpu = max(mask)
    os.sched_setaffinity(0, {cpu})
    try:
        r, seen = _watched_run(s1_file, "jacobi")
        assert os.sched_getaffinity(0) == {cpu}
    finally:
        os.sched_setaffinity(0, mask)
    assert r.ok and all(m == {cpu} and master == {cpu} for rows in seen.values() for _, m, master, _ in rows)


def test_workers_are_forked_or_new_interpreters_with_equal_results(s1_file: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Forked workers share the master's command line; new interpreters run isolation_worker; results are equal.

    The rule: forked when the master runs one Python thread and ``UUV_COSIM_WORKER_START`` is not ``exec``.
    """
    survivor = temporary_folder("uuv-cosim-test-cleanup-")  # a forked worker must not run the master's cleanups
    single = threading.active_count() == 1  # (an earlier test of the session may have left a thread running)
    results, commands = {}, {}
    for start in ("fork", "exec", "fork, another thread running"):
        monkeypatch.setenv(WORKER_START_VARIABLE, start.split(",")[0])
        stop = threading.Event()
        other = threading.Thread(target=stop.wait, daemon=True)
        if "thread" in start:
            other.start()
        try:
            results[start], seen = _watched_run(s1_file, "gauss-seidel")
        finally:
            stop.set()
        assert live_workers() == []
        commands[start] = [cmd for rows in seen.values() for cmd in {row[3] for row in rows}]
        assert len(commands[start]) == 5
    master = Path("/proc/self/cmdline").read_bytes()
    exec_ = commands["exec"] + commands["fork, another thread running"]
    assert all(b"from orchestration.isolation_worker import main" in cmd for cmd in exec_)
    if single:
        assert set(commands["fork"]) == {master}
    else:
        assert all(b"from orchestration.isolation_worker import main" in cmd for cmd in commands["fork"])
    _assert_equal(results["fork"], results["exec"])
    _assert_equal(results["fork"], results["fork, another thread running"])
    assert survivor.is_dir()


@pytest.fixture(scope="module")
def fault_controller(pythonfmu_fmu: Any) -> Path:
    """FaultController.fmu (tests/integration/fault_fmus), built once per session with pythonfmu."""
    return pythonfmu_fmu(Path(__file__).parent / "fault_fmus" / "fault_controller.py")


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("fault", ["discard", "raise", "nan", "exit", "signal"])
def test_a_fault_on_the_inline_step_is_the_fault_of_the_general_path(s1_file: Path, fault_controller: Path,
                                                                     fault: str, algorithm: str) -> None:
    """Without a call limit a step reads its reply at once (IsolatedSlave.step, or step_begin/step_end under
    Jacobi); with one, by the general path (poll, then read): the fault, its message and the results up to it
    are the same."""
    results = {}
    for limit in (None, 60.0):
        sc = load_scenario(s1_file, replace={"controller": fault_controller}, algorithm=algorithm,
                           set_values={"controller.fault": fault, "controller.fail_time": 0.5})
        sc.simulation.stop = STOP
        sc.metrics = []
        results[limit] = run(sc, slave_factory=isolating_factory(["controller"], default_timeout=limit))
        assert live_workers() == []
    assert_same_fault(results[None], results[60.0], "controller", 0.5, 50)


# ---------------------------------------------------------------- under a parallel master: the heavy worker apart
#
# At the probe (the PROBE_STEPS-th step of the run) a parallel master (Jacobi) moves the workers whose steps took
# more than HEAVY_STEP of CPU time to the other CPUs, where they spin on the shared control block, when the machine
# was otherwise idle. The tests set that last condition (OTHER_BUSY_MAX: any load allowed), so that they do not
# depend on what else runs on the machine; the CPU times are measured.

LONG = 2.0  # s of S1: 200 steps, past the probe
PROBE_T = PROBE_STEPS * 0.01


@pytest.fixture
def idle_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two CPUs")
    monkeypatch.setattr(placement, "OTHER_BUSY_MAX", float("inf"))


def _long(s1_file: Path, algorithm: str) -> Any:
    sc = _s1(s1_file, algorithm)
    sc.simulation.stop = LONG
    return sc


class _WatchApart(_Watch):
    def get(self) -> None:
        self._slave.get()
        pid = self._slave.pid
        self._seen.append((self._slave.time, os.sched_getaffinity(pid), os.sched_getaffinity(0), self._slave.apart))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi", "jacobi, one-cpu"])
def test_a_parallel_master_steps_the_heavy_worker_on_another_cpu_with_equal_results(
        s1_file: Path, algorithm: str, idle_machine: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """Jacobi: after the probe the MPC's worker (the heaviest by far) runs on a CPU that is not the master's, in
    spin mode, the others stay on the master's CPU; Gauss-Seidel: the reference's and the disturbance's workers
    (no connected input: stepped a base step ahead) on one other CPU, polling their control blocks (sleeping in
    between), the others on the master's;
    ``UUV_COSIM_PLACEMENT=one-cpu``: all on one CPU to the end. Results: bit for bit those of in-process hosting."""
    if algorithm.endswith("one-cpu"):
        monkeypatch.setenv(PLACEMENT_VARIABLE, "one-cpu")
        algorithm = "jacobi-one-cpu"
    mask = os.sched_getaffinity(0)
    seen: dict[str, list] = {}
    iso = isolating_factory("all")
    master_algorithm = algorithm.removesuffix("-one-cpu")
    result = run(_long(s1_file, master_algorithm), slave_factory=lambda n, i, f: _WatchApart(iso(n, i, f), seen))
    inproc = run(_long(s1_file, master_algorithm))
    _assert_equal(inproc, result, LONG)
    assert live_workers() == [] and os.sched_getaffinity(0) == mask
    after = {name: [row for row in rows if row[0] > PROBE_T + 0.015] for name, rows in seen.items()}
    masters = {frozenset(master) for rows in after.values() for _, _, master, _ in rows}
    assert len(masters) == 1  # the master stays on its one CPU
    (master,) = masters
    assert len(master) == 1
    apart = {name for name, rows in after.items() if all(row[3] for row in rows)}
    if algorithm == "gauss-seidel":  # the input-less FMUs' workers, stepping a base step ahead, poll on one other CPU
        moved = {name for name, rows in after.items() if all(worker != master for _, worker, _, _ in rows)}
        assert moved == {"reference", "disturbance"} == apart  # in the control-block protocol (poll mode)
        assert len({frozenset(after[name][-1][1]) for name in moved}) == 1
        assert all(worker == master for name, rows in after.items() if name not in moved for _, worker, _, _ in rows)
        return
    if algorithm != "jacobi":
        assert apart == set()
        assert all(worker == master for rows in after.values() for _, worker, _, _ in rows)
        return
    assert "controller" in apart and "reference" not in apart
    assert len(apart) <= len(mask) - 1  # one per other CPU
    cpus = [frozenset(after[name][-1][1]) for name in apart]
    assert len(set(cpus)) == len(cpus) and all(len(c) == 1 and not c & master for c in cpus)
    for name, rows in after.items():
        if name not in apart:
            assert all(worker == master and not flag for _, worker, _, flag in rows)
    before = [row for rows in seen.values() for row in rows if 0.0 < row[0] <= PROBE_T]
    assert before and all(worker == master and not flag for _, worker, _, flag in before)


@pytest.mark.parametrize("fault", ["discard", "raise", "nan", "exit", "signal", "hang"])
def test_a_fault_in_spin_mode_is_the_fault_of_the_socket_path(s1_file: Path, fault_controller: Path, fault: str,
                                                             idle_machine: None, monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    """The faulty controller isolated under Jacobi, failing after the probe: stepping on the master's CPU through
    the socket, or on another CPU through the control block (spin mode), the fault, its message and the results
    up to it are the same; no worker is left."""
    results, apart = {}, {}
    for spin in (False, True):
        monkeypatch.setattr(placement, "HEAVY_STEP", 0.0 if spin else float("inf"))
        sc = load_scenario(s1_file, replace={"controller": fault_controller}, algorithm="jacobi",
                           set_values={"controller.fault": fault, "controller.fail_time": 1.5})
        sc.simulation.stop = LONG
        sc.metrics = []
        seen: dict[str, list] = {}
        iso = isolating_factory(["controller"], default_timeout=2.0 if fault == "hang" else None)
        results[spin] = run(sc, slave_factory=lambda n, i, f, seen=seen, iso=iso: _WatchApart(iso(n, i, f), seen)
                            if n == "controller" else iso(n, i, f))
        apart[spin] = {flag for t, _, _, flag in seen["controller"] if t > PROBE_T + 0.015}
        assert live_workers() == []
    assert apart == {False: {False}, True: {True}}
    assert_same_fault(results[False], results[True], "controller", 1.5, 150)


def test_no_worker_goes_apart_when_other_work_keeps_the_cpus_busy(s1_file: Path) -> None:
    """The probe's load check, not set by the test: with a busy loop on every CPU (other processes), the heavy
    worker stays on the master's CPU (a spinning worker on a shared CPU would wait for it)."""
    mask = os.sched_getaffinity(0)
    if len(mask) < 2:
        pytest.skip("needs two CPUs")
    busy = []
    for cpu in sorted(mask):
        pid = os.fork()
        if pid == 0:  # a busy loop on one CPU, until killed
            try:
                os.sched_setaffinity(0, {cpu})
                while True:
                    pass
            finally:
                os._exit(0)
        busy.append(pid)
    try:
        seen: dict[str, list] = {}
        iso = isolating_factory(["controller"])
        result = run(_long(s1_file, "jacobi"), slave_factory=lambda n, i, f: _WatchApart(iso(n, i, f), seen)
                     if n == "controller" else iso(n, i, f))
    finally:
        for pid in busy:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
    assert result.ok and seen["controller"][-1][0] == pytest.approx(LONG)
    assert not any(flag for *_, flag in seen["controller"])


@pytest.mark.parametrize(("variable", "typo", "nearest"), [(PLACEMENT_VARIABLE, "of", "off"),
                                                           (WORKER_START_VARIABLE, "exc", "exec")])
def test_a_mistyped_isolation_environment_variable_is_refused_before_any_fmu_loads(
        s1_file: Path, tmp_path: Path, tmpdir_private: Path, variable: str, typo: str, nearest: str) -> None:
    """A typo would otherwise silently mean the default placement or worker start: one line, status 2, nothing run."""
    out = tmp_path / "out"
    code, _, err = run_cli(["run", str(s1_file), "--isolate", "controller", "--no-plots", "--out", str(out)],
                           tmpdir_private, env={variable: typo})
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1, err
    assert variable in lines[0] and repr(typo) in lines[0] and f"'{nearest}'" in lines[0], lines[0]
    assert "Traceback" not in err
    assert not out.exists() and not list(tmpdir_private.iterdir())  # refused before the output folder and any FMU


def test_a_first_run_with_an_isolating_factory_still_forks_its_workers(s1_file: Path, tmp_path: Path) -> None:
    """A fresh process whose first run isolates through a slave factory (the scenario says nothing of isolation,
    so the run starts the manifest's platform thread while the FMUs load; here it lasts 0.5 s): the fork waits
    for that thread, and the workers are forks of the master (its command line), not new interpreters."""
    import subprocess
    import sys

    script = (
        "import platform, sys, time\nfrom pathlib import Path\n"
        "slow = platform.platform; platform.platform = lambda: (time.sleep(0.5), slow())[1]  # the thread lasts\n"
        "from orchestration import load_scenario, run\nfrom orchestration.isolation import isolating_factory\n"
        "sc = load_scenario(sys.argv[1]); sc.simulation.stop = 0.05; sc.metrics = []\n"
        "iso = isolating_factory('all'); seen = []\n"
        "def make(n, i, f):\n"
        "    s = iso(n, i, f); seen.append(Path(f'/proc/{s.pid}/cmdline').read_bytes()); return s\n"
        "r = run(sc, sys.argv[2], slave_factory=make)\n"
        "print(r.ok, len(seen), all(c == Path('/proc/self/cmdline').read_bytes() for c in seen))\n")
    out = subprocess.run([sys.executable, "-c", script, str(s1_file), str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-3:] == ["True", "5", "True"], out.stdout + out.stderr


# ---------------------------------------------------------------- Gauss-Seidel: input-less FMUs a base step ahead

class _WatchBegins:
    """A proxy of an isolated slave noting each step begun (t, h, begun ahead) and each value set by an event."""

    def __init__(self, slave: Any, calls: dict[str, list]) -> None:
        self._slave = slave
        self._calls = calls.setdefault(slave.name, [])

    def __getattr__(self, name: str) -> Any:
        return getattr(self._slave, name)

    def step_begin(self, t: float, h: float, parallel: bool = True, ahead: bool = False) -> None:
        self._calls.append(("begin", t, h, ahead))
        self._slave.step_begin(t, h, parallel, ahead)

    def set_values(self, variables: Any, values: Any) -> None:
        self._calls.append(("set", variables[0].name, values[0], False))
        self._slave.set_values(variables, values)


def _begins_run(sc: Any, isolate: Any) -> tuple[Any, dict[str, list]]:
    calls: dict[str, list] = {}
    iso = isolating_factory(isolate)
    result = run(sc, slave_factory=lambda n, i, f: _WatchBegins(iso(n, i, f), calls))
    assert live_workers() == []
    return result, calls


def test_gauss_seidel_begins_an_input_less_fmu_a_step_ahead_never_past_the_stop(s1_file: Path) -> None:
    """The reference and the disturbance (no connected input) under Gauss-Seidel: the first step begun at its
    place, every later one a base step ahead; one step begun per base step, each at the grid's t and h, none
    from the stop time; results bit for bit those of in-process hosting."""
    result, calls = _begins_run(_s1(s1_file, "gauss-seidel"), "all")
    _assert_equal(run(_s1(s1_file, "gauss-seidel")), result)
    n = round(STOP / 0.01)
    assert {name for name, rows in calls.items() if rows} == {"reference", "disturbance"}  # the others: step()
    for rows in (calls["reference"], calls["disturbance"]):
        assert [ahead for _, _, _, ahead in rows] == [False] + [True] * (n - 1)
        np.testing.assert_array_equal([t for _, t, _, _ in rows], result.time[:-1])
        np.testing.assert_array_equal([t + h for _, t, h, _ in rows], result.time[1:])


def test_a_step_begun_ahead_stops_at_a_fault(s1_file: Path, fault_controller: Path) -> None:
    """A controller failing at t = 0.5 s under Gauss-Seidel, the reference and the disturbance isolated (begun a
    base step ahead): they have been begun at most one step past the last row, and the fault is that of
    in-process hosting. (A scheduled set on an FMU begun ahead: test_fault_containment's typed C FMUs, whose
    input-less source receives an event at t = 0.5 s and must equal in-process hosting.)"""
    sc = load_scenario(s1_file, replace={"controller": fault_controller}, algorithm="gauss-seidel",
                       set_values={"controller.fault": "raise", "controller.fail_time": 0.5})
    sc.simulation.stop, sc.metrics = STOP, []
    faulty, calls = _begins_run(sc, ["reference", "disturbance"])
    assert not faulty.ok and faulty.fault.component == "controller"
    assert_same_fault(run(sc), faulty, "controller", 0.5, 50)
    for rows in (calls["reference"], calls["disturbance"]):
        assert max(t for _, t, _, _ in rows) <= faulty.time[-1] + 0.01 + 1e-12


def test_multi_rate_input_less_fmus_begun_ahead_equal_in_process(s1_file: Path) -> None:
    """The reference at 3 base steps and the disturbance at 2, isolated, under Gauss-Seidel: each step begun a
    step of its own ahead (at the grid's points k m, the last one shortened to the stop), results bit for bit
    those of in-process hosting."""
    def multi_rate() -> Any:
        sc = _s1(s1_file, "gauss-seidel")
        sc.components["reference"].step_multiple = 3
        sc.components["disturbance"].step_multiple = 2
        return sc

    result, calls = _begins_run(multi_rate(), "all")
    _assert_equal(run(multi_rate()), result)
    n = round(STOP / 0.01)
    for name, m in (("reference", 3), ("disturbance", 2)):
        starts = [t for _, t, _, _ in calls[name]]
        ends = [t + h for _, t, h, _ in calls[name]]
        np.testing.assert_array_equal(starts, result.time[0:n:m])
        np.testing.assert_array_equal(ends, [*result.time[m:n:m], result.time[n]])


@pytest.mark.parametrize("fault", ["raise", "discard", "exit", "signal", "hang"])
def test_a_fault_of_an_fmu_polling_ahead_is_the_fault_on_the_masters_cpu(
        s1_file: Path, fault_controller: Path, fault: str, idle_machine: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """Gauss-Seidel, an input-less faulty FMU (the fault controller added to S1 unconnected, 'rogue') isolated and
    failing at t = 1.5 s, after the probe has moved its worker to another CPU, polling its control block: the
    fault, its message, the step and the results up to it are those of the same run with every worker kept on
    the master's CPU (``UUV_COSIM_PLACEMENT=one-cpu``: the socket path). A hang: under a call limit."""
    from orchestration.scenario import ComponentSpec

    results, polled = {}, {}
    for placement_mode in ("on", "one-cpu"):
        monkeypatch.setenv(PLACEMENT_VARIABLE, placement_mode)
        sc = _s1(s1_file, "gauss-seidel")
        sc.simulation.stop = 2.0
        sc.components["rogue"] = ComponentSpec(name="rogue", fmu=fault_controller,
                                               start_values={"fault": fault, "fail_time": 1.5})
        slaves: dict[str, Any] = {}
        iso = isolating_factory(["rogue", "reference", "disturbance"],
                                default_timeout=2.0 if fault == "hang" else None)
        with pytest.warns(Warning, match="unconnected"):
            results[placement_mode] = run(sc, slave_factory=lambda n, i, f, s=slaves, make=iso:
                                          s.setdefault(n, make(n, i, f)))
        assert live_workers() == []
        polled[placement_mode] = slaves["rogue"]._spin == 2  # its steps went through the control block
    assert polled == {"on": True, "one-cpu": False}
    assert_same_fault(results["on"], results["one-cpu"], "rogue", 1.5, 150)
