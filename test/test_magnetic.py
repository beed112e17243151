"""AMB force law, eq 6: linearisation, clamps and saturation."""

import pytest

from amb_plant import Config
from amb_plant.model.magnetic import amb_force, linearise

CFG = Config()
ARGS = (CFG["c_m"], CFG["amb.k_m"], CFG["amb.k_f"], CFG["amb.bias_voltage"])


def test_analytic_linearisation_matches_finite_differences():
    lin = linearise(*ARGS)
    h_z, h_v = 1e-9, 1e-5
    k_s = (amb_force(h_z, 0.0, *ARGS) - amb_force(-h_z, 0.0, *ARGS)) / (2 * h_z)
    k_v = -(amb_force(0.0, h_v, *ARGS) - amb_force(0.0, -h_v, *ARGS)) / (2 * h_v)
    assert k_s == pytest.approx(lin.k_s, rel=1e-6)
    assert k_v == pytest.approx(lin.k_v, rel=1e-6)
    # the documented design point: 1 MN/m negative stiffness, 80 N/V, 1 kN saturation
    assert (lin.k_s, lin.k_v, lin.saturation_force) == pytest.approx((1e6, 80.0, 1e3), rel=1e-9)


def test_force_is_odd_and_restoring_for_positive_voltage():
    assert amb_force(1e-4, 2.0, *ARGS) == pytest.approx(-amb_force(-1e-4, -2.0, *ARGS), rel=1e-12)
    assert amb_force(0.0, 2.0, *ARGS) < 0.0


def test_voltage_is_clamped_to_the_reference():
    v0 = ARGS[3]
    assert amb_force(1e-4, 3 * v0, *ARGS) == amb_force(1e-4, v0, *ARGS)
    assert amb_force(1e-4, -3 * v0, *ARGS) == amb_force(1e-4, -v0, *ARGS)


def test_force_saturates_and_stays_finite_at_the_stator():
    sat = ARGS[1] / ARGS[2]
    for z in (0.999 * ARGS[0], ARGS[0], 2 * ARGS[0]):
        f = amb_force(z, 0.0, *ARGS)
        assert 0.0 < f <= sat
    assert amb_force(ARGS[0], 0.0, *ARGS) == pytest.approx(sat, rel=1e-6)
