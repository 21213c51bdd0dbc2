"""Twin of the Keysight 34465A 6½-digit digital multimeter, measuring DC volts.

The commands of the 34460/61/65/70A programming reference that a DC-voltage reading needs:
``CONFigure[:VOLTage][:DC] [range|AUTO|MIN|MAX|DEF[,resolution]]``, ``CONFigure?``,
``MEASure[:VOLTage][:DC]? [...]`` (configure and read), ``READ?`` (``INITiate`` then
``FETCh?``), ``[SENSe:]VOLTage[:DC]:NPLCycles``, ``:RANGe``, ``:RANGe:AUTO`` and
``[SENSe:]FUNCtion "VOLT[:DC]"`` (the only function of this twin: another is -224). Numeric
replies are the 34465A's ``+4.31234560E-01``.

Ranges 100 mV … 1000 V, each reading up to 120 % of full scale; beyond it the reading is the
overload value ``+9.90000000E+37``. ``RANGe`` takes the lowest range holding the value
(autorange off); above 1000 V is -222. NPLC is one of 0.001 … 100 (another value in that span
is -224, outside it -222). A reading takes NPLC power-line cycles (60 Hz) of the lab's
virtual time and is rounded to the resolution at that NPLC; on autorange the DMM first
takes the lowest range holding the input. ``CONFigure`` sets the NPLC from the resolution
(default: 10 PLC).

Lab binding: the input is ``source(lab)`` volts at the lab clock's time (on the rig, one
output of the glove box's transmitter, :mod:`simulators.hygrometer`).
"""

from __future__ import annotations

import math

from .ieee488 import Action, Boolean, Real, Setting, Twin
from .scpi import ScpiError, parse_number

__all__ = ["Keysight34465A", "IDN", "RANGES", "NPLC_VALUES", "LINE_FREQUENCY_HZ", "OVERLOAD",
           "resolution"]

IDN = "Keysight Technologies,34465A,SIM0000003,A.03.02-03.15-03.01-00.52-04-01"

#: DC voltage ranges, V.
RANGES = (0.1, 1.0, 10.0, 100.0, 1000.0)
#: A range reads up to this fraction of its full scale.
OVER_RANGE = 1.2
#: Integration times, power-line cycles.
NPLC_VALUES = (0.001, 0.002, 0.006, 0.02, 0.06, 0.2, 1.0, 10.0, 100.0)
#: Power-line frequency setting the integration time, Hz.
LINE_FREQUENCY_HZ = 60.0
#: Reading resolution in parts per million of the range, per NPLC (34465A data sheet, approx.).
_RESOLUTION_PPM = {100.0: 0.03, 10.0: 0.1, 1.0: 0.3, 0.2: 0.7, 0.06: 1.5, 0.02: 3.0,
                   0.006: 6.0, 0.002: 15.0, 0.001: 30.0}
#: The overload reading.
OVERLOAD = 9.9e37


def resolution(range_v, nplc):
    """Smallest reading step, V, on `range_v` at `nplc`."""
    return range_v * _RESOLUTION_PPM[float(nplc)] * 1e-6


def _fmt(x):
    return f"{x:+.8E}"


def _fit_range(value):
    """The lowest range holding `value` V; -222 above the highest."""
    if math.isnan(value) or abs(value) > RANGES[-1] * (1 + 1e-12):
        raise ScpiError(-222, "Data out of range")
    return next(r for r in RANGES if abs(value) <= r * (1 + 1e-12))


class _Range(Real):
    def parse(self, twin, ch, text):
        value = parse_number(text, "V")
        if value in ("MIN", "MAX", "DEF"):
            return self.limit(twin, ch, value)
        return _fit_range(value)


class _Nplc(Real):
    def parse(self, twin, ch, text):
        value = parse_number(text, "PLC")
        if value in ("MIN", "MAX", "DEF"):
            return self.limit(twin, ch, value)
        if math.isnan(value) or not NPLC_VALUES[0] <= value <= NPLC_VALUES[-1]:
            raise ScpiError(-222, "Data out of range")
        match = [n for n in NPLC_VALUES if math.isclose(value, n, rel_tol=1e-9)]
        if not match:
            raise ScpiError(-224, "Illegal parameter value")
        return match[0]


class _Function:
    """``"VOLT"`` / ``"VOLT:DC"`` (quoted); the twin measures nothing else."""

    default = "VOLT"

    def parse(self, twin, ch, text):
        word = text.strip().strip("\"'").upper()
        if word not in ("VOLT", "VOLT:DC", "VOLTAGE", "VOLTAGE:DC"):
            raise ScpiError(-224, "Illegal parameter value")
        return "VOLT"

    def format(self, twin, value):
        return f'"{value}"'


def _set_range(twin, ch, value):
    twin.state[0]["range"] = value
    twin.state[0]["autorange"] = False


def _configure(twin, params):
    """Apply ``[range|AUTO|MIN|MAX|DEF][,resolution|MIN|MAX|DEF]`` (nothing on error)."""
    if len(params) > 2:
        raise ScpiError(-108, "Parameter not allowed")
    first = params[0].strip().upper() if params else "DEF"
    autorange = first in ("AUTO", "DEF")
    if autorange:
        rng = twin.state[0]["range"]
    else:
        value = parse_number(first, "V")
        rng = {"MIN": RANGES[0], "MAX": RANGES[-1]}.get(value) if isinstance(value, str) \
            else _fit_range(value)
    nplc = 10.0
    if len(params) == 2:
        res = parse_number(params[1], "V")
        if res == "MIN":
            nplc = NPLC_VALUES[-1]
        elif res == "MAX":
            nplc = NPLC_VALUES[0]
        elif res != "DEF":
            fine = [n for n in NPLC_VALUES if resolution(rng, n) <= res * (1 + 1e-9)]
            if not fine:
                raise ScpiError(-222, "Data out of range")
            nplc = fine[0]
    st = twin.state[0]
    st.update(function="VOLT", range=rng, autorange=autorange, nplc=nplc)
    twin.memory = None


def _configure_action(twin, ch, params):
    _configure(twin, params)


def _configuration(twin, ch, params):
    st = twin.state[0]
    return f'"VOLT {_fmt(st["range"])},{_fmt(resolution(st["range"], st["nplc"]))}"'


def _measure(twin, ch, params):
    _configure(twin, params)
    return _fmt(twin.take_reading())


def _read(twin, ch, params):
    return _fmt(twin.take_reading())


def _initiate(twin, ch, params):
    twin.memory = twin.take_reading()


def _fetch(twin, ch, params):
    if twin.memory is None:
        raise ScpiError(-230, "Data corrupt or stale")
    return _fmt(twin.memory)


V = "[SENSe:]VOLTage[:DC]"

COMMANDS = (
    Setting("[SENSe:]FUNCtion[:ON]", "function", _Function()),
    Setting(V + ":RANGe", "range", _Range("V", RANGES[0], RANGES[-1], 10.0),
            on_set=_set_range),
    Setting(V + ":RANGe:AUTO", "autorange", Boolean(True)),
    Setting(V + ":NPLCycles", "nplc", _Nplc("PLC", NPLC_VALUES[0], NPLC_VALUES[-1], 10.0)),
    Action("CONFigure[:VOLTage][:DC]", _configure_action),
    Action("CONFigure?", _configuration),
    Action("MEASure[:VOLTage][:DC]?", _measure),
    Action("READ?", _read),
    Action("INITiate[:IMMediate]", _initiate),
    Action("FETCh?", _fetch),
)


class Keysight34465A(Twin):
    """The 34465A twin measuring DC volts of ``source(lab)`` (see the module doc).

    Parameters
    ----------
    lab : object, optional
        The shared lab (``.clock``, ``.lock``); None for a lab-free twin (0 V, no time).
    source : callable, optional
        ``source(lab) -> volts`` at the input now; 0 V by default.
    idn : str, optional
        The ``*IDN?`` reply (two DMMs on one rig differ by serial number).
    """

    IDN = IDN
    CHANNELS = ()
    COMMANDS = COMMANDS

    def __init__(self, lab=None, source=None, *, idn: str | None = None):
        self.lab = lab
        self.source = source
        self.memory = None
        if idn is not None:
            self.IDN = idn
        super().__init__()

    def reset(self):
        self.memory = None
        super().reset()

    def format_number(self, value) -> str:
        return _fmt(float(value))

    def take_reading(self) -> float:
        """One reading: NPLC cycles of lab time, autorange, overload, rounding; V."""
        st = self.state[0]
        nplc = st["nplc"]
        if self.lab is None:
            v = self.source(None) if self.source is not None else 0.0
        else:
            with self.lab.lock:
                self.lab.clock.sleep(nplc / LINE_FREQUENCY_HZ)
                v = self.source(self.lab) if self.source is not None else 0.0
        if st["autorange"]:
            st["range"] = next((r for r in RANGES if abs(v) <= OVER_RANGE * r), RANGES[-1])
        rng = st["range"]
        if not abs(v) <= OVER_RANGE * rng:
            return OVERLOAD
        step = resolution(rng, nplc)
        return round(v / step) * step
