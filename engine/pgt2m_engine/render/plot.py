"""Charts for the docs (training curves, the results table), drawn with matplotlib (the 'plots'
extra), written atomically as PNG."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import Pgt2mError


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")  # files only: no display is needed or wanted
        import matplotlib.pyplot as plt
    except ImportError:
        raise Pgt2mError("charts need matplotlib: pip install 'pgt2m[plots]'") from None
    return plt


def _save(fig, path: str | os.PathLike) -> Path:
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    _pyplot().close(fig)
    return path


def line_chart(path: str | os.PathLike, series: dict[str, tuple[np.ndarray, np.ndarray]], title: str = "",
               xlabel: str = "", log_y: bool = True) -> Path:
    """Lines ``{name: (x (n,), y (n,))}`` with a legend, as a 640 x 360 PNG at ``path``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for name, (x, y) in series.items():
        ax.plot(x, y, label=name, linewidth=1.6)
    if log_y:
        ax.set_yscale("log")
    ax.set_title(title, fontsize=10, loc="left")
    ax.set_xlabel(xlabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(frameon=False, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def bar_chart(path: str | os.PathLike, labels: list[str], values: list[float], errors: list[float | None] | None = None,
              title: str = "") -> Path:
    """Horizontal bars with optional +-``errors`` whiskers and value labels, as a PNG at ``path``."""
    plt = _pyplot()
    errs = [0.0 if e is None or not np.isfinite(e) else e for e in (errors or [0.0] * len(values))]
    fig, ax = plt.subplots(figsize=(6.4, 0.6 + 0.28 * len(labels)))
    y = np.arange(len(labels))
    ax.barh(y, values, xerr=errs, color="#2864c8", ecolor="#5a5e66", capsize=2, height=0.6)
    for yi, v, e in zip(y, values, errs):
        ax.text(v + e, yi, f" {v:.3g}", va="center", fontsize=8, color="#5a5e66")
    ax.set_yticks(y, labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_title(title, fontsize=10, loc="left")
    ax.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    return _save(fig, path)
