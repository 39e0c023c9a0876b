"""The manifest's package versions, read from the distributions' metadata files without importlib.metadata:
the same answers as importlib.metadata.version (the oracle) on this environment and on made-up paths."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from orchestration import observers

ROOT = Path(__file__).resolve().parents[2]
MANIFEST_PACKAGES = ("uuv-cosim", "fmpy", "numpy", "pythonfmu", "scipy", "matplotlib")


def _oracle(name: str) -> str | None:
    try:
        return metadata.version(name)
    except (metadata.PackageNotFoundError, KeyError):  # KeyError: no Version field, where importlib.metadata is
        return None                                    # the importlib_metadata backport (>= 5), as in a full run


def _ours(name: str) -> str | None:
    return observers._version.__wrapped__(name)     # not the per-process memo


@pytest.mark.parametrize("name", [*MANIFEST_PACKAGES, "FMPy", "Jinja2", "osqp", "pytest", "attrs", "pip",
                                  "no-such-distribution-x"])
def test_installed_versions_equal_importlib_metadata(name):
    assert _ours(name) == _oracle(name)


def _dist(folder: Path, child: str, text: str, meta: str = "METADATA") -> None:
    info = folder / child
    if child.endswith(".egg-info") and meta == "":
        info.write_text(text)          # an .egg-info file (old setuptools): the file is the metadata
        return
    info.mkdir(parents=True)
    (info / meta).write_text(text)


def test_made_up_paths_equal_importlib_metadata(tmp_path, monkeypatch):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for d in (a, b, c):
        d.mkdir()
    _dist(a, "Some.Pkg-1.0.dist-info", "Metadata-Version: 2.1\nName: Some.Pkg\nVersion: 1.0\n\nVersion: 9\n")
    _dist(b, "some_pkg-2.0.dist-info", "Name: some_pkg\nVersion: 2.0\n")          # later on the path: not it
    _dist(b, "legacy-0.5.egg-info", "Metadata-Version: 1.1\nName: legacy\nVersion:   0.5rc1\n", meta="PKG-INFO")
    _dist(c, "oldfile-3.1.egg-info", "Metadata-Version: 1.0\nName: oldfile\nVersion: 3.1\n", meta="")
    _dist(c, "noversion-1.dist-info", "Name: noversion\n\nVersion: 7\n")          # only in the body
    (tmp_path / "not-a-folder.txt").write_text("x\n")
    path = [str(a), str(tmp_path / "missing"), str(b), str(c)]
    monkeypatch.setattr(sys, "path", path)
    names = ["some-pkg", "Some.Pkg", "SOME_PKG", "legacy", "oldfile", "noversion", "absent"]
    ours = {n: _ours(n) for n in names}
    assert ours == {n: _oracle(n) for n in names}
    assert ours["some-pkg"] == "1.0" and ours["legacy"] == "0.5rc1" and ours["oldfile"] == "3.1"
    assert ours["absent"] is None


def test_a_new_distribution_on_a_listed_path_is_seen(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "path", [str(tmp_path)])
    assert _ours("late-pkg") is None
    _dist(tmp_path, "late_pkg-4.2.dist-info", "Name: late-pkg\nVersion: 4.2\n")
    assert _ours("late-pkg") == _oracle("late-pkg") == "4.2"


def test_the_manifest_versions_need_no_importlib_metadata():
    script = ("import sys; from orchestration import observers; "
              f"v = [observers._version(p) for p in {MANIFEST_PACKAGES!r}]; "
              "print(all(v), 'importlib.metadata' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False"]


def test_the_exit_policy_reads_pythonfmus_version_without_importlib_metadata() -> None:
    """process_exit's gate on the pythonfmu teardown defect: the version importlib.metadata reports (the oracle),
    read in a process that never imports importlib.metadata for it."""
    from orchestration import process_exit

    want = tuple(int("".join(c for c in p if c.isdigit()) or 0) for p in metadata.version("pythonfmu").split(".")[:3])
    assert process_exit._pythonfmu_version() == want
    probe = ("import sys; from orchestration import process_exit as p; print(p.hard_exit_needed(), "
             "'importlib.metadata' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(want <= process_exit._FIXED_AFTER), "False"]
