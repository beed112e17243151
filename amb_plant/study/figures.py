"""A study's figures: one probability map per outcome, and the peak-force quantile maps.

Two axes: maps over (first axis, second axis), colour the probability, cells hatched where the Wilson
95 % interval is wider than stats.WIDE. One axis: the probability against it with its interval as a band.
No axis: one bar per event with its interval. Built without pyplot (amb_plant.plots).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .spec import StudySpec, label
from .stats import EVENTS, QUANTILES, WIDE, grid_of


def drawable(spec: StudySpec) -> bool:
    return len(spec.axes) <= 2


def _edges(values: Sequence[float]) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        half = 0.1 * abs(v[0]) or 0.5
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _axis_label(key: str) -> str:
    from ..params import resolve

    unit = resolve(key).unit
    return f"{label(key)} [{unit}]" if unit else label(key)


Mark = dict[str, float]  # a point to mark on every map: a value for each of the two axes (schema keys)


def _panels(spec: StudySpec, cells: list[dict[str, Any]], values: list[tuple[str, Any, Any, str]],
            path: Path, cbar: str, vmax: float | None, note: str = "", marks: Sequence[Mark] = ()) -> None:
    """values: (title, value(cell), interval(cell) -> (low, high) or None, colour map) per panel; marks: points
    drawn as white rings on the maps (two axes only)."""
    from ..plots import save, subplots

    n = len(values)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = subplots(rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, (title, value, interval, cmap) in zip(axes.flat, values):
        z = grid_of(spec, cells, value)
        lo = hi = None
        if interval is not None:
            lo, hi = (grid_of(spec, cells, lambda c, k=k, f=interval: f(c)[k]) for k in (0, 1))
        if len(spec.axes) == 2:
            (kx, vx), (ky, vy) = spec.axes
            ex, ey = _edges(vx), _edges(vy)
            mesh = ax.pcolormesh(ex, ey, z.T, cmap=cmap, vmin=0.0, vmax=vmax, shading="flat")
            fig.colorbar(mesh, ax=ax, label=cbar)
            if lo is not None and hi is not None:
                from matplotlib.patches import Rectangle

                for i, j in zip(*np.nonzero(hi - lo > WIDE)):
                    ax.add_patch(Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j], fill=False,
                                           hatch="///", edgecolor="white", linewidth=0.0))
            for m in marks:
                ax.plot(m[kx], m[ky], "o", ms=9, mfc="none", mec="white", mew=2)
            ax.set(xlabel=_axis_label(kx), ylabel=_axis_label(ky))
        elif len(spec.axes) == 1:
            (kx, vx), = spec.axes
            ax.plot(vx, z, "o-")
            if lo is not None and hi is not None:
                ax.fill_between(vx, lo, hi, alpha=0.3, label="95 % interval")
                ax.legend(loc="best")
            ax.set(xlabel=_axis_label(kx), ylabel=cbar, ylim=(0, vmax) if vmax else None)
        else:
            err = None if lo is None or hi is None else np.array([z - lo, hi - z])
            ax.bar([0], z, yerr=err, color="C0", capsize=8)
            ax.set(xticks=[], ylabel=cbar, ylim=(0, vmax) if vmax else None)
        ax.set_title(title)
    if note:
        fig.suptitle(note)
    fig.tight_layout()
    save(fig, path)


def probability_figure(spec: StudySpec, cells: list[dict[str, Any]], path: Path, marks: Sequence[Mark] = ()) -> None:
    """One panel per event seen in any cell: P(event), hatched / banded by its Wilson interval when inputs
    are varied."""
    seen = [e for e in EVENTS if any(c["events"][e]["count"] for c in cells)] or [EVENTS[0]]
    sampled = bool(spec.vary)  # nothing varied: each cell is one deterministic run, no interval to show
    panels = []
    for e in seen:
        def p(c, e=e):
            return c["events"][e]["p"]

        def interval(c, e=e):
            return c["events"][e]["ci_low"], c["events"][e]["ci_high"]

        panels.append((f"P({e})", p, interval if sampled else None, "viridis"))
    note = f"{spec.samples} samples per cell ({spec.sampler})"
    invalid = sum(c["invalid"] for c in cells)
    if invalid:
        note += f"; {invalid} invalid samples left out"
    if sampled:
        note += (f"; hatched: 95 % Wilson interval wider than {WIDE:g}" if len(spec.axes) == 2
                 else "; band: 95 % Wilson interval")
    _panels(spec, cells, panels, path, "probability", 1.0, note, marks)


def peak_force_figure(spec: StudySpec, cells: list[dict[str, Any]], path: Path, marks: Sequence[Mark] = ()) -> None:
    """The p5, p50 and p95 of the peak contact force per cell [kN], over the runs that did not diverge (the
    title says how many did)."""
    panels = [(f"peak contact force, p{q}", lambda c, q=q: None if c["peak_force_N"][f"p{q}"] is None
               else c["peak_force_N"][f"p{q}"] / 1e3, None, "magma") for q in QUANTILES]
    diverged = sum(c["quantile_diverged_left_out"] for c in cells)
    note = f"{diverged} diverged runs left out (their peaks are not touchdowns)" if diverged else ""
    _panels(spec, cells, panels, path, "kN", None, note, marks)
