"""PNG plots of recorded signals against time (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_panels", "plot_signals"]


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
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    try:
        for n in names:
            unit = (units or {}).get(n, "")
            ax.plot(time, signals[n], label=f"{n} [{unit}]" if unit else n)
        ax.set_xlabel("time [s]")
        if ylabel:
            ax.set_ylabel(ylabel)
        if title:
            ax.set_title(title)
        ax.grid(True, alpha=0.3)
        if names:
            ax.legend(loc="best", fontsize="small")
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path


def plot_panels(path: str | Path, time: np.ndarray, signals: Mapping[str, np.ndarray], panels: Sequence[Sequence[Any]],
                *, units: Mapping[str, str] | None = None, title: str = "",
                panel_specs: Sequence[Any] = ()) -> Path:
    """A column of axes sharing the time axis, saved as a PNG.

    Parameters
    ----------
    panels : sequence of panels, each a sequence of (label, signal name or None, parsed expression or None)
        (see :func:`orchestration.system._plot_items`); expressions are evaluated on ``signals``.
    panel_specs : sequence of PanelSpec, optional
        Titles and y labels of the panels.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .metrics import evaluate

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.6 * len(panels) + 0.6), dpi=100, sharex=True,
                             squeeze=False)
    try:
        for j, (ax, items) in enumerate(zip(axes[:, 0], panels, strict=True)):
            for label, name, expr in items:
                y = signals[name] if name is not None else evaluate(expr, signals, time)
                unit = (units or {}).get(name, "") if name is not None else ""
                ax.plot(time, y, label=f"{label} [{unit}]" if unit else label, lw=1.2)
            spec = panel_specs[j] if j < len(panel_specs) else None
            if spec is not None and spec.ylabel:
                ax.set_ylabel(spec.ylabel)
            if spec is not None and spec.title:
                ax.set_title(spec.title, fontsize=10)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize="x-small", ncol=2)
        axes[-1, 0].set_xlabel("time [s]")
        if title:
            fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path
