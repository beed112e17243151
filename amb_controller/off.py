"""Amplifiers off: V_c = 0 on both axes. The magnetic bearing's bias flux then pulls the rotor off centre
(negative stiffness k_s, amb_plant.model.magnetic.linearise) and it falls into the auxiliary bearing: the
classic amplifier-failure touchdown."""

from __future__ import annotations


class AmplifiersOff:
    """A law that commands 0 V whatever it sees."""

    @classmethod
    def from_config(cls, cfg) -> "AmplifiersOff":
        return cls()

    def reset(self) -> None:
        pass

    def retune(self, cfg) -> None:
        pass

    def step(self, x: float, y: float, angle: float) -> tuple[float, float]:
        return 0.0, 0.0

    def __call__(self, sample) -> tuple[float, float]:
        return 0.0, 0.0
