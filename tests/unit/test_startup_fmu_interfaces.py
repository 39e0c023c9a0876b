"""The master's interface and declared bounds of an FMU kept per FMU content (orchestration.fmu_cache.kept),
never stale, never half-written.

The oracle is a fresh reading of the file: fmpy's ``read_model_description`` turned into the master's
interface (``interface_from_model_description``) and bounds (``checks._read_bounds``). A kept copy must equal
it; a changed FMU or changed code must be read again; a run must not need fmpy's parse when a copy is kept.
"""

from __future__ import annotations

import os
import pickle
import shutil
import time
from pathlib import Path
from typing import Any

import pytest
from fmpy import read_model_description
from helpers import gain_description_fmu as _fmu
from helpers import in_racing_processes

from orchestration import checks, fmu_cache, interface
from orchestration.interface import interface_from_model_description, load_interface
from orchestration.observers import file_sha256


def _fresh(fmu: Path, cosimulation: bool = True) -> interface.FMUInterface:
    return interface_from_model_description(read_model_description(str(fmu), validate=False), fmu.resolve(),
                                            cosimulation=cosimulation)


def _forget() -> None:
    """Empty this process's memories of interfaces, bounds and descriptions: the next look-up is a new run's."""
    interface._CACHE.clear()
    interface._MD_CACHE.clear()
    checks._BOUNDS_CACHE.clear()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv(fmu_cache.CACHE_ENV, str(root))
    _forget()
    yield root
    _forget()


@pytest.fixture
def no_parsing(monkeypatch):
    """Make any parse of a model description fail (a kept copy must be used)."""
    def refuse(path: Any) -> Any:
        raise AssertionError(f"parsed {path}")

    def arm() -> None:
        _forget()
        monkeypatch.setattr(interface, "read_model_description", refuse)
    return arm


def test_kept_interface_and_bounds_equal_a_fresh_reading_and_need_no_parse(cache, tmp_path, no_parsing):
    fmu = _fmu(tmp_path / "a.fmu")
    first = load_interface(fmu)
    bounds = checks.declared_bounds(first)
    no_parsing()
    again = load_interface(fmu)
    assert again == first == _fresh(fmu)
    assert again.names("output") == ["y"] and again.dependencies == {"y": frozenset({"u"})}
    assert checks.declared_bounds(again) == bounds == {"k": (0.0, 10.0)}
    entry = cache / file_sha256(fmu)[:32]
    assert sorted(p.name.split("-")[0] for p in entry.glob("*.pickle")) == ["bounds", "interface", "model"]
    assert not list(entry.glob(".tmp-*"))


def test_a_changed_fmu_is_read_again(cache, tmp_path):
    fmu = _fmu(tmp_path / "a.fmu")
    assert load_interface(fmu).names("output") == ["y"]
    assert checks.declared_bounds(load_interface(fmu)) == {"k": (0.0, 10.0)}
    time.sleep(0.01)
    _fmu(fmu, output="y_new", low="-5")      # same path, new content
    _forget()
    itf = load_interface(fmu)
    assert itf.names("output") == ["y_new"] and itf == _fresh(fmu)
    assert checks.declared_bounds(itf) == {"k": (-5.0, 10.0)}


def test_a_copy_names_the_file_it_is_loaded_for(cache, tmp_path):
    one = _fmu(tmp_path / "a.fmu")
    load_interface(one)
    other = tmp_path / "elsewhere" / "b.fmu"
    other.parent.mkdir()
    shutil.copy(one, other)
    _forget()
    itf = load_interface(other)
    assert itf.path == other.resolve() and itf == _fresh(other)


def test_cosimulation_false_is_a_copy_of_its_own(cache, tmp_path):
    fmu = _fmu(tmp_path / "a.fmu")
    assert load_interface(fmu, cosimulation=False) == _fresh(fmu, cosimulation=False)
    _forget()
    assert load_interface(fmu) == _fresh(fmu)
    assert len(list(cache.glob("*/interface-*.pickle"))) == 2


@pytest.mark.parametrize("damage", [b"", b"not a pickle", None])
def test_a_damaged_or_foreign_copy_is_replaced(cache, tmp_path, damage):
    fmu = _fmu(tmp_path / "a.fmu")
    load_interface(fmu)
    checks.declared_bounds(load_interface(fmu))
    for kept in [*cache.glob("*/interface-*.pickle"), *cache.glob("*/bounds-*.pickle")]:
        kept.write_bytes(pickle.dumps({"k": "forged"}) if damage is None else damage)
    _forget()
    itf = load_interface(fmu)
    assert itf == _fresh(fmu)
    assert checks.declared_bounds(itf) == {"k": (0.0, 10.0)}
    (rewritten,) = cache.glob("*/interface-*.pickle")
    with open(rewritten, "rb") as f:
        assert pickle.load(f) == itf


def test_changed_code_is_another_copy(tmp_path):
    source, other = tmp_path / "module.py", tmp_path / "other.py"
    source.write_text("X = 1\n")
    other.write_text("Y = 1\n")
    first = fmu_cache.code_key([source], "cs")
    both = fmu_cache.code_key([source, other])
    assert fmu_cache.code_key([source], "cs") == first and fmu_cache.code_key([source, other]) == both
    assert fmu_cache.code_key([source], "any") != first
    time.sleep(0.01)
    source.write_text("X = 2\n")
    assert fmu_cache.code_key([source], "cs") != first and fmu_cache.code_key([source, other]) != both
    middle = fmu_cache.code_key([source, other])
    other.write_text("Y = 2\n")     # the bounds' key names interface.py too
    assert fmu_cache.code_key([source, other]) != middle
    assert first != fmu_cache.code_key([interface.__file__], "cs") != fmu_cache.code_key([checks.__file__], "cs")


def test_an_unreadable_fmu_keeps_nothing(cache, tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(interface.ScenarioError, match="not an FMU"):
        load_interface(bad)
    fake = interface.FMUInterface(bad, "2.0", "g", "m", "m", {}, {})
    assert checks.declared_bounds(fake) == {}
    assert not list(cache.glob("*/*.pickle"))


def test_cache_off_and_unwritable_write_nothing(tmp_path, monkeypatch):
    fmu = _fmu(tmp_path / "a.fmu")
    blocker = tmp_path / "file"
    blocker.write_text("x\n")
    for value in ("off", str(blocker / "cache")):
        monkeypatch.setenv(fmu_cache.CACHE_ENV, value)
        _forget()
        itf = load_interface(fmu)
        assert itf == _fresh(fmu) and checks.declared_bounds(itf) == {"k": (0.0, 10.0)}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fmu", "file"]
    _forget()


def _worker(root: str, fmu: str) -> Any:
    os.environ[fmu_cache.CACHE_ENV] = root
    _forget()
    itf = load_interface(fmu)
    return itf, checks.declared_bounds(itf)


def test_concurrent_runs(cache, tmp_path):
    fmu = _fmu(tmp_path / "a.fmu")
    got = in_racing_processes(_worker, str(cache), str(fmu))
    assert all(g == (_fresh(fmu), {"k": (0.0, 10.0)}) for g in got)
    assert len(list(cache.glob("*/interface-*.pickle"))) == 1
    assert len(list(cache.glob("*/bounds-*.pickle"))) == 1
    assert not list(cache.glob("*/.tmp-*"))


def test_real_fmus_kept_as_read(cache, fmu_paths, no_parsing):
    """The project's FMUs and the foreign ones in tests/data (FMI 1.0 and 2.0, other tools): the kept interface and
    bounds equal a fresh reading's, and a later run reads neither the FMU's description nor its pickled copy."""
    data = Path(__file__).resolve().parents[1] / "data"
    fmus = [*fmu_paths.values(), *sorted(data.rglob("*.fmu"))]
    first = {}
    for fmu in fmus:
        itf = load_interface(fmu, cosimulation=False)
        first[fmu] = (itf, checks.declared_bounds(itf))
        assert itf == _fresh(fmu, cosimulation=False), fmu
        assert first[fmu][1] == checks._read_bounds(fmu.resolve()), fmu
    no_parsing()
    for fmu in fmus:
        itf = load_interface(fmu, cosimulation=False)
        assert (itf, checks.declared_bounds(itf)) == first[fmu], fmu
