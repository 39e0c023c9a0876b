"""components.design_cache: zoh and dare results kept on disk, bit-identical, never stale, safe to share.

The oracle of every value is the computation itself with the cache off (scipy.linalg, as before the cache);
the tests compare bit patterns, not tolerances: a cached design must be the very result of the computation.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import in_racing_processes

from components import design_cache
from components.linearization import extended_model, hover_linearization
from components.lti_design import dare, zoh
from components.params import vehicle_params

ROOT = Path(__file__).resolve().parents[2]
PARAMS = vehicle_params("table1")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "design"
    monkeypatch.setenv(design_cache.CACHE_ENV, str(root))
    return root


def _model(psi0: float = 0.3, channels: int = 4):
    Ae, Be, _ = extended_model(hover_linearization(PARAMS, psi0=psi0, channels=channels))
    return Ae, Be


def _designs():
    """zoh of an extended hover model at 10 ms and 50 ms, and the MPC-like dare on its first 12 states."""
    Ae, Be = _model()
    Ad, Bd = zoh(Ae, Be, 0.05)
    X, G = dare(Ad[:12, :12], Bd[:12, :4], np.diag([4.0] * 3 + [2.0] * 6 + [0.2] * 3), 2e-4 * np.eye(4))
    Ad10, Bd10 = zoh(Ae, Be, 0.01)
    return Ad, Bd, X, G, Ad10, Bd10


def _same_bits(a, b) -> bool:
    return all(x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()
               for x, y in zip(a, b, strict=True))


def _fresh(monkeypatch):
    monkeypatch.setenv(design_cache.CACHE_ENV, "off")
    return _designs()


def test_hits_return_the_bits_the_computation_returned(cache, monkeypatch):
    first = _designs()                       # misses: computed, stored
    entries = sorted(cache.glob("*.npy"))
    assert len(entries) == 3
    again = _designs()                       # hits
    assert _same_bits(first, again)
    assert all(a is not b for a, b in zip(first, again, strict=True))
    again[0][0, 0] = 99.0                    # a caller may modify what it gets: the entry is unchanged
    assert _same_bits(first, _designs())
    assert _same_bits(first, _fresh(monkeypatch))
    assert not list(cache.glob(".tmp-*"))


def test_another_input_is_another_entry(cache, monkeypatch):
    Ae, Be = _model(psi0=0.3)
    a = zoh(Ae, Be, 0.05)
    Ae2, Be2 = _model(psi0=0.8)
    b = zoh(Ae2, Be2, 0.05)
    c = zoh(Ae, Be, 0.02)
    assert len(list(cache.glob("*.npy"))) == 3
    monkeypatch.setenv(design_cache.CACHE_ENV, "off")
    assert _same_bits(b, zoh(Ae2, Be2, 0.05)) and _same_bits(c, zoh(Ae, Be, 0.02))
    assert not _same_bits(a, b)


def test_the_layout_of_an_input_is_part_of_the_key(cache):
    """A transposed operand with the same values is another entry (a library may round it differently)."""
    Ae, Be = _model()
    Ad, Bd = zoh(Ae, Be, 0.05)
    Ad, Bd = Ad[:12, :12].copy(), Bd[:12, :4].copy()   # the vehicle's states and inputs: stabilisable
    Q, R = np.eye(12), np.eye(4)
    dare(Ad, Bd, Q, R)
    dare(np.asfortranarray(Ad), Bd, Q, R)
    assert len(list(cache.glob("*.npy"))) == 3


def test_changed_code_is_never_served_stale(cache, tmp_path):
    """The bytes of the computing module are in the key: an edited (or another FMU's) copy recomputes."""
    source = tmp_path / "design_module.py"
    source.write_text("VERSION = 1\n")
    calls = []

    def compute(value: float):
        def run():
            calls.append(value)
            return (np.full(3, value),)
        return run

    x = np.arange(3.0)
    assert design_cache.memoised("op", str(source), (x,), compute(1.0))[0][0] == 1.0
    assert design_cache.memoised("op", str(source), (x,), compute(1.0))[0][0] == 1.0
    assert calls == [1.0]
    source.write_text("VERSION = 2  # the design changed\n")
    os.utime(source, ns=(time.time_ns(), time.time_ns() + 10**9))
    assert design_cache.memoised("op", str(source), (x,), compute(2.0))[0][0] == 2.0
    assert calls == [1.0, 2.0]
    assert design_cache.memoised("other op", str(source), (x,), compute(3.0))[0][0] == 3.0


@pytest.mark.parametrize("damage", ["truncate", "garbage", "other key"])
def test_an_unreadable_entry_is_recomputed_and_rewritten(cache, monkeypatch, damage):
    Ae, Be = _model()
    good = zoh(Ae, Be, 0.05)
    (entry,) = cache.glob("*.npy")
    data = entry.read_bytes()
    if damage == "truncate":
        entry.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        entry.write_bytes(b"\x00" * len(data))
    else:
        lines = data.split(b"\n", 2)
        entry.write_bytes(b"\n".join([lines[0], b"0" * len(lines[1]), lines[2]]))
    assert _same_bits(good, zoh(Ae, Be, 0.05))
    assert entry.read_bytes() == data        # rewritten whole
    assert _same_bits(good, zoh(Ae, Be, 0.05))


def test_an_unwritable_folder_only_computes(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    monkeypatch.setenv(design_cache.CACHE_ENV, str(blocker / "design"))
    out = _designs()
    assert _same_bits(out, _fresh(monkeypatch))
    assert blocker.read_text() == "not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_cache_off(monkeypatch, tmp_path):
    for value in ("off", "0", "no", "false", ""):
        monkeypatch.setenv(design_cache.CACHE_ENV, value)
        assert design_cache.cache_root() is None
    monkeypatch.delenv(design_cache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert design_cache.cache_root() == tmp_path / "uuv-cosim" / "design"


def _worker(root: str) -> bytes:
    os.environ[design_cache.CACHE_ENV] = root
    Ad, Bd, X, G, _, _ = _designs()
    return b"".join(a.tobytes() for a in (Ad, Bd, X, G))


def test_concurrent_writers_of_one_key(cache, monkeypatch):
    """Processes that miss together all get the computed bits; one entry per key, no temporary file left."""
    results = in_racing_processes(_worker, str(cache))
    Ad, Bd, X, G, _, _ = _fresh(monkeypatch)
    assert set(results) == {b"".join(a.tobytes() for a in (Ad, Bd, X, G))}
    assert len(list(cache.glob("*.npy"))) == 3
    assert not list(cache.glob(".tmp-*"))


def test_old_entries_and_abandoned_temporary_files_are_pruned(cache, monkeypatch):
    Ae, Be = _model()
    zoh(Ae, Be, 0.05)
    (old,) = cache.glob("*.npy")
    stale = time.time() - (design_cache.MAX_AGE_DAYS + 1) * 86400
    os.utime(old, (stale, stale))
    abandoned = cache / ".tmp-killed.npy"
    abandoned.write_bytes(b"half")
    os.utime(abandoned, (time.time() - 7200, time.time() - 7200))
    fresh_tmp = cache / ".tmp-writing.npy"   # a writer at work: left alone
    fresh_tmp.write_bytes(b"half")
    zoh(Ae, Be, 0.02)                        # this process pruned the folder at its first entry: not again
    assert old.exists() and abandoned.exists()
    monkeypatch.setattr(design_cache, "_PRUNED", set())    # as a new process
    zoh(Ae, Be, 0.03)                        # its first new entry, but the folder was pruned minutes ago: not again
    assert old.exists() and abandoned.exists()
    _age_stamp(cache)
    monkeypatch.setattr(design_cache, "_PRUNED", set())    # a new process, after PRUNE_INTERVAL_S
    zoh(Ae, Be, 0.04)                        # its first new entry: the folder is pruned
    assert not old.exists() and not abandoned.exists() and fresh_tmp.exists()
    assert len(list(cache.glob("[!.]*.npy"))) == 3


def _age_stamp(root) -> None:
    """As if the last pruning of ``root`` was PRUNE_INTERVAL_S + 1 s ago."""
    then = time.time() - design_cache.PRUNE_INTERVAL_S - 1
    os.utime(root / ".pruned", (then, then))


def test_beyond_max_entries_the_least_recently_used_are_removed(cache, monkeypatch):
    """A folder over MAX_ENTRIES keeps the most recently used (read or written) ones, the new entry among them."""
    Ae, Be = _model()
    zoh(Ae, Be, 0.01)
    now = time.time()
    for k in range(8):                       # stand-ins of earlier entries, used k hours ago
        f = cache / f"{k:040x}.npy"
        f.write_bytes(b"entry")
        os.utime(f, (now - 3600 * (k + 1), now - 3600 * (k + 1)))
    monkeypatch.setattr(design_cache, "MAX_ENTRIES", 5)
    _age_stamp(cache)
    monkeypatch.setattr(design_cache, "_PRUNED", set())
    zoh(Ae, Be, 0.02)                        # a new entry: the folder is pruned to the 5 most recently used
    left = sorted(p.name for p in cache.glob("[!.]*.npy"))
    assert len(left) == 5
    assert {f"{k:040x}.npy" for k in range(3)} < set(left)
    assert not any((cache / f"{k:040x}.npy").exists() for k in range(3, 8))


def test_one_pruning_removes_a_bounded_number_of_files(cache, monkeypatch):
    """A folder far over its bound (an old one, before the bound) shrinks by _REMOVALS files per pruning."""
    cache.mkdir()
    for k in range(6):
        f = cache / f"{k:040x}.npy"
        f.write_bytes(b"entry")
        os.utime(f, (time.time() - 7200, time.time() - 7200))
    monkeypatch.setattr(design_cache, "MAX_ENTRIES", 2)
    monkeypatch.setattr(design_cache, "_REMOVALS", 3)
    design_cache._prune(cache, keep=cache / "none")
    assert len(list(cache.glob("*.npy"))) == 3
    _age_stamp(cache)
    monkeypatch.setattr(design_cache, "_PRUNED", set())
    design_cache._prune(cache, keep=cache / "none")
    assert len(list(cache.glob("*.npy"))) == 1   # MAX_ENTRIES counts the new entry ('keep') first


def test_a_warm_cache_imports_no_scipy_linalg(cache):
    """The observer's gains and the MPC's QP structure of S1, set up twice in fresh processes: the second
    imports no scipy.linalg (and gets the same bits)."""
    script = textwrap.dedent("""
        import sys
        import numpy as np
        from components.mpc import Mpc
        from components.observer import ExtendedStateObserver
        from components.params import vehicle_params
        p = vehicle_params("table1")
        g = ExtendedStateObserver(p, channels=4, bandwidth_position=6.0, bandwidth_attitude=18.0).gains(0.01)
        st = Mpc(p, horizon=30, Ts=0.05).structure(0.05)
        arrays = [np.asarray(v) for v in vars(g).values() if isinstance(v, np.ndarray)]
        arrays += [np.asarray(v) for v in vars(st).values() if isinstance(v, np.ndarray)]
        sys.stdout.write(str("scipy.linalg" in sys.modules) + " " + str(sum(hash(a.tobytes()) for a in arrays)))
    """)
    env = {**os.environ, design_cache.CACHE_ENV: str(cache), "PYTHONHASHSEED": "0"}

    def run() -> list[str]:
        proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout.split()

    cold, warm = run(), run()
    assert cold[0] == "True" and warm[0] == "False"
    assert cold[1] == warm[1]


def test_only_the_caches_own_files_are_ever_removed(cache, monkeypatch):
    """UUV_COSIM_DESIGN_CACHE naming a folder that holds other things: old files whose names are not an entry's
    (another .npy of the user's among them) survive every pruning."""
    cache.mkdir()
    theirs = [cache / "weights.npy", cache / ("A" * 40 + ".npy"), cache / ("a" * 39 + ".npy"), cache / "notes.txt"]
    for f in theirs:
        f.write_bytes(b"keep me")
        os.utime(f, (0, 0))
    monkeypatch.setattr(design_cache, "MAX_ENTRIES", 1)
    design_cache._prune(cache, keep=cache / "none")
    assert all(f.read_bytes() == b"keep me" for f in theirs)


def test_a_relative_folder_is_made_absolute_and_a_relative_xdg_ignored(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(design_cache.CACHE_ENV, "rel")
    assert design_cache.cache_root() == tmp_path / "rel"
    monkeypatch.delenv(design_cache.CACHE_ENV)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("XDG_CACHE_HOME", "rel-xdg")
    assert design_cache.cache_root() == tmp_path / ".cache" / "uuv-cosim" / "design"

