"""Twin of the Keysight 33522B two-channel 30 MHz function / arbitrary waveform generator.

Command table and handlers, in the forms of the 33500B Series programming reference: every
``SOURce``/``OUTPut``/``TRIGger`` node takes the channel suffix (1 when omitted), optional nodes
may be left out, numbers take unit suffixes and ``MIN``/``MAX``/``DEF``, queries answer
``+1.000000000000000E+03``.

Out-of-range values (as the reference describes): a number outside a setting's limits is set
to the nearest limit and -222 "Data out of range" is queued; an amplitude or offset that would
take the output past its swing (±5 V into the 50 Ω load setting, ±10 V into ``INF``) is
reduced to fit, with -221 "Settings conflict"; a frequency above the new function's limit
after ``FUNCtion`` is lowered to that limit (-221). NaN is -222 and changes nothing.

Limits (33522B data sheet): sine, square and pulse 1 µHz – 30 MHz, ramp and triangle
1 µHz – 200 kHz, arbitrary 1 µSa/s – 250 MSa/s, noise bandwidth 1 mHz – 30 MHz, PRBS bit
rate 1 mbit/s – 50 Mbit/s; 1 mVpp – 10 Vpp into 50 Ω.

Lab binding: each channel's state goes to ``lab.generator[n]``: the waveform and its shape
(:mod:`simulators.waveforms` gives the harmonics), the phase, the polarity, and the burst.
The rig's inputs (shaker amplifier, piezo driver) are 50 Ω terminated, so with
``OUTPut:LOAD 50`` (the default) they see the set amplitude, and with ``INF`` half of it.
The SYNC output's rising edges (:meth:`Keysight33522B.sync_edge`) trigger the scope.
A burst reaches the lab when it is fired (``*TRG``, ``TRIGger<n>``, with ``TRIGger<n>:DELay``);
internally repeating bursts (trigger source ``IMMediate``) give SYNC edges but are not drawn
in the lab, and an ``EXTernal`` trigger input is not wired on the rig (it never fires).
"""

from __future__ import annotations

import math

from .ieee488 import Action, Boolean, Choice, Integer, Real, Setting, Text, Twin
from .scpi import ScpiError, parse_number

__all__ = ["Keysight33522B", "FREQUENCY_LIMITS", "IDN"]

IDN = "Keysight Technologies,33522B,SIM0000001,4.03-1.19-2.00-52-00"

#: Highest frequency per function, Hz (33522B); the lowest is 1 µHz.
FREQUENCY_LIMITS = {"SIN": 30e6, "SQU": 30e6, "PULS": 30e6, "RAMP": 200e3, "TRI": 200e3,
                    "ARB": 30e6, "NOIS": 30e6, "PRBS": 30e6, "DC": 30e6}
MIN_FREQUENCY = 1e-6
#: Largest open-circuit output, V peak (±10 V into high impedance, ±5 V into 50 Ω).
OPEN_CIRCUIT_SWING = 10.0
#: Output impedance of the generator and input impedance of the rig's inputs, Ω.
SOURCE_OHMS = 50.0
#: Built-in arbitrary waveforms (volatile names are added by ``DATA:ARBitrary``).
BUILTIN_ARBS = ("EXP_RISE", "EXP_FALL", "NEG_RAMP", "SINC", "CARDIAC", "D_LORENTZ",
                "GAUSSIAN", "HAVERSINE", "LORENTZ")
DEFAULT_ARB = "INT:\\BUILTIN\\EXP_RISE.ARB"

#: Crest-factor conversion Vpp -> Vrms per function (square-like: Vpp/2).
_RMS_PER_VPP = {"SIN": 1 / (2 * math.sqrt(2)), "TRI": 1 / (2 * math.sqrt(3)),
                "RAMP": 1 / (2 * math.sqrt(3)), "SQU": 0.5, "PULS": 0.5}


def _load(twin, ch):
    return twin.state[ch]["load"]


def _swing(twin, ch):
    """Largest |offset| + Vpp/2 at the load setting, V."""
    r = _load(twin, ch)
    return OPEN_CIRCUIT_SWING if math.isinf(r) else OPEN_CIRCUIT_SWING * r / (r + SOURCE_OHMS)


def _min_vpp(twin, ch):
    return 0.2e-3 * _swing(twin, ch)  # 1 mVpp into 50 Ω, 2 mVpp into high impedance


def _max_vpp(twin, ch):
    return 2 * _swing(twin, ch)


def _max_frequency(twin, ch):
    return FREQUENCY_LIMITS[twin.state[ch]["function"]]


def _fit_swing(twin, ch, amplitude, offset, *, move):
    """(amplitude, offset) within the swing; the one named `move` gives way (-221)."""
    swing = _swing(twin, ch)
    if abs(offset) + amplitude / 2 <= swing * (1 + 1e-12):
        return amplitude, offset
    twin.error(-221, "Settings conflict")
    if move == "amplitude":
        amplitude = max(2 * (swing - abs(offset)), _min_vpp(twin, ch))
        if abs(offset) + amplitude / 2 > swing:
            offset = math.copysign(swing - amplitude / 2, offset)
    else:
        offset = math.copysign(max(swing - amplitude / 2, 0.0), offset)
    return amplitude, offset


# ---- coupled settings --------------------------------------------------------------------


def _vpp_from_unit(twin, ch, value):
    unit, func = twin.state[ch]["voltage_unit"], twin.state[ch]["function"]
    if unit == "VPP" or func not in _RMS_PER_VPP:
        return value
    rms = value if unit == "VRMS" else _dbm_to_vrms(twin, ch, value)
    return rms / _RMS_PER_VPP[func]


def _dbm_to_vrms(twin, ch, dbm):
    r = _load(twin, ch)
    if math.isinf(r):
        raise ScpiError(-221, "Settings conflict; dBm needs a finite load")
    return math.sqrt(r * 1e-3 * 10 ** (dbm / 10))


def _vpp_to_unit(twin, ch, vpp):
    unit, func = twin.state[ch]["voltage_unit"], twin.state[ch]["function"]
    if unit == "VPP" or func not in _RMS_PER_VPP:
        return vpp
    rms = vpp * _RMS_PER_VPP[func]
    if unit == "VRMS":
        return rms
    r = _load(twin, ch)
    return 10 * math.log10(rms ** 2 / r / 1e-3) if rms > 0 and not math.isinf(r) else -math.inf


def _set_amplitude(twin, ch, value):
    vpp = _vpp_from_unit(twin, ch, value) if isinstance(value, float) else value
    st = twin.state[ch]
    st["amplitude"], st["offset"] = _fit_swing(twin, ch, vpp, st["offset"], move="amplitude")


def _get_amplitude(twin, ch):
    return _vpp_to_unit(twin, ch, twin.state[ch]["amplitude"])


class _Amplitude(Real):
    """Amplitude in the ``VOLTage:UNIT`` unit; limits in Vpp converted to that unit."""

    def parse(self, twin, ch, text):
        value = parse_number(text, "V" if twin.state[ch]["voltage_unit"] != "DBM" else "DBM")
        if value in ("MIN", "MAX", "DEF"):
            return {"MIN": _min_vpp, "MAX": _max_vpp, "DEF": lambda t, c: 0.1}[value](twin, ch)
        if math.isnan(value):
            raise ScpiError(-222, "Data out of range")
        vpp = _vpp_from_unit(twin, ch, value)
        low, high = _min_vpp(twin, ch), _max_vpp(twin, ch)
        if not low <= vpp <= high:
            twin.error(-222, "Data out of range")
            vpp = min(max(vpp, low), high)
        return vpp

    def limit(self, twin, ch, which):
        vpp = {"MIN": _min_vpp, "MAX": _max_vpp, "DEF": lambda t, c: 0.1}[which](twin, ch)
        return _vpp_to_unit(twin, ch, vpp)


def _set_offset(twin, ch, value):
    st = twin.state[ch]
    st["amplitude"], st["offset"] = _fit_swing(twin, ch, st["amplitude"], value, move="offset")


def _set_high(twin, ch, value):
    st = twin.state[ch]
    low = st["offset"] - st["amplitude"] / 2
    _set_levels(twin, ch, value, low)


def _set_low(twin, ch, value):
    st = twin.state[ch]
    high = st["offset"] + st["amplitude"] / 2
    _set_levels(twin, ch, high, value)


def _set_levels(twin, ch, high, low):
    st = twin.state[ch]
    swing = _swing(twin, ch)
    if high - low < _min_vpp(twin, ch) or max(abs(high), abs(low)) > swing * (1 + 1e-12):
        raise ScpiError(-221, "Settings conflict")
    st["amplitude"], st["offset"] = high - low, (high + low) / 2


def _set_function(twin, ch, value):
    st = twin.state[ch]
    st["function"] = value
    top = FREQUENCY_LIMITS[value]
    if st["frequency"] > top:
        st["frequency"] = top
        twin.error(-221, "Settings conflict; frequency lowered to the function's limit")


def _set_frequency(twin, ch, value):
    st = twin.state[ch]
    st["frequency"] = value
    # a pulse keeps its width (hold WIDTh) or its duty cycle (hold DCYCle)
    if st["pulse_hold"] == "DCYC":
        st["pulse_width"] = st["pulse_dcycle"] / 100 / value
    elif st["pulse_width"] >= 1 / value:
        st["pulse_width"] = 0.5 / value
        if st["function"] == "PULS":
            twin.error(-221, "Settings conflict; pulse width reduced")


def _set_period(twin, ch, value):
    _set_frequency(twin, ch, 1 / value)


def _get_period(twin, ch):
    return 1 / twin.state[ch]["frequency"]


def _set_pulse_width(twin, ch, value):
    st = twin.state[ch]
    period = 1 / st["frequency"]
    if value >= period:
        twin.error(-221, "Settings conflict; pulse width reduced")
        value = 0.5 * period
    st["pulse_width"] = value


def _set_pulse_dcycle(twin, ch, value):
    st = twin.state[ch]
    st["pulse_width"] = value / 100 / st["frequency"]


def _get_pulse_dcycle(twin, ch):
    st = twin.state[ch]
    return 100 * st["pulse_width"] * st["frequency"]


def _set_transition(twin, ch, value, which=("pulse_lead", "pulse_trail")):
    for name in which:
        twin.state[ch][name] = value


def _set_arb(twin, ch, value):
    name = value.split("\\")[-1].split(".")[0].upper()
    if name not in twin.arbs and name not in BUILTIN_ARBS:
        raise ScpiError(-224, "Illegal parameter value; no such arbitrary waveform")
    twin.state[ch]["arb"] = value


class _Name(Text):
    """An arbitrary waveform's name, quoted or not (``FUNC:ARB myArb``)."""

    def parse(self, twin, ch, text):
        text = text.strip()
        if text[:1] in "\"'":
            return super().parse(twin, ch, text)
        if not text or not text.replace("_", "").isalnum():
            raise ScpiError(-151, "Invalid string data")
        return text


# ---- actions -------------------------------------------------------------------------------

_APPLY = {"SINusoid": "SIN", "SQUare": "SQU", "TRIangle": "TRI", "RAMP": "RAMP",
          "PULSe": "PULS", "NOISe": "NOIS", "PRBS": "PRBS", "DC": "DC", "ARBitrary": "ARB"}


def _apply(function):
    def run(twin, ch, params):
        if len(params) > 3:
            raise ScpiError(-108, "Parameter not allowed")
        _set_function(twin, ch, function)
        setters = ((COMMANDS_BY_NAME["frequency"], "frequency"),
                   (COMMANDS_BY_NAME["amplitude"], "amplitude"),
                   (COMMANDS_BY_NAME["offset"], "offset"))
        for text, (row, _) in zip(params, setters, strict=False):
            value = row.kind.parse(twin, ch, text)
            row.on_set(twin, ch, value)
        twin.state[ch]["output"] = True
        twin.state[ch]["burst"] = False
        twin.changed(ch, None)

    return run


def _apply_query(twin, ch, params):
    st = twin.state[ch]
    amp = _vpp_to_unit(twin, ch, st["amplitude"])
    return (f'"{st["function"]} {twin.format_number(st["frequency"])},'
            f'{twin.format_number(amp)},{twin.format_number(st["offset"])}"')


def _trigger_channel(twin, ch, params):
    twin.fire(ch, source="IMM")


def _data_arb(twin, ch, params):
    if len(params) < 9:
        raise ScpiError(-109, "Missing parameter; 8 points at least")
    name = params[0].strip().strip("\"'").upper()
    try:
        values = [float(p) for p in params[1:]]
    except ValueError:
        raise ScpiError(-104, "Data type error") from None
    if not all(math.isfinite(v) for v in values):
        raise ScpiError(-222, "Data out of range")
    twin.arbs[name] = values


def _data_clear(twin, ch, params):
    twin.arbs.clear()


def _display_clear(twin, ch, params):
    twin.state[0]["display_text"] = ""


def _noop(twin, ch, params):
    return None


S = "[SOURce#:]"
VOLTS = "[SOURce#:]VOLTage[:LEVel][:IMMediate]"

COMMANDS = (
    Setting(S + "FUNCtion[:SHAPe]", "function",
            Choice("SINusoid", "SQUare", "TRIangle", "RAMP", "PULSe", "PRBS", "NOISe",
                   "ARBitrary", "DC", default="SIN"), on_set=_set_function,
            on_get=lambda t, c: t.state[c]["function"]),
    Setting(S + "FREQuency[:CW]", "frequency",
            Real("HZ", MIN_FREQUENCY, _max_frequency, 1e3), on_set=_set_frequency,
            on_get=lambda t, c: t.state[c]["frequency"]),
    Setting(S + "FREQuency:MODE", "frequency_mode",
            Choice("CW", "LIST", "SWEep", "FIXed", default="CW")),
    Setting(S + "PHASe[:ADJust]", "phase", Real("DEG", -360.0, 360.0, 0.0)),
    Setting(S + "VOLTage:UNIT", "voltage_unit", Choice("VPP", "VRMS", "DBM", default="VPP")),
    Setting(VOLTS + "[:AMPLitude]", "amplitude", _Amplitude("V", _min_vpp, _max_vpp, 0.1),
            on_set=_set_amplitude, on_get=_get_amplitude),
    Setting(VOLTS + ":OFFSet", "offset",
            Real("V", lambda t, c: -_swing(t, c), _swing, 0.0), on_set=_set_offset,
            on_get=lambda t, c: t.state[c]["offset"]),
    Setting(VOLTS + ":HIGH", "high", Real("V", lambda t, c: -_swing(t, c), _swing, 0.05),
            on_set=_set_high, on_get=lambda t, c: t.state[c]["offset"]
            + t.state[c]["amplitude"] / 2),
    Setting(VOLTS + ":LOW", "low", Real("V", lambda t, c: -_swing(t, c), _swing, -0.05),
            on_set=_set_low, on_get=lambda t, c: t.state[c]["offset"]
            - t.state[c]["amplitude"] / 2),
    Setting(S + "FUNCtion:SQUare:DCYCle", "square_dcycle", Real("PCT", 0.01, 99.99, 50.0)),
    Setting(S + "FUNCtion:RAMP:SYMMetry", "ramp_symmetry", Real("PCT", 0.0, 100.0, 100.0)),
    Setting(S + "FUNCtion:PULSe:PERiod", "pulse_period", Real("S", 33e-9, 1e6, 1e-3),
            on_set=_set_period, on_get=_get_period),
    Setting(S + "FUNCtion:PULSe:WIDTh", "pulse_width", Real("S", 16e-9, 1e6, 100e-6),
            on_set=_set_pulse_width, on_get=lambda t, c: t.state[c]["pulse_width"]),
    Setting(S + "FUNCtion:PULSe:DCYCle", "pulse_dcycle", Real("PCT", 0.0, 100.0, 10.0),
            on_set=lambda t, c, v: (_set_pulse_dcycle(t, c, v),
                                    t.state[c].__setitem__("pulse_dcycle", v)),
            on_get=_get_pulse_dcycle),
    Setting(S + "FUNCtion:PULSe:HOLD", "pulse_hold", Choice("WIDTh", "DCYCle", default="WIDT")),
    Setting(S + "FUNCtion:PULSe:TRANsition[:BOTH]", "pulse_lead",
            Real("S", 8.4e-9, 1e-6, 10e-9), on_set=_set_transition,
            on_get=lambda t, c: t.state[c]["pulse_lead"]),
    Setting(S + "FUNCtion:PULSe:TRANsition:LEADing", "pulse_lead",
            Real("S", 8.4e-9, 1e-6, 10e-9)),
    Setting(S + "FUNCtion:PULSe:TRANsition:TRAiling", "pulse_trail",
            Real("S", 8.4e-9, 1e-6, 10e-9)),
    Setting(S + "FUNCtion:ARBitrary", "arb", _Name(DEFAULT_ARB), on_set=_set_arb),
    Setting(S + "FUNCtion:ARBitrary:ADVance", "arb_advance",
            Choice("TRIGger", "SRATe", default="SRAT")),
    Setting(S + "FUNCtion:ARBitrary:FILTer", "arb_filter",
            Choice("NORMal", "STEP", "OFF", default="STEP")),
    Setting(S + "FUNCtion:ARBitrary:SRATe", "arb_srate", Real("SA/S", 1e-6, 250e6, 40e3)),
    Setting(S + "FUNCtion:NOISe:BANDwidth", "noise_bandwidth", Real("HZ", 1e-3, 30e6, 100e3)),
    Setting(S + "FUNCtion:PRBS:BRATe", "prbs_bit_rate", Real("BPS", 1e-3, 50e6, 1e3)),
    Setting(S + "BURSt:STATe", "burst", Boolean()),
    Setting(S + "BURSt:MODE", "burst_mode", Choice("TRIGgered", "GATed", default="TRIG")),
    Setting(S + "BURSt:NCYCles", "burst_cycles", Integer(None, 1, 100_000_000, 1,
                                                         allow_inf=True)),
    Setting(S + "BURSt:INTernal:PERiod", "burst_period", Real("S", 1e-6, 8000.0, 0.01)),
    Setting(S + "BURSt:PHASe", "burst_phase", Real("DEG", -360.0, 360.0, 0.0)),
    Setting(S + "BURSt:GATE:POLarity", "burst_gate_polarity",
            Choice("NORMal", "INVerted", default="NORM")),
    Setting("OUTPut#[:STATe]", "output", Boolean()),
    Setting("OUTPut#:LOAD", "load", Real("OHM", 1.0, 10e3, 50.0, allow_inf=True)),
    Setting("OUTPut#:POLarity", "polarity", Choice("NORMal", "INVerted", default="NORM")),
    Setting("OUTPut:SYNC[:STATe]", "sync", Boolean(True)),
    Setting("OUTPut:SYNC:SOURce", "sync_source", Choice("CH1", "CH2", default="CH1")),
    Setting("OUTPut#:SYNC:MODE", "sync_mode",
            Choice("NORMal", "CARRier", "MARKer", default="NORM")),
    Setting("OUTPut#:SYNC:POLarity", "sync_polarity",
            Choice("NORMal", "INVerted", default="NORM")),
    Setting("OUTPut:TRIGger[:STATe]", "trigger_out", Boolean()),
    Setting("OUTPut:TRIGger:SLOPe", "trigger_out_slope",
            Choice("POSitive", "NEGative", default="POS")),
    Setting("OUTPut:TRIGger:SOURce", "trigger_out_source", Choice("CH1", "CH2", default="CH1")),
    Setting("TRIGger#:SOURce", "trigger_source",
            Choice("IMMediate", "EXTernal", "TIMer", "BUS", default="IMM")),
    Setting("TRIGger#:SLOPe", "trigger_slope", Choice("POSitive", "NEGative", default="POS")),
    Setting("TRIGger#:COUNt", "trigger_count", Integer(None, 1, 1_000_000, 1, allow_inf=True)),
    Setting("TRIGger#:DELay", "trigger_delay", Real("S", 0.0, 1000.0, 0.0)),
    Setting("TRIGger#:TIMer", "trigger_timer", Real("S", 1e-6, 8000.0, 1e-3)),
    Setting("TRIGger#:LEVel", "trigger_level", Real("V", 0.9, 3.8, 1.0)),
    Setting("DISPlay:TEXT[:DATA]", "display_text", Text("")),
    Setting("DISPlay[:STATe]", "display", Boolean(True)),
    Action("DISPlay:TEXT:CLEar", _display_clear),
    Action("TRIGger#[:IMMediate]", _trigger_channel),
    Action("[SOURce#:]PHASe:SYNChronize", _noop),
    Action("[SOURce#:]PHASe:REFerence", _noop),
    Action("[SOURce#:]DATA:VOLatile:CLEar", _data_clear),
    Action("[SOURce#:]DATA:ARBitrary", _data_arb),
    Action("[SOURce#:]DATA:ARBitrary:DAC", _data_arb),
    Action("SYSTem:BEEPer[:IMMediate]", _noop),
    Action("[SOURce#:]APPLy?", _apply_query),
    *(Action(f"[SOURce#:]APPLy:{word}", _apply(func)) for word, func in _APPLY.items()),
)

COMMANDS_BY_NAME = {row.name: row for row in COMMANDS if isinstance(row, Setting)}


class Keysight33522B(Twin):
    """The 33522B twin; ``lab`` receives each channel's output (see the module doc).

    Parameters
    ----------
    lab : object, optional
        The shared lab (``lab.generator[n]``, ``lab.clock``); None for a lab-free twin.
    """

    IDN = IDN
    CHANNELS = (1, 2)
    COMMANDS = COMMANDS
    OPTIONS = "0"

    def __init__(self, lab=None):
        self.lab = lab
        self.arbs: dict = {}
        self.last_burst: dict = {1: None, 2: None}
        #: Called with the channel when an output switches off (the invented DAQ's trigger).
        self.on_output_off = None
        super().__init__()

    def defaults(self):
        state = super().defaults()
        for ch in self.CHANNELS:
            state[ch]["pulse_trail"] = 10e-9
            state[ch]["pulse_dcycle"] = 10.0
        return state

    def reset(self):
        self.last_burst = {1: None, 2: None}
        super().reset()

    # ---- triggers ----------------------------------------------------------------------
    def trigger(self):
        """``*TRG``: fire every channel in burst mode with trigger source BUS."""
        fired = False
        for ch in self.CHANNELS:
            if self.state[ch]["trigger_source"] == "BUS":
                fired |= self.fire(ch, source="BUS")
        if not fired:
            self.error(-211, "Trigger ignored")

    def fire(self, ch, source):
        """Start an N-cycle burst on `ch` now (virtual time); False if not in burst mode."""
        st = self.state[ch]
        if not (st["burst"] and st["burst_mode"] == "TRIG" and st["output"]):
            return False
        now = self.lab.clock.time() if self.lab is not None else 0.0
        self.last_burst[ch] = now + st["trigger_delay"]
        self.changed(ch, "burst_start")
        return True

    def sync_edge(self, after: float):
        """Virtual time of the SYNC output's first rising edge at or after `after`, or None.

        Continuous output: once per cycle of the sync source's waveform, at its phase
        reference (t = k/f). Burst mode: at the start of the last triggered burst (None if it
        started before `after`; an internally triggered burst repeats every
        ``BURSt:INTernal:PERiod`` from t = 0).
        """
        if not self.state[0]["sync"]:
            return None
        ch = 1 if self.state[0]["sync_source"] == "CH1" else 2
        st = self.state[ch]
        if not st["output"] or st["function"] == "DC":
            return None
        if st["burst"] and st["burst_mode"] == "TRIG":
            if st["trigger_source"] == "IMM":
                period = st["burst_period"]
                return math.ceil(after / period - 1e-9) * period
            start = self.last_burst[ch]
            return start if start is not None and start >= after - 1e-12 else None
        f = st["frequency"]
        return math.ceil(after * f - 1e-9) / f

    # ---- lab binding -------------------------------------------------------------------
    def output_state(self, ch) -> dict:
        """What the rig's 50 Ω terminated input on `ch` receives (the lab's fields)."""
        st = self.state[ch]
        r = st["load"]
        scale = 0.5 if math.isinf(r) else (r + SOURCE_OHMS) / (2 * r)
        burst = None
        if st["burst"] and st["burst_mode"] == "TRIG":
            cycles = st["burst_cycles"]
            burst = (math.inf if math.isinf(cycles) else int(cycles), self.last_burst[ch])
        return {
            "function": st["function"],
            "frequency_hz": st["frequency"],
            "amplitude_vpp": st["amplitude"] * scale,
            "offset_v": st["offset"] * scale,
            "output": bool(st["output"]),
            "phase_deg": st["phase"] if burst is None else st["burst_phase"],
            "inverted": st["polarity"] == "INV",
            "shape": {"duty": st["square_dcycle"] / 100, "symmetry": st["ramp_symmetry"] / 100,
                      "width": st["pulse_width"] * st["frequency"],
                      "lead": st["pulse_lead"] * st["frequency"],
                      "trail": st["pulse_trail"] * st["frequency"]},
            "burst": burst,
        }

    def changed(self, ch, name):
        if self.lab is None or ch == 0 or not self.state:
            return
        with self.lab.lock:
            new = self.output_state(ch)
            was_on = self.lab.generator[ch].output
            if was_on and not new["output"] and self.on_output_off is not None:
                # armed output-off records start now, from the steady state the lab holds
                self.on_output_off(ch)
            self.lab.generator[ch].update(new)
