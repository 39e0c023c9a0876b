"""Shared fixtures: the project's FMUs, built once per session and reused by every integration test.

- ``fmu_build_dir``: where the FMUs are built; ``.pytest_cache/d/uuv-fmus`` so that a later session
  reuses them: :mod:`fmus.build` rebuilds an FMU only when the digest of its sources changed.
- ``fmu_path(name)``: builds (if needed) and returns the path of any registered FMU.
- ``fmu_paths``: every registered FMU, name -> path.
- ``fmu_unzip_dir(name)``: the FMU extracted once per session.
- ``scenario_folder``: every ``scenarios/*.toml``, its ``../fmus/build/`` paths pointed at the session's
  FMU build (all files, so that ``extends`` resolves), written once per session; read it, don't write.
  ``s1_file``: its ``s1_setpoint.toml``. (Another build folder: :func:`helpers.write_scenarios`.)
- ``pythonfmu_fmu(script, *extra_files)``: a test model (``tests/integration/*_fmus/*.py``) built with
  ``pythonfmu build``, once per session.
- ``tmpdir_private``: an empty folder to give a command as its ``TMPDIR``.
- ``open_fmu(name, instance_name=...)``: a fresh :class:`FmuInstance` (fmpy FMU2Slave on the extracted
  FMU, value references by name, log messages captured), freed at the end of the test;
  ``open_fmu_module`` likewise, freed at the end of the module.

The FMUs are built in a subprocess (``python -m fmus.build``, the Makefile's command), so the test
process never imports an FMU's entry module from the build staging directory.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from helpers import write_scenarios

ROOT = Path(__file__).resolve().parents[1]

# The suite's FMU and design caches (orchestration.fmu_cache, components.design_cache) are its own, kept between
# sessions beside its FMU build, never the user's ~/.cache: its thousands of test FMUs and random designs would
# otherwise fill the user's caches and push their entries out. Set before any test, so every command inherits them.
for _var, _folder in (("UUV_COSIM_FMU_CACHE", "fmu-cache"), ("UUV_COSIM_DESIGN_CACHE", "design-cache")):
    os.environ.setdefault(_var, str(ROOT / ".pytest_cache" / "d" / _folder))


class FmuInstance:
    """One instance of an FMU through fmpy, with value references by name and captured log messages.

    ``messages`` holds (status, text) of every fmi2CallbackLogger call (status 3 = fmi2Error).
    """

    def __init__(self, path: Path, unzip_dir: Path, instance_name: str = "instance") -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        self.path = path
        self.model_description = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.model_description.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._logger
        # pythonfmu declares canNotUseMemoryManagementFunctions: no allocator needed
        self.fmu = FMU2Slave(
            guid=self.model_description.guid,
            unzipDirectory=str(unzip_dir),
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            raise RuntimeError(f"instantiating {path.name} as '{instance_name}' failed: {self.messages}") from exc
        self._freed = False

    def _log(self, env: object, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        self.messages.append((int(status), message.decode("utf-8", "replace") if message else ""))

    def vrs(self, names: list[str]) -> list[int]:
        """Value references of ``names`` (resolve once, outside any stepping loop)."""
        return [self.vr[n] for n in names]

    def initialize(
        self,
        start_time: float = 0.0,
        real: dict[str, float] | None = None,
        integer: dict[str, int] | None = None,
        boolean: dict[str, bool] | None = None,
        string: dict[str, str] | None = None,
    ) -> None:
        """setupExperiment, start values, enter and exit initialisation mode."""
        self.fmu.setupExperiment(startTime=start_time)
        for values, setter in ((real, self.fmu.setReal), (integer, self.fmu.setInteger),
                               (boolean, self.fmu.setBoolean)):
            if values:
                setter(self.vrs(list(values)), list(values.values()))
        if string:
            self.fmu.setString(self.vrs(list(string)), list(string.values()))
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def get(self, names: list[str]) -> list[float]:
        return list(self.fmu.getReal(self.vrs(names)))

    def errors(self) -> list[str]:
        """Texts of the log messages with status fmi2Error or worse."""
        return [text for status, text in self.messages if status >= 3]

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            self.fmu.freeInstance()


@pytest.fixture(scope="session")
def fmu_build_dir(request: pytest.FixtureRequest) -> Path:
    return Path(request.config.cache.mkdir("uuv-fmus"))


@pytest.fixture(scope="session")
def fmu_path(fmu_build_dir: Path) -> Callable[[str], Path]:
    """Factory: path of the registered FMU ``name``, built on first use (skipped if up to date)."""
    built: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in built:
            result = subprocess.run(
                [sys.executable, "-m", "fmus.build", "--out", str(fmu_build_dir), name],
                cwd=ROOT, capture_output=True, text=True, check=False,
            )
            if result.returncode != 0:
                raise RuntimeError(f"building {name} failed:\n{result.stdout}\n{result.stderr}")
            built[name] = Path(result.stdout.strip().splitlines()[-1])
        return built[name]

    return get


@pytest.fixture(scope="session")
def fmu_paths(fmu_path: Callable[[str], Path]) -> dict[str, Path]:
    """Every registered FMU, built once: name -> path."""
    from fmus.build import REGISTRY

    return {name: fmu_path(name) for name in REGISTRY}


@pytest.fixture(scope="session")
def scenario_folder(fmu_paths: dict[str, Path], fmu_build_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped scenario files, their ``../fmus/build/`` paths pointed at this session's FMU build."""
    return write_scenarios(tmp_path_factory.mktemp("scenarios"), fmu_build_dir)


@pytest.fixture(scope="session")
def s1_file(scenario_folder: Path) -> Path:
    """``scenarios/s1_setpoint.toml`` on the session's FMU build (in ``scenario_folder``: read it, don't write)."""
    return scenario_folder / "s1_setpoint.toml"


@pytest.fixture(scope="session")
def pythonfmu_fmu(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """Factory ``pythonfmu_fmu(script, *extra_files)``: the FMU that ``pythonfmu build`` makes of a test model.

    Built once per session, each script in a folder of its own (the FMU is named after the script's class).
    """
    built: dict[tuple[Path, ...], Path] = {}

    def get(script: Path, *extra: Path) -> Path:
        key = tuple(p.resolve() for p in (script, *extra))
        if key not in built:
            out = tmp_path_factory.mktemp(f"pythonfmu-{script.stem}")
            result = subprocess.run([str(Path(sys.executable).with_name("pythonfmu")), "build", "-f", str(script),
                                     *map(str, extra), "-d", str(out)], cwd=out, capture_output=True, text=True,
                                    check=False)
            fmus = list(out.glob("*.fmu"))
            if result.returncode != 0 or len(fmus) != 1:
                raise RuntimeError(f"pythonfmu build of {script} failed:\n{result.stdout}\n{result.stderr}")
            built[key] = fmus[0]
        return built[key]

    return get


@pytest.fixture
def tmpdir_private(tmp_path: Path) -> Path:
    """An empty folder for a command's ``TMPDIR`` (the test checks that the command leaves it empty)."""
    d = tmp_path / "tmp"
    d.mkdir()
    return d


@pytest.fixture(scope="session")
def fmu_unzip_dir(fmu_path: Callable[[str], Path], tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """Factory: directory of the FMU ``name`` extracted once per session."""
    from fmpy import extract

    extracted: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in extracted:
            extracted[name] = Path(extract(str(fmu_path(name)), str(tmp_path_factory.mktemp(f"fmu-{name}"))))
        return extracted[name]

    return get


def _instance_factory(
    fmu_path: Callable[[str], Path], fmu_unzip_dir: Callable[[str], Path]
) -> Iterator[Callable[..., FmuInstance]]:
    instances: list[FmuInstance] = []

    def open_(name: str, instance_name: str = "instance") -> FmuInstance:
        instance = FmuInstance(fmu_path(name), fmu_unzip_dir(name), instance_name)
        instances.append(instance)
        return instance

    yield open_
    for instance in instances:
        instance.free()


@pytest.fixture
def open_fmu(fmu_path, fmu_unzip_dir) -> Iterator[Callable[..., FmuInstance]]:
    """Factory ``open_fmu(name, instance_name="instance")`` of FMU instances, all freed after the test."""
    yield from _instance_factory(fmu_path, fmu_unzip_dir)


@pytest.fixture(scope="module")
def open_fmu_module(fmu_path, fmu_unzip_dir) -> Iterator[Callable[..., FmuInstance]]:
    """Like ``open_fmu``, for module-scoped fixtures; the instances are freed after the module."""
    yield from _instance_factory(fmu_path, fmu_unzip_dir)



OPEN_LOOP_SCENARIO = """
description = "Open-loop plant under seeded disturbances: a small, fast scenario of real FMUs for tests"

[simulation]
stop = 2.0
step = 0.01
seed = 1
seed_to = ["disturbance.seed"]

[components.plant]
fmu = "{plant}"
start_values = {{ "omega[1:4]" = [4.6, 4.6, 4.6, 4.6] }}

[components.disturbance]
fmu = "{disturbance}"
start_values = {{ force3_noise_sigma = 0.2, force3_noise_tau = 0.3, torque1_noise_sigma = 0.01 }}

[[connections]]
from = "disturbance.force[1:3]"
to = "plant.force[1:3]"

[[connections]]
from = "disturbance.torque[1:3]"
to = "plant.torque[1:3]"

[[metrics]]
name = "final_depth"
kind = "final"
expr = "plant.z"

[[metrics]]
name = "max_roll"
kind = "max"
expr = "abs(plant.phi)"
window = [1.0, 2.0]

[variants.heavy]
start_values = {{ plant = {{ m = 1.2 }} }}

[variants.light]
start_values = {{ plant = {{ m = 1.0 }} }}
"""


@pytest.fixture
def open_loop_scenario(fmu_path: Callable[[str], Path]) -> Callable[[Path], Path]:
    """Writer ``open_loop_scenario(path)`` of a 2 s plant + disturbance scenario with variants heavy/light."""

    def write(path: Path) -> Path:
        path.write_text(OPEN_LOOP_SCENARIO.format(plant=fmu_path("UUVPlant"), disturbance=fmu_path("Disturbance")))
        return path

    return write


def _system_packages():
    """tools/system_packages.py, loaded from its file (it is a set-up script, not a package)."""
    import importlib.util

    if "system_packages" not in sys.modules:
        spec = importlib.util.spec_from_file_location("system_packages", ROOT / "tools" / "system_packages.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["system_packages"] = module  # before exec: its dataclasses look their module up
        spec.loader.exec_module(module)
    return sys.modules["system_packages"]


def pytest_runtest_setup(item: pytest.Item) -> None:
    """``@pytest.mark.system_packages("libatomic1", ...)``: fail at once, with the one command to run, when a
    Debian package of tools/system-packages.txt that the test needs is missing (never a loader traceback)."""
    for mark in item.iter_markers("system_packages"):
        absent = _system_packages().missing(list(mark.args))
        if absent:
            names = ", ".join(r.package for r in absent)
            pytest.fail(f"this test needs the system package(s) {names}; run: "
                        f"{_system_packages().install_command(absent)} (or make setup)", pytrace=False)


_SESSION_STATUS: list[int] = []


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _SESSION_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """End the test process with pytest's status through the project's exit policy.

    This process loads pythonfmu 0.7.0 FMUs and makes some of their calls fail on purpose; the
    policy (:mod:`orchestration.process_exit`, which names the defect) runs the registered cleanups
    and skips the interpreter's teardown while that pythonfmu is installed.
    """
    if _SESSION_STATUS:
        from orchestration.process_exit import exit_process

        exit_process(_SESSION_STATUS[-1])


@pytest.fixture(scope="session")
def fmus(reference_fmu_files: dict[tuple[str, str], Path]) -> dict[tuple[str, str], Path]:
    """:func:`reference_fmu_files`, by the name the tests of foreign FMUs use."""
    return reference_fmu_files


@pytest.fixture(scope="session")
def reference_fmu_files(request: pytest.FixtureRequest) -> dict[tuple[str, str], Path]:
    """The Modelica Reference-FMUs for FMI 1.0, 2.0 and 3.0, compiled once (``c_fmus.reference_fmus``, kept in
    pytest's cache): ``{(model, version): fmu}``."""
    from c_fmus import reference_fmus

    return reference_fmus(Path(request.config.cache.mkdir("reference-fmus")), versions="123")
