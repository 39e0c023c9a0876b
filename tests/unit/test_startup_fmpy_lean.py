"""orchestration.fmpy_lean: fmpy's package without its eager imports, the same fmpy for whoever uses it.

The oracle is fmpy imported as it is (``UUV_COSIM_FMPY_LEAN=0``) in another fresh process: once every lazy name
is used, the lean package must hold the same public names, bound to the same objects of the same modules; until
then, importing ``fmpy.fmi2`` (what a run's FMUs need) must not import the three modules the tail imports. Each
case runs in a fresh interpreter: fmpy can be imported once per process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

EAGER_MODULES = ["fmpy.model_description", "fmpy.simulation", "fmpy.util"]

PROBE = """
import json, sys
import orchestration
from orchestration import fmpy_lean
import fmpy.fmi2
before = sorted(m for m in {eager!r} if m in sys.modules)
lean = fmpy_lean.installed()
from fmpy import read_model_description, simulate_fmu, instantiate_fmu, plot_result, read_csv, write_csv
import fmpy
names = {{n: (getattr(v, "__module__", None) or getattr(v, "__name__", None), type(v).__name__)
          for n, v in vars(fmpy).items() if not n.startswith("_")}}
same = read_model_description is fmpy.model_description.read_model_description
print(json.dumps({{"before": before, "lean": lean, "names": names, "fmu_info": fmpy.util.fmu_info.__module__,
                   "version": fmpy.__version__, "same": same}}))
"""


def _probe(**env: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE.format(eager=EAGER_MODULES)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env={**os.environ, **env})
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_fmi2_imports_none_of_the_eager_modules_and_every_name_still_resolves() -> None:
    lean, eager = _probe(), _probe(UUV_COSIM_FMPY_LEAN="0")
    assert lean["lean"] and not eager["lean"]
    assert lean["before"] == []                         # a run's import of fmpy.fmi2 pays for none of them
    assert eager["before"] == EAGER_MODULES             # fmpy's own import does (what the workaround is for)
    assert lean["names"] == eager["names"]              # the same public names, of the same modules and types
    assert lean["same"] and lean["fmu_info"] == "fmpy.util" and lean["version"] == eager["version"]


def test_an_unknown_name_is_an_attribute_error() -> None:
    code = ("import orchestration, fmpy\n"
            "try:\n    fmpy.no_such_name\nexcept AttributeError as e:\n    print('AE', e)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.stdout.strip() == "AE module 'fmpy' has no attribute 'no_such_name'", proc.stderr


@pytest.mark.parametrize("tail", ["\nfrom .util import plot_result\n", ""])
def test_an_fmpy_with_another_init_is_imported_as_it_is(tmp_path: Path, tail: str) -> None:
    """A package ``fmpy`` whose ``__init__`` does not end with the known tail (another fmpy release) is left to
    Python's import: its whole ``__init__`` runs, and it is not marked lean."""
    package = tmp_path / "fmpy"
    package.mkdir()
    (package / "__init__.py").write_text("RAN_TO_THE_END = False\n" + tail.replace(".util", ".helpers")
                                         + "RAN_TO_THE_END = True\n")
    (package / "helpers.py").write_text("plot_result = 'helpers'\n")
    code = ("import orchestration, fmpy\nfrom orchestration import fmpy_lean\n"
            "print(fmpy.__file__, fmpy.RAN_TO_THE_END, fmpy_lean.installed())\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(package / "__init__.py"), "True", "False"]


def test_fmpy_imported_first_is_left_alone() -> None:
    code = ("import fmpy, sys\nimport orchestration\nfrom orchestration import fmpy_lean\n"
            "print(fmpy_lean.installed(), 'fmpy.simulation' in sys.modules,"
            " any(type(f).__name__ == '_LeanFinder' for f in sys.meta_path))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["False", "True", "False"], proc.stderr
