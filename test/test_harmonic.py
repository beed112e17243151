"""Synchronous-harmonic compensation: linear theory without contact, and the paper's warning in contact."""

import cmath
import math

import numpy as np
import pytest

from amb_controller import AMBController, SynchronousCompensator
from amb_controller.design import dynamic_stiffness, open_loop_gain, synchronous_response
from amb_controller.pid import PIDGains
from amb_plant import Config, simulate
from amb_plant.model.frames import synchronous_vector
from amb_plant.model.magnetic import linearise

CFG = Config.load("config/case_study.yaml")
LIN = linearise(CFG["c_m"], CFG["amb.k_m"], CFG["amb.k_f"], CFG["amb.bias_voltage"])
GAINS = PIDGains.from_config(CFG)
T_FREE = open_loop_gain(GAINS, LIN.k_v, LIN.k_s, CFG["m_r"], CFG["Omega"], CFG["controller.delay_samples"])


def on_free_orbit(cfg: Config) -> Config:
    """Start on the linear unbalance orbit so that no transient reaches the auxiliary bearing."""
    D = dynamic_stiffness(GAINS, LIN.k_v, LIN.k_s, cfg["Omega"], cfg["controller.delay_samples"])
    X = synchronous_response(cfg["m_r"], cfg["e"], cfg["Omega"], cfg["phi"], D)
    return cfg.with_values({"x_r0": X.real, "y_r0": X.imag, "V": abs(X) * cfg["Omega"],
                            "beta": math.degrees(cmath.phase(1j * X))})


class FixedHarmonic:
    """PID plus a fixed harmonic voltage u e^{i theta} [V] from tick ``on`` (a gain-identification input)."""

    def __init__(self, cfg: Config, u: complex, on: int):
        self.law, self.u, self.on, self.k = AMBController.from_config(cfg), u, on, 0

    def __call__(self, sample):
        vx, vy = self.law(sample)
        self.k += 1
        if self.k > self.on:
            v = self.u * cmath.exp(1j * sample.spin_angle)
            vx, vy = vx + v.real, vy + v.imag
        return vx, vy


def sync(result) -> complex:
    w = result.end_window()
    sv = synchronous_vector(result["t"][w], result["x_r"][w], result["y_r"][w], CFG["Omega"], CFG["phi"])
    return complex(sv.u, sv.v)


def forward_gain(cfg: Config, u: float = 1.0) -> complex:
    """Forward (isotropic) part A of the measured map c = A u + B conj(u), from inputs u and i u."""
    base = sync(simulate(cfg, controller=FixedHarmonic(cfg, 0.0, 0)))
    g1 = (sync(simulate(cfg, controller=FixedHarmonic(cfg, u, 3000))) - base) / u
    gi = (sync(simulate(cfg, controller=FixedHarmonic(cfg, 1j * u, 3000))) - base) / (1j * u)
    return (g1 + gi) / 2


def test_bad_gain_and_period_are_rejected():
    with pytest.raises(ValueError, match="invertible"):
        SynchronousCompensator(((1.0, 2.0), (2.0, 4.0)), 0.5, 63, 5.0)
    with pytest.raises(ValueError, match="period"):
        SynchronousCompensator(1e-6, 0.5, 0, 5.0)


def test_open_loop_gain_without_contact_matches_the_simulator():
    """In the linear range (small unbalance and input) the measured gain is design.open_loop_gain's."""
    measured = forward_gain(on_free_orbit(CFG.with_values({"e": 2e-6})), u=0.01)
    assert abs(measured / T_FREE - 1) < 0.01


def test_compensation_without_contact_reaches_the_linear_prediction():
    """With |u| at its limit along -T^-1 c_0, the synchronous amplitude is |c_0| - limit |T|."""
    cfg = on_free_orbit(CFG)
    off = simulate(cfg)
    law = AMBController.from_config(cfg.with_values({"controller.harmonic": True}))
    on = simulate(cfg, controller=law)
    assert abs(law.harmonic.u) == pytest.approx(CFG["controller.harmonic_limit"])
    predicted = abs(sync(off)) - CFG["controller.harmonic_limit"] * abs(T_FREE)
    assert abs(sync(on)) == pytest.approx(predicted, rel=0.01)
    assert on.summary()["contact_episodes"] == 0


def test_no_contact_gains_drive_a_synchronous_rub_into_harder_contact():
    """The paper's warning: in the rub the response phase moves by more than 90 deg, so the update
    built on the no-contact gain pushes the rotor outwards."""
    assert simulate(CFG).summary()["outcome"] == "forward rub"
    in_contact = forward_gain(CFG)
    shift = abs(math.degrees(cmath.phase(in_contact / T_FREE)))
    assert shift > 90.0
    off = simulate(CFG).summary()
    on = simulate(CFG, controller=AMBController.from_config(CFG.with_values({"controller.harmonic": True}))).summary()
    assert on["outcome"] == "forward rub"
    assert on["steady_contact_force_N"] > 1.02 * off["steady_contact_force_N"]


def test_the_applied_voltage_ramps_and_converges_as_the_recurrence_says():
    """On a quasi-static linear plant z_k = (c_0 + T a_{k-1}) e^{i theta_k} (a: the coefficient applied at the
    sample before), the applied coefficient never steps (each sample moves it by at most
    |u_new - u_old| / period) and the error e_k = u_k - u* follows, by hand, the mean of the ramp over a
    revolution: e_{k+1} = e_k - alpha (w e_k + (1 - w) e_{k-1}), w = (P + 1) / (2 P)."""
    P, alpha, T, c0 = 50, 0.5, 4e-5 - 4e-6j, 2e-4 + 1e-4j
    comp = SynchronousCompensator(T, alpha, P, limit=1e3, enabled=True)
    u_star = -c0 / T
    us, applied, a = [comp.u], [], 0j
    for k in range(40 * P):
        angle = 0.37 * k
        z = (c0 + T * a) * cmath.exp(1j * angle)
        before = comp.u
        hx, hy = comp.step(z.real, z.imag, angle)
        a = comp.applied
        applied.append(a)
        assert complex(hx, hy) == pytest.approx(a * cmath.exp(1j * angle), abs=1e-12)
        if comp.u != before:
            us.append(comp.u)
    steps = np.abs(np.diff(applied))
    assert steps.max() <= abs(us[1] - us[0]) / P * (1 + 1e-9)
    e, w = [u - u_star for u in us], (P + 1) / (2 * P)
    expect = [e[0], e[0] * (1 - alpha)]          # the first revolution ran with nothing applied
    for _ in range(len(e) - 2):
        expect.append(expect[-1] - alpha * (w * expect[-1] + (1 - w) * expect[-2]))
    assert np.allclose(e, expect, rtol=1e-9, atol=1e-9 * abs(u_star))
    assert abs(e[-1]) < 1e-6 * abs(u_star)
