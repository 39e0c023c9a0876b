"""Worker groups: several isolated FMUs in one worker process (``worker = "NAME"``, ``--isolate PATTERN:WORKER``).

What is read from the operating system: the process each isolated FMU runs in (its worker's pid) and,
under a parallel master (Jacobi), the CPU mask of that process. The results of every case are compared
bit for bit with in-process hosting (the FMI calls and their order are the same), and a fault of one
FMU of a group with the same fault of that FMU isolated alone.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import assert_same_fault, differing_signals, error_lines, read_signals, run_cli

from orchestration import load_scenario, parse_scenario, placement, run
from orchestration.errors import ScenarioError
from orchestration.isolation import isolating_factory, live_workers
from orchestration.isolation_worker import PROBE_STEPS
from orchestration.scenario import read_scenario_table

pytestmark = pytest.mark.integration

STOP = 1.0  # s of S1: 100 steps
GROUP = {"plant": "w", "observer": "w", "controller": "w"}  # the disturbance alone, the reference in the master


def _s1(s1_file: Path, algorithm: str, stop: float = STOP, **kwargs: Any) -> Any:
    sc = load_scenario(s1_file, algorithm=algorithm, **kwargs)
    sc.simulation.stop = stop
    sc.metrics = []
    return sc


class _Where:
    """A proxy of an isolated slave noting, at each get, (time, worker pid, the worker's CPU mask, apart)."""

    def __init__(self, slave: Any, seen: dict[str, list]) -> None:
        self._slave = slave
        self._rows = seen.setdefault(slave.name, [])

    def __getattr__(self, name: str) -> Any:
        return getattr(self._slave, name)

    def get(self) -> None:
        self._slave.get()
        pid = self._slave.pid
        self._rows.append((self._slave.time, pid, frozenset(os.sched_getaffinity(pid)), self._slave.apart))


def _grouped_run(sc: Any, isolate: set[str], workers: dict[str, str], **factory: Any) -> tuple[Any, dict]:
    seen: dict[str, list] = {}
    iso = isolating_factory(isolate, workers=workers, **factory)

    def make(name: str, instance: Any, fmu: Path) -> Any:
        slave = iso(name, instance, fmu)
        return _Where(slave, seen) if name in isolate else slave

    return run(sc, slave_factory=make), seen


@pytest.fixture
def private_tempdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The folder where this process makes its temporary folders (the workers' among them), empty."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_worker_group_hosts_its_fmus_in_one_process_with_equal_results(s1_file: Path, algorithm: str,
                                                                         private_tempdir: Path) -> None:
    inproc = run(_s1(s1_file, algorithm))
    grouped, seen = _grouped_run(_s1(s1_file, algorithm), {*GROUP, "disturbance"}, GROUP)
    assert inproc.ok and grouped.ok, grouped.fault
    assert grouped.steps_done == inproc.steps_done == 100
    assert differing_signals(inproc, grouped) == [] and len(inproc.signals) > 40
    assert abs(inproc["plant.z"][-1]) > 1e-3  # the vehicle moved: not a comparison of constants
    pids = {name: {pid for _, pid, _, _ in rows} for name, rows in seen.items()}
    assert set(pids) == {*GROUP, "disturbance"} and all(len(p) == 1 for p in pids.values())
    assert pids["plant"] == pids["observer"] == pids["controller"]  # the group: one process
    assert pids["disturbance"] != pids["plant"] and os.getpid() not in pids["plant"] | pids["disturbance"]
    assert live_workers() == [] and list(private_tempdir.iterdir()) == []


@pytest.fixture
def idle_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    """The probe's "otherwise idle" condition taken as met (the CPU times it measures are real)."""
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two CPUs")
    monkeypatch.setattr(placement, "OTHER_BUSY_MAX", float("inf"))


def _apart_after_probe(seen: dict[str, list]) -> dict[str, list]:
    """Each FMU's rows of a :class:`_Where` proxy after the probe (and the step that switches it)."""
    return {n: [r for r in rows if r[0] > PROBE_STEPS * 0.01 + 0.015] for n, rows in seen.items()}


def test_a_parallel_master_moves_a_group_to_another_cpu_as_a_whole(s1_file: Path, idle_machine: None) -> None:
    """Jacobi: at the probe the group {observer, controller} (its FMUs' step times summed) goes to a CPU that is
    not the master's and both its FMUs step there in spin mode; the plant, alone and light, stays; results are
    those of in-process hosting, bit for bit."""
    mask, long = os.sched_getaffinity(0), 2.0
    workers = {"observer": "w", "controller": "w"}
    grouped, seen = _grouped_run(_s1(s1_file, "jacobi", long), {"plant", *workers}, workers)
    inproc = run(_s1(s1_file, "jacobi", long))
    assert grouped.ok and differing_signals(inproc, grouped) == []
    assert live_workers() == [] and os.sched_getaffinity(0) == mask
    after = _apart_after_probe(seen)
    assert after["observer"] and all(r[3] for n in workers for r in after[n])  # both apart, to the end
    (cpu,) = {r[2] for n in workers for r in after[n]}
    (plant_cpu,) = {r[2] for r in after["plant"]}
    assert len(cpu) == 1 and not cpu & plant_cpu  # the plant's worker is on the master's CPU
    assert not any(r[3] for r in after["plant"])


@pytest.mark.parametrize("members", ["all five", "observer and controller"])
def test_gauss_seidel_moves_an_awaited_group_to_another_cpu_spinning(s1_file: Path, members: str,
                                                                    idle_machine: None) -> None:
    """Gauss-Seidel: at the probe a worker group with an FMU the master awaits in its place (every FMU of S1, or
    the observer and the controller) goes to a CPU that is not the master's, where its FMUs step in spin mode to the
    end; with two CPUs the input-less FMUs' own workers (begun a base step ahead) then stay on the master's CPU.
    Results: those of in-process hosting, bit for bit."""
    mask, long = os.sched_getaffinity(0), 2.0
    everything = ["plant", "disturbance", "observer", "reference", "controller"]
    workers = dict.fromkeys(everything if members == "all five" else ["observer", "controller"], "w")
    grouped, seen = _grouped_run(_s1(s1_file, "gauss-seidel", long), set(everything), workers)
    inproc = run(_s1(s1_file, "gauss-seidel", long))
    assert grouped.ok and differing_signals(inproc, grouped) == []
    assert abs(inproc["plant.z"][-1]) > 1e-2
    assert live_workers() == [] and os.sched_getaffinity(0) == mask
    after = _apart_after_probe(seen)
    assert after["observer"] and all(r[3] for n in workers for r in after[n])  # the group apart, to the end
    (cpu,) = {r[2] for n in workers for r in after[n]}
    assert len(cpu) == 1
    rest = {r[2] for n in everything if n not in workers for r in after[n]}
    if len(mask) == 2 and rest:
        (master_cpu,) = rest  # the others: on the master's CPU, on the socket
        assert not cpu & master_cpu and not any(r[3] for n in everything if n not in workers for r in after[n])
    before = [r for rows in seen.values() for r in rows if 0.0 < r[0] <= PROBE_STEPS * 0.01 - 0.015]
    assert before and not any(r[3] for r in before)  # (the FMUs begun ahead reach the probe a step early)


FAULTS = ["raise", "exit", "signal", "hang"]


@pytest.fixture(scope="module")
def fault_controller(pythonfmu_fmu: Any) -> Path:
    return pythonfmu_fmu(Path(__file__).parent / "fault_fmus" / "fault_controller.py")


@pytest.mark.parametrize("fault", FAULTS)
def test_a_fault_of_one_fmu_of_a_group_is_its_fault_alone(s1_file: Path, fault_controller: Path, fault: str,
                                                          private_tempdir: Path) -> None:
    """The misbehaving controller in a group with the observer, or isolated alone: the same fault (class,
    message naming the controller, step), the same results up to it; no process, no temporary folder left.
    An exception leaves the group's process serving the observer; a crash, an exit or a hang (killed at the
    call limit) ends it, and the observer with it, which the run reports as the controller's fault."""
    limit = 2.0 if fault == "hang" else None
    results = {}
    for workers in ({}, {"controller": "w", "observer": "w"}):
        sc = _s1(s1_file, "gauss-seidel", replace={"controller": fault_controller},
                 set_values={"controller.fault": fault, "controller.fail_time": 0.5})
        results[bool(workers)], _ = _grouped_run(sc, {"controller", "observer"}, workers, default_timeout=limit)
        assert live_workers() == [] and list(private_tempdir.iterdir()) == []
    assert_same_fault(results[False], results[True], "controller", 0.5, 50)


# ------------------------------------------------------------------ scenario files and the command line

def _raw_s1(s1_file: Path) -> dict:
    return read_scenario_table(s1_file)[0]


def test_a_worker_key_hosts_the_component_in_its_group(s1_file: Path) -> None:
    raw = _raw_s1(s1_file)
    raw["components"]["controller"]["worker"] = "vehicle-1"
    raw["components"]["observer"].update(worker="vehicle-1", isolation="process")
    sc = parse_scenario(raw, s1_file)
    assert (sc.components["controller"].isolation, sc.components["controller"].worker) == ("process", "vehicle-1")
    assert sc.components["observer"].worker == "vehicle-1"
    assert (sc.components["plant"].isolation, sc.components["plant"].worker) == ("none", None)


@pytest.mark.parametrize(("table", "words"), [
    ({"worker": "w", "isolation": "none"}, ["isolation = 'process'", "'none'"]),
    ({"worker": "a/b"}, ["worker must be a name", "'a/b'"]),
    ({"worker": 3}, ["worker must be a name", "3"]),
    ({"worker": ""}, ["worker must be a name"]),
])
def test_a_bad_worker_key_is_refused_naming_the_component(s1_file: Path, table: dict, words: list[str]) -> None:
    raw = _raw_s1(s1_file)
    raw["components"]["controller"].update(table)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(raw, s1_file)
    text = str(info.value)
    assert "controller" in text and all(w in text for w in words), text


def test_a_fleet_gives_each_vehicle_its_own_worker_group(s1_file: Path, scenario_folder: Path) -> None:
    raw = read_scenario_table(scenario_folder / "fleet_setpoints.toml")[0]
    raw["fleet"]["count"] = 2
    raw["fleet"]["start_values"] = {k: v[:2] for k, v in raw["fleet"]["start_values"].items()}
    for name in ("plant", "controller"):
        raw["components"][name]["worker"] = "vehicle"
    sc = parse_scenario(raw, scenario_folder / "fleet_setpoints.toml")
    assert {n: c.worker for n, c in sc.components.items() if c.worker} == {
        "plant_1": "vehicle_1", "controller_1": "vehicle_1", "plant_2": "vehicle_2", "controller_2": "vehicle_2"}
    assert sc.components["observer_1"].isolation == "none"


def _fleet_file(scenarios: Path, folder: Path, stop: float) -> Path:
    path = folder / "fleet2.toml"
    path.write_text(f'extends = "{scenarios / "fleet_setpoints.toml"}"\nname = "fleet2"\n[fleet]\ncount = 2\n'
                    'template = ["plant", "disturbance", "observer", "reference", "controller"]\n'
                    '[fleet.start_values]\n"reference.target[1:4]" = [[1.0, 2.0, -3.0, 0.0], [-1.0, 2.0, -2.0, 0.5]]\n'
                    '"disturbance.torque2_sine_phase" = [1.5707963267948966, 0.0]\n'
                    f'[simulation]\nstop = {stop}\nalgorithm = "jacobi"\n')
    return path


def _fleet_in_process_and(args: list[str], scenarios: Path, tmp_path: Path, tmpdir: Path, stop: float
                          ) -> tuple[Path, str]:
    """Run the two-vehicle fleet in-process and with ``args``; check their CSVs are equal byte for byte; return the
    output folder and standard error of the second run."""
    fleet = _fleet_file(scenarios, tmp_path, stop)
    for case, extra in (("inproc", []), ("other", args)):
        code, _, err = run_cli(["run", str(fleet), "--no-plots", "--no-progress", "--out", str(tmp_path / case),
                                *extra], tmpdir)
        assert code == 0 and "Traceback" not in err, err
    assert (tmp_path / "inproc" / "signals.csv").read_bytes() == (tmp_path / "other" / "signals.csv").read_bytes()
    return tmp_path / "other", err


def test_isolate_a_pattern_into_a_group_from_the_command_line(scenario_folder: Path, tmp_path: Path,
                                                              tmpdir_private: Path) -> None:
    """``--isolate '*_2:v2'``: vehicle 2 of a fleet in one worker process, vehicle 1 in the master; the CSV is
    the in-process one byte for byte, and the manifest says where each component ran."""
    out, _ = _fleet_in_process_and(["--isolate", "*_2:v2"], scenario_folder, tmp_path, tmpdir_private, 2.0)
    assert read_signals(out / "signals.csv")["plant_2.x"].size == 201
    components = json.loads((out / "manifest.json").read_text())["components"]
    hosting = {n: (c["isolation"], c["worker"]) for n, c in components.items()}
    assert {n for n, h in hosting.items() if h == ("process", "v2")} == {
        f"{c}_2" for c in ("plant", "disturbance", "observer", "reference", "controller")}
    assert {n for n, h in hosting.items() if h == ("none", None)} == {
        f"{c}_1" for c in ("plant", "disturbance", "observer", "reference", "controller")}
    assert list(tmpdir_private.iterdir()) == []


def test_a_later_isolate_option_overrides_an_earlier_one_for_the_components_it_names(
        s1_file: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    """``--isolate all:w --isolate plant``: every FMU in group w but the plant, in a process of its own (the
    manifest says so); every signal is the in-process one bit for bit (but the MPC's own wall-clock solve time)."""
    outs = {}
    for case, extra in (("inproc", []), ("isolated", ["--isolate", "all:w", "--isolate", "plant"])):
        outs[case] = tmp_path / case
        code, _, err = run_cli(["run", str(s1_file), "--stop", "0.5", "--no-plots", "--no-progress", "--out",
                                str(outs[case]), *extra], tmpdir_private)
        assert code == 0 and "Traceback" not in err, err
    a, b = (read_signals(outs[case] / "signals.csv") for case in ("inproc", "isolated"))
    assert set(a) == set(b) and a["plant.z"].size == 51
    assert [n for n in a if n != "controller.solve_time" and not np.array_equal(a[n], b[n])] == []
    components = json.loads((outs["isolated"] / "manifest.json").read_text())["components"]
    hosting = {n: (c["isolation"], c["worker"]) for n, c in components.items()}
    assert hosting == {"plant": ("process", None), **{n: ("process", "w") for n in
                                                      ("disturbance", "observer", "reference", "controller")}}
    assert list(tmpdir_private.iterdir()) == []


@pytest.mark.parametrize(("item", "words"), [
    ("nomatch*:w", ["pattern 'nomatch*' matches no component"]),
    ("controler:w", ["unknown component 'controler'", "'controller'"]),
    ("controller:bad/name", ["worker group must be a name", "'bad/name'"]),
    (":w", ["expected NAME[:WORKER]"]),
])
def test_a_bad_isolate_option_is_one_line_before_any_fmu_loads(s1_file: Path, tmp_path: Path, tmpdir_private: Path,
                                                               item: str, words: list[str]) -> None:
    out = tmp_path / "out"
    code, _, err = run_cli(["run", str(s1_file), "--no-plots", "--isolate", item, "--out", str(out)], tmpdir_private)
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert all(w in lines[0] for w in words), lines[0]
    assert not out.exists() and list(tmpdir_private.iterdir()) == []


# ------------------------------------------------------------------ --isolate auto

def test_independent_parts_and_their_partition_over_bins() -> None:
    comps = ["p1", "c1", "p2", "c2", "shared", "p3", "c3", "lonely"]
    links = [("c1", "p1"), ("p2", "c2"), ("shared", "p3"), ("c3", "shared"), ("p1", "ghost")]  # ghost: unknown
    parts = placement.independent_parts(comps, links)
    assert parts == [["p1", "c1"], ["p2", "c2"], ["shared", "p3", "c3"], ["lonely"]]
    # largest part first into the emptiest bin: 3 | 2, 2 + 2 | 4, then 1 into the first of two equal bins
    assert placement.partition(parts, 2) == [["shared", "p3", "c3", "lonely"], ["p1", "c1", "p2", "c2"]]
    assert placement.partition(parts, 1) == [comps]
    assert placement.partition(parts, 8) == [["shared", "p3", "c3"], ["p1", "c1"], ["p2", "c2"], ["lonely"]]
    assert placement.independent_parts([], []) == []


def test_isolate_auto_puts_a_fleets_second_vehicle_in_a_worker_group(scenario_folder: Path, tmp_path: Path,
                                                                    tmpdir_private: Path) -> None:
    """Two vehicles under Jacobi on a two-CPU mask: vehicle 1 in the master, vehicle 2 in worker group auto_1;
    the CSV is the in-process one byte for byte. On one CPU nothing is isolated, with a warning."""
    out, err = _fleet_in_process_and(["--isolate", "auto"], scenario_folder, tmp_path, tmpdir_private, 1.0)
    components = json.loads((out / "manifest.json").read_text())["components"]
    hosting = {n: c["worker"] for n, c in components.items()}
    if len(os.sched_getaffinity(0)) >= 2:
        assert hosting == {n: "auto_1" if n.endswith("_2") else None for n in components}
    else:
        assert set(hosting.values()) == {None} and "nothing isolated (one CPU" in err


@pytest.mark.parametrize(("algorithm", "why"), [("jacobi", "the system is one connected part"),
                                                ("gauss-seidel", "nothing isolated under gauss-seidel")])
def test_isolate_auto_on_s1_isolates_nothing_and_says_why(s1_file: Path, tmp_path: Path, tmpdir_private: Path,
                                                          algorithm: str, why: str) -> None:
    out = tmp_path / "out"
    code, _, err = run_cli(["run", str(s1_file), "--no-plots", "--no-progress", "--stop", "0.5", "--algorithm",
                            algorithm, "--isolate", "auto", "--out", str(out)], tmpdir_private)
    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("warning: --isolate auto")]
    assert len(warnings) == 1 and why in warnings[0], err
    components = json.loads((out / "manifest.json").read_text())["components"]
    assert {c["isolation"] for c in components.values()} == {"none"}


# ------------------------------------------------------------------ Gauss-Seidel: an input-less isolated FMU

@pytest.mark.parametrize("fault", ["raise", "discard", "exit"])
def test_an_isolated_fmu_without_inputs_steps_early_under_gauss_seidel_with_the_same_fault(
        s1_file: Path, fault_controller: Path, fault: str, private_tempdir: Path) -> None:
    """Gauss-Seidel begins the step of an isolated FMU with no connected input at the start of the base step
    and awaits it at its place in the order. The faulty controller added to S1 unconnected ('rogue'), failing
    at t = 0.5 s: the fault, its message and the results up to it are those of the same FMU isolated under
    Jacobi (the other path that begins steps early) and, for the faults a process survives, in-process."""
    from orchestration.scenario import ComponentSpec

    results = {}
    for case, algorithm, isolate in (("gs", "gauss-seidel", {"rogue", "reference", "disturbance"}),
                                     ("jacobi", "jacobi", {"rogue"}), ("inproc", "gauss-seidel", set())):
        if case == "inproc" and fault == "exit":
            continue
        sc = _s1(s1_file, algorithm)
        sc.components["rogue"] = ComponentSpec(name="rogue", fmu=fault_controller,
                                               start_values={"fault": fault, "fail_time": 0.5})
        with pytest.warns(Warning, match="unconnected"):
            results[case], _ = _grouped_run(sc, isolate, {})
        assert live_workers() == [] and list(private_tempdir.iterdir()) == []
    for case in ("jacobi", "inproc"):  # Jacobi's signals differ from Gauss-Seidel's: the algorithm
        if case in results:
            assert_same_fault(results[case], results["gs"], "rogue", 0.5, 50, signals=case == "inproc")


# ------------------------------------------------------------------ material we did not write

def test_reference_fmus_of_fmi_1_2_3_in_one_worker_group_equal_in_process(request: pytest.FixtureRequest,
                                                                          tmp_path: Path, tmpdir_private: Path) -> None:
    """The Modelica Reference-FMUs (compiled here), FMI 3.0 BouncingBall feeding FMI 2.0 Feedthrough, FMI 1.0
    Dahlquist and FMI 2.0 Stair: all four in one worker process under Gauss-Seidel, and ``--isolate auto``
    under Jacobi (three independent parts over two bins), give the in-process CSV byte for byte."""
    from c_fmus import reference_fmus

    ref = reference_fmus(Path(request.config.cache.mkdir("reference-fmus")), versions="123")
    system = tmp_path / "ref.toml"
    system.write_text(
        '[simulation]\nstop = 3.0\nstep = 0.01\n'
        + "".join(f'[components.{name}]\nfmu = "{ref[model, version]}"\n' for name, model, version in (
            ("ball", "BouncingBall", "3"), ("dahlquist", "Dahlquist", "1"), ("stair", "Stair", "2"),
            ("through", "Feedthrough", "2"))) +
        '[[connections]]\nfrom = "ball.h"\nto = "through.Float64_continuous_input"\n'
        '[recording]\nsignals = ["ball.h", "ball.v", "dahlquist.x", "stair.counter", '
        '"through.Float64_continuous_output"]\n')
    cases = {"gs": [], "gs group": ["--isolate", "all:w"], "jacobi": ["--algorithm", "jacobi"],
             "jacobi auto": ["--algorithm", "jacobi", "--isolate", "auto"]}
    for case, extra in cases.items():
        code, _, err = run_cli(["run", str(system), "--no-plots", "--no-progress", "--out", str(tmp_path / case),
                                *extra], tmpdir_private)
        assert code == 0 and "Traceback" not in err, err
    csv = {case: (tmp_path / case / "signals.csv").read_bytes() for case in cases}
    assert csv["gs"] == csv["gs group"] and csv["jacobi"] == csv["jacobi auto"]
    assert read_signals(tmp_path / "gs" / "signals.csv")["ball.h"].min() < 0.5  # the ball fell: not constants
    hosting = {n: c["worker"] for n, c in
               json.loads((tmp_path / "jacobi auto" / "manifest.json").read_text())["components"].items()}
    if len(os.sched_getaffinity(0)) >= 2:  # parts {ball, through}, {dahlquist}, {stair}: 2 | 1 + 1
        assert hosting == {"ball": None, "through": None, "dahlquist": "auto_1", "stair": "auto_1"}
    assert list(tmpdir_private.iterdir()) == []


@pytest.mark.parametrize("fault", FAULTS)
def test_a_fault_in_a_spinning_group_under_gauss_seidel_is_the_fault_of_the_socket_path(
        s1_file: Path, fault_controller: Path, fault: str, idle_machine: None, private_tempdir: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The misbehaving controller in a group with the observer under Gauss-Seidel, failing after the probe: with
    the group kept on the master's CPU (``UUV_COSIM_PLACEMENT=one-cpu``: commands on the pipes) or moved apart
    (spin mode: commands in the control blocks), the same fault and the same results up to it; nothing left."""
    limit = 2.0 if fault == "hang" else None
    results, apart = {}, {}
    for spin in (False, True):
        if not spin:
            monkeypatch.setenv(placement.PLACEMENT_VARIABLE, "one-cpu")
        else:
            monkeypatch.delenv(placement.PLACEMENT_VARIABLE, raising=False)
        sc = _s1(s1_file, "gauss-seidel", 2.0, replace={"controller": fault_controller},
                 set_values={"controller.fault": fault, "controller.fail_time": 1.5})
        workers = {"controller": "w", "observer": "w"}
        results[spin], seen = _grouped_run(sc, set(workers), workers, default_timeout=limit)
        apart[spin] = {r[3] for r in _apart_after_probe(seen)["observer"]}
        assert live_workers() == [] and list(private_tempdir.iterdir()) == []
    assert apart == {False: {False}, True: {True}}
    assert_same_fault(results[False], results[True], "controller", 1.5, 150)
