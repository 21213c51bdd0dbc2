"""What a procedure needs of an acquisition instrument, whatever its family.

:class:`Recorder` is the interface: named channels in engineering units (each with a
sensitivity in V per unit, its unit, and an input ``range`` in volts peak chosen from
``INPUT_RANGES``), a sample rate and record length, a trigger (``"IMMEDIATE"`` or ``"SYNC"``,
the generator's SYNC output, so every record starts at one drive phase) with a delay
(``trigger_delay``: the first sample comes that long after the trigger; a ring-down records
from a burst's end), and ``arm`` / ``fetch`` / ``acquire`` returning a :class:`Record` whose
per-channel ``overload`` says the signal left the input range. The oscilloscope driver
(:mod:`instruments.infiniivision`) implements it; the invented DAQ
(:mod:`instruments.acquisition`) has the same shape.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Record", "Recorder", "TRIGGERS"]

#: Trigger sources every recorder accepts.
TRIGGERS = ("IMMEDIATE", "SYNC")


@dataclass(frozen=True, eq=False)
class Record:
    """One triggered record.

    Attributes
    ----------
    t : ndarray
        Time of each sample from the trigger, s.
    data : dict of str -> ndarray
        Samples per channel, in engineering units (volts ÷ sensitivity).
    units : dict of str -> str
        Unit of each channel.
    overload : dict of str -> bool
        True where the input range was exceeded during the record.
    """

    t: np.ndarray
    data: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    overload: dict = field(default_factory=dict)

    @property
    def sample_rate(self) -> float:
        """Sample rate, Hz."""
        return 1.0 / (self.t[1] - self.t[0]) if len(self.t) > 1 else math.nan

    @property
    def any_overload(self) -> bool:
        """True if any channel overloaded."""
        return any(self.overload.values())


class Recorder(ABC):
    """The acquisition interface (see the module doc).

    Class attributes ``SAMPLE_RATE_RANGE``, ``RECORD_LENGTH_RANGE`` (closed intervals) and
    ``INPUT_RANGES`` (volts peak, ascending) bound the settings. ``channels`` maps a name to
    an object with ``units``, ``sensitivity`` (V per unit at the input) and a settable
    ``range``.
    """

    SAMPLE_RATE_RANGE: tuple
    RECORD_LENGTH_RANGE: tuple
    INPUT_RANGES: tuple
    channels: dict

    @abstractmethod
    def arm(self) -> None:
        """Start one record; it completes on the trigger."""

    @abstractmethod
    def fetch(self, channels=None) -> Record:
        """Wait for the armed record and return it (all channels by default)."""

    def acquire(self, channels=None) -> Record:
        """Arm, wait for the trigger and return the record."""
        self.arm()
        return self.fetch(channels)
