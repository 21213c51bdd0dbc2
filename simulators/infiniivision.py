"""Twin of a Keysight InfiniiVision 4000 X-series oscilloscope (DSOX4024A, 4 analog channels).

Command table in the forms of the InfiniiVision programmer's guide (root-level ``:``
commands; ``CHANnel<n>``, ``TIMebase``, ``TRIGger[:EDGE]``, ``ACQuire``, ``WAVeform``,
``:DIGitize``, ``:SINGle``, ``:RUN``, ``:STOP``, ``:OPERegister:CONDition?``, ``:TER?``).

What the scope does to a signal:

- vertical: 8 divisions of ``SCALe`` V/div around ``OFFSet``; the 8-bit converter clips at the
  screen's edges (clipped samples read the extreme codes, 0 and 255 / 65535: the overload
  signal) and quantises
  to 2⁸ levels (``NORMal``), 8 + ½·log₂(decimation) bits up to 12 with ``HRESolution``
  (boxcar of the decimated samples), 8 + ½·log₂(count) up to 16 with ``AVERage``;
- the front end adds 0.1 % of the full range rms noise; AC coupling removes the record's mean;
- horizontal: the record spans ``RANGe`` = 10·``SCALe``; the reference point (``LEFT`` /
  ``CENTer`` / ``RIGHt``: 1, 5 or 9 divisions from the left) sits ``POSition`` seconds after the
  trigger, so ``POSition`` > 0 delays the record; ``:WAVeform:POINts`` samples are returned,
  x-increment = range / points; the acquisition rate (``:ACQuire:SRATe?``) is
  min(5 GSa/s, 4 Mpts / range), halved with more than two channels on;
- trigger: edge on ``EXTernal`` (the generator's SYNC, so every record starts at one drive
  phase; in burst mode SYNC rises at the burst's start and falls at its end), on a channel's
  signal, or ``LINE``; sweep ``AUTO`` triggers anyway when no edge comes, ``NORMal`` waits;
- waveform data: IEEE 488.2 definite-length blocks of ``BYTE`` or ``WORD`` codes (byte order,
  signed or unsigned) or ``ASCii`` volts; ``:WAVeform:PREamble?`` gives the ten fields
  (format, type, points, count, x-increment, x-origin, x-reference, y-increment, y-origin,
  y-reference) that turn codes into volts: V = (code − yref)·yinc + yorig.

The sensors reach the inputs through a conditioner: scope input n reads lab channel
``wiring[n][0]`` (V at the sensor) times the conditioner gain ``wiring[n][1]``. Virtual time:
a record is sampled from the lab at its own time window; waiting for a trigger advances the
clock.
"""

from __future__ import annotations

import math

import numpy as np

from .ieee488 import Action, Boolean, Choice, Integer, Real, Setting, Text, Twin
from .scpi import ScpiError

__all__ = ["InfiniiVision", "DEFAULT_WIRING", "IDN"]

IDN = "KEYSIGHT TECHNOLOGIES,DSO-X 4024A,MY00000003,07.50.2021102830"
#: Scope input -> (lab channel, conditioner gain).
DEFAULT_WIRING = {1: ("force", 1.0), 2: ("accel_a", 1.0), 3: ("accel_b", 1.0),
                  4: ("accel_bar", 1.0)}
DIVISIONS_V, DIVISIONS_H = 8, 10
MAX_RATE = 5e9
MEMORY = 4_000_000
#: Front-end noise, rms, as a fraction of the full vertical range.
FRONT_END_NOISE = 1e-3
_REF_FRACTION = {"LEFT": 0.1, "CENT": 0.5, "RIGH": 0.9}
_FORMAT_CODE = {"BYTE": 0, "WORD": 1, "ASC": 4}
_TYPE_CODE = {"NORM": 0, "PEAK": 1, "AVER": 2, "HRES": 3}


def _ch(twin, ch):
    return twin.state[ch]


def _set_range(twin, ch, value):
    twin.state[ch]["scale"] = value / DIVISIONS_V


def _set_time_range(twin, ch, value):
    twin.state[0]["time_scale"] = value / DIVISIONS_H


def _source(kind):
    """A source parameter: CHANnel<n> (n = 1 … 4), EXTernal, LINE."""

    class Source(Choice):
        def parse(self, twin, ch, text):
            word = text.strip().upper()
            for stem in ("CHANNEL", "CHAN"):
                if word.startswith(stem) and word[len(stem):].isdigit():
                    n = int(word[len(stem):])
                    if n not in twin.CHANNELS:
                        raise ScpiError(-224, "Illegal parameter value")
                    return f"CHAN{n}"
            return super().parse(twin, ch, text)

        def format(self, twin, value):
            return value

    return Source(*kind) if kind else Source("CHANnel1")


def _digitize(twin, ch, params):
    """``:DIGitize [CHANnel<n>,...]``: acquire (the listed channels) and stop."""
    sources = [_SOURCE.parse(twin, 0, p) for p in params]
    if any(not s.startswith("CHAN") for s in sources):
        raise ScpiError(-224, "Illegal parameter value")
    twin.only = [int(s[4:]) for s in sources] or None
    twin.arm(single=True, blocking=True)


def _single(twin, ch, params):
    twin.only = None
    twin.arm(single=True, blocking=False)


def _run(twin, ch, params):
    twin.running = True
    twin.armed_at = twin.lab.clock.time()


def _stop(twin, ch, params):
    twin.running = False
    twin.armed_at = None


def _operation_condition(twin, ch, params):
    twin.poll()
    run = 8 if (twin.running or twin.armed_at is not None) else 0
    wait = 32 if twin.armed_at is not None else 0
    return f"{run | wait:+d}"


def _trigger_event(twin, ch, params):
    twin.poll()
    value, twin.triggered = twin.triggered, False
    return "+1" if value else "+0"


def _preamble(twin, ch, params):
    rec = twin.source_record()
    fmt = twin.state[0]["wave_format"]
    yinc, yorig, yref = twin.y_scaling(rec)
    fields = [_FORMAT_CODE[fmt], _TYPE_CODE[twin.state[0]["acq_type"]], rec["points"],
              rec["count"]]
    reals = [rec["xinc"], rec["xorig"], 0, yinc, yorig, yref]
    return ",".join([f"{v:+d}" for v in fields]
                    + [twin.format_number(v) for v in reals[:2]] + ["+0"]
                    + [twin.format_number(v) for v in reals[3:]])


def _data(twin, ch, params):
    rec = twin.source_record()
    fmt = twin.state[0]["wave_format"]
    codes = rec["codes"]
    if fmt == "ASC":
        yinc = rec["full"] / 65536
        volts = (codes - 32768) * yinc + rec["offset"]
        payload = ",".join(f"{v:+.6E}" for v in volts).encode()
    else:
        unsigned = twin.state[0]["unsigned"]
        if fmt == "BYTE":
            data = (codes >> 8).astype(np.uint8)
            if not unsigned:
                data = (data.astype(np.int16) - 128).astype(np.int8)
        else:
            order = "<" if twin.state[0]["byte_order"] == "LSBF" else ">"
            if unsigned:
                data = codes.astype(order + "u2")
            else:
                data = (codes.astype(np.int32) - 32768).astype(order + "i2")
        payload = data.tobytes()
    size = str(len(payload)).encode()
    return b"#" + str(len(size)).encode() + size + payload


def _points_query(twin, ch, params):
    return f"{twin.return_points():+d}"


def _set_points(twin, ch, value):
    twin.state[0]["points"] = value


def _acquire_points(twin, ch, params):
    return f"{twin.acquired_points():+d}"


def _acquire_rate(twin, ch, params):
    return twin.format_number(twin.acquire_rate())


def _xinc(twin, ch, params):
    return twin.format_number(twin.time_range() / twin.return_points())


_SOURCE = _source(())
C = ":CHANnel#"
COMMANDS = (
    Setting(C + ":SCALe", "scale", Real("V", 1e-3, 5.0, 0.1)),
    Setting(C + ":RANGe", "range", Real("V", 8e-3, 40.0, 0.8), on_set=_set_range,
            on_get=lambda t, c: t.state[c]["scale"] * DIVISIONS_V),
    Setting(C + ":OFFSet", "offset", Real("V", -20.0, 20.0, 0.0)),
    Setting(C + ":COUPling", "coupling", Choice("DC", "AC", default="DC")),
    Setting(C + ":IMPedance", "impedance", Choice("ONEMeg", "FIFTy", default="ONEM")),
    Setting(C + ":PROBe", "probe", Real(None, 1e-3, 1e4, 1.0)),
    Setting(C + ":BWLimit", "bw_limit", Boolean()),
    Setting(C + ":DISPlay", "display", Boolean(True)),
    Setting(C + ":UNITs", "units", Choice("VOLT", "AMPere", default="VOLT")),
    Setting(C + ":LABel", "label", Text("")),
    Setting(C + ":INVert", "invert", Boolean()),
    Setting(":TIMebase:SCALe", "time_scale", Real("S", 1e-9, 50.0, 1e-4)),
    Setting(":TIMebase:RANGe", "time_range", Real("S", 1e-8, 500.0, 1e-3),
            on_set=_set_time_range, on_get=lambda t, c: t.time_range()),
    Setting(":TIMebase:POSition", "position", Real("S", -500.0, 500.0, 0.0)),
    Setting(":TIMebase:REFerence", "reference",
            Choice("LEFT", "CENTer", "RIGHt", default="CENT")),
    Setting(":TIMebase:MODE", "time_mode",
            Choice("MAIN", "WINDow", "XY", "ROLL", default="MAIN")),
    Setting(":TRIGger:MODE", "trigger_mode", Choice("EDGE", "GLITch", "PATTern", "TV",
                                                     default="EDGE")),
    Setting(":TRIGger:SWEep", "sweep", Choice("AUTO", "NORMal", default="AUTO")),
    Setting(":TRIGger[:EDGE]:SOURce", "trigger_source",
            _source(("CHANnel1", "EXTernal", "LINE", "WGEN"))),
    Setting(":TRIGger[:EDGE]:LEVel", "trigger_level", Real("V", -40.0, 40.0, 0.0)),
    Setting(":TRIGger[:EDGE]:SLOPe", "trigger_slope",
            Choice("POSitive", "NEGative", "EITHer", "ALTernate", default="POS")),
    Setting(":TRIGger[:EDGE]:COUPling", "trigger_coupling",
            Choice("DC", "AC", "LFReject", default="DC")),
    Setting(":ACQuire:TYPE", "acq_type",
            Choice("NORMal", "AVERage", "HRESolution", "PEAK", default="NORM")),
    Setting(":ACQuire:COUNt", "acq_count", Integer(None, 2, 65536, 8)),
    Action(":ACQuire:POINts?", _acquire_points),
    Action(":ACQuire:SRATe?", _acquire_rate),
    Setting(":WAVeform:SOURce", "wave_source", _source(())),
    Setting(":WAVeform:FORMat", "wave_format", Choice("BYTE", "WORD", "ASCii", default="BYTE")),
    Setting(":WAVeform:POINts", "points", Integer(None, 100, 8_000_000, 1000),
            on_set=_set_points, on_get=lambda t, c: t.return_points()),
    Setting(":WAVeform:POINts:MODE", "points_mode",
            Choice("NORMal", "MAXimum", "RAW", default="NORM")),
    Setting(":WAVeform:BYTeorder", "byte_order", Choice("LSBFirst", "MSBFirst", default="MSBF")),
    Setting(":WAVeform:UNSigned", "unsigned", Boolean(True)),
    Action(":WAVeform:PREamble?", _preamble),
    Action(":WAVeform:DATA?", _data),
    Action(":WAVeform:XINCrement?", _xinc),
    Action(":DIGitize", _digitize),
    Action(":SINGle", _single),
    Action(":RUN", _run),
    Action(":STOP", _stop),
    Action(":OPERegister:CONDition?", _operation_condition),
    Action(":TER?", _trigger_event),
)


class InfiniiVision(Twin):
    """The oscilloscope twin (see the module doc).

    Parameters
    ----------
    lab : object
        The shared lab (``.signals``, ``.clock``, ``.lock``).
    generator : Keysight33522B, optional
        Whose SYNC output is cabled to EXT TRIG.
    wiring : dict, optional
        Input -> (lab channel, conditioner gain); :data:`DEFAULT_WIRING` by default.
    on_record : callable, optional
        ``on_record(lab_names) -> names to overload`` (fault injection).
    """

    IDN = IDN
    CHANNELS = (1, 2, 3, 4)
    COMMANDS = COMMANDS

    def __init__(self, lab, generator=None, wiring=None, on_record=None):
        self.lab = lab
        self.generator = generator
        self.wiring = dict(DEFAULT_WIRING if wiring is None else wiring)
        self.on_record = on_record or (lambda names: ())
        self.records: dict = {}
        self.running = True
        self.armed_at = None
        self.triggered = False
        self.only = None
        super().__init__()

    def defaults(self):
        state = super().defaults()
        state[0]["points"] = 1000
        return state

    def reset(self):
        self.records = {}
        self.running = True
        self.armed_at = None
        self.triggered = False
        super().reset()

    def format_number(self, value):
        if isinstance(value, int):
            return f"{value:+d}"
        return f"{float(value):+.9E}"

    # ---- horizontal ----------------------------------------------------------------------
    def time_range(self):
        return self.state[0]["time_scale"] * DIVISIONS_H

    def active(self):
        """Channels acquired: the displayed ones (or those ``:DIGitize`` lists)."""
        if self.only:
            return list(self.only)
        return [n for n in self.CHANNELS if self.state[n]["display"]]

    def acquire_rate(self):
        halved = 2 if len(self.active()) > 2 else 1
        return min(MAX_RATE, MEMORY / self.time_range()) / halved

    def acquired_points(self):
        return max(int(round(self.acquire_rate() * self.time_range())), 1)

    def return_points(self):
        """Points a :WAVeform:DATA? returns (at most the acquired record, NORMal: 62 500)."""
        cap = self.acquired_points()
        if self.state[0]["points_mode"] == "NORM":
            cap = min(cap, 62_500)
        return max(min(self.state[0]["points"], cap), 1)

    # ---- acquisition ---------------------------------------------------------------------
    def pending_operation(self):
        self.poll()
        return self.armed_at is not None

    def arm(self, single, blocking):
        self.running = False
        self.armed_at = self.lab.clock.time()
        self.records = {}
        self.poll(wait=True)

    def poll(self, wait=True):
        """Complete an armed acquisition if its trigger has come (advancing the clock)."""
        if self.armed_at is None:
            return
        t_trig = self.trigger_time(self.armed_at)
        if t_trig is None:
            return
        self.take_record(t_trig)
        self.armed_at = None
        self.triggered = True

    def trigger_time(self, after):
        """Virtual time of the first trigger event at or after `after`, or None (waiting)."""
        st = self.state[0]
        source, slope = st["trigger_source"], st["trigger_slope"]
        when = None
        if source == "EXT" and self.generator is not None:
            when = self._sync_time(after, slope)
        elif source.startswith("CHAN"):
            when = self._channel_edge(int(source[4:]), after, slope)
        elif source == "LINE":
            when = after
        if when is None and st["sweep"] == "AUTO":
            when = after  # the auto sweep triggers by itself
        return when

    def _sync_time(self, after, slope):
        gen = self.generator
        level = self.state[0]["trigger_level"]
        if not 0.0 < level < 3.3:  # SYNC is a 0 / 3.3 V logic signal
            return None
        edge = gen.sync_edge(after)
        if edge is None or slope in ("POS", "EITH", "ALT"):
            if slope != "NEG" or edge is None:
                return edge
        # falling SYNC: half a cycle later, or the burst's end in burst mode
        ch = 1 if gen.state[0]["sync_source"] == "CH1" else 2
        st = gen.state[ch]
        if st["burst"] and gen.last_burst[ch] is not None:
            return gen.last_burst[ch] + st["burst_cycles"] / st["frequency"]
        return edge + 0.5 / st["frequency"]

    def _channel_edge(self, n, after, slope):
        name, gain = self.wiring[n]
        fs = self.acquire_rate()
        span = self.time_range()
        m = int(min(max(span * fs, 1000), 200_000))
        v = gain * self.lab.signals([name], m / span, m, start=after, noise_scale=0.0)[name]
        level = self.state[0]["trigger_level"]
        above = v >= level
        rising = np.flatnonzero(~above[:-1] & above[1:])
        falling = np.flatnonzero(above[:-1] & ~above[1:])
        idx = {"POS": rising, "NEG": falling}.get(slope, np.union1d(rising, falling))
        return after + (idx[0] + 1) * span / m if idx.size else None

    def take_record(self, t_trig):
        """Sample every displayed channel for the record triggered at `t_trig`."""
        st = self.state[0]
        span = self.time_range()
        points = self.return_points()
        xinc = span / points
        xorig = st["position"] - _REF_FRACTION[st["reference"]] * span
        decimation = max(self.acquired_points() / points, 1.0)
        acq = st["acq_type"]
        count = st["acq_count"] if acq == "AVER" else 1
        names = [self.wiring[n][0] for n in self.active() if n in self.wiring]
        with self.lab.lock:
            signals = self.lab.signals(names, 1 / xinc, points, start=t_trig + xorig,
                                       noise_scale=1 / math.sqrt(count))
            if count > 1:  # the other N − 1 triggered records of the average
                self.lab.clock.sleep((count - 1) * span)
        forced = set(self.on_record(names))
        if acq == "HRES":
            bits, noise_scale = int(min(8 + 0.5 * math.log2(decimation), 12)), \
                1 / math.sqrt(decimation)
        elif acq == "AVER":
            bits, noise_scale = int(min(8 + 0.5 * math.log2(count), 16)), 1 / math.sqrt(count)
        else:
            bits, noise_scale = 8, 1.0
        levels = 1 << bits
        rng = np.random.default_rng(abs(hash((round(t_trig * 1e12), points))) % (1 << 32))
        self.records = {}
        for n in self.active():
            ch = self.state[n]
            full = ch["scale"] * DIVISIONS_V
            if n in self.wiring:
                name, gain = self.wiring[n]
                v = gain * signals[name]
            else:
                name, v = None, np.zeros(points)
            if ch["coupling"] == "AC":
                v -= v.mean()
            if ch["invert"]:
                v = -v
            if self.lab.noise:
                v += rng.standard_normal(points) * (FRONT_END_NOISE * full * noise_scale)
            if name in forced:
                v += np.sign(v + 1e-30) * 2 * full
            # the converter: 2^bits levels over the screen, clipped at its edges
            u = (v - (ch["offset"] - full / 2)) * (levels / full)   # 0 … levels across
            np.clip(u, 0, levels - 1, out=u)
            q = u.astype(np.int32)                                 # floor (u ≥ 0)
            codes = q << (16 - bits)                               # 16-bit, MSB aligned
            top = q == levels - 1
            codes[top] = 65535                                     # clipped high: top code
            self.records[n] = {"codes": codes, "points": points, "xinc": xinc,
                               "xorig": xorig, "count": count, "full": full,
                               "offset": ch["offset"],
                               "clipped": bool(top.any() or (q == 0).any())}

    def source_record(self):
        self.poll()
        source = self.state[0]["wave_source"]
        n = int(source[4:]) if source.startswith("CHAN") else 0
        if self.running and self.armed_at is None:
            # a running scope: the data query reads the latest acquisition
            self.take_record(self.trigger_time(self.lab.clock.time()) or
                             self.lab.clock.time())
        if n not in self.records:
            if n and not self.state[n]["display"]:
                raise ScpiError(-221, "Settings conflict; the source channel is off")
            raise ScpiError(-230, "Data corrupt or stale; no acquisition")
        return self.records[n]

    def y_scaling(self, rec):
        """(y-increment, y-origin, y-reference) of the current format."""
        fmt = self.state[0]["wave_format"]
        full, offset = rec["full"], rec["offset"]
        if fmt == "BYTE":
            yinc, yref = full / 256, 128
        else:
            yinc, yref = full / 65536, 32768
        if not self.state[0]["unsigned"]:
            yref = 0
        return yinc, offset, yref
