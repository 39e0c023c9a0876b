"""Compare the variants of a scenario: run each, tabulate the metrics, overlay the metric signals.

``uuv-cosim compare SCENARIO [--variants a,b] [--out DIR]`` runs every named variant (all of the
file's by default) into ``DIR/<variant>/`` (CSV, manifest, metrics, plots) and writes
``DIR/report.md``: a table of every metric per variant, the wall time and real-time factor of
each run, one overlay figure per metric expression (the expression against time, one line per
variant, the metric's window shaded) and links to each variant's own plots; and ``DIR/report.html``,
the interactive report with every variant overlaid (:mod:`orchestration.report`).

``SCENARIO`` is what ``run`` accepts (:func:`~orchestration.scenario.load_any`): a TOML file, or an
SSP (``.ssp``, ``.ssd``, a folder) or OSP system structure, which have no variants (their one run is
``base``). The output folder is checked, created and locked before any FMU is loaded, as a run's
(:func:`orchestration.outdir.claim`): a folder that holds files is refused unless ``overwrite``, which
removes only what an earlier comparison or run wrote there. ``DIR/manifest.json`` lists every file the
comparison writes (each variant's as ``<variant>/<file>``), written before the first variant runs and
updated after each, so that ``overwrite`` clears a whole earlier study, even one stopped half-way.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import outdir
from .errors import ScenarioError
from .execution import RunResult, run
from .observers import write_json
from .plots import overlay_metric_figures
from .report import write_report
from .scenario import MetricSpec, Scenario, load_any

__all__ = ["Comparison", "compare_variants", "format_report"]


@dataclass
class Comparison:
    """Results of every variant of one scenario."""

    scenario: Path
    out_dir: Path
    results: dict[str, RunResult] = field(default_factory=dict)
    metrics: list[MetricSpec] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    report: Path | None = None
    html: Path | None = None  # the interactive report.html, every variant overlaid

    @property
    def ok(self) -> bool:
        """True when every variant ran to its stop time."""
        return all(r.ok for r in self.results.values())


def _label(variant: str | None) -> str:
    return variant or "base"


def compare_variants(
    scenario: str | Path,
    variants: Sequence[str | None] | None = None,
    out_dir: str | Path | None = None,
    *,
    step: float | None = None,
    stop: float | None = None,
    set_values: dict[str, Any] | None = None,
    progress: bool | None = False,
    overwrite: bool = False,
) -> Comparison:
    """Run the variants of ``scenario`` and write the comparison report.

    Parameters
    ----------
    scenario : path
        Scenario TOML file, or an SSP / OSP system structure (:func:`~orchestration.scenario.load_any`).
    variants : sequence of str, optional
        Variant names (None in the list stands for the scenario without variant); default every
        variant of the file, or the bare scenario when it has none.
    out_dir : path, optional
        Output folder (default ``results/compare/<scenario stem>``, which holds only the latest comparison).
    step, stop, set_values
        Overrides applied to every variant (see :func:`orchestration.load_scenario`).
    overwrite : bool
        Replace an earlier comparison's (or run's) files in ``out_dir`` instead of refusing the folder
        (only what the project wrote there is removed).

    Raises
    ------
    ScenarioError
        The scenario or a variant does not load; the output folder cannot be used
        (:class:`~orchestration.outdir.OutputFolderError`), checked before any FMU is loaded.
    """
    path = Path(scenario).resolve()
    base = load_any(path)
    names: list[str | None] = list(variants) if variants is not None else (list(base.variants) or [None])
    _check_variant_list(names, str(path))
    for v in names:
        if v is not None and v not in base.variants:
            load_any(path, v)  # raises the ScenarioError with suggestions
    scenarios = {_label(v): load_any(path, v, set_values=set_values, step=step, stop=stop) for v in names}
    if out_dir is None:
        out_dir, overwrite = Path("results") / "compare" / path.stem, True
    out_dir = Path(out_dir).absolute()  # an in-process FMU that changes the working folder cannot move the results
    with outdir.claim(out_dir, overwrite=overwrite) as folder:
        _remove_emptied_folders(folder)
        return _compare_into(folder, path, scenarios, progress)


def _check_variant_list(names: Sequence[str | None], file: str) -> None:
    """Each variant named once, none empty (``--variants a,a`` ran ``a`` once, ``a,,b`` asked for a variant ''):
    a :class:`ScenarioError` naming the option."""
    seen: set[str | None] = set()
    for v in names:
        if v is not None and not v.strip():
            raise ScenarioError("--variants has an empty name; expected comma-separated variant names",
                                file=file, variable="--variants")
        if v in seen:
            raise ScenarioError(f"--variants names {v!r} twice; each variant is run once", file=file,
                                variable="--variants")
        seen.add(v)


def _remove_emptied_folders(folder: outdir.OutputFolder) -> None:
    """Remove the sub-folders (an earlier comparison's ``<variant>/``) that ``overwrite`` left empty."""
    emptied = {p.parent for p in folder.removed if p.parent != folder.path}
    for sub in sorted(emptied, key=lambda p: len(p.parts), reverse=True):
        for d in (sub, *sub.parents):
            if d == folder.path or not d.is_relative_to(folder.path):
                break
            try:
                d.rmdir()  # only an empty folder
            except OSError:
                break


def _planned_files(label: str, sc: Scenario) -> list[str]:
    """The files a variant's run may write in ``<label>/`` (listed before it runs)."""
    return [f"{label}/{n}" for n in (*outdir.RUN_FILES, "signals.parquet", *(p.file for p in sc.plots))]


def _compare_into(folder: outdir.OutputFolder, path: Path, scenarios: dict[str, Scenario],
                  progress: bool | None) -> Comparison:
    """Run each scenario (label -> scenario) into ``folder/<label>/`` and write the reports there."""
    out = folder.path
    comparison = Comparison(scenario=path, out_dir=out)
    metrics = next(iter(scenarios.values())).metrics if scenarios else []
    files = ["manifest.json", "comparison.json", "report.md", "report.html",
             *(f"overlay_{m.name}.png" for m in metrics)]
    manifest: dict[str, Any] = {"kind": "comparison", "scenario": str(path), "variants": list(scenarios),
                                "status": "running", "files": files}
    for label, sc in scenarios.items():
        folder.file(label, what="variant")  # stays in the output folder
        files += [f for f in _planned_files(label, sc) if f not in files]
    write_json(out / "manifest.json", manifest)
    for label, sc in scenarios.items():
        comparison.metrics = comparison.metrics or list(sc.metrics)
        result = run(sc, out_dir=out / label, progress=progress)
        comparison.results[label] = result
        listed = result.manifest.get("files", []) if isinstance(result.manifest, dict) else []
        files += [f"{label}/{n}" for n in listed if isinstance(n, str) and f"{label}/{n}" not in files]
        write_json(out / "manifest.json", manifest)
    comparison.figures = overlay_metric_figures(comparison.out_dir, comparison.results, comparison.metrics)
    summary = {label: {"status": r.status, "wall_time": r.wall_time, "metrics": r.metrics,
                       "fault": str(r.fault) if r.fault else None} for label, r in comparison.results.items()}
    write_json(out / "comparison.json", summary)
    comparison.report = out / "report.md"
    comparison.report.write_text(format_report(comparison), encoding="utf-8")
    comparison.html = write_report(comparison.results, out / "report.html", title=f"Comparison: {path.name}")
    manifest["status"] = "ok" if comparison.ok else "failed"
    manifest["files"] = [f for f in files if (out / f).is_file()]
    write_json(out / "manifest.json", manifest)
    return comparison


def fmt_number(x: float) -> str:
    """A number for a report table: 4 significant digits, or a dash for NaN/None."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if x == 0 or 1e-3 <= abs(x) < 1e4:
        return f"{x:.4g}"
    return f"{x:.3e}"


def format_report(c: Comparison) -> str:
    """The Markdown report of a comparison."""
    labels = list(c.results)
    lines = [f"# Comparison: {c.scenario.name}", "",
             f"Scenario `{c.scenario}`, run {_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M} UTC.", ""]
    descriptions = {m.name: m.description for m in c.metrics}
    lines += ["| metric | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for m in c.metrics:
        window = f" [{m.window[0]:g}, {m.window[1]:g}] s" if m.window else ""
        name = f"{m.name} ({m.kind}{window})"
        lines.append(f"| {name} | " + " | ".join(fmt_number(c.results[lb].metrics.get(m.name, math.nan))
                                                   for lb in labels) + " |")
    lines.append("| status | " + " | ".join(c.results[lb].status for lb in labels) + " |")
    lines.append("| wall time [s] | " + " | ".join(fmt_number(c.results[lb].wall_time) for lb in labels) + " |")
    rtf = []
    for lb in labels:
        r = c.results[lb]
        simulated = float(r.time[-1] - r.time[0]) if r.time.size else 0.0
        rtf.append(fmt_number(simulated / r.wall_time) if r.wall_time > 0 else "—")
    lines.append("| real-time factor | " + " | ".join(rtf) + " |")
    lines.append("")
    if any(descriptions.values()):
        lines += ["Metrics:", ""] + [f"- `{n}`: {d}" for n, d in descriptions.items() if d] + [""]
    for lb in labels:
        fault = c.results[lb].fault
        if fault is not None:
            lines += [f"**{lb} stopped early**: `{str(fault).splitlines()[0]}`", ""]
    for fig in c.figures:
        lines += [f"![{fig.stem}]({fig.name})", ""]
    lines += ["Per-variant outputs (CSV, manifest, metrics, plots):", ""]
    for lb in labels:
        r = c.results[lb]
        pngs = [p for p in r.files if p.suffix == ".png"]
        links = ", ".join(f"[{p.name}]({lb}/{p.name})" for p in pngs)
        lines.append(f"- **{lb}**: [{lb}/]({lb}/)" + (f" — {links}" if links else ""))
    return "\n".join(lines) + "\n"
