"""Hertzian line contact between rotor and auxiliary bearing, paper eqs 1-5.

All lengths in m, forces in N, moduli in Pa. The force/penetration law (3) is implicit in f_c because
the half-length a depends on f_c (1). Writing y = f_c / B with B = pi E* l_b R_r R_b / R* turns (3) into

    y (2/3 - ln y) = d,     d = pi E* l_b (dr - c_r) / B,

monotone increasing for y < exp(-1/3). It is solved for t = ln y, where it reads
F(t) = t + ln(2/3 - t) - ln d = 0 with F increasing and concave, so every Newton iterate after the first
lies below the root and the sequence rises monotonically to it (no safeguard needed). A cubic Hermite
table of the root against ln d gives the start, and one Newton step polishes it to round-off. Beyond
y = Y_CAP (f_c = 0.1 B, 181 kN for the case study, four times the paper's largest peak) the law
is continued along its tangent, so that a wild state cannot reach the non-monotone branch.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

Y_CAP = 0.1
_D_CAP = Y_CAP * (2.0 / 3.0 - math.log(Y_CAP))
_T_CAP = math.log(Y_CAP)


class Hertz(NamedTuple):
    """Derived contact constants: R* [m], E* [Pa], A = pi E* l_b [N/m], B [N] (see module doc)."""

    r_star: float
    e_star: float
    a_coef: float
    b_coef: float


def hertz_constants(R_r: float, R_b: float, l_b: float, c_r: float,
                    E_r: float, E_b: float, nu_r: float, nu_b: float) -> Hertz:
    """Eq 2: effective radius R* = R_b (R_b - c_r) / c_r and modulus 1/E* = sum (1 - nu^2)/E."""
    r_star = R_b * (R_b - c_r) / c_r
    e_star = 1.0 / ((1.0 - nu_r**2) / E_r + (1.0 - nu_b**2) / E_b)
    a_coef = math.pi * e_star * l_b
    return Hertz(r_star, e_star, a_coef, R_r * R_b * a_coef / r_star)


def hertz_of(cfg) -> Hertz:
    """hertz_constants for the rotor and bearing data of an amb_plant Config."""
    return hertz_constants(cfg["R_r"], cfg["R_b"], cfg["l_b"], cfg["c_r"], cfg["E_r"], cfg["E_b"], cfg["nu_r"],
                           cfg["nu_b"])


@njit(cache=True)
def penetration(f_c: float, a_coef: float, b_coef: float) -> float:
    """Eq 3 forwards: dr - c_r [m] for a normal force f_c [N] (tangent continuation beyond the cap)."""
    if f_c <= 0.0:
        return 0.0
    y = f_c / b_coef
    if y > Y_CAP:
        slope = (-_T_CAP - 1.0 / 3.0) / a_coef
        return _D_CAP * b_coef / a_coef + slope * (f_c - Y_CAP * b_coef)
    return f_c / a_coef * (2.0 / 3.0 - math.log(y))


def _root_table(l_lo: float, l_hi: float, n: int) -> np.ndarray:
    """g(L) = t - L and dg/dL = 1/(s - 1), s = 2/3 - t, at n points of L = ln d, solved to round-off."""
    ln_d = np.linspace(l_lo, l_hi, n)
    t = ln_d - np.log(2.0 / 3.0 - ln_d)
    for _ in range(8):
        s = 2.0 / 3.0 - t
        t = t - (t + np.log(s) - ln_d) / (1.0 - 1.0 / s)
    return np.stack([t - ln_d, 1.0 / (2.0 / 3.0 - t - 1.0)], axis=1)


# Cubic Hermite table of the root over the working range; one Newton step after it leaves an error of
# about 0.01 x (1e-10)^2, far below round-off. Outside the table two fixed-point steps start Newton.
_L_LO, _L_HI, _L_N = -60.0, math.log(_D_CAP), 2049
_L_STEP = (_L_HI - _L_LO) / (_L_N - 1)
_TABLE = _root_table(_L_LO, _L_HI, _L_N)


@njit(cache=True)
def contact_force(pen: float, a_coef: float, b_coef: float) -> float:
    """Eq 3 inverted: normal force f_c [N] for a penetration pen = dr - c_r [m]; 0 when pen <= 0."""
    if pen <= 0.0:
        return 0.0
    d = a_coef * pen / b_coef
    if d >= _D_CAP:
        return b_coef * (Y_CAP + (d - _D_CAP) / (-_T_CAP - 1.0 / 3.0))
    ln_d = math.log(d)
    x = (ln_d - _L_LO) / _L_STEP
    if x >= 0.0:
        i = min(int(x), _L_N - 2)
        u = x - i
        g0, d0, g1, d1 = _TABLE[i, 0], _TABLE[i, 1] * _L_STEP, _TABLE[i + 1, 0], _TABLE[i + 1, 1] * _L_STEP
        u2 = u * u
        u3 = u2 * u
        t = ln_d + ((2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * d0 + (3 * u2 - 2 * u3) * g1 + (u3 - u2) * d1)
        n_newton = 1
    else:
        t = ln_d - math.log(2.0 / 3.0 - ln_d)
        t = ln_d - math.log(2.0 / 3.0 - t)
        n_newton = 3
    for _ in range(n_newton):
        s = 2.0 / 3.0 - t
        t -= (t + math.log(s) - ln_d) / (1.0 - 1.0 / s)
    return b_coef * math.exp(t)


def half_length(f_c: float | np.ndarray, h: Hertz, l_b: float) -> float | np.ndarray:
    """Eq 1: contact zone half-length a = sqrt(4 R* f_c / (pi E* l_b)) [m]."""
    return np.sqrt(4.0 * h.r_star * np.asarray(f_c) / (math.pi * h.e_star * l_b))


def pressure(s: np.ndarray, a: float, h: Hertz) -> np.ndarray:
    """Eq 4: contact pressure p(s) = E*/(2 R*) sqrt(a^2 - s^2) [Pa] over -a <= s <= a (0 outside)."""
    s = np.asarray(s, dtype=float)
    return h.e_star / (2.0 * h.r_star) * np.sqrt(np.clip(a * a - s * s, 0.0, None))


def heat_flux(s: np.ndarray, a: float, h: Hertz, mu: float, R_r: float, omega_c: float) -> np.ndarray:
    """Eq 5: frictional heat flux q(s) = mu p(s) R_r omega_c [W/m^2]."""
    return mu * pressure(s, a, h) * R_r * abs(omega_c)
