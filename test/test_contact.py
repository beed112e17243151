"""Hertz line contact, eqs 1-5, against hand values and closed forms."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import lambertw

from amb_plant.contact import Y_CAP, contact_force, half_length, heat_flux, hertz_constants, penetration, pressure

# case-study data
R_R, R_B, L_B, C_R, E, NU = 0.0445, 0.045, 0.010, 0.5e-3, 2.1e11, 0.3
H = hertz_constants(R_R, R_B, L_B, C_R, E, E, NU, NU)


def test_effective_radius_and_modulus_by_hand():
    # R* = 45.0 * 44.5 / 0.5 mm = 4005 mm; 1/E* = 2 * 0.91 / 2.1e11  ->  E* = 1.1538e11 Pa
    assert H.r_star == pytest.approx(4.005, rel=1e-12)
    assert H.e_star == pytest.approx(1.153846e11, rel=1e-6)


def test_half_length_and_penetration_at_15kN_by_hand():
    # a = sqrt(4 * 4.005 * 15000 / (pi * 1.1538e11 * 0.01)) = 8.142 mm
    assert half_length(15e3, H, L_B) == pytest.approx(8.142e-3, rel=1e-3)
    # dr - c_r = 15000 / 3.6249e9 * (2/3 + ln(4 * 0.0445 * 0.045 / 8.142e-3^2)) = 4.138e-6 * 5.4612 = 22.60 um
    assert penetration(15e3, H.a_coef, H.b_coef) == pytest.approx(22.60e-6, rel=1e-3)
    assert contact_force(22.598e-6, H.a_coef, H.b_coef) == pytest.approx(15e3, rel=1e-4)


@pytest.mark.parametrize("pen", np.geomspace(1e-15, 1.2e-4, 40))
def test_inversion_matches_lambert_w(pen):
    # y (2/3 - ln y) = d  <=>  y = exp(2/3 + W_{-1}(-d e^{-2/3}))
    d = H.a_coef * pen / H.b_coef
    exact = H.b_coef * math.exp(2 / 3 + lambertw(-d * math.exp(-2 / 3), -1).real)
    assert contact_force(pen, H.a_coef, H.b_coef) == pytest.approx(exact, rel=1e-12)


def test_force_is_zero_out_of_contact_and_monotone_through_the_cap():
    assert contact_force(0.0, H.a_coef, H.b_coef) == 0.0
    assert contact_force(-1e-6, H.a_coef, H.b_coef) == 0.0
    pens = np.linspace(1e-9, 5e-4, 5001)
    f = np.array([contact_force(p, H.a_coef, H.b_coef) for p in pens])
    assert np.all(np.diff(f) > 0)
    cap_pen = penetration(Y_CAP * H.b_coef, H.a_coef, H.b_coef)
    below, above = (contact_force(cap_pen * (1 + s), H.a_coef, H.b_coef) for s in (-1e-9, 1e-9))
    assert above == pytest.approx(below, rel=1e-6)


def test_pressure_integrates_to_the_normal_force():
    f_c = 15e3
    a = half_length(f_c, H, L_B)
    total = quad(lambda s: pressure(s, a, H), -a, a)[0] * L_B
    assert total == pytest.approx(f_c, rel=1e-6)
    assert pressure(np.array([-1.01 * a, 1.01 * a]), a, H).tolist() == [0.0, 0.0]


def test_heat_flux_totals_friction_power():
    f_c, mu, omega = 15e3, 0.1, 1000.0
    a = half_length(f_c, H, L_B)
    power = quad(lambda s: heat_flux(s, a, H, mu, R_R, omega), -a, a)[0] * L_B
    assert power == pytest.approx(mu * f_c * R_R * omega, rel=1e-6)  # friction force x sliding speed [W]
