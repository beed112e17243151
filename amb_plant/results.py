"""SimResult: the time series of a run, its summary in the JSON keys of ``amb sim``, and its figures."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import kernel as K
from .events import classify, episodes_as_dicts
from .frames import synchronous_vector
from .params import Config
from .plots import save, touchdown_figure


@dataclass
class SimResult:
    """A finished (or interrupted) run: ``rec`` has one row per tick, columns ``kernel.REC_COLUMNS``."""

    cfg: Config
    rec: np.ndarray
    episodes: np.ndarray
    episode_count: int
    in_contact_at_end: bool
    wall_time_s: float

    def __getitem__(self, column: str) -> np.ndarray:
        """A record column by name: t [s], x_r, y_r, x_b, y_b [m], vx_r, vy_r, vx_b, vy_b [m/s], f_c, f_peak [N],
        v_cx, v_cy [V], contact [share of the tick]."""
        return self.rec[:, K.REC_COLUMNS.index(column)]

    @property
    def ticks(self) -> int:
        return len(self.rec)

    @property
    def sim_time_s(self) -> float:
        return self.ticks / self.cfg["sim.rate_hz"]

    def end_window(self) -> np.ndarray:
        """Mask of the ticks in the last ``sim.window`` seconds."""
        t = self["t"]
        return t >= t[-1] - self.cfg["sim.window"] + 0.5 / self.cfg["sim.rate_hz"]

    def outcome(self) -> str:
        w = self.end_window()
        return classify(self["contact"][w], self["x_r"][w] - self["x_b"][w], self["y_r"][w] - self["y_b"][w],
                        1.0 / self.cfg["sim.rate_hz"], self.cfg["Omega"])

    def summary(self) -> dict:
        """The run's figures of merit (SI units in the key names)."""
        w = self.end_window()
        sv = synchronous_vector(self["t"][w], self["x_r"][w], self["y_r"][w], self.cfg["Omega"], self.cfg["phi"])
        wall = self.wall_time_s
        return {
            "peak_contact_force_N": float(np.max(self["f_peak"])),
            "steady_contact_force_N": float(np.mean(self["f_c"][w])),
            "contact_episodes": self.episode_count,
            "in_contact_at_end": self.in_contact_at_end,
            "outcome": self.outcome(),
            "phase_lag_deg": sv.phase_lag_deg,
            "orbit_radius_m": float(np.mean(np.hypot(self["x_r"][w], self["y_r"][w]))),
            "sync_amplitude_m": sv.amplitude,
            "max_displacement_m": float(np.max(np.hypot(self["x_r"], self["y_r"]))),
            "ticks": self.ticks,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": wall,
            "realtime_factor": self.sim_time_s / wall if wall > 0 else math.inf,
        }

    def episode_list(self) -> list[dict]:
        return episodes_as_dicts(self.episodes)

    def plot(self, path: str | Path | None = None, title: str = ""):
        """Figure 2/3 panels; saved to ``path`` (PNG) if given, else returned."""
        c = self.cfg
        fig = touchdown_figure(self["t"], self["x_r"], self["y_r"], self["f_c"], omega=c["Omega"], phi=c["phi"],
                               eccentricity=c["e"], c_r=c["c_r"], c_m=c["c_m"], window=c["sim.window"], title=title)
        if path is None:
            return fig
        save(fig, path)
        return None

    def save(self, path: str | Path) -> None:
        """Time series to ``.npz`` (columns as arrays, plus episodes) or ``.csv`` (header row, SI units)."""
        path = Path(path)
        if path.suffix == ".csv":
            np.savetxt(path, self.rec, delimiter=",", header=",".join(K.REC_COLUMNS), comments="")
        elif path.suffix == ".npz":
            np.savez_compressed(path, episodes=self.episodes, **{n: self[n] for n in K.REC_COLUMNS})
        else:
            raise ValueError(f"--out {str(path)!r}: allowed suffixes .npz, .csv")
