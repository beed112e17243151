"""Hertzian line contact between rotor and auxiliary bearing, paper eqs 1-5.

All lengths in m, forces in N, moduli in Pa. The force/penetration law (3) is implicit in f_c because
the half-length a depends on f_c (1). Writing y = f_c / B with B = pi E* l_b R_r R_b / R* turns (3) into

    y (2/3 - ln y) = d,     d = pi E* l_b (dr - c_r) / B,

whose slope in y is -1/3 - ln y: the penetration rises with the force up to the turning point
y = Y_TURN = exp(-1/3) (f_c = 0.7165 B, 1.299 MN for the case study, 29 times the paper's largest peak),
where d = D_TURN = exp(-1/3) too, and falls beyond it. Eq 3 is solved as written over the whole monotone
range 0 < d < D_TURN, for t = ln y, where it reads F(t) = t + ln(2/3 - t) - ln d = 0, F increasing and
concave:

- below y = Y_SPLIT = 0.1 (d < D_SPLIT), the root directly, as q = y / d = exp(t) / d: a polynomial of
  degree 7 per sixteenth of each binary octave of d (d = m 2^e, math.frexp, the polynomial in m), fitted
  to the root solved in extended precision, is within 0.5e-16 of it (a table of 88 kB), so that f_c = B d q
  is within round-off (3.2e-16 relative, the largest over 2e5 random d) with no transcendental function
  but frexp; below the table (d < 2^-87) a fixed-point start and Newton steps on y (2/3 - ln y) = d;
- from there to the turning point F' = w / (1 + w), w = -1/3 - t, vanishes, and the root has a square-root
  branch in ln d. It is tabulated as w against r = sqrt(2 (-1/3 - ln d)), smooth through the turning point
  (w - ln(1 + w) = r^2 / 2, w = r + r^2/3 + ... near r = 0), and one Newton step on
  sqrt(2 (w - ln(1 + w))) = r, whose slope tends to 1 there, polishes it.

The inversion is ill-conditioned near the turning point, intrinsically: a relative change eps of the
penetration moves the force by eps (1 + w) / w, and at the turning point itself by sqrt(2 eps). Beyond
it (d >= D_TURN) eq 3 has no monotone solution (its tangent there is vertical in f_c against dr - c_r),
so the law is continued along the secant through the origin and the turning point, f_c = pi E* l_b
(dr - c_r), continuous in value, increasing, and flagged where a run goes there (results.validity_flags).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

Y_TURN = math.exp(-1.0 / 3.0)  # y = f_c / B where d(dr - c_r)/d f_c = 0: the end of eq 3's monotone range
D_TURN = Y_TURN                 # d there: Y_TURN (2/3 - ln Y_TURN) = Y_TURN (2/3 + 1/3)
Y_SPLIT = 0.1                   # y where the table in ln d hands over to the one in r (module doc)
_D_SPLIT = Y_SPLIT * (2.0 / 3.0 - math.log(Y_SPLIT))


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
    """Eq 3 forwards: dr - c_r [m] for a normal force f_c [N]; beyond the turning point (f_c > Y_TURN B) the
    secant continuation f_c / (pi E* l_b) of contact_force (module doc)."""
    if f_c <= 0.0:
        return 0.0
    y = f_c / b_coef
    if y > Y_TURN:
        return f_c / a_coef
    return f_c / a_coef * (2.0 / 3.0 - math.log(y))


def _q_exact(d: np.ndarray) -> np.ndarray:
    """q = y / d for the root of y (2/3 - ln y) = d below the turn, by Newton on t = ln y: to round-off in
    double, then twice more in long double."""
    ln_d = np.log(d)
    t = ln_d - np.log(2.0 / 3.0 - ln_d)
    for _ in range(6):
        t = t - (t + np.log(2.0 / 3.0 - t) - ln_d) / (1.0 - 1.0 / (2.0 / 3.0 - t))
    ln_d, t, two_thirds = np.log(d.astype(np.longdouble)), t.astype(np.longdouble), np.longdouble(2) / 3
    for _ in range(2):
        t = t - (t + np.log(two_thirds - t) - ln_d) / (1 - 1 / (two_thirds - t))
    return np.exp(t - ln_d)


def _octave_table(e_lo: int, e_hi: int, k: int, degree: int, nodes: int = 10) -> np.ndarray:
    """Per interval m in [1/2 + j / 2k, 1/2 + (j + 1) / 2k) of each octave d = m 2^e, e_lo <= e <= e_hi
    (row (e - e_lo) k + j), the coefficients c_0 .. c_degree of q(d) = sum c_i u^i, u = 2k m - k - j in [0, 1):
    c_0 = q at u = 0 (rounded once), the others least-squares on the differences at Chebyshev nodes."""
    u = 0.5 - 0.5 * np.cos(np.pi * (np.arange(nodes) + 0.5) / nodes)
    e = np.arange(e_lo, e_hi + 1)
    m0 = 0.5 + np.arange(k) / (2.0 * k)
    q0 = _q_exact(np.ldexp(m0, e[:, None]))
    q = _q_exact(np.ldexp(m0[None, :, None] + u / (2.0 * k), e[:, None, None]))
    diff = (q - q0[:, :, None]).astype(float).reshape(-1, nodes)
    coef = np.linalg.lstsq(np.vander(u, degree + 1, increasing=True)[:, 1:], diff.T, rcond=None)[0]
    return np.concatenate([q0.astype(float).reshape(-1, 1), coef.T], axis=1)


def _turn_table(r_hi: float, n: int) -> np.ndarray:
    """w = -1/3 - t and dw/dr = r (1 + w) / w (1 at r = 0) at n points of r = sqrt(2 (-1/3 - ln d)) in
    [0, r_hi], w solved from w - ln(1 + w) = r^2 / 2 by Newton from above (convex: monotone, to round-off)."""
    r = np.linspace(0.0, r_hi, n)
    w = r + r * r  # above the root: w - ln(1 + w) > r^2 / 2 there
    for _ in range(60):
        pos = w > 0.0
        step = (w - np.log1p(w) - 0.5 * r * r) * (1.0 + w) / np.where(pos, w, 1.0)
        w = np.where(pos, w - step, 0.0)
    slope = np.where(r > 0.0, r * (1.0 + w) / np.where(w > 0.0, w, 1.0), 1.0)
    return np.stack([w, slope], axis=1)


# The root below Y_SPLIT by octave of d (module doc): octaves 2^-87 <= d < 1/2 (D_SPLIT lies in the last),
# 16 intervals each, degree 7
_E_LO, _E_HI, _K, _DEG = -86, -1, 16, 7
_OCTAVES = _octave_table(_E_LO, _E_HI, _K, _DEG)
# From Y_SPLIT to the turning point, in r: the table alone is within 4e-15 of the root, the Newton step
# leaves round-off (relative to the conditioning, module doc).
_R_HI, _R_N = math.sqrt(2.0 * (-1.0 / 3.0 - math.log(_D_SPLIT))), 513
_R_STEP = _R_HI / (_R_N - 1)
_TURN = _turn_table(_R_HI, _R_N)


@njit(cache=True)
def _upper_root(d: float) -> float:
    """y for d in [D_SPLIT, D_TURN) by the table in r plus one Newton step; d itself beyond (the secant)."""
    if not d < D_TURN:
        return d
    r = math.sqrt(2.0 * max(-1.0 / 3.0 - math.log(d), 0.0))
    x = r / _R_STEP
    i = min(int(x), _R_N - 2)
    u = x - i
    g0, d0, g1, d1 = _TURN[i, 0], _TURN[i, 1] * _R_STEP, _TURN[i + 1, 0], _TURN[i + 1, 1] * _R_STEP
    u2 = u * u
    u3 = u2 * u
    w = (2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * d0 + (3 * u2 - 2 * u3) * g1 + (u3 - u2) * d1
    if w > 0.0:
        rho = math.sqrt(2.0 * (w - math.log1p(w)))
        w = max(w - (rho - r) * (1.0 + w) * rho / w, 0.0)
    return math.exp(-1.0 / 3.0 - w)


@njit(cache=True)
def contact_force(pen: float, a_coef: float, b_coef: float) -> float:
    """Eq 3 inverted: normal force f_c [N] for a penetration pen = dr - c_r [m]; 0 when pen <= 0, the secant
    continuation pi E* l_b pen beyond the turning point (module doc)."""
    if pen <= 0.0:
        return 0.0
    return scaled_force(pen * (a_coef / b_coef), b_coef)


@njit(cache=True, inline="always")
def scaled_force(d: float, b_coef: float) -> float:
    """contact_force given d = A pen / B > 0 (the kernel keeps A / B, dividing once)."""
    if not d < _D_SPLIT:  # nan (a diverged state) too: it stays nan there, and no table is indexed by it
        return b_coef * _upper_root(d)
    m, e = math.frexp(d)
    if e >= _E_LO:
        x = (m - 0.5) * (2 * _K)
        j = min(int(x), _K - 1)
        u = x - j
        c = _OCTAVES[(e - _E_LO) * _K + j]
        q = c[_DEG]
        for i in range(_DEG - 1, -1, -1):
            q = c[i] + u * q
        return b_coef * (d * q)
    ln_d = math.log(d)
    y = math.exp(ln_d - math.log(2.0 / 3.0 - (ln_d - math.log(2.0 / 3.0 - ln_d))))
    for _ in range(3):
        ln_y = math.log(y)
        y -= (y * (2.0 / 3.0 - ln_y) - d) / (-1.0 / 3.0 - ln_y)
    return b_coef * y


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
