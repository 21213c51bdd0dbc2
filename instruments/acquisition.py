"""SCPI data acquisition of the force gauge and accelerometer channels.

All channels of a record share one trigger, so the phase between force and acceleration is
preserved (paper Eq. ``def``: M̃ + M_c = F/a). The instrument sends volts as one IEEE 488.2
block of float32, channel-major; the driver divides by each sensor's sensitivity to return
engineering units.

Triggers: ``"IMMEDIATE"`` (record on ``INIT``), ``"GENERATOR"`` (record on the generator's
sync: the next rising zero of channel 1, so records are phase-locked to the drive) and ``"OUTPUT_OFF"`` (record starts when the generator's channel 2 output switches off:
a ring-down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pyvisa.constants import StatusCode

from .base import Channel, Instrument, InstrumentError, InstrumentIOError, OneOf, Range, Setting
from .recorder import Record

__all__ = ["Acquisition", "AcquisitionChannel", "Record", "SensorConfig", "DEFAULT_SENSORS"]

#: Sample rate range, Hz.
SAMPLE_RATE_RANGE = (100.0, 204_800.0)
#: Record length range, samples.
RECORD_LENGTH_RANGE = (16, 1 << 20)
#: Input ranges, volts (peak).
INPUT_RANGES = (0.1, 0.3, 1.0, 3.0, 10.0)


@dataclass(frozen=True)
class SensorConfig:
    """What is wired to an input: its number, sensor sensitivity (V per unit) and unit."""

    number: int
    sensitivity: float
    units: str
    iepe: bool = True


#: The rig's wiring (sensitivities are the calibration sheet values).
DEFAULT_SENSORS = {
    "force": SensorConfig(1, 11.24e-3, "N"),           # force gauge, 11.24 mV/N
    "accel_a": SensorConfig(2, 10.2e-3, "m/s^2"),      # cup accelerometer, one side
    "accel_b": SensorConfig(3, 10.2e-3, "m/s^2"),      # cup accelerometer, other side
    "accel_bar": SensorConfig(4, 10.2e-3, "m/s^2"),    # under the bar's cavity
    "drive": SensorConfig(5, 1.0, "V", iepe=False),    # monitor of generator channel 1
    "drive_bar": SensorConfig(6, 1.0, "V", iepe=False),  # monitor of generator channel 2
}


class AcquisitionChannel(Channel):
    """One input (``INPut{n}``) with the sensor wired to it.

    ``range`` and ``iepe`` live in the instrument; ``sensitivity`` and ``units`` describe the
    sensor and live in the driver (they scale volts to engineering units).
    """

    range = Setting(
        "INP{ch}:RANG?", "INP{ch}:RANG {value}", unit="V", kind=float,
        validator=OneOf(INPUT_RANGES),
        doc=f"Set the input range in volts peak, one of {INPUT_RANGES}.")
    iepe = Setting(
        "INP{ch}:IEPE?", "INP{ch}:IEPE {value}", kind=bool,
        doc="Switch the IEPE constant-current supply on (True) or off (False).")

    def __init__(self, parent, name: str, config: SensorConfig):
        super().__init__(parent, config.number)
        self.name = name
        self.sensitivity = config.sensitivity
        self.units = config.units

    @property
    def sensitivity(self) -> float:
        """Return the sensor sensitivity in volts per engineering unit (> 0)."""
        return self._sensitivity

    @sensitivity.setter
    def sensitivity(self, value: float):
        if isinstance(value, bool) or not isinstance(value, int | float | np.number) \
                or not math.isfinite(value) or value <= 0:
            raise ValueError(f"`sensitivity` of {self.name!r} must be a positive finite "
                             f"number (V per unit), got {value!r}.")
        self._sensitivity = float(value)

    def snapshot(self) -> dict:
        snap = super().snapshot()
        snap.update(name=self.name, sensitivity=self.sensitivity, units_out=self.units)
        snap["units"]["sensitivity"] = f"V/({self.units})"
        return snap


class Acquisition(Instrument):
    """Multi-channel SCPI acquisition of the rig's sensors.

    Parameters
    ----------
    resource_manager : pyvisa.ResourceManager
        Manager that opens `address`.
    address : str
        VISA resource name.
    timeout_ms : int
        I/O timeout in milliseconds (waiting for a record extends it by the record length).
    sensors : dict of str -> SensorConfig, optional
        Wiring; defaults to :data:`DEFAULT_SENSORS` (``force``, ``accel_a``, ``accel_b``,
        ``accel_bar``, ``drive`` and the extra ``drive_bar``, monitor of generator ch 2).
    """

    sample_rate = Setting(
        "ACQ:SRAT?", "ACQ:SRAT {value}", unit="Hz", kind=float,
        validator=Range(*SAMPLE_RATE_RANGE),
        doc="Set the sample rate in Hz, 100 Hz to 204.8 kHz.")
    record_length = Setting(
        "ACQ:POIN?", "ACQ:POIN {value}", unit="samples", kind=int,
        validator=Range(*RECORD_LENGTH_RANGE),
        doc="Set the record length in samples, 16 to 1048576.")
    trigger_source = Setting(
        "TRIG:SOUR?", "TRIG:SOUR {value}", kind=str,
        values={"IMMEDIATE": "IMM", "GENERATOR": "GEN", "OUTPUT_OFF": "OOFF"},
        doc="Set the trigger: 'IMMEDIATE', 'GENERATOR' (sync) or 'OUTPUT_OFF' (ring-down).")

    def __init__(self, resource_manager, address: str, *, timeout_ms: int = 5000,
                 name: str | None = None, sensors: dict | None = None):
        sensors = dict(DEFAULT_SENSORS if sensors is None else sensors)
        numbers = [cfg.number for cfg in sensors.values()]
        if len(set(numbers)) != len(numbers):
            raise ValueError(f"`sensors` wire two sensors to one input: {numbers}.")
        super().__init__(resource_manager, address, timeout_ms=timeout_ms,
                         name=name or "acquisition")
        self._sensors = sensors
        self.channels = {n: AcquisitionChannel(self, n, cfg) for n, cfg in sensors.items()}
        self._configure_format()

    def _configure_format(self):
        # little-endian float32 blocks (the driver never relies on the power-on default)
        self.write("FORM:BORD SWAP")

    def reset(self) -> None:
        super().reset()
        self._configure_format()

    def _all_channels(self):
        return list(self.channels.values())

    def _channel_label(self, channel):
        return channel.name

    def _names(self, channels) -> list[str]:
        if channels is None:
            return list(self.channels)
        if isinstance(channels, str):
            channels = [channels]
        names = list(channels)
        if not names:
            raise ValueError("`channels` is empty.")
        for name in names:
            if name not in self.channels:
                raise ValueError(f"`channels` has unknown channel {name!r}; "
                                 f"known: {', '.join(self.channels)}.")
        return names

    def apply_sensor_config(self) -> None:
        """Switch each input's IEPE supply on or off as its sensor's wiring says."""
        for name, ch in self.channels.items():
            ch.iepe = self._sensors[name].iepe

    # ---- acquisition -----------------------------------------------------------------
    def arm(self) -> None:
        """Start a record (``INIT``); it completes on the configured trigger."""
        self.write("INIT")

    def acquire(self, channels=None) -> Record:
        """Take one record (``INIT``, wait, fetch) and return it in engineering units.

        With ``trigger_source = "OUTPUT_OFF"`` use :meth:`arm` and :meth:`fetch` instead
        (the record waits for the generator's output to switch off).

        Parameters
        ----------
        channels : list of str, optional
            Channel names to return; all by default.
        """
        names = self._names(channels)
        with self._lock:
            self.arm()
            return self.fetch(names)

    def fetch(self, channels=None) -> Record:
        """Wait for the armed record to complete and return it in engineering units."""
        names = self._names(channels)
        with self._lock:
            self._wait_for_record()
            volts = self.fetch_volts(names)
            overload = self.overload_status()
            fs = self.sample_rate  # asked, not cached: the time axis must be the record's
        n = next(iter(volts.values())).size
        t = np.arange(n) / fs
        data = {name: volts[name] / self.channels[name].sensitivity for name in names}
        units = {name: self.channels[name].units for name in names}
        return Record(t=t, data=data, units=units,
                      overload={name: overload.get(name, False) for name in names})

    def _wait_for_record(self):
        n = self._known("record_length")
        fs = self._known("sample_rate")
        wait_ms = self.timeout_ms + 1500.0 * n / fs
        with self.timeout_context(wait_ms):
            self.wait()

    def fetch_volts(self, channels=None) -> dict:
        """Raw volts of the last record per channel (``FETC:WAV?``), float32 arrays."""
        names = self._names(channels)
        spec = ",".join(f"CH{self.channels[name].number}" for name in names)
        command = f"FETC:WAV? {spec}"
        try:
            block = self.query_binary_values(command, datatype="f", is_big_endian=False)
        except InstrumentIOError as exc:
            if exc.error_code != StatusCode.error_timeout:
                raise
            raise InstrumentError(self.name, [(0, f"no waveform: {command!r} got no reply "
                                                  f"within {self.timeout_ms:g} ms (does "
                                                  "the instrument implement FETC:WAV?)")]
                                  ) from exc
        except ValueError as exc:  # not an IEEE 488.2 block
            raise InstrumentError(self.name, [(0, f"no waveform: the reply to {command!r} "
                                                  f"is not an IEEE 488.2 block ({exc})")]
                                  ) from exc
        if block.size == 0:
            raise InstrumentError(self.name, [(0, f"no waveform: {command!r} returned an "
                                                  "empty block")])
        if block.size % len(names):
            raise InstrumentError(self.name, [(0, f"block of {block.size} values does not "
                                                  f"split into {len(names)} channels")])
        rows = block.reshape(len(names), -1)
        return {name: rows[i] for i, name in enumerate(names)}

    def overload_status(self) -> dict:
        """Overload flag of each channel in the last record (``STAT:OVLD?``)."""
        reply = self.query("STAT:OVLD?")
        flags = [tok.strip() in ("1", "+1") for tok in reply.split(",") if tok.strip()]
        out = {}
        for name, ch in self.channels.items():
            if 1 <= ch.number <= len(flags):
                out[name] = flags[ch.number - 1]
        return out
