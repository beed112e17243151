"""The plant node's sync modes as ROS-free runners: each advances a PlantRun through a Port.

- ``lockstep.Lockstep``: publish sample k, wait for its answer (bit-identical to ``amb sim``);
- ``realtime.Realtime``: paced to the wall clock, the newest valid command held (zero-order hold);
- ``internal.Internal``: the configured law in-process, in chunks.

A runner's ``start()`` is called when ticking (re)starts (after waiting or a pause), ``step()`` runs
one tick (or chunk), ``stop()`` when ticking pauses, ``finish()`` when the run ends (its last, partial
window of decimated messages goes out: runners.window). ``build(mode, ...)`` makes the mode's runner.
"""

from __future__ import annotations

from .port import Log, Port, Settings

MODES = ("lockstep", "realtime", "internal")


def build(mode: str, run, port: Port, settings: Settings, log: Log, probe=None):
    """The runner of sync mode ``mode`` (one of MODES) over ``run`` (amb_plant.hil.plant_run.PlantRun); realtime
    times its ticks' calls into ``probe`` (amb_plant.hil.tick_probe.TickProbe) if given."""
    if mode == "lockstep":
        from .lockstep import Lockstep
        return Lockstep(run, port, settings, log)
    if mode == "realtime":
        from .realtime import Realtime
        return Realtime(run, port, settings, log, probe)
    if mode == "internal":
        from .internal import Internal
        return Internal(run, port, settings, log)
    raise ValueError(f"mode = {mode!r} is not allowed: one of {', '.join(MODES)}")
