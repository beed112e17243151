"""amb_plant: rotor / auxiliary bearing / magnetic bearing touchdown emulator (Keogh and Yong's model).

The physics (params, contact, magnetic, kernel, plant, thermal, frames, events) imports no ROS.
"""

from .params import Config, ParameterError
from .plant import Plant
from .simulator import simulate

__all__ = ["Config", "ParameterError", "Plant", "simulate"]
