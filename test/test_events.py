"""Outcome classification on synthetic end windows with known answers."""

import numpy as np
import pytest

from amb_plant.model.events import classify

DT = 1e-4
T = np.arange(1000) * DT


def orbit(rate):
    return 0.55e-3 * np.cos(rate * T), 0.55e-3 * np.sin(rate * T)


@pytest.mark.parametrize("share, rate, spin, expected", [
    (np.zeros(1000), 1000.0, 1000.0, "free"),
    (np.where(np.arange(1000) % 100 < 20, 1.0, 0.0), 1000.0, 1000.0, "bouncing"),
    (np.ones(1000), 1000.0, 1000.0, "forward rub"),
    (np.ones(1000), -3000.0, 1000.0, "backward whirl"),
    (np.ones(1000), -1000.0, -1000.0, "forward rub"),
    (np.ones(1000), 1000.0, -1000.0, "backward whirl"),
])
def test_classify(share, rate, spin, expected):
    x, y = orbit(rate)
    assert classify(share, x, y, DT, spin) == expected
