"""Shared helpers of the benchmarks: machine, round-robin sampling, sections of docs/benchmarks.md."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import re
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

DOC = Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"
HEADER = ("# Benchmarks\n\nEach section is written by `make bench` (the script named in it); "
          "numbers are medians of repeated runs.\n")


def machine() -> str:
    """One line: CPU model, cores, Python, OS, date."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    date = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d")
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}; {date}"


def median_time(fn: Callable[[], object], repeats: int = 7, number: int = 1) -> tuple[float, list[float]]:
    """Median over ``repeats`` of the wall time of ``number`` calls of fn, s per call; and all samples."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - start) / number)
    return statistics.median(samples), samples


def round_robin(paths: dict[str, Callable[[], Any]], repeats: int) -> dict[str, list[Any]]:
    """Call every path once (warm-up, discarded), then ``repeats`` rounds of one call each."""
    for fn in paths.values():
        fn()
    samples: dict[str, list[Any]] = {name: [] for name in paths}
    for _ in range(repeats):
        for name, fn in paths.items():
            samples[name].append(fn())
    return samples


def write_section(key: str, body: str) -> None:
    """Replace (or append) the section delimited by <!-- bench:KEY --> ... <!-- /bench:KEY -->."""
    text = DOC.read_text() if DOC.exists() else HEADER
    block = f"<!-- bench:{key} -->\n{body.rstrip()}\n<!-- /bench:{key} -->"
    pattern = re.compile(rf"<!-- bench:{re.escape(key)} -->.*?<!-- /bench:{re.escape(key)} -->", re.S)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(text)
