"""The paper's case study (figures 2-4 statements) and the integrator's convergence."""

import pytest

from amb_plant import Config, simulate

CFG = Config()  # defaults are the case study, beta = +135 deg, 0.6 s


@pytest.fixture(scope="module")
def rub():
    return simulate(CFG).summary()


def test_beta_plus_135_bounces_over_40kN_then_rubs_near_15kN(rub):
    # paper: "multiple bounces occur with peak levels over 40 kN before continuous rub occurs with an
    # eventual steady state of around 15 kN"; figure 3(a) "a forward circular rub mode"
    assert rub["peak_contact_force_N"] > 40e3
    assert rub["steady_contact_force_N"] == pytest.approx(15e3, rel=0.15)
    assert rub["outcome"] == "forward rub"
    assert rub["contact_episodes"] > 3
    assert rub["in_contact_at_end"]


def test_rub_phase_lag_is_well_below_90_while_free_is_near_180(rub):
    free = simulate(CFG.with_values({"x_r0": 0.0, "V": 0.0, "e": 0.1e-3})).summary()
    assert free["contact_episodes"] == 0
    assert free["phase_lag_deg"] > 160  # paper: "nearly 180 deg" without contact
    assert rub["phase_lag_deg"] < 60  # paper: "around 40 deg" in the rub
    assert free["phase_lag_deg"] - rub["phase_lag_deg"] > 90  # the paper's central point


def test_rub_radius_sits_on_the_clearance_plus_mount_and_hertz_deflection(rub):
    # steady rub: r = c_r + f_c / k_b + Hertz penetration (22.6 um at 15 kN, test_contact) within a few um
    f = rub["steady_contact_force_N"]
    expected = CFG["c_r"] + f / CFG["k_b"] + 22.6e-6 * (f / 15e3) ** 0.9
    assert rub["orbit_radius_m"] == pytest.approx(expected, abs=5e-6)


@pytest.mark.parametrize("changes", [{}, {"k_b": 3e8}, {"c_b": 2e4}, {"mu": 0.3}, {"bearing.model": "rolling"}])
def test_halving_the_internal_step_changes_peak_and_steady_force_below_half_a_percent(changes):
    # coarse: the automatic count (sim.substeps = 0: the static count where a contact may start, each contact
    # tick its own, substeps module); fine: every tick at twice the static count
    from amb_plant.sim.plant import auto_substeps

    base = CFG.with_values(changes)
    coarse = simulate(base).summary()
    fine = simulate(base.with_values({"sim.substeps": 2 * auto_substeps(base)})).summary()
    assert coarse["outcome"] == fine["outcome"] and coarse["contact_episodes"] == fine["contact_episodes"]
    for key in ("peak_contact_force_N", "steady_contact_force_N"):
        assert fine[key] == pytest.approx(coarse[key], rel=0.005), key
