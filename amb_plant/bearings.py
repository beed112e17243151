"""Auxiliary bearing models: the contact friction law the kernel is built around (``bearing.model``).

The kernel (amb_plant.kernel) computes the normal force f_c (eq 3) and the slip of the rotor surface
over the stationary bearing, v = (v_r - v_b).t + Omega R_r, and asks the model two things, both
compiled and inlined, so that a model costs nothing when it is not chosen:

- ``before_substep(s, fc, v, h, p, mon)``, once per RK4 substep of length h [s], from the state at the
  substep's start: advances the model's own state (in s and mon) over the substep and returns
  (slide_sign, hold) for the substep;
- ``friction(fc, v, slide_sign, hold, p)``: the friction force [N] on the rotor against +t (the rotor
  gets -ff t, the bearing +ff t) at each RK4 stage.

Models (index = p[layout.MODEL]):

- ``bush`` (0, the paper's): a non-rotating bush, Coulomb friction against the full slip v with its sign
  smoothed over ``bearing.slip_smoothing``: ff = mu f_c v / sqrt(v^2 + v_eps^2). No state of its own.
- ``rolling`` (1): an inner race of inertia J_i spun up by the friction (amb_plant.race: its law, the
  Karnopp stick state and the exact step); the slip is v - omega_i R_b. The race is advanced once per
  substep with the force at the substep's start and its friction held over the substep (first order in
  the substep; the step-halving test bounds its error).

A third model is a module with its two functions and one line in each dispatcher below, plus its
schema entries (amb_plant.params) and layout rows (amb_plant.layout).
"""

from __future__ import annotations

import math

from numba import njit

from .layout import (C_D, J_I, MODEL, MON_FRICTION_WORK, MON_SLIP_PREV, MON_STUCK, MU, R_B, RACE_ANGLE, RACE_SPEED,
                     T_0, V_EPS)
from .race import race_step

MODELS = ("bush", "rolling")
BUSH, ROLLING = range(len(MODELS))


@njit(cache=True, inline="always")
def _bush_friction(fc, v, p):
    return p[MU] * fc * v / math.sqrt(v * v + p[V_EPS] * p[V_EPS])


@njit(cache=True, inline="always")
def friction(fc, v, slide_sign, hold, p):
    """Friction force [N] on the rotor against +t at normal force fc [N] and slip v [m/s] (module doc)."""
    if p[MODEL] == ROLLING:
        return slide_sign * p[MU] * fc + hold
    return _bush_friction(fc, v, p)


@njit(cache=True, inline="always")
def before_substep(s, fc, v, h, p, mon):
    """Advance the model's own state over a substep of h [s] from the substep's start (contact force fc
    [N], rotor surface speed v [m/s] over the stationary bearing); returns (slide_sign, hold) for
    ``friction``, and adds the substep's slip work [J] to mon[MON_FRICTION_WORK]."""
    if p[MODEL] != ROLLING:
        if fc > 0.0:
            mon[MON_FRICTION_WORK] += _bush_friction(fc, v, p) * v * h
        return 0.0, 0.0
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
    # race_step's mean force on the rotor along +v is -ff: hold it, scaled with fc while sliding
    sliding = f_rotor != 0.0 and abs(abs(f_rotor) - p[MU] * fc) <= 1e-12 * p[MU] * fc
    if sliding:
        return -math.copysign(1.0, f_rotor), 0.0
    return 0.0, -f_rotor
