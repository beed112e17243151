"""Headless closed-loop runs: the plant with the PID law in-kernel, or with any Python controller."""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np
from tqdm import tqdm

from amb_controller.pid import STATE_SIZE, PIDGains

from . import kernel as K
from .params import Config
from .plant import Plant, Sample
from .results import SimResult

Controller = Callable[[Sample], "tuple[float, float]"]
CHUNK = 2000  # ticks per compiled call: keeps Ctrl-C and the progress bar responsive


def simulate(cfg: Config, controller: Controller | None = None, *, progress: bool = False) -> SimResult:
    """Run ``sim.duration`` seconds from eq 8's initial conditions, applying the configured shock.

    With ``controller=None`` the amb_controller PID runs inside the compiled loop. Otherwise
    ``controller(sample) -> (v_cx, v_cy)`` is called every tick; either way the command answering
    sample k is applied during tick k + controller.delay_samples (zero until then). Ctrl-C stops the
    run early and returns what was computed so far.
    """
    plant = Plant(cfg)
    n = int(round(cfg["sim.duration"] * cfg["sim.rate_hz"]))
    rec = np.full((n, len(K.REC_COLUMNS)), np.nan)
    kick_tick, kick = schedule_shock(cfg, plant)
    delay = cfg["controller.delay_samples"]
    if controller is None:
        gains = np.array(PIDGains.from_config(cfg).vector())
        pid_x, pid_y = np.zeros(STATE_SIZE + 1), np.zeros(STATE_SIZE + 1)
        # zero ticks: loads (or compiles) the kernel so that neither counts in the wall time
        K.run_pid(plant.state, plant.p, gains, pid_x, pid_y, delay, 0, 0, -1, 0.0, 0.0, plant.monitor, plant.episodes, rec)
    bar = tqdm(total=n, unit="tick", disable=not progress, desc="sim", leave=False)
    start = time.perf_counter()
    done = 0
    try:
        if controller is None:
            while done < n:
                m = min(CHUNK, n - done)
                K.run_pid(plant.state, plant.p, gains, pid_x, pid_y, delay, done, m, kick_tick, kick[0], kick[1],
                          plant.monitor, plant.episodes, rec[done:done + m])
                done += m
                bar.update(m)
        else:
            pending = (0.0, 0.0)
            for k in range(n):
                if k == kick_tick:
                    plant.add_velocity(*kick)
                command = controller(plant.sample())
                if delay:
                    command, pending = pending, command
                plant.record(rec[k])
                plant.step_recorded(rec[k], *command)
                done = k + 1
                if done % CHUNK == 0 or done == n:
                    bar.update(done - bar.n)
    except KeyboardInterrupt:
        pass
    finally:
        bar.close()
    wall = time.perf_counter() - start
    rec = rec[:done]
    return SimResult(cfg, rec, plant.episode_table(), plant.episode_count, plant.in_contact, wall)


def schedule_shock(cfg: Config, plant: Plant) -> tuple[int, tuple[float, float]]:
    """Tick of a velocity shock and its (dvx, dvy) [m/s]; a pulse is set on the plant directly."""
    kind = cfg["shock.kind"]
    if kind == "velocity":
        b = math.radians(cfg["shock.beta_deg"])
        v = cfg["shock.speed"]
        return int(round(cfg["shock.time"] * cfg["sim.rate_hz"])), (v * math.cos(b), v * math.sin(b))
    if kind == "pulse":
        plant.pulse(cfg["shock.peak_g"], cfg["shock.duration"], cfg["shock.direction_deg"], start=cfg["shock.time"])
    return -1, (0.0, 0.0)
