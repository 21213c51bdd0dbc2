"""The station file (TOML): which instrument is where and what is cabled to each input.

Sensor sensitivities and the conditioner's gain are station configuration, not code: they go
into the run file's instrument snapshot with the drivers' settings. Example (the virtual rig's
wiring, ``stations/virtual.toml``)::

    [generator]
    address = "TCPIP0::sim-generator.local::inst0::INSTR"

    [scope]
    address = "TCPIP0::sim-scope.local::inst0::INSTR"

    [sensors.force]            # quartz force gauge -> conditioner ch 1 -> scope CH1
    input = 1
    sensitivity_mV = 11.24     # mV per unit at the sensor
    units = "N"
    conditioner_gain = 1.0

A sensor's volts at the scope input are sensitivity × gain × quantity.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ScopeSensor", "StationFile", "load_station", "DEFAULT_SCOPE_SENSORS"]


@dataclass(frozen=True)
class ScopeSensor:
    """One sensor: scope input, sensitivity (V per unit at the sensor), unit, conditioner gain."""

    input: int
    sensitivity: float
    units: str
    gain: float = 1.0

    def __post_init__(self):
        if self.input not in (1, 2, 3, 4):
            raise ValueError(f"`input` must be a scope input 1 to 4, got {self.input!r}.")
        for name in ("sensitivity", "gain"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"`{name}` must be a positive number, got {value!r}.")

    @property
    def volts_per_unit(self) -> float:
        """Volts at the scope input per engineering unit (sensitivity × gain)."""
        return self.sensitivity * self.gain


#: The rig's wiring (calibration-sheet sensitivities, conditioner at unity gain).
DEFAULT_SCOPE_SENSORS = {
    "force": ScopeSensor(1, 11.24e-3, "N"),
    "accel_a": ScopeSensor(2, 10.2e-3, "m/s^2"),
    "accel_b": ScopeSensor(3, 10.2e-3, "m/s^2"),
    "accel_bar": ScopeSensor(4, 10.2e-3, "m/s^2"),
}


@dataclass(frozen=True)
class StationFile:
    """A parsed station file: addresses and the scope's sensors."""

    generator: str
    scope: str
    sensors: dict
    path: str = ""

    def snapshot(self) -> dict:
        """Plain dict for the run file's instrument snapshot."""
        return {"path": self.path, "generator": self.generator, "scope": self.scope,
                "sensors": {n: {"input": s.input, "sensitivity_V_per_unit": s.sensitivity,
                                "units": s.units, "conditioner_gain": s.gain}
                            for n, s in self.sensors.items()}}


def load_station(path) -> StationFile:
    """Read and check a station file; a clear ValueError names what is wrong."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"station file {str(path)!r} does not exist.") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"station file {str(path)!r} is not valid TOML: {exc}") from None
    addresses = {}
    for role in ("generator", "scope"):
        address = data.get(role, {}).get("address")
        if not isinstance(address, str) or not address:
            raise ValueError(f"station file {str(path)!r}: [{role}] needs an `address`.")
        addresses[role] = address
    sensors = {}
    for name, entry in data.get("sensors", {}).items():
        missing = {"input", "sensitivity_mV", "units"} - set(entry)
        if missing:
            raise ValueError(f"station file {str(path)!r}: [sensors.{name}] lacks "
                             f"{', '.join(sorted(missing))}.")
        try:
            sensors[name] = ScopeSensor(entry["input"], entry["sensitivity_mV"] * 1e-3,
                                        str(entry["units"]),
                                        entry.get("conditioner_gain", 1.0))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"station file {str(path)!r}: [sensors.{name}]: {exc}") from None
    inputs = [s.input for s in sensors.values()]
    if not sensors or len(set(inputs)) != len(inputs):
        raise ValueError(f"station file {str(path)!r}: each sensor needs its own scope input "
                         f"(got {inputs}).")
    return StationFile(addresses["generator"], addresses["scope"], sensors, str(path))
