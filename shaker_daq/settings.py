"""Acquisition settings of a run (stored in the file; every field has a unit in its name)."""

import math
from dataclasses import asdict, dataclass, fields, replace

__all__ = ["Settings"]


@dataclass(frozen=True)
class Settings:
    """Acquisition settings of a run (stored in the file; every field has a unit in its name).

    Immutable: a procedure that needs other values derives a copy (:meth:`replace`), so the
    caller's settings never change.

    Attributes
    ----------
    amplitude_vpp : float
        Generator amplitude (Vpp), ≤ `max_drive_vpp`.
    sample_rate_hz : float or None
        Acquisition rate; None picks ≥ 5× the plan's highest frequency (≥ 25.6 kHz).
    record_length : int
        Minimum samples per record (raised to hold `min_periods` periods).
    min_periods : float
        Periods per record at least.
    settle_periods : float
        Periods waited after each frequency step.
    ringup_times : float
        Ring-up times Q/(πf) of the sharpest resonance seen so far added to the settle.
    q_hint : float or None
        Q assumed before any resonance is seen (e.g. 1000 for the empty bar).
    averages : int
        Records averaged per point (phasors referred to the drive phase, then averaged).
    autorange : bool
        On overload measure that input again at the largest range, and fit every input's
        range to twice the record's peak (see :mod:`shaker_daq.engine`); otherwise only
        flag overloads.
    max_drive_vpp : float
        Interlock: refuse larger amplitudes; stop at the first record whose drive monitor
        (if one is wired) exceeds it peak to peak (+5 %).
    max_accel : float
        Interlock: stop at the first record whose peak |a| on any accelerometer exceeds it
        (m/s², checked on every record before averaging).
    raw : bool
        Store the raw records (chunked, gzip).
    timeout_ms : int
        Instrument I/O timeout.
    """

    amplitude_vpp: float = 1.0
    sample_rate_hz: float | None = None
    record_length: int = 2048
    min_periods: float = 8.0
    settle_periods: float = 10.0
    ringup_times: float = 5.0
    q_hint: float | None = None
    averages: int = 1
    autorange: bool = True
    max_drive_vpp: float = 10.0
    max_accel: float = 2000.0
    raw: bool = False
    timeout_ms: int = 5000

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Raise ValueError naming a bad setting."""
        def positive(name, integer=False):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"setting `{name}` must be a positive number, got {v!r}.")
            if integer and int(v) != v:
                raise ValueError(f"setting `{name}` must be an integer, got {v!r}.")

        for name in ("amplitude_vpp", "record_length", "min_periods", "max_drive_vpp",
                     "max_accel", "timeout_ms"):
            positive(name, integer=name in ("record_length", "timeout_ms"))
        positive("averages", integer=True)
        for name in ("settle_periods", "ringup_times"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"setting `{name}` must be a number >= 0, got {v!r}.")
        if self.sample_rate_hz is not None:
            positive("sample_rate_hz")
        if self.q_hint is not None:
            positive("q_hint")
        if self.amplitude_vpp > self.max_drive_vpp:
            raise ValueError(
                f"setting `amplitude_vpp` ({self.amplitude_vpp:g} Vpp) exceeds the interlock "
                f"`max_drive_vpp` ({self.max_drive_vpp:g} Vpp).")
        for name in ("record_length", "averages", "timeout_ms"):
            object.__setattr__(self, name, int(getattr(self, name)))

    def replace(self, **changes):
        """A validated copy with `changes` (the original is left as it is)."""
        return replace(self, **changes)

    @classmethod
    def from_dict(cls, data):
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown setting(s) {sorted(unknown)}; known: {sorted(known)}.")
        return cls(**data)

    def to_dict(self):
        return asdict(self)


