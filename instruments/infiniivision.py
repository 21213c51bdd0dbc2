"""Keysight InfiniiVision X-series oscilloscope (4000 X / 3000T X, four analog channels).

Speaks the SCPI of the InfiniiVision programmer's guide and implements the acquisition
interface (:class:`~instruments.recorder.Recorder`):

- a channel's input ``range`` (volts peak) is ``:CHANnel<n>:SCALe`` = range / 4 (the screen
  is 8 divisions, centred: ``:OFFSet 0``); the screen's edges are where the converter clips,
  so a clipped sample (the extreme code) flags the channel's overload;
- sample rate fs and record length n set ``:TIMebase:RANGe`` = n / fs and
  ``:WAVeform:POINts`` n (points mode ``MAXimum``, the whole record);
- ``trigger_source = "SYNC"``: edge trigger on ``EXTernal`` (the generator's SYNC output
  cabled to EXT TRIG) at 1.5 V rising, sweep ``NORMal``; ``"IMMEDIATE"``: sweep ``AUTO``;
- ``trigger_delay`` t_d: ``:TIMebase:REFerence LEFT`` (one division from the left) and
  ``:TIMebase:POSition`` = t_d + range/10, so the first sample is t_d after the trigger;
- a record: ``:SINGle``, ``*OPC?`` (returns when it has triggered and completed), then per
  channel ``:WAVeform:SOURce CHANn;PREamble?`` and ``:DATA?`` as 16-bit ``WORD`` codes
  (LSB first, unsigned), volts = (code − yref)·yinc + yorig, units = volts / (sensitivity ×
  conditioner gain) from the station file.
"""

from __future__ import annotations

import math

import numpy as np
from pyvisa.constants import StatusCode

from .base import Channel, Instrument, InstrumentError, InstrumentIOError, OneOf, Range, Setting
from .recorder import TRIGGERS, Record, Recorder
from .station_file import DEFAULT_SCOPE_SENSORS, ScopeSensor

__all__ = ["InfiniiVisionScope", "ScopeChannel", "Preamble", "INPUT_RANGES"]

#: Input ranges, volts peak: 4 × the 1-2-5 volts/division steps (1 mV/div to 5 V/div).
INPUT_RANGES = tuple(round(4 * m * d, 12) for d in (1e-3, 1e-2, 1e-1, 1.0) for m in (1, 2, 5))
#: Sample rates of a returned record, Hz, and its length, points.
SAMPLE_RATE_RANGE = (1.0, 5e9)
RECORD_LENGTH_RANGE = (100, 4_000_000)
#: EXT trigger level for the generator's SYNC (a 0 / 3.3 V logic signal), V.
SYNC_LEVEL = 1.5
#: Fraction of the screen left of the reference point with ``:TIMebase:REFerence LEFT``.
LEFT_REFERENCE = 0.1
#: Longest wait for a trigger beyond the record itself, ms.
TRIGGER_WAIT_MS = 10_000


class Preamble:
    """The ten fields of ``:WAVeform:PREamble?``."""

    FIELDS = ("format", "type", "points", "count", "xincrement", "xorigin", "xreference",
              "yincrement", "yorigin", "yreference")

    def __init__(self, reply: str):
        parts = [p.strip() for p in reply.split(",")]
        if len(parts) != 10:
            raise InstrumentError("scope", [(0, f"preamble has {len(parts)} fields, not 10: "
                                                 f"{reply!r}")])
        values = [float(p) for p in parts]
        for name, value in zip(self.FIELDS, values, strict=True):
            setattr(self, name, value)
        self.points = int(self.points)

    def volts(self, codes: np.ndarray) -> np.ndarray:
        return (codes.astype(np.float64) - self.yreference) * self.yincrement + self.yorigin

    def times(self) -> np.ndarray:
        return (np.arange(self.points) - self.xreference) * self.xincrement + self.xorigin


class ScopeChannel(Channel):
    """One analog input (``:CHANnel<n>``) and the sensor cabled to it."""

    scale = Setting(":CHAN{ch}:SCAL?", ":CHAN{ch}:SCAL {value}", unit="V/div", kind=float,
                    validator=Range(1e-3, 5.0), doc="Set the vertical scale, V/div.")
    offset = Setting(":CHAN{ch}:OFFS?", ":CHAN{ch}:OFFS {value}", unit="V", kind=float,
                     validator=Range(-20.0, 20.0), doc="Set the screen centre's voltage.")
    coupling = Setting(":CHAN{ch}:COUP?", ":CHAN{ch}:COUP {value}", kind=str,
                       values={"DC": "DC", "AC": "AC"}, doc="Set the input coupling.")
    impedance = Setting(":CHAN{ch}:IMP?", ":CHAN{ch}:IMP {value}", kind=str,
                        values={"1M": "ONEM", "50": "FIFT"}, doc="Set the input impedance.")
    probe = Setting(":CHAN{ch}:PROB?", ":CHAN{ch}:PROB {value}", kind=float,
                    validator=Range(1e-3, 1e4), doc="Set the probe attenuation (1 for BNC).")
    bw_limit = Setting(":CHAN{ch}:BWL?", ":CHAN{ch}:BWL {value}", kind=bool,
                       doc="Switch the 20 MHz bandwidth limit.")
    display = Setting(":CHAN{ch}:DISP?", ":CHAN{ch}:DISP {value}", kind=bool,
                      doc="Switch the channel on (acquired) or off.")

    def __init__(self, parent, name: str, sensor: ScopeSensor):
        super().__init__(parent, sensor.input)
        self.name = name
        self.sensor = sensor
        self.units = sensor.units

    @property
    def sensitivity(self) -> float:
        """Volts at the input per engineering unit (sensor sensitivity × conditioner gain)."""
        return self.sensor.volts_per_unit

    @property
    def range(self) -> float:
        """Input range, volts peak (4 × the scale)."""
        return 4 * self._known("scale")

    @range.setter
    def range(self, value: float):
        OneOf(INPUT_RANGES)("range", value)
        with self.parent._lock:
            self.scale = value / 4
            self.offset = 0.0

    def snapshot(self) -> dict:
        snap = super().snapshot()
        snap.update(name=self.name, sensitivity_V_per_unit=self.sensor.sensitivity,
                    conditioner_gain=self.sensor.gain, units_out=self.units)
        return snap


class InfiniiVisionScope(Instrument, Recorder):
    """The oscilloscope as the rig's acquisition (see the module doc).

    Parameters
    ----------
    resource_manager : pyvisa.ResourceManager
    address : str
    timeout_ms : int
        I/O timeout; a record's wait adds its duration and its trigger delay.
    sensors : dict of str -> ScopeSensor, optional
        Wiring, from the station file (:func:`instruments.station_file.load_station`);
        :data:`~instruments.station_file.DEFAULT_SCOPE_SENSORS` by default.
    acquire_type : {"HRESOLUTION", "NORMAL"}
        High resolution (boxcar of the decimated samples, up to 12 bits) or plain 8 bits.
    """

    SAMPLE_RATE_RANGE = SAMPLE_RATE_RANGE
    RECORD_LENGTH_RANGE = RECORD_LENGTH_RANGE
    INPUT_RANGES = INPUT_RANGES

    time_range = Setting(":TIM:RANG?", ":TIM:RANG {value}", unit="s", kind=float,
                         validator=Range(1e-8, 500.0), doc="Set the record's span, s.")
    time_position = Setting(":TIM:POS?", ":TIM:POS {value}", unit="s", kind=float,
                            validator=Range(-500.0, 500.0),
                            doc="Set the time from the trigger to the reference point, s.")
    time_reference = Setting(":TIM:REF?", ":TIM:REF {value}", kind=str,
                             values={"LEFT": "LEFT", "CENTER": "CENT", "RIGHT": "RIGH"},
                             doc="Set where the reference point is on the screen.")
    acquire_type = Setting(":ACQ:TYPE?", ":ACQ:TYPE {value}", kind=str,
                           values={"NORMAL": "NORM", "HRESOLUTION": "HRES",
                                   "AVERAGE": "AVER"},
                           doc="Set the acquisition type.")
    sweep = Setting(":TRIG:SWE?", ":TRIG:SWE {value}", kind=str,
                    values={"AUTO": "AUTO", "NORMAL": "NORM"}, doc="Set the trigger sweep.")
    trigger_input = Setting(":TRIG:EDGE:SOUR?", ":TRIG:EDGE:SOUR {value}", kind=str,
                            values={"EXTERNAL": "EXT", "CHAN1": "CHAN1", "CHAN2": "CHAN2",
                                    "CHAN3": "CHAN3", "CHAN4": "CHAN4"},
                            doc="Set the edge trigger's source.")
    trigger_level = Setting(":TRIG:EDGE:LEV?", ":TRIG:EDGE:LEV {value}", unit="V", kind=float,
                            validator=Range(-40.0, 40.0), doc="Set the trigger level, V.")
    trigger_slope = Setting(":TRIG:EDGE:SLOP?", ":TRIG:EDGE:SLOP {value}", kind=str,
                            values={"POSITIVE": "POS", "NEGATIVE": "NEG"},
                            doc="Set the trigger edge.")
    points = Setting(":WAV:POIN?", ":WAV:POIN {value}", kind=int,
                     validator=Range(*RECORD_LENGTH_RANGE), doc="Set the points returned.")

    def __init__(self, resource_manager, address: str, *, timeout_ms: int = 5000,
                 name: str | None = None, sensors: dict | None = None,
                 acquire_type: str = "HRESOLUTION"):
        sensors = dict(DEFAULT_SCOPE_SENSORS if sensors is None else sensors)
        inputs = [s.input for s in sensors.values()]
        if len(set(inputs)) != len(inputs):
            raise ValueError(f"`sensors` wire two sensors to one input: {inputs}.")
        super().__init__(resource_manager, address, timeout_ms=timeout_ms,
                         name=name or "scope")
        self.channels = {n: ScopeChannel(self, n, s) for n, s in sensors.items()}
        self._sample_rate = 51200.0
        self._record_length = 8192
        self._trigger = "IMMEDIATE"
        self._delay = 0.0
        self._configure(acquire_type)

    def _configure(self, acquire_type="HRESOLUTION"):
        with self._lock:
            for command in (":TIM:MODE MAIN", ":TRIG:MODE EDGE", ":WAV:FORM WORD",
                            ":WAV:BYT LSBF", ":WAV:UNS 1", ":WAV:POIN:MODE MAX",
                            ":TIM:REF LEFT"):
                self.write(command)
            self.acquire_type = acquire_type
            self.trigger_input = "EXTERNAL"
            self.trigger_level = SYNC_LEVEL
            self.trigger_slope = "POSITIVE"
            self.sweep = "AUTO"
            for n in (1, 2, 3, 4):  # only the wired inputs are acquired
                on = any(ch.number == n for ch in self.channels.values())
                self.write(f":CHAN{n}:DISP {1 if on else 0}")

    def reset(self) -> None:
        super().reset()
        self._configure()

    def _all_channels(self):
        return list(self.channels.values())

    def _channel_label(self, channel):
        return channel.name

    # ---- the Recorder interface --------------------------------------------------------
    @property
    def sample_rate(self) -> float:
        """Sample rate of a record, Hz."""
        return self._sample_rate

    @sample_rate.setter
    def sample_rate(self, value: float):
        self._sample_rate = Range(*SAMPLE_RATE_RANGE)("sample_rate", _number("sample_rate",
                                                                             value), "Hz")

    @property
    def record_length(self) -> int:
        """Samples per record."""
        return self._record_length

    @record_length.setter
    def record_length(self, value: int):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ValueError(f"`record_length` must be an int, got {value!r}.")
        self._record_length = int(Range(*RECORD_LENGTH_RANGE)("record_length", value))

    @property
    def trigger_source(self) -> str:
        """``"SYNC"`` (the generator's SYNC on EXT TRIG) or ``"IMMEDIATE"``."""
        return self._trigger

    @trigger_source.setter
    def trigger_source(self, value: str):
        OneOf(TRIGGERS)("trigger_source", value)
        self._trigger = value

    @property
    def trigger_delay(self) -> float:
        """Time from the trigger to the first sample, s (≥ 0)."""
        return self._delay

    @trigger_delay.setter
    def trigger_delay(self, value: float):
        self._delay = Range(0.0, 500.0)("trigger_delay", _number("trigger_delay", value), "s")

    def arm(self) -> None:
        """Set the timebase and the trigger for one record, then ``:SINGle``."""
        with self._lock:
            span = self._record_length / self._sample_rate
            self.time_range = span
            self.time_reference = "LEFT"
            self.time_position = self._delay + LEFT_REFERENCE * span
            self.points = self._record_length
            self.sweep = "NORMAL" if self._trigger == "SYNC" else "AUTO"
            self.write(":SINGle")

    def fetch(self, channels=None) -> Record:
        """Wait for the record (``*OPC?``), read each channel's codes, return units."""
        names = self._names(channels)
        with self._lock:
            wait = self.timeout_ms + 1500.0 * (self._record_length / self._sample_rate
                                                + self._delay) + TRIGGER_WAIT_MS
            try:
                with self.timeout_context(wait):
                    self.query("*OPC?")
            except InstrumentIOError as exc:
                if exc.error_code != StatusCode.error_timeout:
                    raise
                raise InstrumentError(self.name, [(0, f"no trigger within {wait:g} ms (is the "
                                                      "generator's SYNC cabled to EXT TRIG "
                                                      "and its output on?)")]) from exc
            data, overload, t = {}, {}, None
            for name in names:
                ch = self.channels[name]
                # one message: the source, then its preamble (header path :WAVeform)
                pre = Preamble(self.query(f":WAV:SOUR CHAN{ch.number};PRE?"))
                codes = self.query_binary_values(":WAV:DATA?", datatype="H",
                                                 is_big_endian=False)
                if codes.size != pre.points:
                    raise InstrumentError(self.name, [(0, f"{codes.size} samples of "
                                                          f"{name!r}, the preamble says "
                                                          f"{pre.points}")])
                overload[name] = bool(codes.min() == 0 or codes.max() == 0xFFFF)
                data[name] = pre.volts(codes) / ch.sensitivity
                t = pre.times() if t is None else t
        return Record(t=t, data=data, units={n: self.channels[n].units for n in names},
                      overload=overload)

    def _names(self, channels) -> list[str]:
        if channels is None:
            return list(self.channels)
        names = [channels] if isinstance(channels, str) else list(channels)
        if not names:
            raise ValueError("`channels` is empty.")
        for name in names:
            if name not in self.channels:
                raise ValueError(f"`channels` has unknown channel {name!r}; "
                                 f"known: {', '.join(self.channels)}.")
        return names

    def snapshot(self) -> dict:
        snap = super().snapshot()
        snap["recorder"] = {"sample_rate": self._sample_rate,
                            "record_length": self._record_length,
                            "trigger_source": self._trigger, "trigger_delay": self._delay}
        return snap


def _number(name, value):
    if isinstance(value, bool) or not isinstance(value, int | float | np.number) \
            or not math.isfinite(value):
        raise ValueError(f"`{name}` must be a finite number, got {value!r}.")
    return float(value)
