"""Synchronously rotating frame (eq 9) and the synchronous response vector.

With z = x + i y, eq 9 is u + i v = z exp(-i Omega t): a synchronous orbit is a fixed point (u, v).
The unbalance vector sits at angle phi in that frame; the phase lag of the response is how far the
synchronous vector trails it in the direction of spin, sign(Omega) (phi - arg(u + i v)), in [0, 360) deg:
a mirror image of a run (y -> -y, so Omega, phi, beta -> -Omega, -phi, -beta) has the same lag.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


def to_rotating(t: np.ndarray, x: np.ndarray, y: np.ndarray, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq 9: (u, v) [m] of fixed-frame (x, y) [m] at times t [s] for rotor speed omega [rad/s]."""
    c, s = np.cos(omega * t), np.sin(omega * t)
    return c * x + s * y, -s * x + c * y


class SyncVector(NamedTuple):
    """Synchronous response over a window: u, v [m], amplitude [m], phase lag behind unbalance [deg]."""

    u: float
    v: float
    amplitude: float
    phase_lag_deg: float


def synchronous_vector(t, x, y, omega: float, phi: float) -> SyncVector:
    """Mean rotating-frame position over the samples given (the synchronous harmonic of the orbit)."""
    u, v = to_rotating(np.asarray(t), np.asarray(x), np.asarray(y), omega)
    um, vm = float(np.mean(u)), float(np.mean(v))
    return SyncVector(um, vm, math.hypot(um, vm), phase_lag_deg(phi, math.atan2(vm, um), omega))


def phase_lag_deg(phi: float, angle: float, omega: float = 1.0) -> float:
    """Lag [deg, in [0, 360)] of a rotating-frame vector at ``angle`` [rad] behind the unbalance at ``phi``
    [rad], measured in the direction of spin: counter-clockwise for a rotor speed omega >= 0, clockwise for
    omega < 0 [rad/s; only its sign counts; the default is a positive speed]."""
    lag = phi - angle if omega >= 0.0 else angle - phi
    return float(math.degrees(lag) % 360.0)
