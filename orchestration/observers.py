"""Observers (read-only): the recorder and the run manifest.

:class:`Recorder` keeps every recorded signal in one array preallocated for the whole run
(rows = communication points ``t_k = t0 + k h``, ``k = 0..N``, ``t_N = stop``; columns = signals), filled
with one ``numpy.take`` per step; it never grows. The 8-byte slots of FMI 3.0's 64-bit
integers hold their int64/uint64 bits (moved exactly by ``take``); :meth:`Recorder.signals`
returns those columns as int64/uint64 arrays and the CSV prints them as integers. It writes a
CSV (``time`` then one column per signal, named ``component.variable``) with a JSON sidecar of units
(``<name>.units.json``; ``time`` is in s, a signal whose FMU declares no unit gets ``""``).
With an output folder the CSV is streamed: written as the run goes, at each :meth:`Recorder.flush`
(once per wall-clock second), so a killed run leaves its rows up to its last second. A run whose
rows would not fit in the memory given to the recorder uses :class:`StreamingRecorder` instead
(bounded memory: a buffer of rows spilled to disk; :func:`make_recorder` chooses).

:func:`build_manifest` describes a run well enough to repeat it: the scenario (file,
SHA-256, variant, overrides, resolved components and settings), every FMU (path, SHA-256,
GUID, FMI version, generation tool), the Python and package versions, the seed, the
status and the wall time.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import sys
import threading
from collections.abc import Iterator, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from .dist_version import installed_version as _version
from .results_io import header_line
from .system import Ref, System

_FLUSH_LOCK = threading.Lock()
"""Held by a recorder's flush: the run's loop and the watchdog's thread never write the CSV at once."""

__all__ = ["Recorder", "StreamingRecorder", "build_manifest", "file_sha256", "hand_rows_to", "make_recorder",
           "platform_prefetched", "prefetch_platform", "write_json"]


class Recorder:
    """Preallocated recorder of signals at every base communication point.

    Parameters
    ----------
    refs : sequence of Ref
        Recorded signals.
    index : ndarray of intp
        Position of each signal in the master's ``out`` buffer.
    n_steps : int
        Number of base steps N (the array has N + 1 rows).
    t0, h : float
        Start time and base step, s.
    stop : float, optional
        Time of row N, s (default ``t0 + N h``; the master's grid ends exactly at the stop time).
    dtypes : sequence of numpy.dtype, optional
        How each signal is held in its slot (default float64; int64/uint64 bits for 64-bit integers;
        ``object``: a String or Binary value, ``index`` then points into ``objects``).
    objects : list, optional
        The master's by-value list (:attr:`~orchestration.algorithm.MasterAlgorithm.obj_out`).

    With :meth:`stream_to`, the rows recorded so far are appended to the CSV at each
    :meth:`flush` (the execution flushes once per wall-clock second), so that a killed run leaves
    its results up to the last flush.
    """

    def __init__(self, refs: Sequence[Ref], index: np.ndarray, n_steps: int, t0: float, h: float,
                 stop: float | None = None, dtypes: Sequence[Any] | None = None,
                 objects: list[Any] | None = None, rows: int | None = None) -> None:
        self.names = [r.name for r in refs]
        self.units = {r.name: (r.variable.unit or "") for r in refs}
        self.dtypes = [np.dtype(d) for d in dtypes] if dtypes is not None else [np.dtype(np.float64)] * len(refs)
        index = np.asarray(index, dtype=np.intp)
        self._num = [i for i, d in enumerate(self.dtypes) if d.kind != "O"]
        self._obj = [i for i, d in enumerate(self.dtypes) if d.kind == "O"]
        self.index = index[self._num]
        size = n_steps + 1 if rows is None else rows
        self.data = np.full((size, len(self._num)), np.nan)
        self.obj_index = index[self._obj].tolist()
        self.obj_data = np.empty((size, len(self._obj)), dtype=object)
        self.objects = objects if objects is not None else []
        self.t0 = t0
        self.h = h
        self.n_steps = n_steps
        self.stop = t0 + n_steps * h if stop is None else stop
        self.rows = 0
        self.flushed = 0            # rows already written by the stream
        self._sink: Any = None
        self.csv_path: Path | None = None

    def record(self, k: int, out: np.ndarray) -> None:
        """Store the values of the signals at ``t_k`` (row k)."""
        out.take(self.index, None, self.data[k], "clip")
        if self.obj_index:
            row, objects = self.obj_data[k], self.objects
            for j, i in enumerate(self.obj_index):
                row[j] = objects[i]
        self.rows = k + 1

    def times(self, a: int, b: int) -> np.ndarray:
        """``t_k`` of rows ``a <= k < b``, s (row N: the stop time)."""
        t = self.t0 + np.arange(a, b) * self.h
        if b == self.n_steps + 1 and b > a:
            t[-1] = self.stop
        return t

    @property
    def time(self) -> np.ndarray:
        """Times of the recorded rows, ``t0 + k h`` (row N: the stop time), s."""
        return self.times(0, self.rows)

    def _columns(self, a: int, b: int, offset: int = 0) -> dict[int, np.ndarray]:
        """Rows ``a..b-1`` of every signal by recording position (``offset``: first row held in the arrays)."""
        cols = {}
        for j, i in enumerate(self._num):
            cols[i] = self.data[a - offset:b - offset, j].view(self.dtypes[i])
        for j, i in enumerate(self._obj):
            cols[i] = self.obj_data[a - offset:b - offset, j]
        return {i: cols[i] for i in sorted(cols)}

    def signals(self) -> dict[str, np.ndarray]:
        """Recorded rows of each signal, in recording order (views into :attr:`data`; 64-bit integers
        as int64/uint64; String and Binary values as object arrays of str / bytes)."""
        cols = self._columns(0, self.rows)
        return {self.names[i]: cols[i] for i in range(len(self.names))}

    # ------------------------------------------------------------------ CSV

    def stream_to(self, path: str | Path) -> None:
        """Start the CSV at ``path`` (header now, rows at each :meth:`flush`)."""
        self.csv_path = Path(path)
        self.csv_path.parent.mkdir(parents=True, exist_ok=True)
        self._sink = open(self.csv_path, "w", newline="", encoding="utf-8")  # noqa: SIM115 (closed by finish)
        self._sink.write(header_line(["time", *self.names]))
        self._sink.flush()

    def flush(self) -> None:
        """Append the rows recorded since the last flush to the streamed CSV (the run's loop once a second; the
        in-process watchdog's thread when a call hangs: one at a time, :data:`_FLUSH_LOCK`)."""
        with _FLUSH_LOCK:
            if self._sink is not None and self.rows > self.flushed:
                self._write_rows(self._sink, self.flushed, self.rows)
                self.flushed = self.rows
                self._sink.flush()

    def finish(self) -> None:
        """Flush and close the streamed CSV (the rows not yet written handed to the command's
        :class:`~orchestration.results_io.RowWriter` when one is set: :func:`hand_rows_to`)."""
        if self._sink is not None:
            if not self._hand_off():
                self.flush()
            with _FLUSH_LOCK:
                self._sink.close()
                self._sink = None

    def _hand_off(self) -> bool:
        """Send the rows not yet in the streamed CSV to the row writer of :func:`hand_rows_to`; False if none
        is set or it cannot take them (the caller then writes them)."""
        writer, path = _ROW_WRITER, self.csv_path
        if writer is None or path is None or self.rows <= self.flushed:
            return False
        a, b = self.flushed, self.rows
        self._sink.flush()
        size = os.path.getsize(path)
        times, columns = self.times(a, b), list(self._columns(a, b).values())

        def in_process() -> None:  # the worker failed: these rows written here, over what it may have appended
            from .results_io import format_rows

            with open(path, "r+b") as f:
                f.truncate(size)
                f.seek(size)
                f.write(format_rows(times, columns))

        if not writer.hand_off(path, times, columns, in_process):
            return False
        self.flushed = b
        return True

    def _write_rows(self, f: Any, a: int, b: int, offset: int = 0) -> None:
        """Rows ``a..b-1`` as CSV text (:func:`orchestration.results_io.write_rows`: pyarrow's writer; reals in
        their shortest exact form, integers exactly, Binary as hex)."""
        from .results_io import write_rows

        write_rows(f, self.times(a, b), list(self._columns(a, b, offset).values()))

    def write_csv(self, path: str | Path) -> tuple[Path, Path]:
        """Write the recorded rows as CSV plus a ``.units.json`` sidecar; returns both paths.

        When the rows were streamed to ``path``, the stream is completed instead of rewritten.
        """
        path = Path(path)
        if self.csv_path is not None and path.resolve() == self.csv_path.resolve():
            self.finish()
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", newline="", encoding="utf-8") as f:
                f.write(header_line(["time", *self.names]))
                self._write_rows(f, 0, self.rows)
        units = path.with_suffix(".units.json")
        write_json(units, {"time": "s", **self.units})
        return path, units


class StreamingRecorder(Recorder):
    """A recorder with bounded memory: rows go to disk as the run goes.

    Holds at most ``buffer_rows`` rows in memory; when they are full they are appended to the
    CSV and to a raw float64 file (``<csv>.f8.partial``, row-major, the 8-byte slots as recorded),
    which backs :meth:`signals` (a ``numpy.memmap``) once the run is over. Object columns (String,
    Binary) are not supported here: :func:`make_recorder` keeps such runs in memory.
    """

    def __init__(self, refs: Sequence[Ref], index: np.ndarray, n_steps: int, t0: float, h: float,
                 csv_path: str | Path, *, buffer_rows: int, stop: float | None = None,
                 dtypes: Sequence[Any] | None = None) -> None:
        super().__init__(refs, index, n_steps, t0, h, stop=stop, dtypes=dtypes, rows=max(1, buffer_rows))
        if self._obj:
            raise ValueError("StreamingRecorder: String and Binary signals are recorded in memory")
        self.base = 0                # run row of data[0]
        self.stream_to(csv_path)
        self.raw_path = Path(str(csv_path) + ".f8.partial")
        self._raw: Any = open(self.raw_path, "wb")  # noqa: SIM115 (closed by finish)
        self._map: np.ndarray | None = None

    def record(self, k: int, out: np.ndarray) -> None:
        """Store row k; spill the buffer to disk first when it is full."""
        i = k - self.base
        if i >= len(self.data):
            self._spill()
            i = k - self.base
        out.take(self.index, None, self.data[i], "clip")
        self.rows = k + 1

    def _spill(self) -> None:
        self.flush()
        self._raw.write(self.data[:self.rows - self.base].tobytes())
        self._raw.flush()
        self.base = self.rows

    def flush(self) -> None:
        """Append the rows recorded since the last flush to the CSV (those still in memory; one flush at a time)."""
        with _FLUSH_LOCK:
            if self._sink is not None and self.rows > self.flushed:
                self._write_rows(self._sink, self.flushed, self.rows, offset=self.base)
                self.flushed = self.rows
                self._sink.flush()

    def finish(self) -> None:
        """Spill the last rows, close both files and map the raw file for :meth:`signals`."""
        if self._raw is not None:
            self._spill()
            self._raw.close()
            self._raw = None
            super().finish()
            n = len(self._num)
            if self.rows and n:
                self._map = np.memmap(self.raw_path, dtype=np.float64, mode="r", shape=(self.rows, n))
            # the mapping stays valid once the file is unlinked (POSIX); nothing is left on disk
            self.raw_path.unlink(missing_ok=True)

    def signals(self) -> dict[str, np.ndarray]:
        """Every recorded row of each signal (memory-mapped once the run is finished)."""
        self.finish()
        data = self._map if self._map is not None else np.empty((0, len(self._num)))
        return {self.names[i]: data[:, j].view(self.dtypes[i]) for j, i in enumerate(self._num)}


_ROW_WRITER: Any = None


@contextlib.contextmanager
def hand_rows_to(writer: Any) -> Iterator[None]:
    """While in the block, a streamed CSV's rows not yet written when its recorder finishes go to ``writer``
    (a :class:`~orchestration.results_io.RowWriter`, or None: written in this process); the command line's
    ``run --no-plots``. The caller then waits for the writer (:meth:`~orchestration.results_io.RowWriter.wait`)."""
    global _ROW_WRITER
    previous, _ROW_WRITER = _ROW_WRITER, writer
    try:
        yield
    finally:
        _ROW_WRITER = previous


def make_recorder(refs: Sequence[Ref], index: np.ndarray, n_steps: int, t0: float, h: float, *,
                  stop: float | None = None, dtypes: Sequence[Any] | None = None, objects: list[Any] | None = None,
                  csv_path: str | Path | None = None, memory_limit: int = 256 << 20) -> Recorder:
    """The recorder for a run: preallocated when its rows fit in ``memory_limit`` bytes (or when
    there is no CSV to stream to, or String/Binary signals), else a :class:`StreamingRecorder`;
    either streams its CSV to ``csv_path`` when given."""
    dt = [np.dtype(d) for d in dtypes] if dtypes is not None else [np.dtype(np.float64)] * len(refs)
    row_bytes = 8 * max(1, len(refs))
    if csv_path is None or (n_steps + 1) * row_bytes <= memory_limit or any(d.kind == "O" for d in dt):
        rec = Recorder(refs, index, n_steps, t0, h, stop=stop, dtypes=dt, objects=objects)
        if csv_path is not None:
            rec.stream_to(csv_path)
        return rec
    # a buffer of a few MB at most: one spill to disk per buffer
    rows = max(1, min(memory_limit, 8 << 20) // row_bytes)
    return StreamingRecorder(refs, index, n_steps, t0, h, csv_path, buffer_rows=rows, stop=stop, dtypes=dt)


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file (hex); remembered per process while the file's size and mtime stay the same.

    A run hashes each FMU twice (the extraction cache's key and the manifest), a sweep many times.
    """
    st = os.stat(path)
    key = (os.path.realpath(path), st.st_size, st.st_mtime_ns)
    digest = _SHA256_SEEN.get(key)
    if digest is None:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        digest = _SHA256_SEEN[key] = h.hexdigest()
    return digest


_SHA256_SEEN: dict[tuple[str, int, int], str] = {}


_PLATFORM_THREAD: threading.Thread | None = None


def prefetch_platform() -> None:
    """Start :func:`platform.platform` in a thread of its own (once per process) for the manifest.

    On Linux it runs ``uname -p`` in a subprocess (3-6 ms, mostly waiting), which then overlaps the
    loading of the FMUs instead of delaying the manifest written before the first step (issue 13).
    Call it only where no process is forked while it runs: a fork copies no other thread, and a child
    could inherit a lock that thread holds.
    """
    global _PLATFORM_THREAD
    if _PLATFORM_THREAD is None:
        _PLATFORM_THREAD = threading.Thread(target=platform.platform, name="uuv-cosim-platform", daemon=True)
        _PLATFORM_THREAD.start()


def platform_prefetched() -> None:
    """Wait for the thread of :func:`prefetch_platform`, if one runs (a few ms): before a fork."""
    if _PLATFORM_THREAD is not None:
        _PLATFORM_THREAD.join()


def _platform() -> str:
    """``platform.platform()``, once the thread of :func:`prefetch_platform` (if any) has computed it."""
    platform_prefetched()
    return platform.platform()


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None if np.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON (NaN as null), UTF-8, atomically: a reader, or a run stopped by a full disk
    or a file-size limit, sees the previous complete file or the new one, never a part (it left invalid JSON)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        part.write_text(json.dumps(_jsonable(data), indent=2) + "\n", encoding="utf-8")
        os.replace(part, path)
    except BaseException:
        with contextlib.suppress(OSError):
            part.unlink()
        raise
    return path


SSP_EXTRACTION_PREFIX = "uuv-ssp-"
"""The prefix of the temporary folder an ``.ssp`` archive is extracted to (``orchestration.ssp_import``)."""


def _fmu_origin(scenario_file: str, fmu: Path) -> str:
    """Where a run's FMU comes from: its file, or for an ``.ssp`` archive's member ``archive.ssp!/resources/X.fmu``
    (the extracted copy is gone when the process ends)."""
    if str(scenario_file).lower().endswith(".ssp"):
        for parent in fmu.parents:
            if parent.name.startswith(SSP_EXTRACTION_PREFIX):
                return f"{scenario_file}!/{fmu.relative_to(parent).as_posix()}"
    return str(fmu)


def build_manifest(system: System, *, algorithm: str, step: float, status: str, wall_time: float,
                   steps_done: int, n_steps: int, fault: str | None = None,
                   files: Sequence[str] = ()) -> dict[str, Any]:
    """Describe a run: scenario, FMUs (SHA-256, GUID), versions, seed, status and wall time."""
    sc = system.scenario
    sim = sc.simulation
    fmus = {}
    for name, inst in system.instances.items():
        spec = sc.components[name]
        itf = inst.interface
        fmus[name] = {
            "path": _fmu_origin(sc.file, spec.fmu), "sha256": file_sha256(spec.fmu) if spec.fmu.is_file() else None,
            "guid": itf.guid, "fmi_version": itf.fmi_version, "model_name": itf.model_name,
            "generation_tool": itf.generation_tool, "step_multiple": inst.step_multiple,
            "start_values": {sv.variable.name: sv.value for sv in inst.start_values},
            "replaced_from": str(spec.replaced_from) if spec.replaced_from else None,
            "isolation": spec.isolation, "worker": spec.worker, "call_timeout": spec.call_timeout,
        }
    return {
        "scenario": {"name": sc.name, "file": sc.file, "sha256": sc.sha256, "variant": sc.variant,
                     "overrides": sc.overrides, "description": sc.description},
        "simulation": {"start": sim.start, "stop": sim.stop, "step": step, "algorithm": algorithm,
                       "seed": sim.seed, "seed_to": sim.seed_to, "n_steps": n_steps, "steps_done": steps_done},
        "order": system.order,
        # the connections Gauss-Seidel delays to break loops (under Jacobi every connection carries the value
        # of the previous communication point, and none is delayed beyond that)
        "delayed_connections": [str(c) for c in system.delayed] if algorithm == "gauss-seidel" else [],
        "components": fmus,
        "connections": [str(c) for c in system.connections],
        "status": status,
        "fault": fault,
        "warnings": system.warnings,
        "wall_time_s": wall_time,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "python": sys.version,
        "platform": _platform(),
        "packages": {p: _version(p) for p in ("uuv-cosim", "fmpy", "numpy", "pythonfmu", "scipy", "matplotlib")},
        "files": list(files),
    }
