"""Regenerate the README's rolling-bearing table and docs/img/rolling_race.png: the four case-study runs
(headless, 0.6 s, default step) with the bush and the rolling bearing. Run from the repository root:
``.venv/bin/python docs/rolling_table.py`` prints the table's markdown rows."""

from __future__ import annotations

import math

from amb_plant import Config, simulate
from amb_plant.sim.plots import race_figure, save
from amb_plant.sim.results import rolling_speed

CASES = (("beta = +135", []), ("beta = -135", ["beta=-135"]), ("k_b = 3e8", ["k_b=3e8"]), ("c_b = 2e4", ["c_b=2e4"]))


def row(label: str, model: str, s: dict) -> str:
    energy = s["friction_energy_J"]
    energy_text = f"{energy / 1e3:.1f} kJ" if energy >= 1e4 else f"{energy:.0f} J"
    spin = s.get("race_spinup_time_s", math.nan)
    spin_text = "" if model == "bush" else f"{spin * 1e3:.1f} ms"
    stator = f"at {s['stator_contact_time_s'] * 1e3:.1f} ms" if s["stator_contact"] else "no"
    peak, steady = s["peak_contact_force_N"] / 1e3, s["steady_contact_force_N"] / 1e3
    return (f"| {label} | {model} | {peak:.1f} kN | {steady:.2f} kN | {s['contact_episodes']} | {s['outcome']} "
            f"| {spin_text} | {energy_text} | {stator} |")


def main() -> None:
    races, speeds = [], []
    for label, changes in CASES:
        for model in ("bush", "rolling"):
            cfg = Config.load("config/case_study.yaml", changes + [f"bearing.model={model}"])
            run = simulate(cfg)
            s = run.summary()
            print(row(label if model == "bush" else "", model, s))
            if model == "rolling":
                races.append((label, run["t"], run["race_speed"], run["f_c"]))
                speeds.append(s["race_speed_end_rad_s"])
                rolling = rolling_speed(cfg)
    print(f"race end speed {min(speeds):.1f}-{max(speeds):.1f} rad/s (rolling speed {rolling:.1f})")
    save(race_figure(races, rolling), "docs/img/rolling_race.png")


if __name__ == "__main__":
    main()
