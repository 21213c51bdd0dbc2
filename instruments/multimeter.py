"""DC-voltage multimeter (Keysight 34465A SCPI) and the hygrometer read through two of them.

The glove box's humidity/temperature transmitter has two 0–1 V analog outputs; each is read by
a 34465A-compatible DMM. Which volts mean which humidity and temperature is the transmitter's
calibration, station configuration (:class:`TransmitterScaling`), not the driver's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import Instrument, InstrumentError, OneOf, Setting

__all__ = ["Multimeter", "Hygrometer", "TransmitterScaling", "NPLC_VALUES", "DC_RANGES"]

#: Integration times the 34465A accepts, in power-line cycles.
NPLC_VALUES = (0.001, 0.002, 0.006, 0.02, 0.06, 0.2, 1.0, 10.0, 100.0)
#: DC voltage ranges, V.
DC_RANGES = (0.1, 1.0, 10.0, 100.0, 1000.0)
#: Readings at or above this are the DMM's overload value (+9.9E+37).
OVERLOAD = 9.0e37


class Multimeter(Instrument):
    """A 34465A-compatible DMM measuring DC volts.

    Examples
    --------
    >>> dmm = Multimeter(rig.resource_manager, rig.addresses["dmm_humidity"])  # doctest: +SKIP
    >>> dmm.configure_dc_voltage(1.0); dmm.nplc = 10; dmm.read()               # doctest: +SKIP
    """

    nplc = Setting(
        "SENS:VOLT:DC:NPLC?", "SENS:VOLT:DC:NPLC {value}", unit="PLC", kind=float,
        validator=OneOf(NPLC_VALUES),
        doc="Set the integration time in power-line cycles, one of 0.001 … 100.")
    range = Setting(
        "SENS:VOLT:DC:RANG?", "SENS:VOLT:DC:RANG {value}", unit="V", kind=float,
        validator=OneOf(DC_RANGES),
        doc="Set the DC range in volts: 0.1, 1, 10, 100 or 1000 (switches autorange off).")
    autorange = Setting(
        "SENS:VOLT:DC:RANG:AUTO?", "SENS:VOLT:DC:RANG:AUTO {value}", kind=bool,
        doc="Switch autoranging on (True) or off.")

    def __init__(self, resource_manager, address: str, *, timeout_ms: int = 5000,
                 name: str | None = None):
        super().__init__(resource_manager, address, timeout_ms=timeout_ms, name=name or "dmm")

    def configure_dc_voltage(self, range_v: float | None = None) -> None:
        """Configure a DC-voltage measurement on `range_v` (V; None: autorange)."""
        if range_v is None:
            self.write("CONF:VOLT:DC AUTO")
        else:
            OneOf(DC_RANGES)("range_v", float(range_v), "V")
            self.write(f"CONF:VOLT:DC {float(range_v)!r}")
        self._cache.clear()

    def read(self) -> float:
        """Take one reading in the present configuration (``READ?``), V."""
        return self._value(self.query("READ?"), "READ?")

    def measure_dc_voltage(self, range_v: float | None = None) -> float:
        """Configure and read in one command (``MEAS:VOLT:DC?``), V."""
        if range_v is not None:
            OneOf(DC_RANGES)("range_v", float(range_v), "V")
        cmd = "MEAS:VOLT:DC?" + ("" if range_v is None else f" {float(range_v)!r}")
        return self._value(self.query(cmd), cmd)

    def _value(self, reply: str, command: str) -> float:
        try:
            v = float(reply)
        except ValueError:
            raise InstrumentError(self.name, [(0, f"unparsable reading {reply!r} to "
                                                  f"{command!r}")]) from None
        if not math.isfinite(v) or abs(v) >= OVERLOAD:
            raise InstrumentError(self.name, [(0, f"overload ({reply}) on {command!r}: "
                                                  "raise the range")])
        return v


@dataclass(frozen=True)
class TransmitterScaling:
    """The transmitter's analog outputs: the value at 0 V and at 1 V of each (station config).

    Defaults: 0–100 %RH and −40…+80 °C over 0–1 V (a common transmitter calibration).
    """

    humidity_percent: tuple = (0.0, 100.0)
    temperature_c: tuple = (-40.0, 80.0)
    full_scale_v: float = 1.0

    def __post_init__(self):
        for name in ("humidity_percent", "temperature_c"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo != hi):
                raise ValueError(f"`{name}` must be two different finite values, got "
                                 f"{getattr(self, name)!r}.")
        if not (math.isfinite(self.full_scale_v) and self.full_scale_v > 0):
            raise ValueError(f"`full_scale_v` must be > 0, got {self.full_scale_v!r}.")

    def humidity(self, volts: float) -> float:
        """Relative humidity (fraction) for the humidity output's `volts`."""
        lo, hi = self.humidity_percent
        return (lo + (hi - lo) * volts / self.full_scale_v) / 100.0

    def temperature(self, volts: float) -> float:
        """Temperature (°C) for the temperature output's `volts`."""
        lo, hi = self.temperature_c
        return lo + (hi - lo) * volts / self.full_scale_v


class Hygrometer:
    """The transmitter read by two DMMs: :meth:`read` → (relative humidity, °C).

    Parameters
    ----------
    humidity_dmm, temperature_dmm : Multimeter
        The DMMs on the humidity and the temperature outputs.
    scaling : TransmitterScaling
        The transmitter's calibration.
    nplc : float
        Integration time of each reading (10 PLC: 6½ digits, 0.17 s at 60 Hz).
    """

    def __init__(self, humidity_dmm: Multimeter, temperature_dmm: Multimeter,
                 scaling: TransmitterScaling | None = None, *, nplc: float = 10.0):
        self.humidity_dmm, self.temperature_dmm = humidity_dmm, temperature_dmm
        self.scaling = scaling or TransmitterScaling()
        Multimeter.settings()["nplc"].validate(nplc)
        self.nplc = float(nplc)

    def configure(self) -> None:
        """Both DMMs: DC volts on the 1 V range (the outputs span 0–1 V) at `nplc`."""
        rng = next(r for r in DC_RANGES if r >= self.scaling.full_scale_v)
        for dmm in (self.humidity_dmm, self.temperature_dmm):
            dmm.configure_dc_voltage(rng)
            dmm.nplc = self.nplc
            dmm.check_errors()

    def read(self) -> tuple[float, float]:
        """One reading of each output: (relative humidity as a fraction, temperature °C)."""
        h = self.scaling.humidity(self.humidity_dmm.read())
        t = self.scaling.temperature(self.temperature_dmm.read())
        return h, t

    def snapshot(self) -> dict:
        """Both DMMs' snapshots and the scaling (for the data file)."""
        return {"humidity_dmm": self.humidity_dmm.snapshot(),
                "temperature_dmm": self.temperature_dmm.snapshot(),
                "scaling": {"humidity_percent": list(self.scaling.humidity_percent),
                            "temperature_c": list(self.scaling.temperature_c),
                            "full_scale_v": self.scaling.full_scale_v}}

    def close(self) -> None:
        """Close both DMMs."""
        self.humidity_dmm.close()
        self.temperature_dmm.close()
