"""Discrete PID law for one AMB axis: filtered derivative, clamped integral with anti-windup, clamped output.

Plain Python on plain sequences, so the same source runs interpreted in the ROS controller node and,
compiled by numba, inside the headless simulator's loop; both give identical numbers.

Per sample k, with error e_k = measured displacement [m] (set point 0), sample period T [s]:

    D_k = (tau D_{k-1} + e_k - e_{k-1}) / (tau + T)      derivative through 1/(tau s + 1), backward Euler
    I_k = clamp(I_{k-1} + T e_k, +-integral_limit / ki)  frozen while the output is saturated the same way
    V_k = clamp(kp e_k + ki I_k + kd D_k, +-u_max)       control voltage [V]

Its transfer function in the linear range is G(z) = kp + ki T z/(z - 1) + kd (1 - 1/z)/(tau + T - tau/z).
"""

from __future__ import annotations

from dataclasses import dataclass

# layout of the gains vector
KP, KI, KD, TAU, DT, U_MAX, I_LIMIT = range(7)
# layout of one axis' state vector
INTEGRAL, DERIVATIVE, LAST_ERROR, STARTED = range(4)
STATE_SIZE = 4


def pid_update(gains, state, error):
    """Advance one axis by one sample: returns the control voltage [V] for ``error`` [m]; updates ``state``."""
    kp = gains[KP]
    ki = gains[KI]
    kd = gains[KD]
    tau = gains[TAU]
    dt = gains[DT]
    u_max = gains[U_MAX]
    if state[STARTED] == 0.0:
        state[LAST_ERROR] = error
        state[STARTED] = 1.0
    deriv = (tau * state[DERIVATIVE] + (error - state[LAST_ERROR])) / (tau + dt)
    integ = state[INTEGRAL] + dt * error
    if ki > 0.0:
        i_max = gains[I_LIMIT] / ki
        integ = min(max(integ, -i_max), i_max)
    u = kp * error + ki * integ + kd * deriv
    if (u > u_max and error > 0.0) or (u < -u_max and error < 0.0):
        integ = state[INTEGRAL]
        u = kp * error + ki * integ + kd * deriv
    state[INTEGRAL] = integ
    state[DERIVATIVE] = deriv
    state[LAST_ERROR] = error
    return min(max(u, -u_max), u_max)


@dataclass(frozen=True)
class PIDGains:
    """PID gains on displacement: kp [V/m], ki [V/(m s)], kd [V s/m], derivative_tau [s], dt [s],
    u_max [V] (output clamp, the AMB reference voltage V_0), integral_limit [V]."""

    kp: float
    ki: float
    kd: float
    derivative_tau: float
    dt: float
    u_max: float
    integral_limit: float

    def vector(self) -> list[float]:
        return [self.kp, self.ki, self.kd, self.derivative_tau, self.dt, self.u_max, self.integral_limit]

    @classmethod
    def from_config(cls, cfg) -> "PIDGains":
        """Gains from an amb_plant Config (controller.*, amb.bias_voltage, sim.rate_hz)."""
        return cls(cfg["controller.kp"], cfg["controller.ki"], cfg["controller.kd"],
                   cfg["controller.derivative_tau"], 1.0 / cfg["sim.rate_hz"], cfg["amb.bias_voltage"],
                   cfg["controller.integral_limit"])


class PID:
    """Two-axis PID controller: ``step(x, y) -> (V_cx, V_cy)`` once per sample."""

    def __init__(self, gains: PIDGains):
        self.gains = gains
        self._g = gains.vector()
        self.reset()

    def retune(self, gains: PIDGains) -> None:
        """Use ``gains`` from the next sample on; the state (integral, derivative filter) is kept."""
        self.gains = gains
        self._g = gains.vector()

    def reset(self) -> None:
        self._sx = [0.0] * STATE_SIZE
        self._sy = [0.0] * STATE_SIZE

    def step(self, x: float, y: float) -> tuple[float, float]:
        """Control voltages [V] for the measured displacements x, y [m]."""
        return pid_update(self._g, self._sx, x), pid_update(self._g, self._sy, y)
