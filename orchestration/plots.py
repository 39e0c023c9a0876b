"""Every figure of the orchestrator, as PNG files (matplotlib, Agg backend).

- :func:`plot_signals`, :func:`plot_panels`: the ``[[plots]]`` of a scenario (one axis, or a
  column of panels sharing the time axis); :func:`figure_jobs` lists a run's figures as picklable
  :class:`FigureJob` values and :func:`render` draws one (in the run's process, or in the plotting
  process of :mod:`orchestration.plot_worker`);
- :func:`overlay_metric_figures`: one figure per metric expression with every variant of a
  comparison (``uuv-cosim compare``);
- :func:`sweep_summary_figure`: each metric of a sweep against its parameter, or its
  distribution (``uuv-cosim sweep``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FigureJob", "PanelsFigure", "figure_jobs", "overlay_metric_figures", "plot_panels", "plot_signals",
           "render", "sweep_summary_figure"]


# PNG zlib level: 1 writes a figure of four 4000-point panels in a third of the CPU of PIL's default 6,
# for a file about 1.3x larger (issue 13)
_PNG = {"compress_level": 1}
_AXIS_PX = 700  # pixels of an 8 in axis at 100 dpi, rounded up
PREPARED_TICKS = 12
"""Major ticks made per axis of a figure prepared ahead of its data (:meth:`PanelsFigure.make_ticks`): more than the
at most 11 that drawing these axes made (30 random data sets); an axis that needs more gets the rest when drawn."""


def _figure(width: float, height: float, dpi: float = 100) -> Any:
    """A ``matplotlib.figure.Figure`` on its own Agg canvas: no pyplot (its import and figure manager
    cost ~0.2 s of a run), no display, nothing to close."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path, **kwargs: Any) -> None:
    fig.savefig(path, pil_kwargs=_PNG, **kwargs)


def mathtext_error(text: str) -> str | None:
    """Why matplotlib cannot draw ``text`` (a figure's title, a y label, a line's label), or None.

    A text with an even number of unescaped ``$`` is mathtext (matplotlib's rule), parsed here as the figure
    would parse it; a figure was drawn only after the run, which a ``$x^$`` ended with exit status 1.
    matplotlib is imported only for such a text.
    """
    count = text.count("$") - text.count(r"\$")
    if count <= 0 or count % 2:
        return None
    from matplotlib.mathtext import MathTextParser

    try:
        MathTextParser("path").parse(text)
    except ValueError as exc:
        lines = [line for line in str(exc).splitlines() if line.strip()]
        why = lines[-1].split(": ", 1)[-1] if lines else "not valid mathtext"
        return why if len(why) <= 120 else why[:100] + " ..."
    return None


def _fixed_layout(fig: Any, rows: int, *, title: bool) -> None:
    """Margins of a column of panels in inches (what ``tight_layout`` finds for tick labels of up to
    7 characters, a y label and a panel title), without its extra draw of every artist (~0.1 s)."""
    w, h = fig.get_size_inches()
    top = 0.35 + (0.35 if title else 0.0)
    fig.subplots_adjust(left=0.85 / w, right=1 - 0.15 / w, bottom=0.5 / h, top=1 - top / h,
                        hspace=0.55 * rows / max(h - top - 0.5 - 0.55 * (rows - 1), 0.5))


def _pixel_decimate(t: np.ndarray, y: np.ndarray, pixels: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ~4 samples per pixel column of the axis: the first, smallest, largest and last of each
    column's samples, in time order, so the drawn line is the same to the pixel; every sample of a
    short signal."""
    n = y.size
    if n <= 4 * pixels or t.size != n:
        return t, y
    edges = np.searchsorted(t, np.linspace(t[0], t[-1], pixels + 1)[1:-1])
    starts = np.concatenate(([0], edges))
    ends = np.concatenate((edges, [n])) - 1
    keep = starts <= ends
    starts, ends = starts[keep], ends[keep]
    finite = np.where(np.isfinite(y), y, np.nan)
    idx = [starts, ends]
    if np.isfinite(finite).all():
        lo = np.minimum.reduceat(finite, starts)
        hi = np.maximum.reduceat(finite, starts)
        seg = np.repeat(np.arange(starts.size), ends - starts + 1)
        pos = np.arange(n)
        idx.append(pos[finite == lo[seg]])
        idx.append(pos[finite == hi[seg]])
    else:
        return t, y  # gaps (NaN) drawn as matplotlib draws them
    sel = np.unique(np.concatenate(idx))
    return t[sel], y[sel]


def plot_signals(path: str | Path, time: np.ndarray, signals: Mapping[str, np.ndarray], names: Sequence[str], *,
                 units: Mapping[str, str] | None = None, title: str = "", ylabel: str = "") -> Path:
    """Plot ``names`` against ``time`` on one axis and save a PNG.

    Parameters
    ----------
    path : str or pathlib.Path
        Output file (``.png``).
    time : ndarray, shape (n,)
        s.
    signals : mapping of str to ndarray
        Recorded signals.
    names : sequence of str
        Signals to draw (legend entries), with their unit when known.
    units : mapping, optional
        Signal to unit.
    title, ylabel : str
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = _figure(8, 4.5)
    ax = fig.subplots()
    for n in names:
        unit = (units or {}).get(n, "")
        ax.plot(*_pixel_decimate(time, np.asarray(signals[n]), _AXIS_PX), label=f"{n} [{unit}]" if unit else n)
    ax.set_xlabel("time [s]")
    if ylabel:
        ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if names:
        ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    _save(fig, path)
    return path


class PanelsFigure:
    """A column of axes sharing the time axis, built before its data: :func:`plot_panels` in three steps.

    ``PanelsFigure(panels, ...)`` creates the figure, its axes, titles, labels, legends and (empty) lines;
    :meth:`fill` gives the lines their data (the axes' limits follow); :meth:`save` draws and writes the PNG.
    The plotting process (:mod:`orchestration.plot_worker`) builds it while the run goes on and draws it
    once with stand-in data (fonts and text layouts cached), so that only :meth:`fill` and :meth:`save`
    remain when the run ends; the file is the same, byte for byte, as :func:`plot_panels` writes.

    Parameters: those of :func:`plot_panels` without ``path``, ``time`` and ``signals``.
    """

    def __init__(self, panels: Sequence[Sequence[Any]], *, units: Mapping[str, str] | None = None, title: str = "",
                 panel_specs: Sequence[Any] = ()) -> None:
        self.fig = fig = _figure(8, 2.6 * len(panels) + 0.6)
        self.axes = axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
        self.lines: list[tuple[Any, str | None, Any]] = []  # (Line2D, signal name or None, expression or None)
        for j, (ax, items) in enumerate(zip(axes, panels, strict=True)):
            for label, name, expr in items:
                unit = (units or {}).get(name, "") if name is not None else ""
                (line,) = ax.plot([], [], label=f"{label} [{unit}]" if unit else label, lw=1.2)
                self.lines.append((line, name, expr))
            spec = panel_specs[j] if j < len(panel_specs) else None
            if spec is not None and spec.ylabel:
                ax.set_ylabel(spec.ylabel)
            if spec is not None and spec.title:
                ax.set_title(spec.title, fontsize=10, y=1.0)  # y given: not placed above top ticks (none): same pixels
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize="x-small", ncol=2)
        axes[-1].set_xlabel("time [s]")
        if title:
            fig.suptitle(title)
        _fixed_layout(fig, len(panels), title=bool(title))

    def make_ticks(self, count: int = PREPARED_TICKS) -> None:
        """Create ``count`` major ticks on each axis now: matplotlib creates them at the first drawing (~40 ms
        of a 4-panel figure's ~0.2 s, measured), and only places them at the later ones. A figure built before the
        data arrive (:mod:`orchestration.plot_worker`) is then drawn sooner after the run; its pixels are the
        same (a tick beyond those the locator asks for is never drawn)."""
        for ax in self.axes:
            ax.xaxis.get_major_ticks(count)
            ax.yaxis.get_major_ticks(count)

    def fill(self, time: np.ndarray, signals: Mapping[str, np.ndarray]) -> None:
        """Give every line its samples (``time``, s; expressions evaluated on ``signals``), limits to the data."""
        from .metrics import evaluate

        for line, name, expr in self.lines:
            y = signals[name] if name is not None else evaluate(expr, signals, time)
            y = np.broadcast_to(np.asarray(y, dtype=float), np.shape(time))
            line.set_data(*_pixel_decimate(time, y, _AXIS_PX))
        for ax in self.axes:
            ax.relim()
            ax.autoscale_view()

    def save(self, path: str | Path) -> Path:
        """Draw the figure and write it as a PNG; returns the file."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        _save(self.fig, path)
        return path


def plot_panels(path: str | Path, time: np.ndarray, signals: Mapping[str, np.ndarray], panels: Sequence[Sequence[Any]],
                *, units: Mapping[str, str] | None = None, title: str = "",
                panel_specs: Sequence[Any] = ()) -> Path:
    """A column of axes sharing the time axis, saved as a PNG.

    Parameters
    ----------
    panels : sequence of panels, each a sequence of (label, signal name or None, parsed expression or None)
        (:data:`orchestration.system.PlotItem`); expressions are evaluated on ``signals``.
    panel_specs : sequence of PanelSpec, optional
        Titles and y labels of the panels.
    """
    figure = PanelsFigure(panels, units=units, title=title, panel_specs=panel_specs)
    figure.fill(time, signals)
    return figure.save(path)


@dataclass
class FigureJob:
    """One ``[[plots]]`` figure of a run, everything it needs and nothing else (picklable).

    Attributes
    ----------
    kind : str
        ``"panels"`` (:func:`plot_panels`) or ``"signals"`` (:func:`plot_signals`).
    path : pathlib.Path
        The PNG file.
    time : ndarray, shape (n,)
        s.
    signals : dict of str to ndarray
        The recorded signals the figure draws (its expressions' signals included).
    options : dict
        The other keyword arguments of the plotting function (panels, units, title, ...).
    """

    kind: str
    path: Path
    time: np.ndarray
    signals: dict[str, np.ndarray]
    options: dict[str, Any] = field(default_factory=dict)


def _used_signals(panels: Sequence[Sequence[Any]]) -> list[str]:
    """The recorded signals a figure's panels read: its signal names and its expressions' signals."""
    names: list[str] = []
    for items in panels:
        for _, name, expr in items:
            names.extend([name] if name is not None else expr.signals.values())
    return list(dict.fromkeys(names))


def figure_jobs(plots: Sequence[tuple[Any, Sequence[Sequence[Any]]]], out: Path, time: np.ndarray | None,
                signals: Mapping[str, np.ndarray] | None, units: Mapping[str, str]) -> list[FigureJob]:
    """The figures of a run's ``[[plots]]`` (:attr:`orchestration.system.System.plots`) as jobs for :func:`render`.

    Parameters
    ----------
    plots : sequence of (PlotSpec, panels)
    out : pathlib.Path
        The run's output folder (each figure's file is ``out / spec.file``).
    time : ndarray or None
        Recorded communication points, s.
    signals : mapping or None
        The run's numeric signals; None (and ``time`` None): the jobs without data, to prepare the figures
        before the run (:meth:`orchestration.plot_worker.PlotWorker.prepare`).
    units : mapping
        The signals' units.
    """
    from .scenario import PanelSpec

    jobs = []
    time = np.empty(0) if time is None else time
    for pl, panels in plots:
        used = _used_signals(panels)
        data = {n: signals[n] for n in used} if signals is not None else {}
        units_used = {n: units[n] for n in used if n in units}
        items = panels[0] if panels else []
        if not pl.panels and all(name is not None for _, name, _ in items):
            names = [name for _, name, _ in items if name is not None]
            jobs.append(FigureJob("signals", out / pl.file, time, data, {
                "names": names, "units": units_used, "title": pl.title, "ylabel": pl.ylabel}))
            continue
        specs = list(pl.panels) if pl.panels else [PanelSpec(pl.signals, pl.ylabel)]
        jobs.append(FigureJob("panels", out / pl.file, time, data, {
            "panels": panels, "units": units_used, "title": pl.title, "panel_specs": specs}))
    return jobs


def render(job: FigureJob) -> Path:
    """Draw and save one :class:`FigureJob`; returns its file."""
    if job.kind == "panels":
        return plot_panels(job.path, job.time, job.signals, **job.options)
    return plot_signals(job.path, job.time, job.signals, **job.options)


def overlay_metric_figures(out_dir: str | Path, results: Mapping[str, Any], metrics: Sequence[Any]) -> list[Path]:
    """``overlay_<metric>.png`` in ``out_dir``: each metric's expression against time, one line per run.

    Parameters
    ----------
    out_dir : str or pathlib.Path
    results : mapping of str to RunResult
        Label -> result (``time``, s, and ``signals``); a run that lacks a signal of an expression
        is left out of that figure.
    metrics : sequence of MetricSpec
        One figure per distinct expression (the first metric's name), with its window shaded.
    """
    from .metrics import evaluate, parse_expression

    figures: list[Path] = []
    seen: set[str] = set()
    for m in metrics:
        if m.expr in seen:
            continue
        expr = parse_expression(m.expr, where=f"metric '{m.name}'")
        fig = _figure(8, 3.6)
        ax = fig.subplots()
        for label, r in results.items():
            if r.time.size == 0:
                continue
            try:
                y = evaluate(expr, r.signals, r.time)
            except KeyError:
                continue  # a variant that did not record a signal of this expression
            ax.plot(r.time, y, label=label, lw=1.2)
        if m.window is not None:
            ax.axvspan(*m.window, color="0.85", zorder=0, label="metric window")
        ax.set_xlabel("time [s]")
        ax.set_title(m.expr, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        fig.tight_layout()
        path = Path(out_dir) / f"overlay_{m.name}.png"
        _save(fig, path)
        seen.add(m.expr)
        figures.append(path)
    return figures


def _sweep_curves(ax: Any, ok: Any, x: str, col: str) -> None:
    import pandas as pd

    numeric = pd.api.types.is_numeric_dtype(ok[x])  # a String (or mixed) parameter: its values as categories
    labels = [] if numeric else sorted(ok[x].astype(str).unique())
    for variant, group in ok.groupby("variant"):
        xs = group[x].astype(float) if numeric else group[x].astype(str).map(labels.index)
        order = xs.argsort()
        ax.plot(xs.iloc[order], group[col].astype(float).iloc[order], "o-" if numeric else "o",
                label=variant or "base")
    if not numeric:
        ax.set_xticks(range(len(labels)), labels)
    elif (xs := ok[x].astype(float)).min() > 0 and xs.max() / xs.min() >= 10:
        ax.set_xscale("log")
    ys = ok[col].astype(float)
    if ys.min() > 0 and ys.max() / ys.min() >= 10:
        ax.set_yscale("log")
    ax.set_xlabel(x.removeprefix("param:"))
    ax.set_ylabel(col.removeprefix("metric:"), fontsize=8)
    ax.grid(True, alpha=0.3, which="both")


def _sweep_histograms(ax: Any, ok: Any, col: str) -> None:
    values = ok[col].astype(float)
    finite = values[np.isfinite(values)]
    bins = np.histogram_bin_edges(finite, bins=20) if len(finite) else 10
    for variant, group in ok.groupby("variant"):
        data = group[col].astype(float)
        ax.hist(data[np.isfinite(data)], bins=bins, alpha=0.6, label=f"{variant or 'base'} (n={len(data)})")
    ax.set_xlabel(col.removeprefix("metric:"))
    ax.set_ylabel("runs")


def sweep_summary_figure(frame: Any, out_file: str | Path) -> Path | None:
    """The sweep's summary as a PNG: each metric per variant (None when there is nothing to draw).

    With exactly one enumerated (grid or list) parameter and no random one, each metric is drawn
    against that parameter (one line per variant, log axes when the values span a decade);
    otherwise the distribution of each metric over the successful runs (histograms per variant).
    ``frame`` is the sweep's table (pandas): columns ``status``, ``variant``, ``param:*``, ``metric:*``.
    """
    metric_cols = [c for c in frame.columns if c.startswith("metric:")]
    param_cols = [c for c in frame.columns if c.startswith("param:")]
    ok = frame[frame["status"] == "ok"] if "status" in frame else frame
    if not metric_cols or ok.empty:
        return None
    fig = _figure(7, 2.6 * len(metric_cols))
    axes = fig.subplots(len(metric_cols), 1, squeeze=False)
    curve = len(param_cols) == 1 and ok[param_cols[0]].nunique() == len(ok) / max(1, ok["variant"].nunique())
    for ax, col in zip(axes[:, 0], metric_cols, strict=True):
        if curve:
            _sweep_curves(ax, ok, param_cols[0], col)
        else:
            _sweep_histograms(ax, ok, col)
        ax.legend(fontsize=8)
    failed = int((frame["status"] != "ok").sum()) if "status" in frame else 0
    fig.suptitle(f"{len(ok)} successful runs, {failed} failed")
    fig.tight_layout()
    out = Path(out_file)
    _save(fig, out, dpi=120)
    return out
