"""A rolling-element auxiliary bearing: the inner race (amb_plant.race: its law, Karnopp stick state and
exact step) spun up by the friction; the slip is v - omega_i R_b. The race is advanced once per substep
with the force at the substep's start and its friction held over the substep: scaled with f_c while it
slides (slide_sign), the force keeping it rolling while stuck (hold). First order in the substep; the
step-halving test bounds its error."""

from __future__ import annotations

import math

from numba import njit

from ..layout import C_D, J_I, MON_FRICTION_WORK, MON_SLIP_PREV, MON_STUCK, MU, R_B, RACE_ANGLE, RACE_SPEED, T_0
from ..race import race_step


@njit(cache=True, inline="always")
def friction(fc, v, slide_sign, hold, p):
    return slide_sign * p[MU] * fc + hold


@njit(cache=True, inline="always")
def before_substep(s, fc, v, h, p, mon):
    prev = mon[MON_SLIP_PREV]
    a_r = 0.0 if math.isnan(prev) else (v - prev) / h
    mon[MON_SLIP_PREV] = v
    omega = s[RACE_SPEED]
    new, f_rotor, work, stuck = race_step(omega, h, fc, v, a_r, p[MU], p[R_B], p[J_I], p[T_0], p[C_D],
                                          mon[MON_STUCK] == 1.0)
    s[RACE_ANGLE] += 0.5 * (omega + new) * h
    s[RACE_SPEED] = new
    mon[MON_STUCK] = 1.0 if stuck else 0.0
    mon[MON_FRICTION_WORK] += work
    if fc <= 0.0:
        return 0.0, 0.0
    # race_step's mean force on the rotor along +v is -ff: while sliding the whole substep it is -mu f_c
    # sign(slip), held as a sign so that it follows f_c through the RK4 stages; otherwise held as a force
    if f_rotor != 0.0 and abs(abs(f_rotor) - p[MU] * fc) <= 1e-12 * p[MU] * fc:
        return -math.copysign(1.0, f_rotor), 0.0
    return 0.0, -f_rotor
