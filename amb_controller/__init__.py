"""Controllers for the amb_plant emulator: plain Python laws, usable in-process or from a ROS node."""

from .pid import PID, PIDGains, pid_update

__all__ = ["PID", "PIDGains", "pid_update"]
