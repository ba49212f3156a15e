"""The picture of a yield study (``yield.png``): the distribution of what each success
criterion compares, with its threshold, and each scattered parameter against the criterion
margin it correlates with most, written with matplotlib's Agg canvas."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io.atomic import atomic_path

__all__ = ["plot_yield"]

_PASS, _FAIL = "C0", "C3"


def plot_yield(path: str | Path, criteria: Sequence[str],
               quantities: Sequence[Sequence[tuple[Sequence[float], float | None, str]]],
               success: Sequence[bool], inputs: Mapping[str, Sequence[float]],
               margins: Mapping[str, Sequence[float]], leading: Sequence[Mapping],
               title: str = "") -> Path:
    """Top row: per criterion, a histogram of the compared values of every completed sample
    (all elements of an ``all``/``any``), stacked by whether the sample succeeded, and the
    threshold as a dashed line. Bottom row: per parameter (in the order of ``leading``),
    its value against the margin of the criterion it correlates with most (> 0: holds),
    successes and failures in two colours (or against the measure it correlates with most,
    where that is a measure rather than a margin). Writes ``path`` atomically and returns it."""
    ok = np.asarray(success, dtype=bool)
    n_top, params = len(criteria), [r["parameter"] for r in leading]
    ncols = max(n_top, len(params), 1)
    fig = Figure(figsize=(3.6 * ncols, 6.4), dpi=130)
    FigureCanvasAgg(fig)
    for j, (text, rows) in enumerate(zip(criteria, quantities)):
        ax = fig.add_subplot(2, ncols, j + 1)
        good = [v for (values, _, _), s in zip(rows, ok) if s for v in values]
        bad = [v for (values, _, _), s in zip(rows, ok) if not s for v in values]
        everything = np.asarray(good + bad, dtype=float)
        everything = everything[np.isfinite(everything)]
        if everything.size:
            bins = np.histogram_bin_edges(everything, bins=min(20, max(5, everything.size // 2)))
            ax.hist([good, bad], bins=bins, stacked=True, color=[_PASS, _FAIL],
                    label=["sample succeeds", "sample fails"])
        threshold = next((t for _, t, _ in rows if t is not None), None)
        if threshold is not None:
            ax.axvline(threshold, color="k", ls="--", lw=1.2, label="threshold")
        ax.set_xlabel(rows[0][2] if rows else "", fontsize=8)
        ax.set_ylabel("count", fontsize=8)
        ax.set_title(text, fontsize=8)
        ax.tick_params(labelsize=7)
        if j == 0:
            ax.legend(fontsize=7)
    for j, row in enumerate(leading):
        name = row["parameter"]
        target = row["with"]
        if target == "success" or target is None:
            target = criteria[0] if criteria else None
        ax = fig.add_subplot(2, ncols, ncols + j + 1)
        x = np.asarray(inputs[name], dtype=float)
        y = np.asarray(margins.get(target, [np.nan] * len(x)), dtype=float)
        ax.plot(x[ok], y[ok], "o", color=_PASS, ms=4)
        ax.plot(x[~ok], y[~ok], "x", color=_FAIL, ms=5)
        if target in criteria:  # a margin: the criterion holds above 0
            ax.axhline(0.0, color="k", ls="--", lw=1.0)
        rho = row["rho"]
        ax.set_title(f"{name}" + ("" if rho is None else f"  (rho {rho:+.2f})"), fontsize=8)
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel(f"margin: {target}" if target in criteria else target, fontsize=7)
        ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return Path(path)
