"""orchestration.fmu_cache: PythonFMU FMUs extracted once (compiled), one slot per live instance,
other FMUs and a disabled cache in temporary folders removed on release."""

from __future__ import annotations

import os
import time
import zipfile
from pathlib import Path

import pytest

from orchestration import fmu_cache

PYTHONFMU = "PythonFMU 0.7.0"


def _fake_fmu(path: Path, body: str = "X = 1\n") -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        z.writestr("resources/model.py", body)
        z.writestr("resources/pkg/__init__.py", "")
    return path


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv(fmu_cache.CACHE_ENV, str(root))
    return root


def test_extracted_once_compiled_and_kept_after_release(cache, tmp_path):
    fmu = _fake_fmu(tmp_path / "a.fmu")
    first = Path(fmu_cache.extract(fmu, PYTHONFMU))
    assert first.is_relative_to(cache) and first.name == "0"
    assert (first / "resources" / "model.py").read_text() == "X = 1\n"
    assert list((first / "resources" / "__pycache__").glob("model.*.pyc"))
    assert (first / fmu_cache.MARKER).is_file()
    fmu_cache.release(first)
    assert first.is_dir()  # kept for the next run
    (first / "resources" / "probe").write_text("same folder")
    again = Path(fmu_cache.extract(fmu, PYTHONFMU))
    assert again == first and (again / "resources" / "probe").is_file()
    fmu_cache.release(again)


def test_live_instances_get_slots_of_their_own(cache, tmp_path):
    fmu = _fake_fmu(tmp_path / "a.fmu")
    a, b = Path(fmu_cache.extract(fmu, PYTHONFMU)), Path(fmu_cache.extract(fmu, PYTHONFMU))
    assert (a.name, b.name) == ("0", "1") and a.parent == b.parent
    fmu_cache.release(a)
    c = Path(fmu_cache.extract(fmu, PYTHONFMU))
    assert c == a  # the freed slot is reused
    for d in (b, c):
        fmu_cache.release(d)


def test_another_content_is_another_entry(cache, tmp_path):
    one = Path(fmu_cache.extract(_fake_fmu(tmp_path / "a.fmu"), PYTHONFMU))
    fmu_cache.release(one)
    two = Path(fmu_cache.extract(_fake_fmu(tmp_path / "a.fmu", "X = 2\n"), PYTHONFMU))
    assert two.parent != one.parent and (two / "resources" / "model.py").read_text() == "X = 2\n"
    fmu_cache.release(two)


@pytest.mark.parametrize("tool", ["gcc", "Reference FMUs", ""])
def test_other_fmus_use_a_temporary_folder_removed_on_release(cache, tmp_path, tool):
    d = Path(fmu_cache.extract(_fake_fmu(tmp_path / "a.fmu"), tool))
    assert not d.is_relative_to(cache) and (d / "resources" / "model.py").is_file()
    fmu_cache.release(d)
    assert not d.exists() and not cache.exists()


def test_cache_off(tmp_path, monkeypatch):
    monkeypatch.setenv(fmu_cache.CACHE_ENV, "off")
    assert fmu_cache.cache_root() is None
    d = Path(fmu_cache.extract(_fake_fmu(tmp_path / "a.fmu"), PYTHONFMU))
    fmu_cache.release(d)
    assert not d.exists()


def test_a_folder_without_marker_is_never_used_nor_removed(cache, tmp_path):
    fmu = _fake_fmu(tmp_path / "a.fmu")
    d = Path(fmu_cache.extract(fmu, PYTHONFMU))
    fmu_cache.release(d)
    (d / fmu_cache.MARKER).unlink()        # e.g. a half-deleted cache
    other = Path(fmu_cache.extract(fmu, PYTHONFMU))
    assert not other.is_relative_to(cache) and (other / "resources" / "model.py").is_file()
    fmu_cache.release(other)
    assert not other.exists() and d.is_dir()


def test_unwritable_cache_falls_back_to_a_temporary_folder(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(fmu_cache.CACHE_ENV, str(blocker / "cache"))
    d = Path(fmu_cache.extract(_fake_fmu(tmp_path / "a.fmu"), PYTHONFMU))
    assert (d / "resources" / "model.py").is_file()
    fmu_cache.release(d)
    assert not d.exists()


def _aged(path: Path, seconds: float) -> None:
    then = time.time() - seconds
    os.utime(path, (then, then))


def test_a_use_marks_the_entry_and_the_least_recently_used_beyond_max_entries_are_removed(cache, tmp_path,
                                                                                         monkeypatch):
    """Every extraction or kept copy read marks its entry used; a new entry prunes (when due) to MAX_ENTRIES, keeping
    the most recently used and every entry used within the hour (it may be loading elsewhere), and entries unused
    for MAX_AGE_DAYS whatever the count."""
    monkeypatch.setattr(fmu_cache, "MAX_ENTRIES", 4)
    fmus = [_fake_fmu(tmp_path / f"m{k}.fmu", f"X = {k}\n") for k in range(7)]
    entries = []
    for fmu in fmus[:6]:
        d = Path(fmu_cache.extract(fmu, PYTHONFMU))
        fmu_cache.release(d)
        entries.append(d.parent)
    assert all(e.is_dir() for e in entries)            # all used within the hour: none removed for the count
    for k, e in enumerate(entries):                    # used 6, 5, .., 1 hours ago
        _aged(e, 3600 * (6 - k) + 60)
    d = Path(fmu_cache.extract(fmus[0], PYTHONFMU))     # a use marks it: now the most recently used
    fmu_cache.release(d)
    assert time.time() - entries[0].stat().st_mtime < 60
    _aged(entries[5], fmu_cache.MAX_AGE_DAYS * 86400 + 60)
    monkeypatch.setattr(fmu_cache, "_pruned", set())     # as a new process
    new = Path(fmu_cache.extract(fmus[6], PYTHONFMU))   # a new entry: pruned to the new one and the 3 most recent
    fmu_cache.release(new)
    assert sorted(p.name for p in cache.iterdir() if p.is_dir()) == sorted(
        e.name for e in (new.parent, entries[0], entries[4], entries[3]))
    other = _fake_fmu(tmp_path / "m7.fmu", "X = 7\n")   # this process pruned the cache: a further entry prunes nothing
    fmu_cache.release(Path(fmu_cache.extract(other, PYTHONFMU)))
    assert len([p for p in cache.iterdir() if p.is_dir()]) == 5


def test_a_kept_copy_read_marks_its_entry(cache, tmp_path):
    fmu = _fake_fmu(tmp_path / "a.fmu")
    assert fmu_cache.kept(fmu, "probe", lambda: {"n": 1}, lambda c: isinstance(c, dict)) == {"n": 1}
    (entry,) = [p for p in cache.iterdir() if p.is_dir()]
    _aged(entry, 7200)
    assert fmu_cache.kept(fmu, "probe", lambda: {"n": 2}, lambda c: isinstance(c, dict)) == {"n": 1}  # the copy
    assert time.time() - entry.stat().st_mtime < 60


def test_one_pruning_removes_a_bounded_number_of_entries(cache, tmp_path, monkeypatch):
    """A cache far over its bound (an old one, before the bound) shrinks by _REMOVALS entries per pruning."""
    monkeypatch.setattr(fmu_cache, "_REMOVALS", 2)
    cache.mkdir()
    for k in range(5):
        (cache / f"{k:032x}").mkdir()
        _aged(cache / f"{k:032x}", fmu_cache.MAX_AGE_DAYS * 86400 + 60)
    fmu_cache._prune(cache, keep=cache / "none")
    assert len(list(cache.iterdir())) == 3
    monkeypatch.setattr(fmu_cache, "_pruned", set())     # as a new process
    fmu_cache._prune(cache, keep=cache / "none")
    assert len(list(cache.iterdir())) == 1


def test_only_the_caches_own_entries_are_ever_removed(cache, tmp_path, monkeypatch):
    """UUV_COSIM_FMU_CACHE naming a folder that holds other things (a user's home, say): old folders and files
    whose names are not an entry's, and a link to a folder elsewhere, survive every pruning."""
    monkeypatch.setattr(fmu_cache, "MAX_ENTRIES", 1)
    cache.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "thesis.tex").write_text("keep me")
    theirs = [cache / "projects", cache / "0123456789abcdef0123456789ABCDEF", cache / ("a" * 31)]
    for d in theirs:
        d.mkdir()
        (d / "notes.txt").write_text("keep me")
    (cache / ("b" * 32)).symlink_to(elsewhere, target_is_directory=True)
    (cache / ("c" * 32)).write_text("a file named like an entry")
    for p in [*theirs, cache / ("c" * 32)]:
        _aged(p, fmu_cache.MAX_AGE_DAYS * 86400 + 60)
    fmu_cache._prune(cache, keep=cache / "none")
    assert all((d / "notes.txt").is_file() for d in theirs)
    assert (elsewhere / "thesis.tex").is_file() and (cache / ("c" * 32)).is_file()


def test_a_relative_cache_folder_is_taken_from_the_working_folder_and_a_relative_xdg_ignored(tmp_path, monkeypatch):
    """UUV_COSIM_FMU_CACHE=relcache failed every PythonFMU FMU (fmpy: "relative path can't be expressed as a file
    URI"); XDG_CACHE_HOME must be absolute to count (XDG base directories: a relative one is invalid)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(fmu_cache.CACHE_ENV, "relcache")
    assert fmu_cache.cache_root() == tmp_path / "relcache"
    d = Path(fmu_cache.extract(_fake_fmu(tmp_path / "a.fmu"), PYTHONFMU))
    assert d.is_absolute() and d.is_relative_to(tmp_path / "relcache")
    fmu_cache.release(d)
    monkeypatch.delenv(fmu_cache.CACHE_ENV)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("XDG_CACHE_HOME", "rel-xdg")
    assert fmu_cache.cache_root() == tmp_path / ".cache" / "uuv-cosim" / "fmus"
