"""Eight-pole differential magnetic bearing force law, paper eq 6, one axis.

    f_m = -(k_m / k_f) tanh( k_f [ (V_0 + V_c)^2 / (c_m + z)^2 - (V_0 - V_c)^2 / (c_m - z)^2 ] )

f_m in N, z in m (rotor displacement on the axis), V_c and V_0 in V, k_m in N m^2/V^2, k_f in m^2/V^2;
k_m / k_f is the saturation force. A positive V_c pushes the rotor towards -z.

Two guards make the law usable in a simulation: the amplifier cannot exceed its reference, so
|V_c| <= V_0 (beyond that the law would reverse its sign), and |z| is held below 0.999 c_m where
the law is singular; at that gap the tanh is saturated anyway, so the guard changes no force.

Linearised about z = 0, V_c = 0 (the expansion is in docs/linearisation.md):

    f_m ~= -k_v V_c + k_s z,   k_v = 4 k_m V_0 / c_m^2 [N/V],   k_s = 4 k_m V_0^2 / c_m^3 [N/m]
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit

Z_GUARD = 0.999


@njit(cache=True)
def amb_force(z: float, v_c: float, c_m: float, k_m: float, k_f: float, v_0: float) -> float:
    """Eq 6 force [N] on the rotor along one axis, with |V_c| clamped to V_0 and |z| < c_m."""
    return saturated_force(z, v_c, c_m, k_m / k_f, k_f, v_0)


@njit(cache=True, inline="always")
def saturated_force(z: float, v_c: float, c_m: float, f_sat: float, k_f: float, v_0: float) -> float:
    """amb_force given the saturation force f_sat = k_m / k_f [N] (the kernel keeps it, dividing once)."""
    v = min(max(v_c, -v_0), v_0)
    zl = Z_GUARD * c_m
    zz = min(max(z, -zl), zl)
    gaps = c_m * c_m - zz * zz   # the bracket over one denominator: (c_m + z)^2 (c_m - z)^2
    bracket = 4.0 * (v * c_m - v_0 * zz) * (v_0 * c_m - v * zz) / (gaps * gaps)
    return -f_sat * math.tanh(k_f * bracket)


class Linearised(NamedTuple):
    """Small-signal AMB constants at the centre: force/voltage k_v [N/V], negative stiffness k_s [N/m]."""

    k_v: float
    k_s: float
    saturation_force: float


def linearise(c_m: float, k_m: float, k_f: float, v_0: float) -> Linearised:
    """Analytic linearisation of eq 6 about z = 0, V_c = 0 (see module doc)."""
    return Linearised(4.0 * k_m * v_0 / c_m**2, 4.0 * k_m * v_0**2 / c_m**3, k_m / k_f)


def linearise_config(cfg) -> Linearised:
    """linearise at an amb_plant Config's c_m, amb.k_m, amb.k_f and amb.bias_voltage."""
    return linearise(cfg["c_m"], cfg["amb.k_m"], cfg["amb.k_f"], cfg["amb.bias_voltage"])
