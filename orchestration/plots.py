"""PNG plots of recorded signals against time (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_signals"]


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
