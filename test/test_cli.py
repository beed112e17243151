"""The amb command line, run as a user would."""

import json
import subprocess
import sys

import numpy as np
import pytest

SIM_KEYS = {"peak_contact_force_N", "steady_contact_force_N", "contact_episodes", "in_contact_at_end", "outcome",
            "phase_lag_deg", "orbit_radius_m", "max_displacement_m", "ticks", "sim_time_s", "wall_time_s",
            "realtime_factor"}
FLASH_KEYS = {"s_over_a", "temperature_rise_K", "max_rise_K", "max_at_s_over_a", "half_length_m", "peclet_bearing",
              "partition"}


def amb(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "amb_plant.cli", *args], capture_output=True, text=True, timeout=300)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_sim_json_plot_and_out(tmp_path):
    png, npz, csv = tmp_path / "f.png", tmp_path / "s.npz", tmp_path / "s.csv"
    out = json.loads(amb("sim", "--json", "--duration", "0.2", "--plot", str(png), "--out", str(npz)).stdout)
    assert SIM_KEYS | {"episodes"} <= out.keys()
    assert len(out["episodes"]) == out["contact_episodes"]
    assert out["ticks"] == 2000 and out["sim_time_s"] == pytest.approx(0.2)
    assert 0 <= out["phase_lag_deg"] < 360
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = np.load(npz)
    assert len(data["t"]) == 2000 and np.max(data["f_peak"]) == pytest.approx(out["peak_contact_force_N"])
    amb("sim", "--duration", "0.01", "--set", "sim.window=0.01", "--out", str(csv))
    assert csv.read_text().splitlines()[0].startswith("t,x_r,y_r")


@pytest.mark.parametrize("args, words", [
    (("sim", "--set", "k_b=-5"), ["bearing.stiffness", "k_b", "-5"]),
    (("sim", "--set", "frobnicate=2"), ["frobnicate"]),
    (("sim", "--config", "/nonexistent.yaml"), ["/nonexistent.yaml", "does not exist"]),
    (("sweep", "--beta", "10:0:5"), ["--beta", "10:0:5"]),
])
def test_bad_input_is_one_line_naming_the_problem(args, words):
    proc = amb(*args, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("amb: error:")
    for w in words:
        assert w in lines[0]


def test_flash_json():
    out = json.loads(amb("flash", "--set", "f_c=15000", "--set", "flash.points=41", "--json").stdout)
    assert FLASH_KEYS <= out.keys()
    assert len(out["s_over_a"]) == len(out["temperature_rise_K"]) == 41
    assert out["max_rise_K"] == pytest.approx(max(out["temperature_rise_K"]))


def test_sweep_writes_map_json_and_figure(tmp_path):
    proc = amb("sweep", "--beta=-135,135", "--V", "0.2", "--duration", "0.05", "--set", "sim.window=0.02",
               "--jobs", "2", "--out", str(tmp_path), "--json")
    summary = json.loads(proc.stdout)
    assert summary["complete"] and summary["points"] == 2
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert sorted(p["beta_deg"] for p in data["points"]) == [-135.0, 135.0]
    assert all(p["peak_contact_force_N"] > 1e3 for p in data["points"])
    assert (tmp_path / "sweep.png").stat().st_size > 10_000


def test_params_lists_every_key_with_units():
    out = amb("params").stdout
    assert "`bearing.clearance` | c_r | 0.0005 | m |" in out
