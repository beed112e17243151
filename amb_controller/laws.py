"""Controller laws chosen by name (``controller.law``): each is one module with a ``from_config(cfg)``.

A law object has ``step(x, y, angle) -> (V_cx, V_cy)`` [V] once per sample, ``reset()``, ``retune(cfg)``
(new gains at the next sample, state kept) and ``__call__(sample)`` (a controller for
amb_plant.simulate). The ROS controller node, ``amb sim`` and the plant's internal mode all build the law
through ``build``; a new law is a new module plus one line in ``LAWS``.

``compiled(cfg)`` says when the numba PID inside amb_plant's kernel computes exactly what the law does
(the PID with harmonic compensation off, reading an ideal sensor: the kernel's PID reads the true
displacement): then the headless loops use it; otherwise they call the law interpreted, once per tick, on
the sensor's reading (amb_plant.sensor).
"""

from __future__ import annotations

from importlib import import_module

# name -> "module:factory"; the factory takes an amb_plant Config
LAWS: dict[str, str] = {
    "pid": "amb_controller.law:AMBController.from_config",
    "off": "amb_controller.off:AmplifiersOff.from_config",
}
NAMES: tuple[str, ...] = tuple(LAWS)


def build(cfg):
    """The law named by ``cfg["controller.law"]``, built from ``cfg``."""
    module, _, attr = LAWS[cfg["controller.law"]].partition(":")
    factory = import_module(module)
    for part in attr.split("."):
        factory = getattr(factory, part)
    return factory(cfg)


def compiled(cfg) -> bool:
    """True when amb_plant's compiled PID equals the configured law bit for bit: the PID without harmonic
    compensation, and an ideal sensor (amb_plant.sensor.SensorModel.ideal)."""
    from amb_plant.sensor import SensorModel

    return cfg["controller.law"] == "pid" and not cfg["controller.harmonic"] and SensorModel.from_config(cfg).ideal
