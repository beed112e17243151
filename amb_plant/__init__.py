"""amb_plant: rotor / auxiliary bearing / magnetic bearing touchdown emulator (Keogh and Yong's model).

The physics (params, contact, magnetic, kernel, plant, thermal, frames, events) imports no ROS. The
package face is lazy: ``from amb_plant import simulate`` loads numba then, and ``import
amb_plant.hil.interface`` (constants) loads neither numba nor matplotlib.
"""

from importlib import import_module

_FACE = {"Config": "params", "ParameterError": "params", "Plant": "sim.plant", "simulate": "sim.simulator"}

__all__ = sorted(_FACE)


def __getattr__(name: str):
    if name in _FACE:
        return getattr(import_module(f".{_FACE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
