"""Inner race of a rolling-element auxiliary bearing, spun up by the contact friction,
without the rest of the kernel: the law, its integrator, and a harness at constant contact force.

The race has one rotational degree of freedom, speed omega_i [rad/s]:

    J_i d(omega_i)/dt = f_t R_b - T_drag,   T_drag = T_0 sign(omega_i) + c_d omega_i   (Palmgren-style)

f_t [N] is the friction force on the race surface, along the slip v_s = v_r - omega_i R_b [m/s], where
v_r is the rotor's surface velocity at the contact point (Omega R_r plus the tangential relative
velocity of rotor and bearing). While it slides, f_t = mu f_c sign(v_s) (Coulomb). Near stick the
smoothed sign of the bush model (a slope mu f_c / v_eps) would be far too stiff: at f_c = 15 kN it gives
the slip a rate R_b^2 mu f_c / (J_i v_eps) = 1.1e7 1/s, 700 RK4 substeps per 100 us tick. So the race
has a stick state instead (Karnopp): once the slip has reached zero, the race rolls with the rotor,
and the friction is the force that keeps it rolling, as long as that needs no more than mu f_c; beyond,
it slides again.

``race_step`` advances omega_i over a step h at a contact force and rotor surface speed held over the
step, exactly (the race equation is linear in omega_i between sign changes), landing on v_s = 0 when the
slip would change sign within the step. It returns the new speed, the mean friction force on the
rotor's surface over the step (opposite to f_t on the race) and the slip work [J] dissipated in the
step: exact, so the clutch identity (slip work while spinning up from rest = the race's final kinetic
energy 1/2 J_i omega^2, whatever mu and f_c) holds to rounding.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


@njit(cache=True)
def drag(omega: float, t0: float, c_d: float) -> float:
    """The race's drag torque T_drag [N m] at speed omega [rad/s]."""
    return (t0 if omega > 0.0 else -t0 if omega < 0.0 else 0.0) + c_d * omega


@njit(cache=True)
def _slide(omega: float, h: float, torque: float, t0: float, c_d: float, j_i: float) -> float:
    """omega after h under a constant friction torque [N m], the drag's Coulomb part frozen at its sign."""
    sign = 1.0 if omega > 0.0 else -1.0 if omega < 0.0 else (1.0 if torque > 0.0 else -1.0)
    drive = torque - t0 * sign
    if c_d == 0.0:
        return omega + h * drive / j_i
    target = drive / c_d
    return target + (omega - target) * math.exp(-c_d * h / j_i)


@njit(cache=True)
def rolling_need(v_r: float, a_r: float, r_b: float, j_i: float, t0: float, c_d: float) -> float:
    """The friction force [N] on the race that keeps it rolling with a rotor surface moving at v_r [m/s]
    and accelerating at a_r [m/s^2]: (J_i a_r / R_b + T_drag(v_r / R_b)) / R_b."""
    return (j_i * a_r / r_b + drag(v_r / r_b, t0, c_d)) / r_b


@njit(cache=True)
def race_step(omega: float, h: float, f_c: float, v_r: float, a_r: float, mu: float, r_b: float, j_i: float,
              t0: float, c_d: float, stuck: bool) -> tuple[float, float, float, bool]:
    """Advance the race speed omega [rad/s] over h [s] at contact force f_c [N] and rotor surface speed
    v_r [m/s] (changing at a_r [m/s^2]). ``stuck``: the race was rolling with the rotor. Returns (omega,
    mean friction force on the rotor surface [N] along +v_r, slip work [J], stuck)."""
    cap = mu * f_c
    if f_c <= 0.0:                            # no contact: the race coasts against its drag
        return _slide(omega, h, 0.0, t0, c_d, j_i), 0.0, 0.0, False
    if stuck:
        need = rolling_need(v_r, a_r, r_b, j_i, t0, c_d)
        if abs(need) <= cap:
            return v_r / r_b, -need, 0.0, True
    v_s = v_r - omega * r_b
    if v_s == 0.0:
        v_s = 1.0 if (j_i * a_r / r_b + drag(omega, t0, c_d)) > 0.0 else -1.0   # about to slide that way
    f_t = cap if v_s > 0.0 else -cap
    end = _slide(omega, h, f_t * r_b, t0, c_d, j_i)
    v_end = v_r + a_r * h - end * r_b
    if (v_end > 0.0) == (v_s > 0.0) or v_end == 0.0:    # slides the whole step
        return end, -f_t, _work(omega, end, h, v_r, a_r, r_b, f_t), False
    # the slip reaches zero within the step: slide until then (bisection on the exact solution), then stick
    lo, hi = 0.0, h
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (v_r + a_r * mid - _slide(omega, mid, f_t * r_b, t0, c_d, j_i) * r_b > 0.0) == (v_s > 0.0):
            lo = mid
        else:
            hi = mid
    tau = hi
    omega_tau = (v_r + a_r * tau) / r_b
    work = _work(omega, omega_tau, tau, v_r, a_r, r_b, f_t)
    need = (j_i * a_r / r_b + drag(omega_tau, t0, c_d)) / r_b    # rolling for the rest of the step
    return (v_r + a_r * h) / r_b, -(f_t * tau + need * (h - tau)) / h, work, True


@njit(cache=True)
def _work(omega0: float, omega1: float, tau: float, v_r: float, a_r: float, r_b: float, f_t: float) -> float:
    """Slip work f_t * integral of v_s dt over tau, by the change of race and rotor travel (exact when f_t
    is constant): integral v_s = (v_r tau + a_r tau^2 / 2) - R_b * integral omega, with the race's angle
    advanced by the trapezoid of omega (exact for the linear case, second-order with drag)."""
    race_travel = r_b * 0.5 * (omega0 + omega1) * tau
    return f_t * (v_r * tau + 0.5 * a_r * tau * tau - race_travel)


class SpinUp(NamedTuple):
    """A spin-up at constant contact force: times [s], race speed [rad/s], friction force on the rotor
    surface [N], cumulative slip work [J]; and the first time the race reaches 90 % of the rolling speed
    v_r / R_b [s] (nan if never)."""

    t: np.ndarray
    omega: np.ndarray
    friction: np.ndarray
    work: np.ndarray
    t90: float


def spin_up(f_c: float, mu: float, v_r: float, r_b: float, j_i: float, t0: float = 0.0, c_d: float = 0.0,
            omega0: float = 0.0, h: float = 1.25e-5, t_end: float = 0.01) -> SpinUp:
    """The race law driven directly: contact force f_c [N] and rotor surface speed v_r [m/s] held
    constant, from race speed omega0 [rad/s], steps of h [s] until t_end [s]."""
    n = int(math.ceil(t_end / h))
    t = np.arange(n + 1) * h
    omega, friction, work = np.empty(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    omega[0] = omega0
    stuck = False
    for k in range(n):
        omega[k + 1], friction[k + 1], dw, stuck = race_step(omega[k], h, f_c, v_r, 0.0, mu, r_b, j_i, t0, c_d,
                                                             stuck)
        work[k + 1] = work[k] + dw
    rolling = v_r / r_b
    reached = np.nonzero(omega >= 0.9 * rolling)[0] if rolling > 0 else np.nonzero(omega <= 0.9 * rolling)[0]
    t90 = math.nan
    if len(reached):
        k = reached[0]
        # between samples the speed is linear while sliding: interpolate the crossing
        t90 = float(t[k])
        if k > 0:
            t90 = float(t[k - 1] + h * (0.9 * rolling - omega[k - 1]) / (omega[k] - omega[k - 1]))
    return SpinUp(t, omega, friction, work, t90)
