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

The glove-box campaign (§`sec:granmdehum`) also reads a humidity/temperature transmitter
through two DMMs; its sections are optional (the other commands ignore them)::

    [dmm_humidity]             # 34465A on the transmitter's humidity output
    address = "TCPIP0::sim-dmm-rh.local::inst0::INSTR"

    [dmm_temperature]          # 34465A on its temperature output
    address = "TCPIP0::sim-dmm-t.local::inst0::INSTR"

    [transmitter]              # the transmitter's calibration: values at 0 V and at full scale
    humidity_percent = [0.0, 100.0]
    temperature_c = [-40.0, 80.0]
    full_scale_v = 1.0
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .multimeter import TransmitterScaling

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
    dmm_humidity: str | None = None
    dmm_temperature: str | None = None
    transmitter: TransmitterScaling | None = None

    def snapshot(self) -> dict:
        """Plain dict for the run file's instrument snapshot."""
        snap = {"path": self.path, "generator": self.generator, "scope": self.scope,
                "sensors": {n: {"input": s.input, "sensitivity_V_per_unit": s.sensitivity,
                                "units": s.units, "conditioner_gain": s.gain}
                            for n, s in self.sensors.items()}}
        if self.dmm_humidity:
            snap.update(dmm_humidity=self.dmm_humidity, dmm_temperature=self.dmm_temperature)
        if self.transmitter is not None:
            t = self.transmitter
            snap["transmitter"] = {"humidity_percent": list(t.humidity_percent),
                                   "temperature_c": list(t.temperature_c),
                                   "full_scale_v": t.full_scale_v}
        return snap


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
    dmms = {}
    for role in ("dmm_humidity", "dmm_temperature"):
        if role in data:
            address = data[role].get("address") if isinstance(data[role], dict) else None
            if not isinstance(address, str) or not address:
                raise ValueError(f"station file {str(path)!r}: [{role}] needs an `address`.")
            dmms[role] = address
    if len(dmms) == 1:
        missing = ({"dmm_humidity", "dmm_temperature"} - set(dmms)).pop()
        raise ValueError(f"station file {str(path)!r}: the hygrometer needs both DMMs; "
                         f"[{missing}] is missing.")
    return StationFile(addresses["generator"], addresses["scope"], sensors, str(path),
                       dmms.get("dmm_humidity"), dmms.get("dmm_temperature"),
                       _transmitter(data.get("transmitter"), path))


def _transmitter(entry, path):
    """The [transmitter] section as a TransmitterScaling (None when absent)."""
    if entry is None:
        return None
    unknown = set(entry) - {"humidity_percent", "temperature_c", "full_scale_v"}
    if unknown:
        raise ValueError(f"station file {str(path)!r}: [transmitter] has unknown keys "
                         f"{sorted(unknown)}; use humidity_percent, temperature_c, "
                         "full_scale_v.")
    kw = {}
    for key in ("humidity_percent", "temperature_c"):
        if key in entry:
            pair = entry[key]
            if not (isinstance(pair, list) and len(pair) == 2
                    and all(isinstance(v, (int, float)) for v in pair)):
                raise ValueError(f"station file {str(path)!r}: [transmitter] `{key}` must be "
                                 f"two numbers [at 0 V, at full scale], got {pair!r}.")
            kw[key] = tuple(float(v) for v in pair)
    if "full_scale_v" in entry:
        kw["full_scale_v"] = entry["full_scale_v"]
    try:
        return TransmitterScaling(**kw)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"station file {str(path)!r}: [transmitter]: {exc}") from None
