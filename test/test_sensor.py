"""The displacement sensor model (amb_plant.model.sensor): offset, white noise and quantisation against their
definitions and statistics, its sensor.* schema keys, and what a headless controller reads through it."""

import math

import numpy as np
import pytest

from amb_controller import laws
from amb_plant import Config, ParameterError, simulate
from amb_plant.cli.main import cmd_params
from amb_plant.model.sensor import SensorModel
from amb_plant.sim.simulator import compiled_pid

QUIET = {"rotor.eccentricity": 0.0, "initial.x_r": 0.0, "initial.speed": 0.0}   # levitated at rest
SHORT = {"sim.duration": 0.05, "sim.window": 0.01}
INPUTS = np.random.default_rng(12345).uniform(-4e-4, 4e-4, size=(2000, 2))   # true displacements [m]


def reads(sensor: SensorModel, points=INPUTS) -> np.ndarray:
    return np.array([sensor.read(float(x), float(y)) for x, y in points])


def test_offset_shifts_each_axis_by_exactly_the_offset():
    out = reads(SensorModel(offset_x=5e-6, offset_y=-3e-6))
    # one float addition: exact up to the rounding of the sum (half an ulp of 4e-4 is 2.7e-20 m)
    np.testing.assert_allclose(out - INPUTS, np.broadcast_to([5e-6, -3e-6], INPUTS.shape), rtol=0, atol=1e-19)


def test_noise_is_white_gaussian_with_the_given_standard_deviation():
    sigma, n = 2e-6, 20000
    err = reads(SensorModel(noise=sigma, seed=3), np.full((n, 2), 1e-4)) - 1e-4
    for axis in err.T:
        assert axis.std() == pytest.approx(sigma, rel=0.03)   # the estimate's own spread: 1/sqrt(2n) = 0.5 %
        assert abs(axis.mean()) < 4 * sigma / math.sqrt(n)
        lag1 = np.corrcoef(axis[:-1], axis[1:])[0, 1]          # white: successive samples uncorrelated
        assert abs(lag1) < 4 / math.sqrt(n)
    assert abs(np.corrcoef(err[:, 0], err[:, 1])[0, 1]) < 4 / math.sqrt(n)   # independent axes


def test_quantisation_gives_multiples_of_the_quantum_within_half_of_it():
    q = 1e-7
    out = reads(SensorModel(quantum=q))
    steps = out / q
    assert np.all(np.abs(steps - np.round(steps)) <= 1e-9 * np.maximum(1.0, np.abs(steps)))
    assert np.all(np.abs(out - INPUTS) <= q / 2 * (1 + 1e-9))
    assert len(np.unique(np.round(steps))) > 1000   # not all one value: 2000 points over 8000 steps


def test_offset_comes_before_the_rounding_and_noise_before_it_too():
    q = 1e-6
    assert SensorModel(quantum=q, offset_x=0.4 * q, offset_y=0.6 * q).read(0.0, 0.0) == (0.0, q)
    out = reads(SensorModel(quantum=q, noise=3e-6, offset_x=1e-7, seed=1))
    steps = out / q
    assert np.all(np.abs(steps - np.round(steps)) <= 1e-9 * np.maximum(1.0, np.abs(steps)))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_reading_passes_through_unquantised(bad):
    sensor = SensorModel(quantum=1e-6, offset_y=1e-7)
    x, y = sensor.read(bad, 1.2345e-5)
    assert (math.isnan(x) if math.isnan(bad) else x == bad)
    assert y == 1.2345e-5 + 1e-7   # the other axis is left unrounded as well


def test_reset_repeats_the_sequence_and_the_seed_sets_it():
    sensor = SensorModel(noise=1e-6, seed=42)
    first = reads(sensor, INPUTS[:200])
    later = reads(sensor, INPUTS[:200])
    sensor.reset()
    assert np.array_equal(reads(sensor, INPUTS[:200]), first)
    assert not np.array_equal(later, first)   # without reset the draws go on
    assert np.array_equal(reads(SensorModel(noise=1e-6, seed=42), INPUTS[:200]), first)
    assert not np.any(reads(SensorModel(noise=1e-6, seed=43), INPUTS[:200]) == first)


def test_ideal_means_no_offset_noise_or_quantum_whatever_the_seed():
    assert SensorModel().ideal and SensorModel(seed=9).ideal
    for name in ("noise", "quantum", "offset_x", "offset_y"):
        assert not SensorModel(**{name: 1e-6}).ideal, name
    assert SensorModel().read(1e-4, -2e-4) == (1e-4, -2e-4)


def test_from_config_reads_the_sensor_keys():
    cfg = Config({"sensor.noise": 1e-6, "sensor.quantum": 1e-8, "sensor.offset_x": 2e-6, "sensor.offset_y": -1e-6,
                  "sensor.seed": 5})
    assert SensorModel.from_config(cfg) == SensorModel(1e-6, 1e-8, 2e-6, -1e-6, 5)


@pytest.mark.parametrize("values, words", [
    ({"sensor.noise": -1e-6}, ["sensor.noise", "-1e-06", "[0, 0.01] m"]),
    ({"sensor.quantum": 1e-13}, ["sensor.quantum", "1e-13", "0 or [1e-12, 0.01] m"]),
    ({"sensor.quantum": 0.02}, ["sensor.quantum", "0.02", "0 or [1e-12, 0.01] m"]),
    ({"sensor.offset_x": 0.011}, ["sensor.offset_x", "0.011", "[-0.01, 0.01] m"]),
    ({"sensor.seed": 2**31}, ["sensor.seed", "2147483648", "[0, 2.14748e+09]"]),
    ({"sensor.seed": 1.5}, ["sensor.seed", "1.5", "not a int"]),
])
def test_bad_sensor_values_name_the_key_value_and_range(values, words):
    for make in (lambda: Config(values), lambda: SensorModel(**{k.split(".")[1]: v for k, v in values.items()})):
        with pytest.raises(ParameterError) as err:
            make()
        message = str(err.value)
        assert "\n" not in message
        for word in words:
            assert word in message, (word, message)


def test_quantum_zero_and_the_smallest_nonzero_are_allowed():
    assert Config({"sensor.quantum": 0.0})["sensor.quantum"] == 0.0
    assert Config.load(None, ["sensor.quantum=1e-12"])["sensor.quantum"] == 1e-12


def test_amb_params_lists_the_sensor_keys(capsys):
    cmd_params(None)
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| `sensor.")]
    assert [row.split("`")[1] for row in rows] == [f"sensor.{n}" for n in
                                                   ("noise", "quantum", "offset_x", "offset_y", "seed")]
    assert "| m | 0 or [1e-12, 0.01] m |" in rows[1]


def test_headless_pid_regulates_what_it_reads_so_the_true_x_settles_at_minus_the_offset():
    """The PID's integral drives the reading x + 5 um to 0: the true rotor x settles at -5 um (with P alone
    it would be -K_p k_v / (K_p k_v - k_s) 5 um = -10 um), y stays at 0."""
    offset = 5e-6
    cfg = Config({**QUIET, "sensor.offset_x": offset, "sim.duration": 0.6, "sim.window": 0.05})
    assert not compiled_pid(cfg)
    r = simulate(cfg)
    w = r.end_window()
    assert r["x_r"][w].mean() == pytest.approx(-offset, rel=0.05)
    assert np.abs(r["y_r"]).max() < 1e-12
    summary = r.summary()
    assert summary["controller_law"] == "pid" and summary["contact_episodes"] == 0
    assert [line for line in summary["warnings"] if line.startswith("sensor: ")] == [
        "sensor: offsets x 5e-06 m, y 0 m: the controller reads these, the record and summary hold the true "
        "displacement"]


def test_an_external_controller_reads_the_sensor_and_the_record_holds_the_truth():
    offset = 3e-6
    cfg = Config({**QUIET, **SHORT, "sensor.offset_y": offset})
    seen = []
    r = simulate(cfg, controller=lambda s: (seen.append((s.x, s.y)), (0.0, 0.0))[1])
    read = np.array(seen)
    np.testing.assert_allclose(read[:, 0] - r["x_r"], 0.0, rtol=0, atol=1e-19)
    np.testing.assert_allclose(read[:, 1] - r["y_r"], offset, rtol=0, atol=1e-19)


def test_a_noisy_headless_run_repeats_with_its_seed():
    cfg = Config({**SHORT, "sensor.noise": 1e-6, "sensor.seed": 7})
    one, two = simulate(cfg), simulate(cfg)
    assert np.array_equal(one.rec, two.rec)
    other = simulate(cfg.with_values({"sensor.seed": 8}))
    assert not np.array_equal(one["v_cx"], other["v_cx"])


def test_an_ideal_sensor_keeps_the_compiled_pid_bit_for_bit():
    cfg = Config({**SHORT, "sensor.seed": 123})   # a seed alone adds nothing
    assert compiled_pid(cfg)
    compiled = simulate(cfg)
    interpreted = simulate(cfg, controller=laws.build(cfg))   # the law per tick, forced by passing it
    assert np.array_equal(compiled.rec, interpreted.rec)
    assert np.array_equal(compiled.episodes, interpreted.episodes, equal_nan=True) and compiled.episode_count > 0
    assert np.array_equal(compiled.rec, simulate(Config(SHORT)).rec)
    assert not [line for line in compiled.summary()["warnings"] if line.startswith("sensor")]
