"""The manifest written before the first step, with its start-up shortcuts (issue 13): the platform computed
in a thread while the FMUs load, the package versions read from the distributions' metadata files. Both must
say what ``platform.platform()`` and ``importlib.metadata.version`` say (the oracles, in another process)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import run_cli

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("uuv-cosim", "fmpy", "numpy", "pythonfmu", "scipy", "matplotlib")


def _oracle() -> dict:
    script = ("import json, platform; from importlib import metadata; "
              f"print(json.dumps([platform.platform(), {{p: metadata.version(p) for p in {PACKAGES!r}}}]))")
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    plat, versions = json.loads(out.stdout)
    return {"platform": plat, "packages": versions}


@pytest.mark.parametrize("isolate", [[], ["--isolate", "reference"]])
def test_manifest_platform_and_packages(s1_file, tmp_path, tmpdir_private, isolate):
    """In-process (the platform prefetched) and with an isolated component (computed in place): the same."""
    out = tmp_path / "run"
    res = run_cli(["run", str(s1_file), "--stop", "0.05", "--no-plots", "--no-progress", "--out", str(out), *isolate],
                  tmpdir_private, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    want = _oracle()
    assert manifest["platform"] == want["platform"]
    assert manifest["packages"] == want["packages"]
    assert not list(tmpdir_private.iterdir())


def test_prefetch_then_manifest_platform_in_a_fresh_process():
    script = ("import platform, threading; from orchestration import observers; "
              "observers.prefetch_platform(); observers.prefetch_platform(); "
              "n = sum(t.name == 'uuv-cosim-platform' for t in threading.enumerate()); "
              "p = observers._platform(); print(repr((n <= 1, p)))")
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == repr((True, _oracle()["platform"]))
