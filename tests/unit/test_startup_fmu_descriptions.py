"""orchestration.fmu_cache.model_description: fmpy's parsed model description kept per FMU content, never stale.

The oracle is fmpy's own parsing of the file (``read_model_description``): a kept description must describe
the FMU as a fresh parse does, and a changed FMU must be parsed again.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import pytest
from fmpy import read_model_description
from helpers import gain_description_fmu as _fmu
from helpers import in_racing_processes

from orchestration import fmu_cache
from orchestration.observers import file_sha256


def _summary(md) -> tuple:
    return (md.guid, md.modelName, md.fmiVersion, md.coSimulation.modelIdentifier,
            [(v.name, v.valueReference, v.causality, v.start) for v in md.modelVariables],
            [(u.variable.name, None if u.dependencies is None else [d.name for d in u.dependencies])
             for u in md.outputs],
            [(v.name, v.min, v.max, v.unit, getattr(v.declaredType, "name", None)) for v in md.modelVariables],
            [(u.name, repr(u.baseUnit)) for u in md.unitDefinitions])


class Reader:
    """fmpy's parser, counting its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, path: str):
        self.calls += 1
        return read_model_description(path, validate=False)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv(fmu_cache.CACHE_ENV, str(root))
    return root


def test_parsed_once_then_kept(cache, tmp_path):
    fmu = _fmu(tmp_path / "a.fmu")
    read = Reader()
    first = fmu_cache.model_description(fmu, read)
    again = fmu_cache.model_description(fmu, read)
    assert read.calls == 1
    assert _summary(first) == _summary(again) == _summary(read_model_description(str(fmu), validate=False))
    (kept,) = cache.glob("*/model-description-*.pickle")
    assert not list(cache.glob("*/.tmp-*"))
    assert kept.parent.name == file_sha256(fmu)[:32]      # keyed by the FMU's content


def test_a_changed_fmu_is_parsed_again(cache, tmp_path):
    fmu = _fmu(tmp_path / "a.fmu")
    read = Reader()
    assert [v.name for v in fmu_cache.model_description(fmu, read).modelVariables] == ["k", "u", "y"]
    time.sleep(0.01)
    _fmu(fmu, guid="{00000000-0000-0000-0000-000000000002}", output="y_new")   # same path, new content
    md = fmu_cache.model_description(fmu, read)
    assert read.calls == 2
    assert md.guid == "{00000000-0000-0000-0000-000000000002}"
    assert [v.name for v in md.modelVariables] == ["k", "u", "y_new"]
    assert _summary(md) == _summary(read_model_description(str(fmu), validate=False))


@pytest.mark.parametrize("damage", [b"", b"not a pickle", None])
def test_a_damaged_or_foreign_copy_is_replaced(cache, tmp_path, damage):
    import pickle

    fmu = _fmu(tmp_path / "a.fmu")
    read = Reader()
    fmu_cache.model_description(fmu, read)
    (kept,) = cache.glob("*/model-description-*.pickle")
    kept.write_bytes(pickle.dumps({"guid": "forged"}) if damage is None else damage)
    md = fmu_cache.model_description(fmu, read)
    assert read.calls == 2 and _summary(md) == _summary(read_model_description(str(fmu), validate=False))
    assert fmu_cache.model_description(fmu, read).guid == md.guid and read.calls == 2   # rewritten


def test_unwritable_cache_and_cache_off_parse_every_time(tmp_path, monkeypatch):
    fmu = _fmu(tmp_path / "a.fmu")
    blocker = tmp_path / "file"
    blocker.write_text("x\n")
    for value in (str(blocker / "cache"), "off"):
        monkeypatch.setenv(fmu_cache.CACHE_ENV, value)
        read = Reader()
        mds = [fmu_cache.model_description(fmu, read) for _ in range(2)]
        assert read.calls == 2 and {m.guid for m in mds} == {"{00000000-0000-0000-0000-000000000001}"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fmu", "file"]


def test_read_errors_propagate_and_nothing_is_kept(cache, tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(Exception, match=r"[Zz]ip"):
        fmu_cache.model_description(bad, Reader())
    assert not list(cache.glob("*/*.pickle"))


def _worker(root: str, fmu: str) -> Any:
    os.environ[fmu_cache.CACHE_ENV] = root
    return _summary(fmu_cache.model_description(fmu, Reader()))


def test_concurrent_runs(cache, tmp_path):
    fmu = _fmu(tmp_path / "a.fmu")
    got = in_racing_processes(_worker, str(cache), str(fmu))
    assert all(g == _summary(read_model_description(str(fmu), validate=False)) for g in got)
    assert len(list(cache.glob("*/model-description-*.pickle"))) == 1
    assert not list(cache.glob("*/.tmp-*"))


def test_abandoned_temporary_copies_are_pruned(cache, tmp_path, monkeypatch):
    fmu = _fmu(tmp_path / "a.fmu")
    fmu_cache.model_description(fmu, Reader())
    (entry,) = [p for p in cache.iterdir() if p.is_dir()]
    abandoned = entry / ".tmp-killed.pickle"
    abandoned.write_bytes(b"half")
    old = time.time() - 7200
    os.utime(abandoned, (old, old))
    fmu_cache._prune(cache, keep=cache / "none")   # this process pruned it when the copy was written: not again
    assert abandoned.exists()
    monkeypatch.setattr(fmu_cache, "_pruned", set())   # as a new process
    fmu_cache._prune(cache, keep=cache / "none")
    assert not abandoned.exists()
    assert list(entry.glob("model-description-*.pickle"))


def test_real_fmus_keep_their_interface_bounds_and_units(cache, fmu_paths):
    """The project's FMUs (pythonfmu, FMI 2.0) and the foreign ones in tests/data (FMI 1.0 and 2.0, other tools):
    the master's interface, the declared bounds and the units from a kept description equal a fresh parse's."""
    from orchestration.interface import interface_from_model_description

    data = Path(__file__).resolve().parents[1] / "data"
    for fmu in [*fmu_paths.values(), *sorted(data.rglob("*.fmu"))]:
        fresh = read_model_description(str(fmu), validate=False)
        fmu_cache.model_description(fmu, Reader())
        read = Reader()
        kept = fmu_cache.model_description(fmu, read)
        assert read.calls == 0, fmu
        assert interface_from_model_description(kept, fmu) == interface_from_model_description(fresh, fmu), fmu
        assert _summary(kept) == _summary(fresh), fmu
