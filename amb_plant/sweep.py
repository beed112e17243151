"""Touchdown outcome map: the run's outcome and peak force over a grid of incidence angle beta and speed V."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .events import OUTCOMES
from .jsonio import dumps
from .params import Config, ParameterError
from .simulator import simulate


def parse_grid(text: str, name: str) -> list[float]:
    """``start:stop:step`` (stop included when on the grid) or a comma list, e.g. ``-180:180:15`` or ``0.1,0.2``."""
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            return [float(v) for v in np.arange(start, stop + step * 1e-9, step)]
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(f"--{name} {text!r}: allowed start:stop:step with step > 0, stop >= start, "
                             "or a comma-separated list") from None


def _point(values: dict) -> dict:
    s = simulate(Config(values)).summary()
    return {"beta_deg": values["initial.beta_deg"], "V_m_s": values["initial.speed"],
            **{k: s[k] for k in ("outcome", "peak_contact_force_N", "steady_contact_force_N", "contact_episodes",
                                 "phase_lag_deg", "max_displacement_m")}}


@dataclass
class SweepResult:
    """Points of the map (dicts with beta_deg, V_m_s, outcome, peak_contact_force_N, ...), possibly partial."""

    betas: list[float]
    speeds: list[float]
    points: list[dict] = field(default_factory=list)
    complete: bool = False

    def grid(self, key: str) -> np.ndarray:
        """(len(speeds), len(betas)) array of ``key`` (outcomes as their index in OUTCOMES); nan where missing."""
        out = np.full((len(self.speeds), len(self.betas)), np.nan)
        for p in self.points:
            v = OUTCOMES.index(p[key]) if key == "outcome" else p[key]
            out[self.speeds.index(p["V_m_s"]), self.betas.index(p["beta_deg"])] = v
        return out

    def save(self, out_dir: str | Path) -> tuple[Path, Path]:
        """Write sweep.json and sweep.png into ``out_dir``; returns their paths."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        js = out_dir / "sweep.json"
        pts = sorted(self.points, key=lambda p: (p["V_m_s"], p["beta_deg"]))
        js.write_text(dumps({"complete": self.complete, "beta_deg": self.betas, "V_m_s": self.speeds,
                             "points": pts}, indent=1))
        png = out_dir / "sweep.png"
        self.plot(png)
        return js, png

    def plot(self, path: str | Path) -> None:
        from matplotlib.colors import BoundaryNorm, ListedColormap

        from .plots import save, subplots

        fig, (ax_o, ax_f) = subplots(2, 1, figsize=(11, 2.2 + 1.2 * len(self.speeds)), sharex=True)
        extent = _extent(self.betas), _extent(self.speeds)
        cmap = ListedColormap(["#4caf50", "#2196f3", "#f44336", "#ff9800", "#9e9e9e"])  # OUTCOMES order
        img = ax_o.imshow(self.grid("outcome"), origin="lower", aspect="auto", cmap=cmap,
                          norm=BoundaryNorm(np.arange(-0.5, len(OUTCOMES)), cmap.N), extent=(*extent[0], *extent[1]))
        bar = fig.colorbar(img, ax=ax_o, ticks=range(len(OUTCOMES)))
        bar.ax.set_yticklabels(OUTCOMES)
        ax_o.set(ylabel="V [m/s]", title="Touchdown outcome at the end of the run")
        img = ax_f.imshow(self.grid("peak_contact_force_N") / 1e3, origin="lower", aspect="auto", cmap="magma",
                          extent=(*extent[0], *extent[1]))
        fig.colorbar(img, ax=ax_f, label="peak f_c [kN]")
        ax_f.set(xlabel="beta [deg]", ylabel="V [m/s]", title="Peak contact force")
        fig.tight_layout()
        save(fig, path)


def _extent(values: list[float]) -> tuple[float, float]:
    step = (values[-1] - values[0]) / (len(values) - 1) if len(values) > 1 else (0.2 * abs(values[0]) or 1.0)
    return values[0] - step / 2, values[-1] + step / 2


def sweep(cfg: Config, betas: list[float], speeds: list[float], jobs: int | None = None,
          progress: bool = True) -> SweepResult:
    """Run every (beta, V) point of the grid from ``cfg`` in ``jobs`` processes (default: all cores).

    Ctrl-C stops the sweep and returns the points finished so far (``complete`` False).
    """
    tasks = [{**cfg, "initial.beta_deg": b, "initial.speed": v} for v in speeds for b in betas]
    for task in tasks:
        Config(task)  # every grid point is validated before any work starts
    result = SweepResult(list(betas), list(speeds))
    with ProcessPoolExecutor(max_workers=jobs or os.cpu_count()) as pool:
        futures = [pool.submit(_point, t) for t in tasks]
        try:
            for fut in tqdm(as_completed(futures), total=len(futures), unit="run", desc="sweep", disable=not progress):
                result.points.append(fut.result())
            result.complete = True
        except KeyboardInterrupt:
            for fut in futures:
                fut.cancel()
    return result
