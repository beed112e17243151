"""Small-signal behaviour of AMB + digital PID, from the code, against the stated targets and linear theory."""

import cmath
import math

import numpy as np
import pytest

from amb_controller.design import dynamic_stiffness, pid_response, synchronous_response
from amb_controller.pid import PID, PIDGains
from amb_plant import Config, simulate
from amb_plant.model.frames import synchronous_vector
from amb_plant.model.magnetic import amb_force, linearise

CFG = Config()
M = CFG["m_r"]


def test_pid_code_follows_its_documented_transfer_function():
    gains = PIDGains.from_config(CFG)
    omega, dt = 700.0, gains.dt
    pid = PID(gains)
    k = np.arange(40000)
    e = 1e-6 * np.sin(omega * k * dt)  # small: no clamp is reached
    u = np.array([pid.step(x, 0.0)[0] for x in e])
    tail = k > 20000  # derivative filter transient gone; the pure integrator keeps a constant offset
    basis = np.stack([np.sin(omega * k * dt), np.cos(omega * k * dt), np.ones(len(k))], axis=1)[tail]
    a, b, _ = np.linalg.lstsq(basis, u[tail], rcond=None)[0]
    measured = (a + 1j * b) / 1e-6
    assert abs(measured - pid_response(gains, omega)) < 1e-6 * abs(measured)


def test_amb_and_pid_pair_has_the_stated_stiffness_and_damping():
    """Drive the code's PID and AMB force law with a small sinusoidal displacement at 223.6 rad/s, sampled
    every tick, the command delayed and held as in the simulator; fit the force's fundamental:
    -f = K z + C dz/dt."""
    gains = PIDGains.from_config(CFG)
    args = (CFG["c_m"], CFG["amb.k_m"], CFG["amb.k_f"], CFG["amb.bias_voltage"])
    omega, z0, dt, sub = math.sqrt(1e6 / M), 1e-7, gains.dt, 20
    pid, pending, t, f = PID(gains), 0.0, [], []
    for k in range(30000):
        command = pid.step(z0 * math.sin(omega * k * dt), 0.0)[0]
        if CFG["controller.delay_samples"]:
            command, pending = pending, command
        for j in range(sub):
            tj = (k + j / sub) * dt
            t.append(tj)
            f.append(amb_force(z0 * math.sin(omega * tj), command, *args))
    t, f = np.array(t), np.array(f)
    tail = t > 1.0
    basis = np.stack([np.sin(omega * t), np.cos(omega * t), np.ones(len(t))], axis=1)[tail]
    a, b, _ = np.linalg.lstsq(basis, -f[tail], rcond=None)[0]
    assert a / z0 == pytest.approx(1e6, rel=0.05)  # stiffness [N/m]
    assert b / (z0 * omega) == pytest.approx(1e3, rel=0.05)  # damping [N s/m]


def test_levitated_rotor_natural_frequency_is_225_rad_s():
    """Free decay of a small displacement in the full simulator."""
    cfg = CFG.with_values({"e": 0.0, "x_r0": 2e-6, "V": 0.0, "sim.duration": 0.3, "sim.window": 0.1})
    r = simulate(cfg)
    t, x = r["t"], r["x_r"]
    peaks = [t[i] for i in range(1, len(x) - 1) if x[i] > x[i - 1] and x[i] >= x[i + 1] and x[i] > 0]
    assert 2 * math.pi / np.mean(np.diff(peaks)) == pytest.approx(225.0, rel=0.05)


def test_free_synchronous_response_matches_linear_theory():
    lin = linearise(CFG["c_m"], CFG["amb.k_m"], CFG["amb.k_f"], CFG["amb.bias_voltage"])
    gains = PIDGains.from_config(CFG)
    omega, ecc = CFG["Omega"], 2e-6
    D = dynamic_stiffness(gains, lin.k_v, lin.k_s, omega, CFG["controller.delay_samples"])
    X = synchronous_response(M, ecc, omega, CFG["phi"], D)
    # start on the predicted orbit so that only the synchronous response remains
    cfg = CFG.with_values({"e": ecc, "x_r0": X.real, "y_r0": X.imag, "V": abs(X) * omega,
                           "beta": math.degrees(cmath.phase(1j * X)), "sim.duration": 0.5})
    r = simulate(cfg)
    w = r.end_window()
    sv = synchronous_vector(r["t"][w], r["x_r"][w], r["y_r"][w], omega, CFG["phi"])
    assert sv.amplitude == pytest.approx(abs(X), rel=0.02)
    lag_theory = math.degrees(CFG["phi"] - cmath.phase(X)) % 360
    assert sv.phase_lag_deg == pytest.approx(lag_theory, rel=0.02)
    assert r.summary()["contact_episodes"] == 0
