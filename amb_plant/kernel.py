"""Compiled (numba) kernel: equations of motion (eq 7), one 100 us tick, and the headless loop.

State vector s [m, m/s]: rotor x, y, vx, vy, then auxiliary bearing x, y, vx, vy (fixed frame, relative
to the housing). Within a tick the control voltages are held (zero-order hold) and the state is advanced
by ``n_sub`` classical RK4 substeps. The stiff part is the bearing mass: on its mount it is over-damped
with time constants 14 and 36 us, and between contact and mount it rings near 16 kHz, so one explicit
step of 100 us is unstable; plant.auto_substeps keeps |h lambda| <= 1.6 (8 substeps of 12.5 us).
Convergence with the substep is tested (test/test_case_study.py).

Forces on the rotor: eq 6 per axis, Hertz contact (eq 3) along the normal n from bearing to rotor
centre, Coulomb friction mu f_c against the slip velocity of the rotor surface over the bearing at the
contact point, (v_r - v_b).t + Omega R_r with t = n rotated +90 deg (its sign smoothed over
``slip_smoothing`` m/s), unbalance m_r e Omega^2 at angle Omega t + phi, and the inertial force of a
base half-sine acceleration pulse. The bearing gets the opposite contact and friction forces, its mount
k_b, c_b, and its own inertial force.

Contact episodes are tracked at substep resolution; onset and end times are interpolated linearly in
the penetration between substeps.

Divergence: after every tick the state is checked (all of it finite, rotor and bearing within the bearing
radius R_b of the housing centre, beyond which the model's geometry means nothing). The first tick that
fails sets the monitor's divergence time (the end of that tick) and the headless loop stops there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from amb_controller.pid import pid_update as _pid_update_py

from . import bearings, jitcache
from .contact import contact_force
from .layout import (  # the layouts of p, s, the monitor and the record rows
    A_H, B_H, C_B, C_M, C_R, DT, ECC, K_B, K_F, K_M, M_B, M_R, MON_COUNT, MON_DIVERGED, MON_IN, MON_LAST_END,
    MON_MAX, MON_PEAK, MON_PEN, MON_SIZE, MON_SLIP_PREV, MON_T, N_SUB, OMEGA, PHI, PULSE_AX, PULSE_AY, PULSE_T,
    PULSE_T0, R_B, R_CONTACT, R_FC, R_FPEAK, R_R, R_RACE_ANGLE, R_RACE_SPEED, R_T, R_VCX, R_VCY, R_VXB, R_VXR,
    R_VYB, R_VYR, R_XB, R_XR, R_YB, R_YR, RACE_ANGLE, RACE_SPEED, V_0, VXB, VXR, VYB, VYR, XB, XR, YB, YR,
)
from .magnetic import amb_force

jitcache.check()   # before anything compiled is loaded (numba loads a cache at the first call)

pid_update = njit(cache=True)(_pid_update_py)


def new_monitor() -> np.ndarray:
    mon = np.zeros(MON_SIZE)
    mon[MON_LAST_END] = np.nan
    mon[MON_DIVERGED] = np.nan
    mon[MON_SLIP_PREV] = np.nan
    return mon


@njit(cache=True, inline="always")
def derivs(t, xr, yr, vxr, vyr, xb, yb, vxb, vyb, vcx, vcy, cu, su, p, slide_sign, hold):
    """Time derivatives of the state (eq 7) plus the normal force f_c [N] and the penetration [m].

    cu, su: cos and sin of the unbalance angle Omega t + phi at time t (the caller rotates them);
    slide_sign, hold: the bearing model's friction state over the substep (bearings.before_substep).
    """
    dx = xr - xb
    dy = yr - yb
    dr = math.sqrt(dx * dx + dy * dy)
    pen = dr - p[C_R]
    fx = 0.0
    fy = 0.0
    fc = 0.0
    if pen > 0.0:
        fc = contact_force(pen, p[A_H], p[B_H])
        nx = dx / dr
        ny = dy / dr
        slip = -(vxr - vxb) * ny + (vyr - vyb) * nx + p[OMEGA] * p[R_R]
        ff = bearings.friction(fc, slip, slide_sign, hold, p)
        fx = -fc * nx + ff * ny
        fy = -fc * ny - ff * nx
    unb = p[M_R] * p[ECC] * p[OMEGA] * p[OMEGA]
    bx = 0.0
    by = 0.0
    if p[PULSE_T] > 0.0 and p[PULSE_T0] <= t <= p[PULSE_T0] + p[PULSE_T]:
        w = math.sin(math.pi * (t - p[PULSE_T0]) / p[PULSE_T])
        bx = p[PULSE_AX] * w
        by = p[PULSE_AY] * w
    fmx = amb_force(xr, vcx, p[C_M], p[K_M], p[K_F], p[V_0])
    fmy = amb_force(yr, vcy, p[C_M], p[K_M], p[K_F], p[V_0])
    axr = (fmx + fx + unb * cu) / p[M_R] - bx
    ayr = (fmy + fy + unb * su) / p[M_R] - by
    axb = (-fx - p[C_B] * vxb - p[K_B] * xb) / p[M_B] - bx
    ayb = (-fy - p[C_B] * vyb - p[K_B] * yb) / p[M_B] - by
    return vxr, vyr, axr, ayr, vxb, vyb, axb, ayb, fc, pen


@njit(cache=True, inline="always")
def surface(xr, yr, vxr, vyr, xb, yb, vxb, vyb, p):
    """Normal force f_c [N] (0 out of contact) and the rotor's surface speed over the stationary bearing at
    the contact point [m/s], (v_r - v_b).t + Omega R_r, in a state."""
    dx = xr - xb
    dy = yr - yb
    dr = math.sqrt(dx * dx + dy * dy)
    pen = dr - p[C_R]
    if pen <= 0.0:
        return 0.0, p[OMEGA] * p[R_R]
    return contact_force(pen, p[A_H], p[B_H]), (-(vxr - vxb) * dy + (vyr - vyb) * dx) / dr + p[OMEGA] * p[R_R]


@njit(cache=True)
def state_force(s, p):
    """Normal contact force [N] in state ``s``."""
    dr = math.hypot(s[XR] - s[XB], s[YR] - s[YB])
    return contact_force(dr - p[C_R], p[A_H], p[B_H])


@njit(cache=True)
def _onset(t_on, fc, mon, episodes):
    """A contact episode starts at t_on [s] with force f_c [N]."""
    mon[MON_IN] = 1.0
    mon[MON_PEAK] = fc
    k = int(mon[MON_COUNT])
    if k < episodes.shape[0]:
        episodes[k, 0] = t_on
        episodes[k, 1] = np.nan
        episodes[k, 2] = fc
    mon[MON_COUNT] += 1.0


@njit(cache=True)
def _store_peak(peak, mon, episodes):
    """Record ``peak`` [N] as the current episode's largest force."""
    mon[MON_PEAK] = peak
    k = int(mon[MON_COUNT]) - 1
    if k < episodes.shape[0]:
        episodes[k, 2] = peak


@njit(cache=True)
def _close(t_off, peak, mon, episodes):
    """The current episode (peak force ``peak``) ends at t_off [s]."""
    _store_peak(peak, mon, episodes)
    mon[MON_IN] = 0.0
    mon[MON_LAST_END] = t_off
    k = int(mon[MON_COUNT]) - 1
    if k < episodes.shape[0]:
        episodes[k, 1] = t_off


@njit(cache=True)
def advance(t, s, vcx, vcy, p, mon, episodes):
    """Advance ``s`` in place over one tick from time t [s] with voltages held; returns (peak f_c, contact share)."""
    n = int(p[N_SUB])
    h = p[DT] / n
    peak = 0.0
    inside = 0
    touching = mon[MON_IN] == 1.0
    ep_peak = mon[MON_PEAK]
    pen_prev = mon[MON_PEN]
    t_prev = mon[MON_T]
    xr, yr, vxr, vyr, xb, yb, vxb, vyb = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]
    # unbalance direction at the substep start, middle and end, by exact rotation of the tick start's
    ang = p[OMEGA] * t + p[PHI]
    c0, s0 = math.cos(ang), math.sin(ang)
    ch, sh = math.cos(0.5 * p[OMEGA] * h), math.sin(0.5 * p[OMEGA] * h)
    for i in range(n):
        ti = t + i * h
        cm, sm = c0 * ch - s0 * sh, s0 * ch + c0 * sh
        c1, s1 = cm * ch - sm * sh, sm * ch + cm * sh
        fc0, v0 = surface(xr, yr, vxr, vyr, xb, yb, vxb, vyb, p)
        sgn, hold = bearings.before_substep(s, fc0, v0, h, p, mon)
        a1 = derivs(ti, xr, yr, vxr, vyr, xb, yb, vxb, vyb, vcx, vcy, c0, s0, p, sgn, hold)
        fc, pen = a1[8], a1[9]
        if pen > 0.0:
            inside += 1
            if not touching:
                t_on = ti
                if pen_prev < 0.0:
                    t_on = t_prev + (ti - t_prev) * pen_prev / (pen_prev - pen)
                _onset(t_on, fc, mon, episodes)
                touching = True
                ep_peak = fc
            elif fc > ep_peak:
                ep_peak = fc
        elif touching:
            _close(t_prev + (ti - t_prev) * pen_prev / (pen_prev - pen), ep_peak, mon, episodes)
            touching = False
        if fc > peak:
            peak = fc
        pen_prev = pen
        t_prev = ti
        q = 0.5 * h
        a2 = derivs(ti + q, xr + q * a1[0], yr + q * a1[1], vxr + q * a1[2], vyr + q * a1[3],
                    xb + q * a1[4], yb + q * a1[5], vxb + q * a1[6], vyb + q * a1[7], vcx, vcy, cm, sm, p, sgn, hold)
        a3 = derivs(ti + q, xr + q * a2[0], yr + q * a2[1], vxr + q * a2[2], vyr + q * a2[3],
                    xb + q * a2[4], yb + q * a2[5], vxb + q * a2[6], vyb + q * a2[7], vcx, vcy, cm, sm, p, sgn, hold)
        a4 = derivs(ti + h, xr + h * a3[0], yr + h * a3[1], vxr + h * a3[2], vyr + h * a3[3],
                    xb + h * a3[4], yb + h * a3[5], vxb + h * a3[6], vyb + h * a3[7], vcx, vcy, c1, s1, p, sgn, hold)
        c0, s0 = c1, s1
        w = h / 6.0
        xr += w * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        yr += w * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
        vxr += w * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
        vyr += w * (a1[3] + 2.0 * a2[3] + 2.0 * a3[3] + a4[3])
        xb += w * (a1[4] + 2.0 * a2[4] + 2.0 * a3[4] + a4[4])
        yb += w * (a1[5] + 2.0 * a2[5] + 2.0 * a3[5] + a4[5])
        vxb += w * (a1[6] + 2.0 * a2[6] + 2.0 * a3[6] + a4[6])
        vyb += w * (a1[7] + 2.0 * a2[7] + 2.0 * a3[7] + a4[7])
    s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7] = xr, yr, vxr, vyr, xb, yb, vxb, vyb
    if touching:
        _store_peak(ep_peak, mon, episodes)
    mon[MON_PEN] = pen_prev
    mon[MON_T] = t_prev
    if peak > mon[MON_MAX]:
        mon[MON_MAX] = peak
    r_b2 = p[R_B] * p[R_B]
    valid = xr * xr + yr * yr < r_b2 and xb * xb + yb * yb < r_b2 and math.isfinite(vxr + vyr + vxb + vyb)
    if not valid and math.isnan(mon[MON_DIVERGED]):
        mon[MON_DIVERGED] = t + p[DT]
    return peak, inside / n


@njit(cache=True)
def record_sample(row, t, s, p):
    """Fill the sampled columns of one record row at time t."""
    row[R_T] = t
    row[R_XR] = s[XR]
    row[R_YR] = s[YR]
    row[R_VXR] = s[VXR]
    row[R_VYR] = s[VYR]
    row[R_XB] = s[XB]
    row[R_YB] = s[YB]
    row[R_VXB] = s[VXB]
    row[R_VYB] = s[VYB]
    row[R_FC] = state_force(s, p)
    row[R_RACE_SPEED] = s[RACE_SPEED]
    row[R_RACE_ANGLE] = s[RACE_ANGLE]


@njit(cache=True)
def run_pid(s, p, gains, pid_x, pid_y, delay, k0, n_ticks, kick_tick, kick_vx, kick_vy, mon, episodes, rec):
    """Headless closed loop: ticks k0 .. k0 + n_ticks - 1 with the PID law in-kernel.

    Each tick: apply the velocity kick if this is ``kick_tick``, sample, run the PID on the sample, apply
    the command answering sample k - delay (``pending`` carries it), advance, record into ``rec``.
    ``pid_x``/``pid_y`` hold each axis' PID state then the pending command; all arrays change in place.
    Returns the number of ticks done: n_ticks, or fewer if the state diverged (the last one diverged).
    """
    dt = p[DT]
    for j in range(n_ticks):
        k = k0 + j
        t = k * dt
        if k == kick_tick:
            s[VXR] += kick_vx
            s[VYR] += kick_vy
        ux = pid_update(gains, pid_x, s[XR])
        uy = pid_update(gains, pid_y, s[YR])
        if delay == 1:
            ux, pid_x[-1] = pid_x[-1], ux
            uy, pid_y[-1] = pid_y[-1], uy
        ux = min(max(ux, -p[V_0]), p[V_0])
        uy = min(max(uy, -p[V_0]), p[V_0])
        row = rec[j]
        record_sample(row, t, s, p)
        peak, share = advance(t, s, ux, uy, p, mon, episodes)
        row[R_FPEAK] = peak
        row[R_VCX] = ux
        row[R_VCY] = uy
        row[R_CONTACT] = share
        if not math.isnan(mon[MON_DIVERGED]):
            return j + 1
    return n_ticks
