"""Wall-clock timing of a real-time run, without ROS: tick lateness, command age, and what they mean.

A real-time tick k is due at t0 + (k - k0) / rate, where (t0, k0) are taken when the loop is ready
(and again on resume), so start-up is not counted. Per tick the loop records its lateness (start - due
[s]) and the age of the command it applied (k minus the sample that command answers [ticks]; none
before the first command). ``TickTiming`` keeps the last ``capacity`` ticks, summarises them for the
run's summary (``summary``) and for each diagnostics period (``window``), and ``assess`` turns a
window into a /diagnostics level against documented thresholds:

- ERROR: the loop cannot keep up: over the window it ran fewer than ``KEEP_UP`` x rate ticks per
  second of wall time, so its lateness grows without bound;
- WARN: more than ``Thresholds.late_share`` of the window's ticks started over one period late, or
  the command age's p99 exceeds ``Thresholds.command_age_ticks`` (more than 1 % of the window's
  commands are older: TickTiming counts them against its ``age_limit``);
- OK otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CAPACITY = 2**20   # ticks kept (105 s at 10 kHz): summary statistics are over the last this many ticks
KEEP_UP = 0.9      # a window below this share of the nominal tick rate means the loop cannot keep up
OLD_SHARE = 0.01   # more than this share of a window's commands above the age limit: its p99 is above it
KEYS = ("lateness_p50_s", "lateness_p99_s", "lateness_max_s", "late_share", "command_age_p50_ticks",
        "command_age_p99_ticks")


@dataclass(frozen=True)
class Thresholds:
    """/diagnostics WARN limits: share of ticks more than one period late; command age p99 [ticks]."""

    late_share: float = 0.01
    command_age_ticks: float = 10.0


class TickTiming:
    """Per-tick lateness [s] and applied command age [ticks] of the last ``capacity`` ticks, and counters
    of the current diagnostics window: late ticks, the largest lateness and command age, and the ticks
    whose command was older than ``age_limit`` [ticks] (/diagnostics WARN) or than ``delay`` [ticks]
    (the controller's designed delay). Counters, not quantiles, because a window's report must fit
    between two ticks: here, with the caches cold after 10 000 ticks of busy-waiting, one numpy call
    costs about 100 us, the period of a tick."""

    def __init__(self, rate_hz: float, capacity: int = CAPACITY, age_limit: float = 10.0, delay: int = 1):
        self.rate = rate_hz
        self.period = 1.0 / rate_hz
        self.age_limit, self.delay = age_limit, delay
        self.lateness = np.full(capacity, np.nan)
        self.age = np.full(capacity, np.nan)
        self.count = 0            # ticks timed since the run started
        self._window_start = (0, 0.0)
        self._new_window()

    def _new_window(self) -> None:
        self._late = self._old = self._beyond = self._aged = 0
        self._max = 0.0
        self._max_age = 0

    def tick(self, lateness: float, age: int | None) -> None:
        """Record one tick: its lateness [s] and the age of the command it applied [ticks] (None: none)."""
        i = self.count % len(self.lateness)
        self.lateness[i] = lateness
        self.count += 1
        if lateness > self.period:
            self._late += 1
        if lateness > self._max:
            self._max = lateness
        if age is None:
            self.age[i] = math.nan
            return
        self.age[i] = age
        self._aged += 1
        if age > self._max_age:
            self._max_age = age
        if age > self.delay:
            self._beyond += 1
            if age > self.age_limit:
                self._old += 1

    def _last(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """The last m ticks' lateness and age (two slices of the ring)."""
        m = min(m, self.count, len(self.lateness))
        end = self.count % len(self.lateness)
        if m <= end:
            return self.lateness[end - m:end], self.age[end - m:end]
        return (np.concatenate((self.lateness[end - m:], self.lateness[:end])),
                np.concatenate((self.age[end - m:], self.age[:end])))

    def summary(self) -> dict:
        """Statistics over the last ``capacity`` ticks (keys as in the module doc; None where undefined)."""
        late, age = self._last(self.count)
        age = age[np.isfinite(age)]
        out: dict = dict.fromkeys(KEYS)
        if len(late):
            p50, p99 = _quantiles(late)
            out.update(lateness_p50_s=p50, lateness_p99_s=p99, lateness_max_s=float(late.max()),
                       late_share=float(np.count_nonzero(late > self.period) / len(late)))
        if len(age):
            out["command_age_p50_ticks"], out["command_age_p99_ticks"] = _quantiles(age)
        return out

    def window(self, wall: float) -> dict:
        """The ticks since the previous call (``ticks``) and their rate ``ticks_per_s`` over the wall time
        [s] elapsed between the calls (``wall``: the run's wall clock now); ``late_share``,
        ``lateness_max_s``, ``command_age_max_ticks``, and the shares of the ticks that applied a command
        older than age_limit (``old_command_share``) or than the designed delay (``beyond_delay_share``);
        None where there were no ticks or no commands."""
        count0, wall0 = self._window_start
        self._window_start = (self.count, wall)
        m, aged = self.count - count0, self._aged
        out = {"ticks": m, "ticks_per_s": m / (wall - wall0) if wall > wall0 else None,
               "late_share": self._late / m if m else None, "lateness_max_s": self._max if m else None,
               "command_age_max_ticks": self._max_age if aged else None,
               "old_command_share": self._old / aged if aged else None,
               "beyond_delay_share": self._beyond / aged if aged else None}
        self._new_window()
        return out


def _quantiles(x: np.ndarray) -> tuple[float, float]:
    """The 50 % and 99 % quantiles (linear interpolation, as numpy's default) from one sort: np.percentile
    itself costs 150-300 us of overhead here, more than a tick."""
    v = np.sort(x)
    out = []
    for q in (0.5, 0.99):
        pos = q * (len(v) - 1)
        i = int(pos)
        out.append(float(v[i] + (v[min(i + 1, len(v) - 1)] - v[i]) * (pos - i)))
    return out[0], out[1]


def assess(window: dict, rate_hz: float, limits: Thresholds) -> tuple[str, str]:
    """The level ("OK", "WARN", "ERROR") of a ``TickTiming.window`` and why (module doc)."""
    if window.get("ticks") and window["ticks_per_s"] is not None and window["ticks_per_s"] < KEEP_UP * rate_hz:
        return "ERROR", (f"cannot keep up: {window['ticks_per_s']:.0f} ticks/s of {rate_hz:g} "
                         f"(below {KEEP_UP:g} x): lateness grows")
    reasons = []
    if window.get("late_share") is not None and window["late_share"] > limits.late_share:
        reasons.append(f"{100 * window['late_share']:.2g} % of ticks late (limit {100 * limits.late_share:g} %)")
    old = window.get("old_command_share")
    if old is not None and old > OLD_SHARE:
        reasons.append(f"command age above {limits.command_age_ticks:g} ticks on {100 * old:.2g} % of ticks "
                       f"(p99 above the limit)")
    return ("WARN", "; ".join(reasons)) if reasons else ("OK", "")
