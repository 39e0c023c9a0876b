"""Interactive report: one self-contained ``report.html`` of a run, or of the variants of a comparison.

The file opens offline: plotly.js is embedded once in the page (no CDN, no other file). It holds

- the 3D trajectory of every vehicle against its reference (a component that records ``x``, ``y``,
  ``z`` is a vehicle; one that records ``pos[1..3]`` is a reference), inertial frame, z up, m;
- every recorded signal with its unit against time, one figure per component, one panel per
  vector variable and unit (scalars sharing a unit share a panel), time axes linked within a figure;
  zoom, pan and legend toggles are plotly's own;
- the expression of every metric against time (its window shaded) and the table of metric values;
- the manifest of each run (scenario, FMUs with SHA-256, versions, status, real-time statistics).

With several runs (``compare``), each is one colour and every panel overlays them.

Size: a trace holds at most ``max_points`` points (default 5000). A longer signal is decimated by
min-max buckets: the time range is cut into ``max_points / 2`` equal buckets and each keeps its
smallest and largest sample, in time order, so peaks and saturation survive; the report says which
traces were decimated and that ``signals.csv`` holds every point. Undecimated traces on the uniform
grid ``t_k = t0 + k h`` are stored as ``x0``/``dx`` (no time array) and values as float32 (7
significant digits), so a 40 s run of 50 signals at 10 ms is about 1.6 MB plus plotly.js (4.8 MB).

Sources: a :class:`~orchestration.execution.RunResult`, or the output folder of a run
(``signals.csv``, ``signals.units.json``, ``metrics.json``, ``manifest.json``).
``python -m orchestration.report OUT_DIR [OUT_DIR ...] [--out FILE]`` writes the report of folders.
"""

from __future__ import annotations

import argparse
import base64
import html
import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import evaluate, parse_expression
from .names import quote, split_text

__all__ = ["ReportRun", "decimate", "load_run", "write_report"]

MAX_POINTS = 5000
_VECTOR = re.compile(r"^(?P<base>.+)\[(?P<index>\d+)\]$")
_PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
            "#bcbd22", "#17becf")


@dataclass
class ReportRun:
    """What the report shows of one run.

    Attributes
    ----------
    label : str
        Legend name of the run (variant name in a comparison).
    time : ndarray, shape (n,)
        Recorded communication points, s.
    signals : dict of str to ndarray
        ``component.variable`` -> values at :attr:`time`, in recording order.
    units : dict of str to str
    metrics : dict of str to dict
        Name -> ``{"value", "kind", "expr", "window", "description"}`` (missing keys allowed).
    manifest : dict
    """

    label: str
    time: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict)


def _read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}


def _load_folder(folder: Path, label: str) -> ReportRun:
    csv = folder / "signals.csv"
    if not csv.is_file():
        raise FileNotFoundError(f"{folder}: no signals.csv (not the output folder of a run)")
    with open(csv, encoding="utf-8") as f:
        names = f.readline().strip().split(",")
    table = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    if table.size == 0:
        table = np.empty((0, len(names)))
    units = _read_json(folder / "signals.units.json")
    metrics = _read_json(folder / "metrics.json").get("metrics", {})
    return ReportRun(label=label, time=table[:, 0], signals={n: table[:, i + 1] for i, n in enumerate(names[1:])},
                     units={n: units.get(n, "") for n in names[1:]}, metrics=metrics,
                     manifest=_read_json(folder / "manifest.json"))


def _load_result(result: Any, label: str) -> ReportRun:
    specs = {spec.name: spec for spec, _ in result.system.metrics} if result.system is not None else {}
    metrics = {}
    for name, value in result.metrics.items():
        spec = specs.get(name)
        metrics[name] = {"value": value} if spec is None else {
            "value": value, "kind": spec.kind, "expr": spec.expr, "description": spec.description,
            "window": list(spec.window) if spec.window else None}
    return ReportRun(label=label, time=np.asarray(result.time), signals=dict(result.signals),
                     units=dict(result.units), metrics=metrics, manifest=dict(result.manifest))


def load_run(source: Any, label: str | None = None) -> ReportRun:
    """A :class:`ReportRun` from a RunResult, an output folder or a ReportRun.

    Parameters
    ----------
    source : RunResult, str, pathlib.Path or ReportRun
    label : str, optional
        Default: the scenario variant, else the scenario name, else the folder name.
    """
    if isinstance(source, ReportRun):
        return source
    if isinstance(source, str | Path):
        run = _load_folder(Path(source), label or Path(source).resolve().name)
    else:
        run = _load_result(source, label or "")
    if not label:
        sc = run.manifest.get("scenario", {})
        run.label = sc.get("variant") or sc.get("name") or run.label or "run"
    return run


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Min-max bucket decimation to at most ``max_points`` samples (every sample if fewer).

    The samples are cut into ``max_points // 2`` consecutive buckets of ``ceil(n / buckets)`` samples
    (the last one shorter); each bucket keeps its smallest and its largest finite sample, in time order
    (one sample if they coincide; its first sample if it holds no finite one). The global extremes are
    therefore always kept. Returns the kept times and values.
    """
    n = y.size
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    size = -(-n // buckets)
    padded = np.full(buckets * size, np.nan)
    padded[:n] = np.where(np.isfinite(y), y, np.nan)
    grid = padded.reshape(buckets, size)
    valid = ~np.all(np.isnan(grid), axis=1)
    start = np.arange(buckets) * size
    lo = np.where(valid, np.argmin(np.where(np.isnan(grid), np.inf, grid), axis=1), 0) + start
    hi = np.where(valid, np.argmax(np.where(np.isnan(grid), -np.inf, grid), axis=1), 0) + start
    idx = np.unique(np.concatenate([lo, hi])[np.concatenate([start, start]) < n])
    return t[idx], y[idx]


@dataclass
class _Builder:
    """Traces to plotly dicts with the report's size rules; remembers what it decimated."""

    max_points: int
    decimated: set[str] = field(default_factory=set)

    def xy(self, name: str, t: np.ndarray, y: np.ndarray) -> dict[str, Any]:
        """``x0``/``dx`` and float32 ``y`` when ``t`` is uniform and short enough, else both arrays."""
        y = np.asarray(y, dtype=float)
        if y.size > self.max_points:
            self.decimated.add(name)
            td, yd = decimate(t, y, self.max_points)
            return {"x": td.astype(np.float64), "y": yd.astype(np.float32)}
        if t.size >= 2:
            dt = np.diff(t)
            if np.allclose(dt, dt[0], rtol=1e-9, atol=1e-12):
                return {"x0": float(t[0]), "dx": float(dt[0]), "y": y.astype(np.float32)}
        return {"x": t.astype(np.float64), "y": y.astype(np.float32)}


def _split(name: str) -> tuple[str, str]:
    """(component as written, variable) of a recorded ``component.variable`` (a quoted component may
    hold dots: ``"sub.ctrl".u``)."""
    parts = split_text(name)
    return (quote(parts[0]), parts[1]) if parts is not None else (name, name)


def _component(name: str) -> str:
    return _split(name)[0]


def _group_key(name: str, unit: str) -> tuple[str, str]:
    """Panel of a signal: (vector base name, unit) for ``v[i]``; ('', unit) for scalars."""
    m = _VECTOR.match(_split(name)[1])
    return (m.group("base") if m else "", unit)


def _panels(runs: Sequence[ReportRun]) -> dict[str, dict[tuple[str, str], list[str]]]:
    """component -> panel key -> signal names, in the order first recorded over all runs."""
    out: dict[str, dict[tuple[str, str], list[str]]] = {}
    for run in runs:
        for name in run.signals:
            unit = run.units.get(name, "")
            names = out.setdefault(_component(name), {}).setdefault(_group_key(name, unit), [])
            if name not in names:
                names.append(name)
    return out


def _panel_title(key: tuple[str, str], names: list[str]) -> str:
    base, unit = key
    label = base if base else ", ".join(_split(n)[1] for n in names)
    if len(label) > 70:
        label = label[:67] + "..."
    return f"{label} [{unit}]" if unit else label


def _axis(k: int) -> str:
    """Plotly's name of the k-th (1-based) axis: '' for the first, else the number."""
    return "" if k == 1 else str(k)


def _subplots(titles: Sequence[str], spacing: float) -> dict[str, Any]:
    """Layout of a column of panels sharing the time axis, as ``plotly.subplots.make_subplots(rows=len(titles),
    cols=1, shared_xaxes=True, vertical_spacing=spacing, subplot_titles=titles)`` lays it out (row 1 on top;
    the other panels' x axes match the bottom one's and hide their tick labels)."""
    rows = len(titles)
    height = (1 - spacing * (rows - 1)) / rows
    layout: dict[str, Any] = {"annotations": []}
    for k in range(1, rows + 1):
        top = 1 - (k - 1) * (height + spacing)
        x: dict[str, Any] = {"anchor": f"y{_axis(k)}", "domain": [0.0, 1.0]}
        if k < rows:
            x |= {"matches": f"x{rows}", "showticklabels": False}
        layout[f"xaxis{_axis(k)}"] = x
        layout[f"yaxis{_axis(k)}"] = {"anchor": f"x{_axis(k)}", "domain": [max(0.0, top - height), top]}
        layout["annotations"].append({"font": {"size": 16}, "showarrow": False, "text": titles[k - 1], "x": 0.5,
                                      "xanchor": "center", "xref": "paper", "y": top, "yanchor": "bottom",
                                      "yref": "paper"})
    return layout


def _figure_signals(component: str, panels: dict[tuple[str, str], list[str]], runs: Sequence[ReportRun],
                    b: _Builder) -> dict[str, Any]:
    keys = list(panels)
    layout = _subplots([_panel_title(k, panels[k]) for k in keys], min(0.08, 0.25 / len(keys)))
    data: list[dict[str, Any]] = []
    several = len(runs) > 1
    for row, key in enumerate(keys, start=1):
        for j, name in enumerate(panels[key]):
            for i, run in enumerate(runs):
                if name not in run.signals:
                    continue
                colour = _PALETTE[(i if several else j) % len(_PALETTE)]
                dash = ("solid", "dash", "dot", "dashdot", "longdash", "longdashdot")[j % 6] if several else "solid"
                unit = run.units.get(name, "")
                trace = {"type": "scatter", "name": f"{run.label}: {name}" if several else name, "mode": "lines",
                         "line": {"color": colour, "dash": dash, "width": 1.4},
                         "legendgroup": run.label if several else name,
                         "hovertemplate": f"{name}<br>t=%{{x:.6g}} s<br>%{{y:.7g}} {unit}<extra>{run.label}</extra>",
                         "xaxis": f"x{_axis(row)}", "yaxis": f"y{_axis(row)}",
                         **b.xy(f"{run.label}: {name}", run.time, run.signals[name])}
                if several and j == 0 and row == 1:
                    trace["legendgrouptitle"] = {"text": run.label}
                data.append(trace)
        layout[f"yaxis{_axis(row)}"]["title"] = {"text": key[1] or "-"}
    layout[f"xaxis{_axis(len(keys))}"]["title"] = {"text": "time [s]"}
    layout |= {"title": {"text": component}, "height": 170 + 210 * len(keys), "template": _TEMPLATE,
               "legend": {"groupclick": "toggleitem"}, "margin": {"l": 70, "r": 20, "t": 70, "b": 50}}
    return {"data": data, "layout": layout}


def _trajectory_sets(run: ReportRun) -> tuple[list[str], list[str]]:
    """Components recorded as vehicles (x, y, z) and as references (pos[1..3])."""
    vehicles, refs = [], []
    for comp in dict.fromkeys(_component(n) for n in run.signals):
        if all(f"{comp}.{c}" in run.signals for c in "xyz"):
            vehicles.append(comp)
        if all(f"{comp}.pos[{i}]" in run.signals for i in (1, 2, 3)):
            refs.append(comp)
    return vehicles, refs


def _stride(n: int, max_points: int) -> np.ndarray:
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(np.intp))


def _figure_trajectory(runs: Sequence[ReportRun], b: _Builder) -> dict[str, Any] | None:
    data: list[dict[str, Any]] = []
    several = len(runs) > 1
    for i, run in enumerate(runs):
        vehicles, refs = _trajectory_sets(run)
        for j, comp in enumerate(vehicles + refs):
            is_ref = comp in refs
            cols = [f"{comp}.pos[{k}]" for k in (1, 2, 3)] if is_ref else [f"{comp}.{c}" for c in "xyz"]
            idx = _stride(run.time.size, b.max_points)
            if run.time.size > b.max_points:
                b.decimated.add(f"{run.label}: {comp} (3D)")
            xyz = [np.asarray(run.signals[c])[idx] for c in cols]
            span = max((float(np.nanmax(a) - np.nanmin(a)) for a in xyz if a.size), default=0.0)
            name = f"{run.label}: {comp}" if several else comp
            colour = _PALETTE[(i if several else j) % len(_PALETTE)]
            if is_ref and span < 1e-9 and xyz[0].size:
                xyz = [a[-1:] for a in xyz]  # a setpoint: one marker
            data.append({
                "type": "scatter3d", "x": xyz[0].astype(np.float64), "y": xyz[1].astype(np.float64),
                "z": xyz[2].astype(np.float64), "name": name, "mode": "markers" if xyz[0].size == 1 else "lines",
                "line": {"color": colour, "width": 3 if is_ref else 5, "dash": "dash" if is_ref else "solid"},
                "marker": {"color": colour, "size": 6, "symbol": "diamond"},
                "hovertemplate": "x=%{x:.4g} m<br>y=%{y:.4g} m<br>z=%{z:.4g} m<extra>" + name + "</extra>"})
    if not data:
        return None
    return {"data": data, "layout": {
        "title": {"text": "3D trajectory and reference (inertial frame, z up)"}, "height": 620,
        "scene": {"xaxis": {"title": {"text": "x [m]"}}, "yaxis": {"title": {"text": "y [m]"}},
                  "zaxis": {"title": {"text": "z [m]"}}, "aspectmode": "data"},
        "margin": {"l": 0, "r": 0, "t": 50, "b": 0}, "template": _TEMPLATE}}


def _figure_metrics(runs: Sequence[ReportRun], b: _Builder) -> dict[str, Any] | None:
    """One panel per distinct metric expression, evaluated on each run's signals, windows shaded."""
    exprs: dict[str, list[tuple[str, Any]]] = {}
    for run in runs:
        for name, m in run.metrics.items():
            if m.get("expr"):
                exprs.setdefault(m["expr"], [])
                if (name, m.get("window")) not in exprs[m["expr"]]:
                    exprs[m["expr"]].append((name, m.get("window")))
    if not exprs:
        return None
    keys = list(exprs)
    layout = _subplots([", ".join(dict.fromkeys(n for n, _ in exprs[e])) for e in keys], min(0.1, 0.3 / len(keys)))
    data: list[dict[str, Any]] = []
    shapes: list[dict[str, Any]] = []
    for row, expr in enumerate(keys, start=1):
        parsed = parse_expression(expr, where="report metric")
        for i, run in enumerate(runs):
            try:
                y = evaluate(parsed, run.signals, run.time) if run.time.size else np.empty(0)
            except KeyError:
                continue  # a run that did not record a signal of this expression
            y = np.broadcast_to(np.asarray(y, dtype=float), run.time.shape)
            data.append({"type": "scatter", "name": f"{run.label}: {expr}" if len(runs) > 1 else expr,
                         "mode": "lines", "line": {"color": _PALETTE[i % len(_PALETTE)], "width": 1.4},
                         "legendgroup": run.label, "showlegend": len(runs) > 1 or row == 1,
                         "xaxis": f"x{_axis(row)}", "yaxis": f"y{_axis(row)}",
                         **b.xy(f"{run.label}: {expr}", run.time, y)})
        for _, window in exprs[expr]:
            if window:
                shapes.append({"type": "rect", "fillcolor": "grey", "opacity": 0.12, "line": {"width": 0},
                               "x0": window[0], "x1": window[1], "xref": f"x{_axis(row)}", "y0": 0, "y1": 1,
                               "yref": f"y{_axis(row)} domain"})
    layout[f"xaxis{_axis(len(keys))}"]["title"] = {"text": "time [s]"}
    layout |= {"shapes": shapes, "title": {"text": "Metric expressions (metric windows shaded)"},
               "height": 170 + 230 * len(keys), "template": _TEMPLATE,
               "margin": {"l": 70, "r": 20, "t": 70, "b": 50}}
    return {"data": data, "layout": layout}


def _fmt(x: Any) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if isinstance(x, float | int) and not isinstance(x, bool):
        return f"{x:.6g}"
    return html.escape(str(x))


def _metrics_table(runs: Sequence[ReportRun]) -> str:
    names = list(dict.fromkeys(n for r in runs for n in r.metrics))
    if not names:
        return "<p>No metrics defined.</p>"
    head = "".join(f"<th>{html.escape(r.label)}</th>" for r in runs)
    rows = []
    for n in names:
        spec = next(r.metrics[n] for r in runs if n in r.metrics)
        window = spec.get("window")
        kind = html.escape(str(spec.get("kind") or "")) + (f" [{window[0]:g}, {window[1]:g}] s" if window else "")
        cells = "".join(f"<td class=num>{_fmt(r.metrics.get(n, {}).get('value'))}</td>" for r in runs)
        desc = html.escape(spec.get("description") or spec.get("expr") or "")
        rows.append(f"<tr><td><b>{html.escape(n)}</b></td><td class=kind>{kind}</td>{cells}"
                    f"<td class=desc>{desc}</td></tr>")
    status = "".join(f"<td>{_fmt(r.manifest.get('status'))}</td>" for r in runs)
    wall = "".join(f"<td class=num>{_fmt(r.manifest.get('wall_time_s'))}</td>" for r in runs)
    rows.append(f"<tr><td>status</td><td></td>{status}<td></td></tr>")
    rows.append(f"<tr><td>wall time [s]</td><td></td>{wall}<td></td></tr>")
    return (f"<table class=metrics><thead><tr><th>metric</th><th>kind</th>{head}<th>description</th></tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>")


def _realtime_table(runs: Sequence[ReportRun]) -> str:
    rows: list[tuple[str, dict[str, Any]]] = [(r.label, r.manifest["real_time"]) for r in runs
                                              if r.manifest.get("real_time")]
    if not rows:
        return ""
    keys = list(dict.fromkeys(k for _, rt in rows for k in rt))
    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    body = "".join("<tr><td>" + html.escape(label) + "</td>" + "".join(f"<td class=num>{_fmt(rt.get(k))}</td>"
                                                                       for k in keys) + "</tr>" for label, rt in rows)
    return f"<h2>Real-time pacing</h2><table class=metrics><tr><th>run</th>{head}</tr>{body}</table>"


# plotly's "plotly_white" template, the parts these figures use (plotly.io.templates["plotly_white"].layout)
_TEMPLATE: dict[str, Any] = {"layout": {
    "autotypenumbers": "strict", "colorway": ["#636efa", "#EF553B", "#00cc96", "#ab63fa", "#FFA15A", "#19d3f3",
                                              "#FF6692", "#B6E880", "#FF97FF", "#FECB52"],
    "font": {"color": "#2a3f5f"}, "hovermode": "closest", "hoverlabel": {"align": "left"},
    "paper_bgcolor": "white", "plot_bgcolor": "white", "title": {"x": 0.05},
    "shapedefaults": {"line": {"color": "#2a3f5f"}},
    "annotationdefaults": {"arrowcolor": "#2a3f5f", "arrowhead": 0, "arrowwidth": 1},
    **{axis: {"gridcolor": "#EBF0F8", "linecolor": "#EBF0F8", "ticks": "", "title": {"standoff": 15},
              "zerolinecolor": "#EBF0F8", "automargin": True, "zerolinewidth": 2} for axis in ("xaxis", "yaxis")},
    "scene": {axis: {"backgroundcolor": "white", "gridcolor": "#DFE8F3", "linecolor": "#EBF0F8",
                     "showbackground": True, "ticks": "", "zerolinecolor": "#EBF0F8", "gridwidth": 2}
              for axis in ("xaxis", "yaxis", "zaxis")}}}
_CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": True}

_CSS = """body{font-family:system-ui,sans-serif;margin:1.2em 2em;color:#222}
table.metrics{border-collapse:collapse;font-size:.9em;margin:.5em 0;width:100%}
table.metrics td,table.metrics th{border:1px solid #ccc;padding:.25em .6em}
td.num{text-align:right;font-family:monospace} td.desc{color:#555;font-size:.85em;word-break:break-word}
td.kind{white-space:nowrap}
pre{background:#f6f6f6;padding:.8em;overflow:auto;max-height:40em;font-size:.8em}
.note{color:#555;font-size:.9em}
.top{display:flex;flex-wrap:wrap;gap:1.5em;align-items:flex-start}
.top>.col{flex:1 1 560px;min-width:0;overflow-x:auto}"""


def _header(runs: Sequence[ReportRun], title: str | None) -> str:
    sc = runs[0].manifest.get("scenario", {})
    sim = runs[0].manifest.get("simulation", {})
    title = title or f"uuv-cosim report: {sc.get('name') or runs[0].label}"
    parts = [f"<h1>{html.escape(title)}</h1>"]
    if sc.get("description"):
        parts.append(f"<p>{html.escape(sc['description'])}</p>")
    facts = [f"runs: {', '.join(html.escape(r.label) for r in runs)}"]
    if sim:
        facts.append(f"{sim.get('algorithm')}, h = {sim.get('step')} s, {sim.get('start')} to {sim.get('stop')} s, "
                     f"seed {sim.get('seed')}")
    parts.append(f"<p class=note>{'; '.join(facts)}. Scenario file {html.escape(str(sc.get('file', '')))}.</p>")
    return "\n".join(parts)


def _json_default(obj: Any) -> Any:
    """numpy arrays as plotly.js typed-array specs (``{"dtype", "bdata"}``: base64 of the little-endian
    bytes, as plotly.py writes them); numpy scalars as numbers."""
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj, dtype=obj.dtype.newbyteorder("<"))
        return {"dtype": {"float32": "f4", "float64": "f8"}[a.dtype.name],
                "bdata": base64.b64encode(a.tobytes()).decode("ascii")}
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _figure_html(fig: dict[str, Any], div_id: str) -> str:
    """The figure's div and the script drawing it (plotly.js embedded once in the page's head), from its
    JSON (no plotly figure objects: their validation of every property cost 0.3 s of S1's report)."""
    def dump(obj: Any) -> str:
        return json.dumps(obj, default=_json_default, separators=(",", ":")).replace("</", "<\\/")

    height = fig["layout"].get("height")
    style = f"height:{height}px; width:100%;" if height else "height:100%; width:100%;"
    return (f'<div><div id="{div_id}" class="plotly-graph-div" style="{style}"></div>'
            f'<script type="text/javascript">window.PLOTLYENV=window.PLOTLYENV || {{}};'
            f'if (document.getElementById("{div_id}")) {{Plotly.newPlot("{div_id}", {dump(fig["data"])}, '
            f'{dump(fig["layout"])}, {dump(_CONFIG)})}};</script></div>')


def _plotlyjs() -> bytes:
    """plotly.js as plotly ships it (``plotly.offline.get_plotlyjs``), UTF-8, read without importing plotly.

    The file's bytes as they are (~5 MB, not all ASCII: decoding and re-encoding them cost ~15 ms and a page
    string of 2-4 bytes per character ~20 ms more; issue 13); a file with a carriage return is read as text,
    as ``get_plotlyjs`` reads it (universal newlines), so that the report's bytes are the same either way."""
    import importlib.util

    spec = importlib.util.find_spec("plotly")  # a top-level package: found, not imported
    for folder in (spec.submodule_search_locations or []) if spec is not None else []:
        bundled = Path(folder) / "package_data" / "plotly.min.js"
        if bundled.is_file():
            data = bundled.read_bytes()
            return data if b"\r" not in data else bundled.read_text(encoding="utf-8").encode("utf-8")
    from plotly.offline import get_plotlyjs

    return get_plotlyjs().encode("utf-8")


def write_report(runs: Any, path: str | Path, *, title: str | None = None, max_points: int = MAX_POINTS) -> Path:
    """Write the self-contained interactive report of one run or of several (overlaid).

    Parameters
    ----------
    runs : RunResult, output folder, ReportRun, a sequence of them, or a mapping label -> one of them
    path : str or pathlib.Path
        The ``.html`` file to write.
    title : str, optional
    max_points : int
        Largest number of points per trace (>= 4); longer signals are min-max decimated.

    Returns
    -------
    pathlib.Path
    """
    if max_points < 4:
        raise ValueError(f"max_points must be >= 4, got {max_points}")
    if isinstance(runs, Mapping):
        items = [load_run(v, str(k)) for k, v in runs.items()]
    elif isinstance(runs, Sequence) and not isinstance(runs, str):
        items = [load_run(v) for v in runs]
    else:
        items = [load_run(runs)]
    b = _Builder(max_points)
    traj = _figure_trajectory(items, b)
    body: list[str] = [_header(items, title), "<div class=top><div class=col><h2>Metrics</h2>", _metrics_table(items),
                       _realtime_table(items), "</div>"]
    if traj is not None:
        body.append("<div class=col>" + _figure_html(traj, "fig-trajectory") + "</div>")
    body.append("</div>")
    figm = _figure_metrics(items, b)
    if figm is not None:
        body.append(_figure_html(figm, "fig-metrics"))
    body.append("<h2>Recorded signals</h2>")
    for k, (comp, panels) in enumerate(_panels(items).items()):
        body.append(_figure_html(_figure_signals(comp, panels, items, b), f"fig-signals-{k}"))
    note = (f"Every trace holds at most {max_points} points; longer ones were decimated by min-max buckets "
            f"(each of {max_points // 2} equal time buckets keeps its smallest and largest sample): "
            + html.escape(", ".join(sorted(b.decimated))) + ". ") if b.decimated else \
        f"Every recorded point is plotted (no trace exceeds {max_points} points). "
    body.insert(1, f"<p class=note>{note}Values are plotted to 7 significant digits (float32); "
                   "signals.csv holds the full values.</p>")
    body.append("<h2>Manifest</h2>")
    for r in items:
        text = html.escape(json.dumps(r.manifest, indent=2, default=str))
        body.append(f"<details{' open' if len(items) == 1 else ''}><summary>{html.escape(r.label)}</summary>"
                    f"<pre>{text}</pre></details>")
    head = ("<!DOCTYPE html>\n<html lang=en><head><meta charset=utf-8>"
            f"<title>{html.escape(title or 'uuv-cosim report')}</title><style>{_CSS}</style>"
            "<script type=\"text/javascript\">")
    tail = "</script></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:  # UTF-8, plotly.js's bytes in the middle (as one string written as text before)
        f.write(head.encode("utf-8"))
        f.write(_plotlyjs())
        f.write(tail.encode("utf-8"))
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m orchestration.report OUT_DIR [OUT_DIR ...] [--out FILE] [--max-points N]``."""
    p = argparse.ArgumentParser(prog="python -m orchestration.report", description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", type=Path, help="output folders of runs (overlaid when several)")
    p.add_argument("--out", type=Path, help="report file (default FOLDER/report.html of the first folder)")
    p.add_argument("--max-points", type=int, default=MAX_POINTS)
    p.add_argument("--title")
    args = p.parse_args(argv)
    try:
        out = write_report([*args.folders], args.out or args.folders[0] / "report.html", title=args.title,
                           max_points=args.max_points)
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
