"""No command leaves a folder in the temporary directory, on TOML and SSP, on success and on error.

Each command runs as ``uuv-cosim`` does (``python -m orchestration.cli``, which ends through
:mod:`orchestration.process_exit`) in a subprocess whose ``TMPDIR`` is a fresh, empty folder; after
the command that folder must be empty again. An SSP archive is extracted to a temporary folder, an
FMU to another: both must be gone, also when the command fails after the extraction.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import run_cli

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
OSP = ROOT / "tests" / "data" / "foreign" / "dp-ship" / "OspSystemStructure.xml"

SCENARIO = """
[simulation]
stop = 0.05
step = 0.01
algorithm = "jacobi"

[components.reference]
fmu = "{fmu}"
start_values = {{ kind = "setpoint", "target[1:4]" = [1.0, 2.0, -3.0, 0.0] }}

[recording]
signals = ["reference.pos[1:4]"]
"""


@pytest.fixture(scope="module")
def files(fmu_path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("cli-tmp")
    toml = folder / "ref.toml"
    toml.write_text(SCENARIO.format(fmu=fmu_path("Reference")))
    ssp = folder / "ref.ssp"
    tmp = folder / "tmp-export"
    tmp.mkdir()
    done = run_cli(["export-ssp", str(toml), "--out", str(ssp)], tmp, cwd=folder)
    assert done.returncode == 0, done.stderr
    assert not list(tmp.iterdir())
    return {"toml": toml, "ssp": ssp, "fmu": fmu_path("Reference"), "folder": folder}


COMMANDS = {
    "run-toml": (["run", "{toml}", "--out", "{out}", "--no-progress"], 0),
    "run-ssp": (["run", "{ssp}", "--out", "{out}", "--no-progress"], 0),
    "validate-toml": (["validate", "{toml}"], 0),
    "validate-ssp": (["validate", "{ssp}"], 0),
    "validate-fmu": (["validate", "{fmu}"], 0),
    "inspect": (["inspect", "{fmu}"], 0),
    "export-ssp": (["export-ssp", "{toml}", "--out", "{out}.ssp", "--osp", "{out}-osp"], 0),
    # errors after the SSP was extracted, and before anything was read
    "run-ssp-bad-value": (["run", "{ssp}", "--out", "{out}", "--set", "reference.kidn=1"], 2),
    "validate-ssp-bad-stop": (["run", "{ssp}", "--out", "{out}", "--stop", "0.055"], 2),
    "run-missing": (["run", "{folder}/missing.toml"], 2),
    "inspect-not-an-fmu": (["inspect", "{toml}"], 2),
    # an OSP system structure of FMI 1.0 FMUs that other tools wrote (tests/data/foreign), and a bad override
    "run-osp": (["run", "{osp}", "--stop", "0.08", "--out", "{out}", "--no-progress"], 0),
    "run-osp-bad-value": (["run", "{osp}", "--stop", "0.08", "--out", "{out}", "--set", "'DP Controler'.Kp=1"], 2),
}


@pytest.mark.parametrize("name", list(COMMANDS))
def test_no_temporary_folder_is_left(files: dict[str, Path], tmp_path: Path, name: str) -> None:
    args, status = COMMANDS[name]
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    values = {k: str(v) for k, v in files.items()} | {"out": str(tmp_path / "out"), "osp": str(OSP)}
    done = run_cli([a.format(**values) for a in args], tmpdir, cwd=tmp_path)
    assert done.returncode == status, (done.stdout, done.stderr)
    if status == 2:
        assert done.stderr.startswith("error: ") and "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmpdir.iterdir()) == []
