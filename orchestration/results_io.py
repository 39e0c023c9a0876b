"""Fast writers of a run's recorded signals: CSV (always) and Parquet (on request).

Both are written through pyarrow's C++ writers from the recorder's columns, without a text
conversion in Python: a 40 s run of S1 (4001 rows x 52 signals, 3.4 MB of CSV) is written in
about 30 ms plus 40 ms of pyarrow import, against 100 ms for ``numpy.savetxt`` (issue 13).

CSV (``signals.csv``): a header line ``time,component.variable,...`` (a name is quoted only when
it holds a comma, a quote or a line break), then one line per communication point. Reals are
printed in their shortest form that reads back to the same double (``0.1``, ``-15``,
``4.58252454985241``, ``nan``, ``inf``): every value round-trips exactly, as with the 17 digits
of before. 64-bit integers (FMI 3.0 Int64, UInt64, Enumeration) are printed exactly, Strings
as text (quoted), Binary values as lowercase hex.

Parquet (``signals.parquet``, with ``formats`` holding ``"parquet"``; the CLI's ``--format
csv,parquet``): the same columns with their types (float64, int64, uint64, string, binary),
the unit of each column in its field metadata (``unit``) and the run's in the schema metadata
(``units``: JSON of name -> unit, as the sidecar). Read it with ``pandas.read_parquet`` or
``pyarrow.parquet.read_table``.

The units sidecar ``signals.units.json`` is written next to them in both cases.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .plot_worker import ForkedHelper, _read_all, _receive, _send, _write_all, as_helper, fork_server, helper

__all__ = ["FORMATS", "RowWriter", "format_rows", "header_line", "parse_formats", "row_writer", "start_row_writer",
           "write_csv", "write_parquet", "write_rows", "write_signals"]

FORMATS = ("csv", "parquet")
"""Result formats a user may ask for; CSV is always written (reports and tools read it)."""


def parse_formats(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """``"csv,parquet"`` (or a sequence) -> ``("csv", "parquet")``; CSV always included, first.

    Raises
    ------
    ValueError
        An unknown format, naming the valid ones.
    """
    if text is None:
        return ("csv",)
    items = [s.strip().lower() for s in (text.split(",") if isinstance(text, str) else text)]
    unknown = [s for s in items if s and s not in FORMATS]
    if unknown:
        raise ValueError(f"unknown result format(s) {', '.join(map(repr, unknown))}; valid: {', '.join(FORMATS)}")
    return ("csv", *[f for f in FORMATS[1:] if f in items])


def _buffers_array(kind: Any, values: np.ndarray) -> Any:
    """A pyarrow array on the buffer of a numpy array (``pyarrow.array`` would import pandas: 0.2 s)."""
    import pyarrow as pa

    values = np.ascontiguousarray(values)
    return pa.Array.from_buffers(kind, len(values), [None, pa.py_buffer(values)])


def _bytes_array(kind: Any, items: Sequence[bytes]) -> Any:
    """A pyarrow large_string / large_binary array of ``items`` (64-bit offsets), built from its buffers."""
    import pyarrow as pa

    offsets = np.zeros(len(items) + 1, dtype=np.int64)
    np.cumsum([len(b) for b in items], out=offsets[1:])
    return pa.Array.from_buffers(kind, len(items), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(items))])


def _arrow_column(values: np.ndarray, *, for_csv: bool) -> Any:
    """One recorded column as a pyarrow array: numbers as they are; str / bytes (Binary as hex in the CSV)."""
    import pyarrow as pa

    if values.dtype.kind != "O":
        kind = {"f": pa.float64(), "i": pa.int64(), "u": pa.uint64()}[values.dtype.kind]
        return _buffers_array(kind, values.astype(kind.to_pandas_dtype(), copy=False))
    items = values.tolist()
    if any(isinstance(x, bytes | bytearray) for x in items):
        if for_csv:
            return _bytes_array(pa.large_string(), [bytes(x).hex().encode() for x in items])
        return _bytes_array(pa.large_binary(), [bytes(x) for x in items])
    return _bytes_array(pa.large_string(), [str(x).encode() for x in items])


def header_line(names: Sequence[str]) -> str:
    """The CSV header line of ``names`` (``"time"`` first is the caller's), a name quoted only when needed."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(names)
    return buf.getvalue()


def format_rows(time: np.ndarray, columns: Mapping[str, np.ndarray] | Sequence[np.ndarray]) -> bytes:
    """The CSV lines (no header) of ``time`` and ``columns`` (same length, in column order), UTF-8."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    values = list(columns.values()) if isinstance(columns, Mapping) else list(columns)
    arrays = [_arrow_column(np.asarray(time, dtype=np.float64), for_csv=True),
              *(_arrow_column(np.asarray(v), for_csv=True) for v in values)]
    table = pa.Table.from_arrays(arrays, names=[f"c{i}" for i in range(len(arrays))])
    if not table.num_rows:
        return b""
    sink = pa.BufferOutputStream()
    pacsv.write_csv(table, sink, pacsv.WriteOptions(include_header=False))
    return sink.getvalue().to_pybytes()


def write_rows(f: Any, time: np.ndarray, columns: Mapping[str, np.ndarray] | Sequence[np.ndarray]) -> None:
    """Append the CSV lines of ``time`` and ``columns`` to the open file ``f`` (text or binary mode):
    the chunk writer of a streamed CSV."""
    data = format_rows(time, columns)
    if data:
        f.write(data.decode() if isinstance(f, io.TextIOBase) else data)


def write_csv(path: str | Path, time: np.ndarray, columns: Mapping[str, np.ndarray]) -> Path:
    """Write ``time`` and ``columns`` (name -> values, same length, in column order) as CSV; returns the path."""
    path = Path(path)
    with open(path, "wb") as f:
        f.write(header_line(["time", *columns]).encode())
        write_rows(f, time, columns)
    return path


def write_parquet(path: str | Path, time: np.ndarray, columns: Mapping[str, np.ndarray],
                  units: Mapping[str, str]) -> Path:
    """Write ``time`` and ``columns`` as Parquet with each column's unit (field and schema metadata)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    all_units = {"time": "s", **{n: units.get(n, "") for n in columns}}
    arrays = [_arrow_column(np.asarray(time, dtype=np.float64), for_csv=False),
              *(_arrow_column(v, for_csv=False) for v in columns.values())]
    fields = [pa.field(n, a.type, metadata={"unit": all_units[n]}) for n, a in zip(all_units, arrays, strict=True)]
    schema = pa.schema(fields, metadata={"units": json.dumps(all_units)})
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path)
    return path


def write_signals(recorder: Any, folder: str | Path, formats: Sequence[str] = ("csv",),
                  stem: str = "signals") -> list[Path]:
    """Write a :class:`~orchestration.observers.Recorder`'s rows: ``STEM.csv``, ``STEM.units.json``, and
    ``STEM.parquet`` when ``formats`` holds ``"parquet"``; returns the paths written, CSV first."""
    from .observers import write_json

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    time, columns = recorder.time, recorder.signals()
    files = [write_csv(folder / f"{stem}.csv", time, columns),
             write_json(folder / f"{stem}.units.json", {"time": "s", **recorder.units})]
    if "parquet" in parse_formats(formats):
        files.append(write_parquet(folder / f"{stem}.parquet", time, columns, recorder.units))
    return files


# --------------------------------------------------------------------------- the CSV's last rows in a side process

class RowWriter(ForkedHelper):
    """A process of its own that appends a streamed CSV's last rows (``uuv-cosim run --no-plots``, issue 13).

    Forked by :func:`row_writer` at the command's start (a small process then, as the plotting process of
    :mod:`orchestration.plot_worker`), it imports pyarrow at once, on the other core, and waits. A run shorter
    than the recorder's flush interval writes all its rows when its loop ends: :meth:`hand_off` sends them
    (pickled through a pipe, ~1.7 MB for S1) and returns, the run writes its metrics and manifest, and
    :meth:`wait` collects the outcome; the worker appends the bytes :func:`format_rows` makes (the run's process
    would write the same) to the same file. A worker that died, or failed to write, is replaced by ``fallback()`` (the
    rows written in the run's process, over whatever the worker appended). Dies with the command
    (``PR_SET_PDEATHSIG``), ignores SIGINT, leaves with ``os._exit`` and is always reaped by :meth:`close`.
    """

    def __init__(self, pid: int, jobs_fd: int, reply_fd: int) -> None:
        super().__init__(pid, jobs_fd, reply_fd)
        self._fallback: Any = None

    def hand_off(self, path: str | Path, time: np.ndarray, columns: Sequence[np.ndarray], fallback: Any) -> bool:
        """Send the rows to append to ``path``; False (nothing sent) when the worker is gone or already used."""
        fd, self._jobs_fd = self._jobs_fd, None
        if fd is None:
            return False
        try:
            _send(fd, (str(path), np.asarray(time), [np.ascontiguousarray(c) for c in columns]))
        except OSError:
            return False
        finally:
            os.close(fd)
        self._fallback = fallback
        return True

    def wait(self, timeout: float = 120.0) -> str | None:
        """After :meth:`hand_off`: None when the rows are written (by the worker, else by ``fallback``), or the
        one-line reason why they could not be."""
        import pickle
        import select

        fallback, self._fallback = self._fallback, None
        if fallback is None:
            return None
        fd, self._reply_fd = self._reply_fd, None
        outcome = None
        if fd is not None:
            try:
                while True:
                    try:
                        ready = select.select([fd], [], [], timeout)[0]
                        break
                    except InterruptedError:
                        continue
                data = _read_all(fd) if ready else b""
                outcome = pickle.loads(data) if data else None
            finally:
                os.close(fd)
        self.close()
        if outcome == "ok":
            return None
        try:
            fallback()
        except Exception as exc:
            return f"cannot write the signals' last rows: {type(exc).__name__}: {exc}"
        return None


def _serve_rows(jobs_fd: int, reply_fd: int) -> None:
    """The worker: import pyarrow, append the one batch of rows it is sent, reply ``"ok"``."""
    import pickle

    as_helper()
    import pyarrow.csv  # noqa: F401  (now: the run's process is loading its FMUs on the other core)

    message = _receive(jobs_fd)
    if message is None:
        return
    path, time, columns = message
    with open(path, "ab") as f:
        f.write(_format_in_halves(time, columns))
    _write_all(reply_fd, pickle.dumps("ok"))


def _format_in_halves(time: np.ndarray, columns: Sequence[np.ndarray]) -> bytes:
    """:func:`format_rows`, the second half of the rows in a thread of its own (pyarrow's writer releases the GIL;
    the run's process waits meanwhile, so both cores format: ~13 ms instead of ~23 ms for S1's 4001 rows); the
    same bytes, each line depending on its row only."""
    n = len(time)
    if n < 2048:
        return format_rows(time, columns)
    import threading

    half, second = n // 2, [b""]

    def later() -> None:
        second[0] = format_rows(time[half:], [c[half:] for c in columns])

    worker = threading.Thread(target=later, name="uuv-cosim-rows")
    worker.start()
    try:
        first = format_rows(time[:half], [c[:half] for c in columns])
    finally:
        worker.join()
    if not second[0]:
        raise RuntimeError("the second half of the rows was not formatted")
    return first + second[0]


def start_row_writer() -> RowWriter | None:
    """Fork the :class:`RowWriter` (None where ``fork`` is missing)."""
    forked = fork_server(_serve_rows)
    return None if forked is None else RowWriter(*forked)


def row_writer(enabled: bool = True) -> contextlib.AbstractContextManager[RowWriter | None]:
    """A :class:`RowWriter` (None when not ``enabled`` or without ``fork``), closed and reaped on exit."""
    return helper(start_row_writer, enabled)
