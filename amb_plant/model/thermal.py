"""Blok flash temperature of the auxiliary bearing surface around the contact, paper eqs 10-11.

For a steady normal force f_c [N], friction mu and angular slip speed omega_c [rad/s] (the paper takes
omega_c = Omega), the frictional heat (5) is split by the partition coefficient (10)

    alpha = 1 / (1 + (K_b / K_r) sqrt((1 + Pe_b) / (1 + Pe_r))),   Pe = R_r omega_c a / (2 kappa),

and the bearing's surface temperature rise over the zone -a <= s <= a is (11)

    T_b(s) = alpha mu kappa_b^2 E* / (pi K_b R_r omega_c R*)
             * int_{S - Pe_b}^{S + Pe_b} e^u K_0(|u|) sqrt(Pe_b^2 - (u - S)^2) du,   S = R_r omega_c s / (2 kappa_b).

The surface slides through the zone towards +s, so heat is carried to the trailing edge s = +a.
The integral is taken over u = S + Pe_b sin(phi), which removes the square-root end points, with
e^u K_0(|u|) evaluated through the exponentially scaled k0e (no overflow at Pe ~ 1e4) and the
logarithmic singularity of K_0 at u = 0 given to the quadrature as a break point.

Note on the coefficient: eq 11 is the paper's, and it equals the moving line source of Carslaw and
Jaeger in an infinite medium, q/(2 pi K). A source on the surface of a half-space whose surface is
insulated gives twice that; we keep the paper's coefficient so that its figure 5 is what is computed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad
from scipy.special import k0e

from .contact import half_length, hertz_of
from ..params import Config


@dataclass(frozen=True)
class FlashResult:
    """Temperature rise profile [K] over s/a, with the inputs that shaped it."""

    f_c: float
    s_over_a: np.ndarray
    temperature_rise_K: np.ndarray
    half_length_m: float
    peclet_bearing: float
    peclet_rotor: float
    partition: float

    @property
    def max_rise_K(self) -> float:
        return float(np.max(self.temperature_rise_K))

    @property
    def max_at_s_over_a(self) -> float:
        return float(self.s_over_a[int(np.argmax(self.temperature_rise_K))])

    def as_dict(self) -> dict:
        return {
            "f_c_N": self.f_c,
            "s_over_a": self.s_over_a.tolist(),
            "temperature_rise_K": self.temperature_rise_K.tolist(),
            "max_rise_K": self.max_rise_K,
            "max_at_s_over_a": self.max_at_s_over_a,
            "half_length_m": self.half_length_m,
            "peclet_bearing": self.peclet_bearing,
            "peclet_rotor": self.peclet_rotor,
            "partition": self.partition,
        }


def partition(pe_b: float, pe_r: float, K_b: float, K_r: float) -> float:
    """Eq 10: share alpha of the frictional heat that enters the bearing."""
    return 1.0 / (1.0 + (K_b / K_r) * math.sqrt((1.0 + pe_b) / (1.0 + pe_r)))


def _kernel(u: float) -> float:
    """e^u K_0(|u|), finite for all u != 0."""
    return float(k0e(u)) if u >= 0.0 else float(k0e(-u)) * math.exp(2.0 * u)


def flash_integral(S: float, pe: float) -> float:
    """The integral of eq 11 at scaled position S for Peclet number pe (dimensionless)."""
    if abs(S) > pe:
        raise ValueError(f"S = {S:g} must lie inside the zone |S| <= Pe = {pe:g}")
    # below u = -40 the kernel is < 1e-34 of its peak: the range starts there
    lo = math.asin(max(-1.0, min(1.0, (-40.0 - S) / pe)))
    found = {lo, math.pi / 2}
    for u in (0.0, -3.0, 3.0, 30.0, 300.0):  # u = 0 is the log singularity; the rest resolve the peak
        x = (u - S) / pe
        if -1.0 < x < 1.0 and math.asin(x) > lo:
            found.add(math.asin(x))
    edges = sorted(found)

    def f(phi: float) -> float:
        c = math.cos(phi)
        return _kernel(S + pe * math.sin(phi)) * c * c

    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        total += quad(f, a, b, limit=200, epsabs=1e-14, epsrel=1e-9)[0]
    return pe * pe * total


def flash_temperature(cfg: Config, f_c: float | None = None, omega_c: float | None = None,
                      points: int | None = None) -> FlashResult:
    """Eq 11 profile over ``points`` evenly spaced values of s/a in [-1, 1].

    f_c [N] defaults to flash.f_c; omega_c [rad/s] to flash.omega_c, or |rotor.speed| when that is 0.
    """
    f_c = cfg["flash.f_c"] if f_c is None else float(f_c)
    omega_c = (cfg["flash.omega_c"] or abs(cfg["Omega"])) if omega_c is None else float(omega_c)
    points = cfg["flash.points"] if points is None else int(points)
    if not f_c > 0:
        raise ValueError(f"f_c = {f_c!r} is out of range: allowed (0, inf) N")
    if not omega_c > 0:
        raise ValueError(f"omega_c = {omega_c!r} is out of range: allowed (0, inf) rad/s")
    h = hertz_of(cfg)
    a = float(half_length(f_c, h, cfg["l_b"]))
    speed = cfg["R_r"] * omega_c
    pe_b = speed * a / (2.0 * cfg["kappa_b"])
    pe_r = speed * a / (2.0 * cfg["kappa_r"])
    alpha = partition(pe_b, pe_r, cfg["K_b"], cfg["K_r"])
    coef = alpha * cfg["mu"] * cfg["kappa_b"] ** 2 * h.e_star / (math.pi * cfg["K_b"] * speed * h.r_star)
    s_over_a = np.linspace(-1.0, 1.0, points)
    rise = np.array([coef * flash_integral(x * pe_b, pe_b) for x in s_over_a])
    return FlashResult(f_c, s_over_a, rise, a, pe_b, pe_r, alpha)


class MaxRiseTable:
    """Maximum flash rise [K] against normal force, tabulated once on a log grid and interpolated in
    log-log (the rise grows close to f_c^(3/4)), for a live estimate at a few hundred hertz. With
    ``speeds`` (slip speeds [m/s], increasing) the table is also over the slip speed, for a bearing whose
    slip is not Omega R_r (the rolling model's spun-up race): ``table(f_c, slip)``."""

    def __init__(self, cfg: Config, f_min: float = 10.0, f_max: float = 1.0e6, points: int = 25,
                 profile_points: int = 41, speeds: np.ndarray | None = None):
        self.log_f = np.linspace(math.log(f_min), math.log(f_max), points)
        self.log_v = None if speeds is None else np.log(np.asarray(speeds, dtype=float))
        omegas = [None] if speeds is None else [v / cfg["R_r"] for v in speeds]
        self.log_rise = np.log([[flash_temperature(cfg, f_c=math.exp(x), omega_c=w, points=profile_points).max_rise_K
                                 for x in self.log_f] for w in omegas])

    def __call__(self, f_c: float, slip: float | None = None) -> float:
        """Maximum rise [K] at normal force ``f_c`` [N] (0 for no contact) and, for a table over speeds, slip
        speed ``slip`` [m/s] (0 below the table's lowest speed: no sliding, no flash)."""
        if not f_c > 0.0:
            return 0.0
        x = math.log(f_c)
        if self.log_v is None:
            return float(math.exp(np.interp(x, self.log_f, self.log_rise[0])))
        if slip is None or not slip >= math.exp(self.log_v[0]):
            return 0.0
        per_speed = [np.interp(x, self.log_f, row) for row in self.log_rise]
        return float(math.exp(np.interp(math.log(slip), self.log_v, per_speed)))
