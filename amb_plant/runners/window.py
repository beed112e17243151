"""Decimated outputs: one message per window of N ticks, for the window's first tick, carrying the
largest peak force and the mean contact share over the window (so no contact is missed by decimation).
Windows start at multiples of N (and at the first tick of a run) and may span chunks.
"""

from __future__ import annotations

from typing import Iterator, NamedTuple

import numpy as np

from .. import layout as L


class Window(NamedTuple):
    """A finished window: its first tick, that tick's record row, peak force [N], mean contact share, and
    what the sensors reported at that tick (x, y [m]) when given."""

    first: int
    row: np.ndarray
    peak: float
    share: float
    seen: tuple[float, float] | None = None


class Windows:
    """Gathers record rows into windows of ``every`` ticks; a run of ``n`` ticks closes its last window."""

    def __init__(self, every: int, n: int):
        self.every, self.n = every, n
        self._open: list | None = None      # first tick, its row, peak, share sum, ticks, sensor reading

    def add(self, k: int, row: np.ndarray) -> Window | None:
        """Tick k's finished row; the window it completes, if any (every = 1: always, without a copy)."""
        peak, share = float(row[L.R_FPEAK]), float(row[L.R_CONTACT])
        if self.every == 1:
            return Window(k, row, peak, share)
        w = self._open
        if w is None or k % self.every == 0:      # scalar bookkeeping: a real-time tick cannot afford numpy's
            w = self._open = [k, row.copy(), peak, share, 1, None]
        else:
            w[2], w[3], w[4] = max(w[2], peak), w[3] + share, w[4] + 1
        if k + 1 - w[0] >= self.every or k + 1 >= self.n:
            self._open = None
            return Window(w[0], w[1], w[2], w[3] / w[4])
        return None

    def add_rows(self, k0: int, rows: np.ndarray, seen: np.ndarray | None = None) -> Iterator[Window]:
        """Finished rows of ticks k0, k0 + 1, ... (and the sensor readings, rows of x, y, if given);
        yields the windows they complete."""
        dec, j, m = self.every, 0, len(rows)
        while j < m:
            k = k0 + j
            if self._open is None or k % dec == 0:
                self._open = [k, rows[j].copy(), 0.0, 0.0, 0, None if seen is None else (seen[j, 0], seen[j, 1])]
            w = self._open
            end = min(m, j + dec - (k - w[0]))
            seg = rows[j:end]
            w[2] = max(w[2], float(seg[:, L.R_FPEAK].max()))
            w[3] += float(seg[:, L.R_CONTACT].sum())
            w[4] += len(seg)
            j = end
            if k0 + end - w[0] >= dec or k0 + end >= self.n:
                self._open = None
                yield Window(w[0], w[1], w[2], w[3] / w[4], w[5])
