"""Flash temperature, eqs 10-11: the integral against a direct superposition, the trailing-edge maximum,
the high-Peclet scaling, and the partition coefficient."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import k0

from amb_plant import Config
from amb_plant.model.contact import hertz_of
from amb_plant.model.thermal import flash_temperature, partition

CFG = Config()


def test_profile_equals_direct_superposition_of_moving_line_sources():
    """Eq 11 is the heat flux alpha q(s') of eq 5 spread with the moving line-source kernel
    e^{U (s - s') / 2 kappa} K_0(U |s - s'| / 2 kappa) / (2 pi K); integrate that in s' directly, at low
    speed where the kernel is smooth enough for plain quadrature."""
    omega_c = 0.5  # rad/s -> Pe ~ 10
    res = flash_temperature(CFG, f_c=15e3, omega_c=omega_c, points=9)
    h = hertz_of(CFG)
    a, U, kap, K = res.half_length_m, CFG["R_r"] * omega_c, CFG["kappa_b"], CFG["K_b"]

    def q_b(sp):
        return res.partition * CFG["mu"] * h.e_star * U / (2 * h.r_star) * math.sqrt(max(a * a - sp * sp, 0.0))

    for x, rise in zip(res.s_over_a[1:-1], res.temperature_rise_K[1:-1]):
        s = x * a

        def g(sp, s=s):
            return q_b(sp) * math.exp(U * (s - sp) / (2 * kap)) * k0(U * abs(s - sp) / (2 * kap)) / (2 * math.pi * K)

        direct = quad(g, -a, s, limit=200)[0] + quad(g, s, a, limit=200)[0]
        assert rise == pytest.approx(direct, rel=1e-5)


def test_maximum_lies_towards_the_trailing_edge_and_the_leading_edge_is_cold():
    res = flash_temperature(CFG, f_c=15e3)
    assert 0.3 < res.max_at_s_over_a < 1.0  # paper: "maxima towards the trailing edge"
    assert res.temperature_rise_K[0] < 1e-3 * res.max_rise_K


def test_high_peclet_rise_scales_as_force_to_the_three_quarters():
    """At Pe ~ 1e4, e^u K_0(u) ~ sqrt(pi / 2u), so the integral ~ Pe^{3/2} at fixed s/a and Pe ~ a ~ sqrt(f_c);
    the coefficient of eq 11 does not depend on f_c (alpha = 1/2 for equal materials)."""
    low, high = (flash_temperature(CFG, f_c=f, points=101).max_rise_K for f in (5e3, 20e3))
    assert high / low == pytest.approx(4.0**0.75, rel=0.01)


def test_rise_is_proportional_to_friction():
    base = flash_temperature(CFG, f_c=15e3, points=21).temperature_rise_K
    triple = flash_temperature(CFG.with_values({"mu": 0.3}), f_c=15e3, points=21).temperature_rise_K
    np.testing.assert_allclose(triple, 3 * base, rtol=1e-12)


def test_partition_coefficient():
    assert partition(100.0, 100.0, 35.0, 35.0) == 0.5
    # a better-conducting bearing takes more than half: 1 / (1 + K_b/K_r ...) with K_b/K_r = 1/3 -> 3/4
    assert partition(50.0, 50.0, 35.0, 105.0) == pytest.approx(0.75)
    assert partition(0.0, 3.0, 35.0, 35.0) == pytest.approx(1 / 1.5)


def test_bad_inputs_are_rejected():
    with pytest.raises(ValueError, match="f_c"):
        flash_temperature(CFG, f_c=-1.0)
    with pytest.raises(ValueError, match="omega_c"):
        flash_temperature(CFG.with_values({"Omega": 0.0}), f_c=1e3)


def test_max_rise_table_interpolates_the_direct_profile():
    from amb_plant.model.thermal import MaxRiseTable

    table = MaxRiseTable(CFG, f_min=1e3, f_max=1e5, points=11, profile_points=41)
    for f in (1.7e3, 15e3, 44e3):
        direct = flash_temperature(CFG, f_c=f, points=41).max_rise_K
        assert table(f) == pytest.approx(direct, rel=0.01)
    assert table(0.0) == 0.0
