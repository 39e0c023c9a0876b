"""``uuv-cosim inspect`` and ``validate`` on FMI 1.0, 2.0 and 3.0 FMUs, whatever the platform naming.

FMI 1.0 and 2.0 put the Linux library under ``binaries/linux64``, FMI 3.0 under
``binaries/x86_64-linux``. The FMUs are the C "Typed" test model compiled with gcc for each
version (``tests/c_fmus.py``), plus copies made here: one whose only binary is for Windows, one
without a co-simulation interface (model exchange only). The FMI 1.0 FMUs of the DP-vessel demo
(20-sim, ``tests/data/foreign``) are checked too.
"""

from __future__ import annotations

import platform
import re
import zipfile
from pathlib import Path

import pytest
from c_fmus import typed_fmu

import orchestration
from orchestration.cli import main
from orchestration.interface import binary_name, platform_folder
from orchestration.scenario import load_any

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("gcc", "libc6-dev")]

FOREIGN = Path(__file__).resolve().parents[2] / "tests" / "data" / "foreign"


@pytest.fixture(scope="module")
def typed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("typed")
    return {v: typed_fmu(d, v) for v in ("1", "2", "3")}


def _rewrite(src: Path, dst: Path, names=lambda n: n, md=lambda text: text) -> Path:
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, "w") as out:
        for item in z.namelist():
            data = z.read(item)
            if item == "modelDescription.xml":
                data = md(data.decode()).encode()
            out.writestr(names(item), data)
    return dst


def test_platform_folders_follow_the_fmi_version() -> None:
    assert platform_folder("2.0", "Linux", "x86_64") == "linux64"
    assert platform_folder("1.0", "Windows", "AMD64") == "win64"
    assert platform_folder("3.0", "Linux", "x86_64") == "x86_64-linux"
    assert platform_folder("3.0", "Darwin", "arm64") == "aarch64-darwin"
    assert binary_name("3.0", "M", "Windows", "AMD64") == "binaries/x86_64-windows/M.dll"


@pytest.mark.skipif(platform.system() != "Linux" or platform.machine() != "x86_64", reason="the FMUs are linux x86_64")
@pytest.mark.parametrize("version", ["1", "2", "3"])
def test_inspect_and_validate_every_fmi_version(typed, capsys, version: str) -> None:
    folder = "x86_64-linux" if version == "3" else "linux64"
    assert main(["inspect", str(typed[version])]) == 0
    out = capsys.readouterr().out
    assert f"FMI {version}.0" in out and f"runs here: binaries/{folder}/Typed{version}.so" in out
    assert f"binaries for {folder}" in out and "no linux64 binary" not in out
    assert main(["validate", str(typed[version]), "--strict"]) == 0
    assert re.search(rf"Typed{version}, FMI {version}\.0, \d+ inputs", capsys.readouterr().out)


@pytest.mark.skipif(platform.system() != "Linux", reason="a Windows-only FMU cannot run on Linux")
def test_a_binary_for_another_platform_only_is_reported(typed, tmp_path, capsys) -> None:
    win = _rewrite(typed["3"], tmp_path / "Win.fmu",
                   names=lambda n: n.replace("x86_64-linux", "x86_64-windows").replace(".so", ".dll"))
    assert main(["inspect", str(win)]) == 0
    assert "cannot run here: no binary for this platform, binaries/x86_64-linux/Typed3.so (platforms in the " \
           "FMU: x86_64-windows)" in capsys.readouterr().out
    assert main(["validate", str(win)]) == 0  # a valid FMU, for another machine: a warning
    assert f"warning: {win}: cannot run here: no binary for this platform" in capsys.readouterr().out
    assert main(["validate", str(win), "--strict"]) == 2


def test_a_model_exchange_only_fmu_is_described_but_not_runnable(typed, tmp_path, capsys) -> None:
    me = _rewrite(typed["2"], tmp_path / "ME.fmu",
                  md=lambda t: re.sub(r"<CoSimulation\b", "<ModelExchange", t))
    assert main(["inspect", str(me)]) == 0
    out = capsys.readouterr().out
    assert "cannot run here: no co-simulation interface" in out and "u_real" in out
    assert main(["validate", str(me), "--strict"]) == 2
    assert f"error: {me}: cannot run here: no co-simulation interface" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["OSOM", "DPController"])
def test_foreign_fmi1_fmus(capsys, name: str) -> None:
    assert main(["inspect", str(FOREIGN / "dp-ship" / f"{name}.fmu")]) == 0
    out = capsys.readouterr().out
    assert "FMI 1.0" in out and "dependencies declared: no (assumed)" in out
    if name == "DPController":  # fmpy's validator takes ~15 s of CPU on OSOM's 158 parameters
        assert main(["validate", str(FOREIGN / "dp-ship" / f"{name}.fmu")]) == 0


def test_names_declared_twice_are_reported_by_inspect_and_at_load(capsys) -> None:
    """OSP's DPController declares iepsi, iex and iey twice (value references 18-20 and 27-29)."""
    fmu = FOREIGN / "dp-ship" / "DPController.fmu"
    assert main(["inspect", str(fmu)]) == 0
    assert "declared more than once (the last declaration listed and used): iepsi, iex, iey" in capsys.readouterr().out
    system = orchestration.build_system(load_any(FOREIGN / "dp-ship", stop=1.0), emit_warnings=False)
    (line,) = [w for w in system.warnings if "more than once" in w]
    assert "component 'DP Controller': its FMU declares iepsi, iex, iey more than once" in line
