"""Twin of the invented six-input IEPE acquisition unit (``instruments.Acquisition``).

No such instrument can be bought: it stays until the procedures move to the oscilloscope
(:mod:`simulators.infiniivision`). Commands: ``ACQ:SRAT``, ``ACQ:POIN``, ``TRIG:SOUR
IMM|GEN|OOFF``, ``FORM:BORD NORM|SWAP``, ``INP<n>:RANG``, ``INP<n>:IEPE``, ``INIT``,
``FETC:WAV? CH1,...`` (one IEEE 488.2 block of float32 volts, channel-major) and
``STAT:OVLD?``. ``TRIG:SOUR GEN`` starts a record at the next rising zero of generator
channel 1; ``OOFF`` when channel 2's output switches off (a ring-down).
"""

from __future__ import annotations

import numpy as np

from .ieee488 import Action, Boolean, Choice, Integer, Real, Setting, Twin
from .scpi import ScpiError, parse_number

__all__ = ["InventedDAQ", "LAB_CHANNELS"]

#: Input number -> lab channel.
LAB_CHANNELS = {1: "force", 2: "accel_a", 3: "accel_b", 4: "accel_bar", 5: "drive",
                6: "drive_bar"}
INPUT_RANGES = (0.1, 0.3, 1.0, 3.0, 10.0)


class _OneOfReal(Real):
    def parse(self, twin, ch, text):
        value = parse_number(text, "V", keywords=False)
        if value not in INPUT_RANGES:
            raise ScpiError(-224, "Illegal parameter value")
        return value


def _init(twin, ch, params):
    twin.record = None
    trig = twin.state[0]["trigger"]
    if trig == "OOFF":
        twin.pending = "OOFF"
        return None
    if trig == "GEN":
        twin.wait_for_sync()
    twin.take_record(ringdown=False)
    return None


def _fetch(twin, ch, params):
    if twin.record is None:
        raise ScpiError(-230, "Data corrupt or stale; no completed record")
    by_ch, _ = twin.record
    names = [p.strip().upper() for p in params] or [f"CH{n}" for n in by_ch]
    try:
        numbers = [int(n[2:]) for n in names if n.startswith("CH")]
    except ValueError:
        raise ScpiError(-224, "Illegal parameter value") from None
    if len(numbers) != len(names) or any(n not in by_ch for n in numbers):
        raise ScpiError(-224, "Illegal parameter value")
    dtype = np.dtype("<f4" if twin.state[0]["byte_order"] == "SWAP" else ">f4")
    payload = np.concatenate([by_ch[n] for n in numbers]).astype(dtype)
    size = str(payload.nbytes).encode()
    return b"#" + str(len(size)).encode() + size + payload.tobytes()


def _overload(twin, ch, params):
    flags = twin.record[1] if twin.record is not None else {}
    return ",".join("1" if flags.get(n) else "0" for n in LAB_CHANNELS)


COMMANDS = (
    Setting("ACQuire:SRATe", "sample_rate", Real("HZ", 100.0, 204800.0, 51200.0)),
    Setting("ACQuire:POINts", "record_length", Integer(None, 16, 1 << 20, 8192)),
    Setting("TRIGger:SOURce", "trigger",
            Choice("IMMediate", "GENerator", "OOFF", default="IMM")),
    Setting("FORMat:BORDer", "byte_order", Choice("NORMal", "SWAPped", default="NORM")),
    Setting("INPut#:RANGe", "range", _OneOfReal("V", 0.1, 10.0, 10.0)),
    Setting("INPut#:IEPE", "iepe", Boolean(True)),
    Action("INITiate[:IMMediate]", _init),
    Action("FETCh:WAVeform?", _fetch),
    Action("STATus:OVLD?", _overload),
)


class InventedDAQ(Twin):
    """The invented DAQ's twin, recording from `lab`; `faults` may force overloads."""

    IDN = "Virtual Rig,DAQ-6 IEPE acquisition,SIM0000002,1.0"
    CHANNELS = tuple(LAB_CHANNELS)
    COMMANDS = COMMANDS

    def __init__(self, lab, generator=None, on_record=None):
        self.lab = lab
        self.generator = generator
        self.on_record = on_record or (lambda names: ())
        self.record = None
        self.pending = None
        super().__init__()

    def reset(self):
        self.record = None
        self.pending = None
        super().reset()

    def format_number(self, value):
        if isinstance(value, int):
            return str(value)
        return f"{float(value):+.16E}"

    def pending_operation(self):
        return self.pending is not None

    def wait_for_sync(self):
        """Advance the clock to the next rising zero of generator channel 1."""
        if self.generator is None:
            return
        edge = self.generator.sync_edge(self.lab.clock.time())
        if edge is not None and edge > self.lab.clock.time():
            self.lab.clock.sleep(edge - self.lab.clock.time())

    def output_switched_off(self, channel):
        if self.pending == "OOFF" and channel == 2:
            self.take_record(ringdown=True)

    def take_record(self, ringdown=False):
        fs = float(self.state[0]["sample_rate"])
        n = int(self.state[0]["record_length"])
        ranges = {LAB_CHANNELS[c]: float(self.state[c]["range"]) for c in LAB_CHANNELS}
        names = list(LAB_CHANNELS.values())
        with self.lab.lock:
            volts, overload = self.lab.acquire(names, fs, n, ranges, ringdown=ringdown)
        forced = self.on_record(names)
        by_ch, ovl = {}, {}
        for c, name in LAB_CHANNELS.items():
            v = np.asarray(volts[name], dtype=np.float32)
            flag = bool(overload.get(name, False))
            if name in forced:  # an injected overload: flagged, and the data clipped
                v = np.clip(v, -ranges[name], ranges[name]).astype(np.float32)
                flag = True
            by_ch[c] = v
            ovl[c] = flag
        self.record = (by_ch, ovl)
        self.pending = None
