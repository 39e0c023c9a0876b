"""The ``uuv-cosim`` program chooses one BLAS thread before numpy loads its OpenBLAS (orchestration.program).

Each case runs a fresh interpreter: what is checked is the order of imports at a process's start, and the
threads OpenBLAS starts when numpy is imported (its pool: one thread per CPU unless told otherwise).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata

import pytest

from orchestration import program

_PROBE = r"""
import json, os, sys
from orchestration import program
set_here = program.one_blas_thread_by_default()
before = sorted(m for m in ("numpy", "fmpy") if m in sys.modules)
from orchestration import cli  # the command line's modules: numpy and the rest
from threadpoolctl import threadpool_info
blas = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
print(json.dumps({"set_here": set_here, "loaded_before": before, "blas_threads": blas,
                  "process_threads": len(os.listdir("/proc/self/task"))}))
"""


def _probe(env_extra: dict[str, str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in program.BLAS_THREAD_VARIABLES}
    env.update(env_extra)
    proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not os.path.isdir("/proc/self/task") or (os.cpu_count() or 1) < 2,
                    reason="needs Linux's /proc and two CPUs, where OpenBLAS starts a thread pool")
def test_the_program_sets_one_blas_thread_before_numpy_loads() -> None:
    found = _probe({})
    assert found["set_here"] is True
    assert found["loaded_before"] == []  # importing the package and its program module loads neither
    assert found["blas_threads"] and set(found["blas_threads"]) == {1}
    assert found["process_threads"] == 1  # no OpenBLAS pool thread started at all


@pytest.mark.skipif(not os.path.isdir("/proc/self/task") or (os.cpu_count() or 1) < 2,
                    reason="needs Linux's /proc and two CPUs, where OpenBLAS starts a thread pool")
def test_a_users_choice_of_blas_threads_is_kept() -> None:
    found = _probe({"OPENBLAS_NUM_THREADS": "2"})
    assert found["set_here"] is False
    assert set(found["blas_threads"]) == {2}
    assert found["process_threads"] == 2  # OpenBLAS's pool, as the user asked


def test_the_console_script_is_the_program_entry() -> None:
    scripts = {e.name: e.value for e in metadata.entry_points(group="console_scripts")}
    assert scripts["uuv-cosim"] == "orchestration.program:entry"


def test_the_packages_api_is_imported_when_first_used() -> None:
    import orchestration
    from orchestration import execution, scenario, system

    assert orchestration.run is execution.run
    assert orchestration.load_scenario is scenario.load_scenario
    assert orchestration.build_system is system.build_system
    assert set(orchestration.__all__) <= set(dir(orchestration))
    with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
        orchestration.nothing_here  # noqa: B018


def test_a_submodule_is_reached_from_the_package_as_before() -> None:
    probe = ("import sys, orchestration; m = orchestration.observers; "
             "print(m.__name__, 'orchestration.observers' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["orchestration.observers", "True"]
