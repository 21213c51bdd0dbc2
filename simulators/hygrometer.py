"""The glove box's hygrometer: a humidity/temperature transmitter with two 0–1 V outputs, each
read by a Keysight 34465A twin (:mod:`simulators.keysight_34465a`).

The transmitter reads the air of the lab's glove box (``lab.environment.box``, a
:class:`simulators.glovebox.GloveBox`) at the lab clock's time, or the room (:data:`ROOM`)
when the rig is not in a box. Each output is linear, V = (x − x₀)/(x₁ − x₀) volts for x
between the values x₀ at 0 V and x₁ at 1 V, held within 0–1 V.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ROOM", "TransmitterOutput", "HUMIDITY_OUTPUT", "TEMPERATURE_OUTPUT"]

#: The room outside the box (fraction, °C).
ROOM = {"humidity": 0.40, "temperature": 22.0}


def _air(lab):
    """(relative humidity as a fraction, °C) the transmitter sits in, at the lab's time."""
    box = getattr(getattr(lab, "environment", None), "box", None)
    if box is None:
        return ROOM["humidity"], ROOM["temperature"]
    return box.humidity(lab.clock.time()), box.temperature_c


@dataclass(frozen=True)
class TransmitterOutput:
    """One analog output: `quantity` ("humidity" in %RH or "temperature" in °C) and its true
    values at 0 V and at 1 V."""

    quantity: str
    at_0v: float
    at_1v: float

    def __post_init__(self):
        if self.quantity not in ("humidity", "temperature"):
            raise ValueError(f"`quantity` must be 'humidity' or 'temperature', got "
                             f"{self.quantity!r}.")
        if not (np.isfinite(self.at_0v) and np.isfinite(self.at_1v)
                and self.at_0v != self.at_1v):
            raise ValueError(f"`at_0v`, `at_1v` must be two different finite values, got "
                             f"{self.at_0v!r}, {self.at_1v!r}.")

    def volts(self, lab) -> float:
        """The output's voltage now (the lab clock's time), V."""
        humidity, temperature = _air(lab)
        value = 100.0 * humidity if self.quantity == "humidity" else temperature
        return float(np.clip((value - self.at_0v) / (self.at_1v - self.at_0v), 0.0, 1.0))


#: The virtual transmitter's outputs: 0–100 %RH and −40…+80 °C over 0–1 V.
HUMIDITY_OUTPUT = TransmitterOutput("humidity", 0.0, 100.0)
TEMPERATURE_OUTPUT = TransmitterOutput("temperature", -40.0, 80.0)
