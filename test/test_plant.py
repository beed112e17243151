"""Plant stepping, controller paths, friction direction, shocks and contact episodes."""

import math

import numpy as np
import pytest

from amb_controller.pid import PID, PIDGains
from amb_plant import Config, Plant, simulate

CFG = Config({"sim.duration": 0.15, "sim.window": 0.05})


def test_python_controller_loop_equals_the_in_kernel_loop_bit_for_bit():
    pid = PID(PIDGains.from_config(CFG))
    python = simulate(CFG, controller=lambda s: pid.step(s.x, s.y))
    kernel = simulate(CFG)
    assert np.array_equal(python.rec, kernel.rec)
    assert np.array_equal(python.episodes, kernel.episodes, equal_nan=True)


def test_zero_delay_applies_the_command_in_the_same_tick():
    seen = []

    def controller(sample):
        seen.append(sample.tick)
        return (1.0, -1.0) if sample.tick == 0 else (0.0, 0.0)

    for delay, applied_at in ((0, 0), (1, 1)):
        short = CFG.with_values({"controller.delay_samples": delay, "sim.duration": 0.001, "sim.window": 0.001})
        r = simulate(short, controller=controller)
        assert r["v_cx"][applied_at] == 1.0 and r["v_cy"][applied_at] == -1.0
        assert np.count_nonzero(r["v_cx"]) == 1


def test_friction_direction_follows_the_slip_so_negative_speed_mirrors_the_run():
    """Reflect y -> -y: spin, unbalance phase and incidence change sign, the motion is the mirror image."""
    cfg = CFG.with_values({"phi": 0.3})
    mirror = cfg.with_values({"Omega": -cfg["Omega"], "phi": -0.3, "beta": -cfg["beta"], "y_r0": -cfg["y_r0"]})
    a, b = simulate(cfg), simulate(mirror)
    assert a.summary()["contact_episodes"] > 0
    np.testing.assert_allclose(b["x_r"], a["x_r"], atol=1e-9)
    np.testing.assert_allclose(b["y_r"], -a["y_r"], atol=1e-9)
    np.testing.assert_allclose(b["f_c"], a["f_c"], rtol=1e-6, atol=1e-3)


@pytest.mark.parametrize("omega", [1000.0, -1000.0])
def test_friction_impulse_is_mu_times_the_normal_impulse_against_the_slip(omega):
    """Radial impact at (-c_r, 0) moving -x: the rotor surface there slides along -y for positive spin, so
    friction pushes the rotor +y, with a tangential impulse mu times the normal one (Coulomb, gross slip).
    The controller is off so that it does not answer the y motion during the 1 ms impact."""
    mu = 0.1
    cfg = CFG.with_values({"e": 0.0, "Omega": omega, "mu": mu, "x_r0": -0.45e-3, "V": 0.2, "beta": 180.0,
                           "sim.duration": 0.004, "sim.window": 0.001,
                           "controller.kp": 0.0, "controller.ki": 0.0, "controller.kd": 0.0})
    r = simulate(cfg)
    start, end = r.episodes[0, :2]
    before, after = np.searchsorted(r["t"], start) - 1, np.searchsorted(r["t"], end) + 1
    dvx = r["vx_r"][after] - r["vx_r"][before]
    dvy = r["vy_r"][after] - r["vy_r"][before]
    assert dvx > 0.3  # bounced back
    assert dvy * np.sign(omega) > 0
    assert abs(dvy) / dvx == pytest.approx(mu, rel=0.06)


def test_velocity_shock_at_t0_equals_the_eq8_initial_velocity():
    still = CFG.with_values({"V": 0.0, "shock.kind": "velocity", "shock.time": 0.0, "shock.speed": 0.2,
                             "shock.beta_deg": 135.0})
    assert np.array_equal(simulate(still).rec, simulate(CFG).rec)


def test_velocity_shock_applied_during_a_run_causes_contact():
    plant = Plant(CFG.with_values({"x_r0": 0.0, "V": 0.0, "e": 0.0}))
    pid = PID(PIDGains.from_config(plant.cfg))
    for _ in range(100):
        plant.step(*pid.step(plant.sample().x, plant.sample().y))
    assert plant.episode_count == 0
    plant.kick(1.0, 45.0)
    for _ in range(100):
        s = plant.sample()
        plant.step(*pid.step(s.x, s.y))
    assert plant.episode_count >= 1 and plant.peak_force > 1e3


def test_base_pulse_throws_the_rotor_into_the_bearing_along_minus_its_direction():
    cfg = CFG.with_values({"x_r0": 0.0, "V": 0.0, "e": 0.0, "shock.kind": "pulse", "shock.time": 0.01,
                           "shock.peak_g": 30.0, "shock.duration": 0.01, "shock.direction_deg": 0.0})
    r = simulate(cfg)
    first = np.argmax(r["contact"] > 0)
    assert r.episode_count >= 1
    assert r["t"][first] > 0.01
    assert r["x_r"][first] < -0.4e-3  # the housing moves +x, the rotor lags towards -x


def test_episodes_are_ordered_and_carry_the_peak():
    r = simulate(Config())
    ep = r.episodes
    assert r.episode_count == len(ep) > 3
    starts, ends = ep[:, 0], ep[:-1, 1]
    assert np.all(np.diff(starts) > 0) and np.all(ends > starts[:-1]) and np.all(ends < starts[1:])
    assert np.nanmax(ep[:, 2]) == pytest.approx(r.summary()["peak_contact_force_N"], rel=1e-12)
    assert math.isnan(ep[-1, 1]) == r.in_contact_at_end


def test_plant_reports_contact_state_and_applies_configured_shocks():
    plant = Plant(Config({"x_r0": 0.0, "V": 0.0, "e": 0.0, "shock.kind": "pulse", "shock.peak_g": 50.0,
                          "shock.duration": 0.005}))
    pid = PID(PIDGains.from_config(plant.cfg))
    assert "half-sine 50 g" in plant.apply_shock()
    for _ in range(300):
        s = plant.sample()
        plant.step(*pid.step(s.x, s.y))
    table = plant.episode_table()
    finished = table[~np.isnan(table[:, 1])]
    assert plant.last_contact_end == finished[-1, 1]
    assert plant.in_contact == (plant.contact_force > 0.0)
    assert plant.peak_force == pytest.approx(np.max(table[:, 2]), rel=1e-12)
    assert "no shock" in Plant(Config()).apply_shock()


def test_running_record_summary_equals_the_full_record():
    """The plant node keeps only the last sim.window of rows: its summary is the full record's."""
    from amb_plant.sim.results import RunningRecord

    cfg = Config.load("config/case_study.yaml", ["sim.duration=0.25", "sim.window=0.05"])
    res = simulate(cfg)
    one, chunks = RunningRecord(cfg), RunningRecord(cfg)
    for k, row in enumerate(res.rec):
        one.row(k)[:] = row
        one.commit(k)
    for k0 in range(0, res.ticks, 700):
        chunks.commit_rows(k0, res.rec[k0:k0 + 700])
    assert len(one.rows) == 502 < res.ticks
    args = (res.episode_count, res.in_contact_at_end, res.wall_time_s)
    full = {k: v for k, v in res.summary().items() if k not in ("end", "controller_law")}  # the runner's keys
    # run-wide, from the plant (like the episode count): the work of friction and the first episode's start
    kw = {"friction_energy": res.friction_energy, "first_contact_s": float(res.episodes[0, 0])}
    assert one.summary(*args, **kw) == chunks.summary(*args, **kw) == full
