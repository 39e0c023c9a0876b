"""Fault containment: FMUs hosted in worker processes, the per-call watchdog, and what a fault leaves behind.

The faulty component is ``fault_fmus/fault_controller.py`` (FaultController: the Controller ports,
a hover command until ``fail_time`` = 1 s, then it discards, raises, outputs NaN, ends its process,
kills itself with SIGSEGV or hangs), substituted into S1 as the controller. Every case is run
isolated (the controller in a worker process) and, where the master's process survives it,
in-process too.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from helpers import error_lines, processes_with, read_csv, run_cli, start_cli

from orchestration import load_scenario, run
from orchestration.errors import FMUCallError, NonFiniteOutputError
from orchestration.isolation import IsolatedProcessError, isolating_factory, live_workers
from orchestration.slave import live_instances

pytestmark = pytest.mark.integration

FAULT_SOURCES = Path(__file__).parent / "fault_fmus"


@pytest.fixture(scope="session")
def fault_controller(pythonfmu_fmu) -> Path:
    """FaultController.fmu, built once per session with pythonfmu."""
    return pythonfmu_fmu(FAULT_SOURCES / "fault_controller.py")


def _s1(s1_file: Path, fault_fmu: Path | None = None, fault: str = "none", stop: float | None = None, **kw):
    replace = {"controller": fault_fmu} if fault_fmu is not None else {}
    sv = {"controller.fault": fault, "controller.fail_time": 1.0} if fault_fmu is not None else {}
    sc = load_scenario(s1_file, replace=replace, set_values=sv, **kw)
    if stop is not None:
        # a shorter run: the metrics of the last 10 s do not apply to it
        sc.simulation.stop = stop
        sc.metrics = []
    return sc


# ---------------------------------------------------------------------------------------- bit for bit

@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_isolated_s1_equals_in_process_s1_bit_for_bit(s1_file: Path, algorithm: str) -> None:
    inproc = run(_s1(s1_file, stop=4.0, algorithm=algorithm))
    isolated = run(_s1(s1_file, stop=4.0, algorithm=algorithm), slave_factory=isolating_factory("all"))
    assert inproc.ok and isolated.ok, (inproc.fault, isolated.fault)
    assert inproc.steps_done == isolated.steps_done == 400
    np.testing.assert_array_equal(inproc.time, isolated.time)
    # the MPC's solve_time is its own wall-clock measurement; every other signal must be identical
    names = [n for n in inproc.signals if n != "controller.solve_time"]
    assert len(names) > 40 and set(isolated.signals) == set(inproc.signals)
    differ = [n for n in names if not np.array_equal(inproc[n], isolated[n], equal_nan=True)]
    assert differ == []
    # and the vehicle did move: the comparison is not one of constants
    assert abs(inproc["plant.z"][-1]) > 0.2
    assert live_workers() == [] and live_instances() == []


# ---------------------------------------------------------------------------------------- faults, API

CONTAINED = {
    # fault: (exception class, words of its message)
    "discard": (FMUCallError, "fmi2DoStep(t=1, h=0.01) returned status 2 (discard) at t=1 s"),
    "raise": (FMUCallError, "fmi2DoStep(t=1, h=0.01) returned status 4 (fatal) at t=1 s"),
    "nan": (NonFiniteOutputError, "non-finite value (NaN/Inf) of omega[1]"),
}
PROCESS = {
    "exit": "fmi2DoStep ended the process hosting the FMU (exit status 3) at t=1 s",
    "signal": "fmi2DoStep crashed the process hosting the FMU (signal 11, SIGSEGV) at t=1 s",
    "hang": "fmi2DoStep did not return within 2 s (the call time limit; its process was killed) at t=1 s",
}


def _check_partial(result, out: Path) -> None:
    """Results up to the start of the failed step (t = 1 s) are kept, in memory and on disk."""
    assert result.status == "fault" and result.steps_done == 100
    assert result.time[-1] == pytest.approx(1.0) and result.time.size == 101
    header, data = read_csv(out / "signals.csv")
    assert data.shape == (101, len(header)) and data[-1, 0] == pytest.approx(1.0)
    np.testing.assert_array_equal(data[:, header.index("plant.z")], result["plant.z"])
    # the hover command was applied until the fault
    assert np.all(result["controller.omega[1]"] == 4.5825)


@pytest.mark.parametrize("fault", sorted(CONTAINED))
def test_contained_faults_give_the_same_message_in_process_and_isolated(
        s1_file: Path, fault_controller: Path, tmp_path: Path, fault: str) -> None:
    cls, words = CONTAINED[fault]
    results = {}
    for mode, factory in (("in-process", None), ("isolated", isolating_factory(["controller"], default_timeout=30))):
        out = tmp_path / mode
        r = run(_s1(s1_file, fault_controller, fault), out, slave_factory=factory)
        assert isinstance(r.fault, cls), (mode, r.fault)
        msg = str(r.fault)
        assert msg.startswith("component 'controller': ") and words in msg, msg
        assert f"injected fault '{fault}'" in msg  # the FMU's own log is quoted
        _check_partial(r, out)
        results[mode] = r
    assert str(results["in-process"].fault) == str(results["isolated"].fault)
    for name, values in results["in-process"].signals.items():
        if name != "controller.solve_time":
            np.testing.assert_array_equal(values, results["isolated"][name], err_msg=name)
    assert live_workers() == [] and live_instances() == []


@pytest.mark.parametrize("fault", sorted(PROCESS))
def test_a_worker_that_dies_or_hangs_is_a_fault_naming_component_call_time_and_cause(
        s1_file: Path, fault_controller: Path, tmp_path: Path, fault: str) -> None:
    factory = isolating_factory(["controller"], default_timeout=2.0)
    r = run(_s1(s1_file, fault_controller, fault), tmp_path / "out", slave_factory=factory)
    assert isinstance(r.fault, IsolatedProcessError), r.fault
    assert str(r.fault).startswith("component 'controller': ")
    assert PROCESS[fault] in str(r.fault)
    assert r.fault.component == "controller" and r.fault.call == "fmi2DoStep" and r.fault.time == pytest.approx(1.0)
    if fault == "exit":
        assert r.fault.exit_status == 3 and r.fault.signal is None
    else:
        assert r.fault.signal == (11 if fault == "signal" else 9) and r.fault.timed_out is (fault == "hang")
    _check_partial(r, tmp_path / "out")
    assert r.manifest["status"] == "fault" and "controller" in r.manifest["fault"]
    assert live_workers() == [] and live_instances() == []


def test_a_worker_leaves_no_temporary_folder_and_no_process(s1_file: Path, fault_controller: Path,
                                                           tmp_path: Path) -> None:
    """Every FMU isolated, the controller killed by the watchdog: no worker, no extraction folder left."""
    before = set(os.listdir(tempfile.gettempdir()))
    pids: list[int] = []
    factory = isolating_factory("all", default_timeout=2.0)

    def spy(name, instance, fmu):
        slave = factory(name, instance, fmu)
        pids.append(slave.pid)
        return slave

    r = run(_s1(s1_file, fault_controller, "hang"), slave_factory=spy)
    assert isinstance(r.fault, IsolatedProcessError) and r.fault.timed_out
    assert len(pids) == 5
    # every worker was reaped (a process left running or a zombie would still be in /proc)
    assert [pid for pid in pids if Path(f"/proc/{pid}").exists()] == []
    left = {n for n in set(os.listdir(tempfile.gettempdir())) - before if n.startswith("uuv-cosim-worker-")}
    assert left == set()
    assert live_workers() == []


def test_a_call_time_limit_is_per_component(s1_file: Path, fault_controller: Path) -> None:
    """A generous limit of the faulty component lets it run; its own short limit stops it."""
    ok = run(_s1(s1_file, fault_controller, "none", stop=2.0),
             slave_factory=isolating_factory(["controller", "plant"], {"controller": 30.0}, default_timeout=30.0))
    assert ok.ok, ok.fault
    r = run(_s1(s1_file, fault_controller, "hang", stop=2.0),
            slave_factory=isolating_factory(["controller", "plant"], {"controller": 1.0}, default_timeout=60.0))
    assert "did not return within 1 s" in str(r.fault)
    assert r.steps_done == 100


def test_an_fmu_that_cannot_load_is_a_fault_and_leaves_no_worker(s1_file: Path, tmp_path: Path) -> None:
    broken = tmp_path / "Broken.fmu"
    good = load_scenario(s1_file).components["controller"].fmu
    # a copy of the MPC whose binary is missing: fmpy's extraction works, loading the library does not
    import zipfile

    with zipfile.ZipFile(good) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    r = run(load_scenario(s1_file, replace={"controller": broken}), slave_factory=isolating_factory(["controller"]))
    assert r.status == "fault" and r.steps_done == 0
    assert str(r.fault).startswith("component 'controller': cannot load the FMU")
    assert live_workers() == [] and live_instances() == []


# ---------------------------------------------------------------------------------------- the command line

def _fault_args(s1_file: Path, fault_controller: Path, fault: str, out: Path) -> list[str]:
    return ["run", str(s1_file), "--stop", "2", "--replace", f"controller={fault_controller}",
            "--set", f'controller.fault="{fault}"', "--out", str(out), "--no-progress"]


ALONE_OR_IN_A_GROUP = [pytest.param(["--isolate", "controller"], id="alone"),
                       pytest.param(["--isolate", "controller:w", "--isolate", "observer:w"], id="group")]


@pytest.mark.parametrize("sent", ["SIGTERM", "SIGINT"])
def test_cli_an_in_process_fmu_ignoring_sigterm_does_not_swallow_it(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path, sent: str) -> None:
    """An in-process FMU sets SIGINT and SIGTERM to SIG_IGN: the guard forwarded SIGTERM as itself, which it dropped
    (the run went on, ended ok, or was killed at the end of the grace period as 'an FMU hung' in another
    component). Every interrupt now reaches the run as a signal of its own (orchestration.signals.FORWARDED)."""
    import signal
    import time

    out = tmp_path / "out"
    args = [*_fault_args(s1_file, fault_controller, "ignore_signals", out), "--stop", "8", "--real-time", "2"]
    proc = start_cli(args, tmpdir_private, env={"UUV_COSIM_INTERRUPT_GRACE": "15"})
    signals_file = out / "signals.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not (
            signals_file.is_file() and len(signals_file.read_text().splitlines()) > 150):  # past t = 1 s
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()[1]
    signum = getattr(signal, sent)
    os.kill(proc.pid, signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    (line,) = error_lines(err)
    assert line.startswith(f"error: interrupted ({sent}) at t="), line
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


@pytest.mark.parametrize("fault", ["close_streams", "chdir", "umask"])
def test_cli_an_in_process_fmu_changing_the_process_state_loses_nothing(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path, fault: str) -> None:
    """An in-process FMU that closes descriptors 1 and 2 (the summary's print was an internal error, or exit 2 with
    nothing said), changes the working folder (a relative --out lost every row: 'the output folder was removed')
    or the umask, while the run goes on: the run ends ok, with all its rows where it was asked to write them."""
    work = tmp_path / "work"
    work.mkdir()
    args = _fault_args(s1_file, fault_controller, fault, Path("out"))  # relative: resolved in `work`
    done = run_cli(args, tmpdir_private, cwd=work)
    assert done.returncode == 0, done.stderr
    manifest = json.loads((work / "out" / "manifest.json").read_text())
    assert manifest["status"] == "ok"
    names, data = read_csv(work / "out" / "signals.csv")  # nothing printed into it (descriptor 1 reused)
    assert names[0] == "time" and data.shape[0] == 201
    assert list(tmpdir_private.iterdir()) == []
    # (umask 0o777: the files written at the end had mode 0000, unreadable but for root)
    assert all((p.stat().st_mode & 0o600) == 0o600 for p in (work / "out").iterdir() if p.is_file())


def test_cli_a_sweep_ends_the_helper_processes_its_runs_fmus_left_running(
        fault_controller: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    """Each sweep run's process leads a session of its own: what its FMU started and left is killed when it ends."""
    (tmp_path / "base.toml").write_text(
        f'[simulation]\nstop = 0.2\nstep = 0.01\n[components.c]\nfmu = "{fault_controller}"\n'
        'start_values = { fault = "spawn", fail_time = 0.05 }\n')
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('[sweep]\nscenario = "base.toml"\nrun_seed_to = []\n[[parameters]]\nname = "c.hover"\n'
                     'kind = "list"\nvalues = [1.0, 2.0]\n')
    done = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"],
                   tmpdir_private)
    assert done.returncode == 0, done.stderr
    assert "2 runs (0 failed)" in done.stdout, done.stdout
    assert processes_with(str(tmpdir_private)) == [] and list(tmpdir_private.iterdir()) == []


@pytest.mark.parametrize("isolate", [pytest.param([], id="in-process"), *ALONE_OR_IN_A_GROUP])
def test_cli_a_helper_process_an_fmu_left_running_is_ended_with_the_run(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path, isolate: list[str]) -> None:
    """An FMU that starts a helper process (as FMUs wrapping a tool do) and never ends it: the run ends it, with the
    FMU's worker (isolated) or with the run's own process (in-process, the command line's guard)."""
    done = run_cli([*_fault_args(s1_file, fault_controller, "spawn", tmp_path / "out"), *isolate], tmpdir_private)
    assert done.returncode == 0, done.stderr
    assert processes_with(str(tmpdir_private)) == [] and list(tmpdir_private.iterdir()) == []


@pytest.mark.parametrize("isolate", ALONE_OR_IN_A_GROUP)
@pytest.mark.parametrize("fault", ["exit", "signal", "hang"])
def test_cli_isolated_process_faults_end_with_a_message_partial_results_and_nothing_left(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path, fault: str,
        isolate: list[str]) -> None:
    """The controller isolated alone, or in a worker group with the observer (whose process it takes down)."""
    out = tmp_path / "out"
    status, _, err = run_cli([*_fault_args(s1_file, fault_controller, fault, out), *isolate, "--timeout", "2"],
                             tmpdir_private)
    assert status == 1, err
    assert error_lines(err) == [f"error: component 'controller': {PROCESS[fault]}"], err
    assert "Traceback" not in err
    _, data = read_csv(out / "signals.csv")
    assert data.shape[0] == 101 and data[-1, 0] == pytest.approx(1.0)
    assert json.loads((out / "manifest.json").read_text())["status"] == "fault"
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


@pytest.mark.parametrize(("fault", "how", "status"), [("exit", "ended with exit status 3", 3),
                                                      ("signal", "was killed by signal 11 (SIGSEGV)", 139)])
def test_cli_in_process_exit_or_crash_is_named_and_tells_to_isolate(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path, fault: str, how: str,
        status: int) -> None:
    got, _, err = run_cli(_fault_args(s1_file, fault_controller, fault, tmp_path / "out"), tmpdir_private)
    assert got == status, err
    assert error_lines(err) == [
        f"error: the run's process {how} inside fmi2DoStep of component 'controller' at t=1 s: an FMU hosted in the "
        "master's process took the run down (on disk: the results streamed so far). "
        "Run the component isolated (--isolate controller, or isolation = \"process\" in its scenario table) to "
        "contain such a fault: it is then reported with the results up to it."], err
    # the manifest, 'running' when the process died, completed by the guard
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["status"] == "crashed" and manifest["fault"] == error_lines(err)[0].removeprefix("error: ")
    # the guard removes the dead run's temporary folder (its FMU extractions)
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


def test_cli_in_process_hang_is_named_and_the_warning_tells_to_isolate(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    """In-process, a hung call cannot be stopped: the watchdog says so; the user (here the test) kills the run."""
    import signal
    import time

    proc = start_cli([*_fault_args(s1_file, fault_controller, "hang", tmp_path / "out"), "--timeout", "2"],
                     tmpdir_private)
    deadline = time.monotonic() + 120
    lines: list[str] = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        lines.append(line)
        if "has not returned" in line:
            break
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    warning = lines[-1]
    assert warning.startswith("warning: component 'controller' has not returned from its FMI call for 2 s "
                              "(from t=1 s)"), lines
    assert "cannot be stopped" in warning and "--isolate controller" in warning


@pytest.mark.parametrize("sent", ["SIGTERM", "SIGINT"])
def test_cli_one_interrupt_ends_a_run_hung_in_process_after_the_grace_period(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path, sent: str) -> None:
    """What a batch scheduler sends once: the guard gives the run UUV_COSIM_INTERRUPT_GRACE s to stop, then kills the
    work hung in the FMU's doStep, says where it hung, completes the manifest and exits with the interrupt's status."""
    import signal
    import time

    out = tmp_path / "out"
    proc = start_cli([*_fault_args(s1_file, fault_controller, "hang", out), "--timeout", "1"], tmpdir_private,
                     env={"UUV_COSIM_INTERRUPT_GRACE": "2"})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and "has not returned" not in proc.stderr.readline():
        pass
    signum = getattr(signal, sent)
    sent_at = time.monotonic()
    os.kill(proc.pid, signum)  # the guard's pid: one signal, as `timeout` or a scheduler sends it
    _, err = proc.communicate(timeout=60)
    assert 2.0 <= time.monotonic() - sent_at < 30
    assert proc.returncode == 128 + signum, err
    (line,) = [x for x in err.splitlines() if x.startswith("error:")]
    assert line.startswith(f"error: interrupted ({sent}), and the run did not stop (no stop within 2 s of {sent}): "
                           "killed inside fmi2DoStep of component 'controller' at t=1 s"), line
    assert "--isolate controller --timeout S" in line
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["fault"] == line.removeprefix("error: ")
    assert read_csv(out / "signals.csv")[1].shape[0] >= 2  # rows streamed before the hang
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


@pytest.mark.parametrize(("isolate", "sent"), [
    pytest.param(["--isolate", "plant"], "SIGTERM", id="alone"),
    pytest.param(["--isolate", "plant:w", "--isolate", "observer:w"], "SIGTERM", id="group"),
    # a terminal or ssh session that closes: SIGHUP killed the run on the spot, its manifest left "running"
    pytest.param(["--isolate", "plant"], "SIGHUP", id="hangup")])
def test_cli_sigterm_writes_partial_results_and_leaves_nothing(s1_file: Path, tmp_path: Path,
                                                               tmpdir_private: Path, isolate: list[str],
                                                               sent: str) -> None:
    import signal
    import time

    out = tmp_path / "out"
    # paced at 5x real time, S1's 40 s take 8 s of wall clock: the signal lands while the run goes on
    proc = start_cli(["run", str(s1_file), "--out", str(out), "--no-progress", *isolate, "--real-time", "5"],
                     tmpdir_private)
    # wait for the run loop: the isolated plant's worker up, the manifest saying 'running', rows streamed to disk
    signals, manifest_file = out / "signals.csv", out / "manifest.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not (
            len(processes_with(str(tmpdir_private))) >= 3 and signals.is_file()
            and len(signals.read_text().splitlines()) > 2 and manifest_file.is_file()
            and '"running"' in manifest_file.read_text()):
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()[1]  # still running: the signal cannot come after the end
    signum = getattr(signal, sent)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    assert len(error_lines(err)) == 1 and error_lines(err)[0].startswith(f"error: interrupted ({sent}) at t="), err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    _, data = read_csv(out / "signals.csv")
    assert 1 < data.shape[0] < 4001 and data.shape[0] == manifest["simulation"]["steps_done"] + 1
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


def test_cli_under_nohup_a_hangup_changes_nothing(s1_file: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    """``nohup uuv-cosim run ...`` (SIGHUP inherited as ignored): the guard does not take SIGHUP over, so the run
    outlives its terminal and ends as if nothing had happened (the guard took it over, and killed the run at the
    end of its grace period)."""
    import signal
    import time

    out = tmp_path / "out"
    proc = start_cli(["run", str(s1_file), "--out", str(out), "--no-progress", "--no-plots", "--stop", "6",
                      "--real-time", "3"], tmpdir_private, env={"UUV_COSIM_INTERRUPT_GRACE": "0.5"},
                     preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    manifest_file = out / "manifest.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not (
            manifest_file.is_file() and '"running"' in manifest_file.read_text()):
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()[1]
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    manifest = json.loads(manifest_file.read_text())
    assert manifest["status"] == "ok" and manifest["simulation"]["steps_done"] == 600
    assert list(tmpdir_private.iterdir()) == []


# ---------------------------------------------------------------------------------------- bad input, up front

@pytest.mark.parametrize(("args", "words"), [
    (["--stop", "inf"], "simulation.stop must be a finite number of seconds, got inf"),
    (["--step", "nan"], "simulation.step must be a finite number of seconds, got nan"),
    (["--stop", "1e6"], "the run would write up to"),
    (["--seed", str(2**40)], "component 'disturbance', variable 'seed': start value 1099511627776 is outside the "
                             "range of the Integer variable (int32"),
    (["--isolate", "contrl"], "--isolate: unknown component 'contrl'; did you mean 'controller'"),
    (["--timeout", "-1"], "--timeout must be a positive number of seconds"),
])
def test_cli_bad_input_is_one_line_and_status_2_before_any_fmu_is_loaded(
        s1_file: Path, tmp_path: Path, tmpdir_private: Path, args: list[str], words: str) -> None:
    out = tmp_path / "out"
    status, _, err = run_cli(["run", str(s1_file), "--out", str(out), *args], tmpdir_private)
    assert status == 2, err
    assert len(error_lines(err)) == 1 and words in error_lines(err)[0], err
    assert "Traceback" not in err
    assert not out.exists() and list(tmpdir_private.iterdir()) == []  # nothing extracted, nothing written


@pytest.mark.parametrize("case", ["file", "under_a_file", "read_only"])
def test_cli_unusable_output_folders_are_refused_at_once(s1_file: Path, tmp_path: Path, tmpdir_private: Path,
                                                          case: str) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("mine")
    out = {"file": blocker, "under_a_file": blocker / "out", "read_only": Path("/proc/uuv-cosim-out")}[case]
    status, _, err = run_cli(["run", str(s1_file), "--out", str(out)], tmpdir_private)
    assert status == 2, err
    assert len(error_lines(err)) == 1 and "output folder" in error_lines(err)[0] and "Traceback" not in err
    assert blocker.read_text() == "mine" and list(tmpdir_private.iterdir()) == []


def test_cli_a_used_folder_is_refused_and_overwrite_leaves_only_the_new_run(
        s1_file: Path, fault_controller: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    out = tmp_path / "out"
    assert run_cli(["run", str(s1_file), "--stop", "2", "--out", str(out), "--no-progress"], tmpdir_private)[0] == 0
    (out / "my_notes.txt").write_text("mine")
    status, _, err = run_cli(_fault_args(s1_file, fault_controller, "discard", out), tmpdir_private)
    assert status == 2 and "already holds files" in err and "--overwrite" in err
    status, _, err = run_cli([*_fault_args(s1_file, fault_controller, "discard", out), "--overwrite"], tmpdir_private)
    assert status == 1, err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "fault"
    # the earlier run's 201 rows are gone: the CSV is the failed run's own (up to t = 1 s)
    assert read_csv(out / "signals.csv")[1].shape[0] == 101
    # report.html, written after the manifest, is added to its files then
    assert "report.html" in manifest["files"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*manifest["files"], "my_notes.txt"])


def test_cli_a_second_run_into_a_folder_in_use_is_refused(s1_file: Path, tmp_path: Path,
                                                         tmpdir_private: Path) -> None:
    from orchestration.outdir import claim

    with claim(tmp_path / "out"):
        status, _, err = run_cli(["run", str(s1_file), "--stop", "2", "--out", str(tmp_path / "out")], tmpdir_private)
    assert status == 2 and f"in use by another run (process {os.getpid()})" in err, err


def test_cli_quick_try_stop_2_runs_and_reports_late_metrics_as_nan(s1_file: Path, tmp_path: Path,
                                                                  tmpdir_private: Path) -> None:
    status, out, err = run_cli(["run", str(s1_file), "--stop", "2", "--out", str(tmp_path / "out"), "--no-progress"],
                               tmpdir_private)
    assert status == 0, err
    assert "rms_position_error_last10 = nan" in out and "rms_position_error = " in out
    assert "metric 'rms_position_error_last10': window [30, 40] s lies outside the run [0, 2] s" in err
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())["metrics"]
    assert metrics["rms_position_error_last10"]["value"] is None  # NaN, written as null
    assert math.isfinite(metrics["rms_position_error"]["value"])


def test_cli_validate_a_corrupt_fmu_is_one_line(tmp_path: Path, tmpdir_private: Path) -> None:
    bad = tmp_path / "Corrupt.fmu"
    bad.write_bytes(b"PK\x03\x04 truncated")
    status, _, err = run_cli(["validate", str(bad)], tmpdir_private)
    assert status == 2 and error_lines(err) == [f"error: {bad}: not an FMU: the file is not a zip archive "
                                            "(corrupt or truncated?)"], err


def test_plot_file_names_outside_the_folder_are_refused(s1_file: Path, tmp_path: Path) -> None:
    from orchestration.errors import ScenarioError

    text = s1_file.read_text().replace('file = "figure3.png"', 'file = "../../figure3.png"')
    bad = tmp_path / "s1_bad_plot.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError, match=r"plot file name '../../figure3.png' must be a relative path"):
        load_scenario(bad)


def test_an_in_memory_run_that_cannot_fit_is_refused_before_loading(s1_file: Path) -> None:
    from orchestration.errors import ScenarioError

    sc = load_scenario(s1_file, stop=1e6)
    with pytest.raises(ScenarioError, match=r"the run would need .* of memory to record"):
        run(sc)  # no output folder: every row would be kept in memory
    assert live_instances() == []


# ---------------------------------------------------------------------------------------- any FMU

TYPED_EXTREMES = {"real": 0.1 + 2.0 ** -40, "f32": -3.4e38, "i8": -128, "u8": 255, "i16": -32768, "u16": 65535,
                  "int": 2 ** 31 - 1, "u32": 2 ** 32 - 1, "i64": -(2 ** 63), "u64": 2 ** 64 - 1, "bool": True,
                  "enum": 3}


@pytest.mark.system_packages("gcc", "libc6-dev")
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_isolated_c_fmus_of_fmi_1_2_3_carry_every_type_exactly(tmp_path: Path, algorithm: str) -> None:
    """The C Typed FMUs (FMI 1.0, 2.0, 3.0; y_T = u_T, x' = u_real) isolated equal in-process, every value exact."""
    from c_fmus import typed_fmu

    typed = {v: typed_fmu(tmp_path, v) for v in "123"}
    starts = ", ".join(f"u_{k} = {'true' if v is True else repr(v)}" for k, v in TYPED_EXTREMES.items())
    conns = "".join(f'[[connections]]\nfrom = "src.y_{k}"\nto = "dst.u_{k}"\n' for k in TYPED_EXTREMES)
    path = tmp_path / "typed.toml"
    path.write_text(f"""
[simulation]
stop = 1.0
step = 0.1
algorithm = "{algorithm}"
[components.src]
fmu = "{typed['3']}"
start_values = {{ {starts} }}
[components.dst]
fmu = "{typed['3']}"
[components.two]
fmu = "{typed['2']}"
[components.one]
fmu = "{typed['1']}"
{conns}
[[connections]]
from = "src.y_enum"
to = "two.u_enum"
[[connections]]
from = "two.y_real"
to = "one.u_real"
[[connections]]
from = "src.y_real"
to = "two.u_real"
[[events]]
time = 0.5
variable = "src.u_i64"
value = {2 ** 63 - 1}
[recording]
signals = ["dst.*", "two.*", "one.*"]
""")
    inproc = run(load_scenario(path), tmp_path / "a")
    isolated = run(load_scenario(path), tmp_path / "b", slave_factory=isolating_factory("all"))
    assert inproc.ok and isolated.ok, (inproc.fault, isolated.fault)
    assert set(inproc.signals) == set(isolated.signals) and len(inproc.signals) > 25
    for name, values in inproc.signals.items():
        assert values.dtype == isolated[name].dtype and np.array_equal(values, isolated[name]), name
    assert isolated["dst.y_u64"].tolist()[0] == 2 ** 64 - 1 and isolated["dst.y_i64"].tolist()[-1] == 2 ** 63 - 1
    assert isolated["one.x"][-1] > 0  # the FMI 1.0 integrator did integrate its input
    assert (tmp_path / "a" / "signals.csv").read_bytes() == (tmp_path / "b" / "signals.csv").read_bytes()
    assert live_workers() == []
