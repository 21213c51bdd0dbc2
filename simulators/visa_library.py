"""pyvisa-sim library that serves the virtual instruments from one shared lab.

:class:`RigVisaLibrary` subclasses pyvisa-sim's ``SimVisaLibrary``: it parses each
instrument's YAML (``simulators/yaml/*.yaml``, shipped as package data) with pyvisa-sim's own
parser, then

- binds each device to the lab: the generator's settings (function, frequency, amplitude,
  offset, output) are pushed into ``lab.generator`` whenever they change; the acquisition's
  sample rate, record length and input ranges go to ``lab.acquire`` with every record;
- answers dynamic commands with Python handlers registered for a pattern (YAML key
  ``dynamic``, ignored by pyvisa-sim; more with :meth:`SimInstrument.register`); a handler
  returns ``str``, raw ``bytes`` (e.g. an IEEE 488.2 block), ``None`` (no reply) or
  :data:`FALLTHROUGH` (let the YAML answer);
- reads whole buffers instead of pyvisa-sim's byte-per-loop read;
- handles ``*RST`` / ``*CLS``, queues SCPI errors for unknown headers and out-of-range values,
  answers "Query INTERRUPTED" when a reply is left unread;
- holds one lock per resource and calls the lab under its lock;
- applies the rig's faults (:mod:`simulators.faults`).

Timeouts are virtual by default: a read with nothing to answer advances the lab clock by the
resource's timeout and raises at once (a real instrument would make you wait that long).

Each session has its own input buffer and reply queue (like a VXI-11 link), so two sessions on
one instrument never read each other's replies; two threads on one *session* still need the
driver's lock.

Private pyvisa-sim / pyvisa names used (pinned ``pyvisa-sim>=0.6,<0.8``, each covered by a
test in ``tests/simulators/test_visa_hooks.py``): ``parser.get_device`` with ``loader=None``,
``Device._match``, ``Device._error_queues``, ``ErrorQueue._queue`` / ``._error_map``,
``Component._properties``, ``Device._channels``, ``Device._output_buffers`` (stock reads),
``Device._query_eom`` / ``._response_eom``, ``Property.init_value`` / ``.specs``,
``ChannelProperty._value``, ``Session.attrs``, ``VisaLibraryBase._registry``.
"""

from __future__ import annotations

import importlib.resources
import itertools
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from pyvisa import constants, errors
from pyvisa_sim import parser
from pyvisa_sim.component import NoResponse
from pyvisa_sim.devices import Devices
from pyvisa_sim.highlevel import SimVisaLibrary

from .faults import Faults
from .hygrometer import HANDLERS as DMM_HANDLERS

__all__ = ["FALLTHROUGH", "RigVisaLibrary", "SimInstrument", "yaml_path", "write_stock_yaml",
           "HANDLERS"]

#: Returned by a handler to let the static YAML definition answer.
FALLTHROUGH = object()

#: Device YAML files shipped with the package.
DEVICE_FILES = ("generator.yaml", "acquisition.yaml", "dmm.yaml")

#: Entries an error queue holds before it overflows (SCPI: the last becomes -350).
ERROR_QUEUE_LENGTH = 20
#: Commands kept in an instrument's transcript (the older half is dropped beyond this).
TRANSCRIPT_LENGTH = 20000
#: Bytes of a reply kept in the transcript (binary blocks are cut).
TRANSCRIPT_REPLY_BYTES = 256

#: Largest instantaneous generator output, V (|offset| + Vpp/2), as the real instrument.
MAX_SWING = 5.0

_counter = itertools.count(1)
_NODE = re.compile(r"^([A-Z*]+)(\d*)(\??)$")


def yaml_path(name: str) -> Path:
    """Filesystem path of a packaged device YAML (``"generator.yaml"``, ...)."""
    ref = importlib.resources.files("simulators").joinpath("yaml", name)
    with importlib.resources.as_file(ref) as path:
        return Path(path)


def write_stock_yaml(path) -> str:
    """Write both instruments' YAMLs merged into one file for *plain* pyvisa-sim.

    A dry run of the real-instrument path with static replies and no physics
    (``shaker-daq sweep --generator ADDR --acquisition ADDR --visa-library
    'rig.yaml@sim'``): identity, settings and the error queue answer; ``FETC:WAV?`` does
    not, so a run stops with a "no waveform" error. Returns ``f"{path}@sim"``.
    """
    merged = {"spec": "1.1", "devices": {}, "resources": {}}
    for name in ("generator", "acquisition"):
        with open(yaml_path(f"{name}.yaml"), encoding="utf-8") as fp:
            data = yaml.safe_load(fp)
        merged["devices"].update(data["devices"])
        merged["resources"].update(data["resources"])
    Path(path).write_text(yaml.safe_dump(merged, sort_keys=False), encoding="utf-8")
    return f"{path}@sim"


_DEFINITIONS: dict = {}


def _definitions(path: Path) -> dict:
    """The YAML file as pyvisa-sim reads it (all scalars as str), cached per path and mtime.

    Same result as ``pyvisa_sim.parser.parse_file`` (BaseLoader), with libyaml when present:
    parsing is most of the cost of opening a rig.
    """
    path = Path(path)
    key = (str(path.resolve()), path.stat().st_mtime_ns)
    data = _DEFINITIONS.get(key)
    if data is None:
        loader = getattr(yaml, "CBaseLoader", yaml.BaseLoader)
        with open(path, encoding="utf-8") as fp:
            data = yaml.load(fp, Loader=loader)
        ver = tuple(int(v) for v in data["spec"].split("."))
        if ver[0] != parser.SPEC_VERSION_TUPLE[0] or ver > parser.SPEC_VERSION_TUPLE:
            raise ValueError(f"{path}: spec {data['spec']} not supported by pyvisa-sim "
                             f"{parser.SPEC_VERSION}")
        _DEFINITIONS[key] = data
    return data


# --------------------------------------------------------------------------------------
# Lab adapters (the lab's interface is in TEAM.md: "The lab model")
# --------------------------------------------------------------------------------------

_GEN_FIELDS = {"function": "function", "frequency": "frequency_hz",
               "amplitude": "amplitude_vpp", "offset": "offset_v", "output": "output"}


def _generator_state(lab, channel: int):
    gen = lab.generator
    if hasattr(gen, "channel"):
        return gen.channel(channel)
    if isinstance(gen, dict):
        for key in (channel, str(channel)):
            if key in gen:
                return gen[key]
        raise KeyError(f"lab.generator has no channel {channel}")
    return gen[channel - 1]


def _set_field(state, name, value):
    if isinstance(state, dict):
        state[name] = value
    else:
        setattr(state, name, value)


# --------------------------------------------------------------------------------------
# One simulated instrument
# --------------------------------------------------------------------------------------


class _Link:
    """One session's input buffer, reply queue and read position (like a VXI-11 link)."""

    __slots__ = ("input", "replies", "offset")

    def __init__(self, replies=None):
        self.input = bytearray()
        self.replies = replies if replies is not None else deque()
        self.offset = 0


class SimInstrument:
    """A simulated instrument behind one resource name: pyvisa-sim device + Python handlers.

    Parameters
    ----------
    library : RigVisaLibrary
        Owner (gives the lab, the faults and the other instruments).
    resource_name : str
        Canonical VISA resource name.
    device : pyvisa_sim.devices.Device
        The device parsed from the YAML.
    definition : dict
        The device's YAML dictionary (for defaults and the extra keys).
    """

    def __init__(self, library, resource_name, device, definition):
        self.library = library
        self.resource_name = resource_name
        self.device = device
        self.definition = definition
        self.role = definition.get("role", device.name)
        self.lock = threading.RLock()
        self.links: dict[int, _Link] = {}
        self.transcript: list[tuple[str, object]] = []
        self.record_transcript = True
        scpi = definition.get("scpi", {})
        self.short_forms = {k.upper(): v.upper() for k, v in scpi.get("short_forms", {}).items()}
        self.implied = [(re.compile(p), r) for p, r in scpi.get("implied", [])]
        self.handlers: list[tuple[re.Pattern, Callable, bool]] = []
        for entry in definition.get("dynamic", []):
            name = entry["handler"]
            if name not in HANDLERS:
                raise ValueError(f"{resource_name}: unknown dynamic handler {name!r}")
            self.register(entry["q"], HANDLERS[name])
        # role state
        self.record = None          # last completed record: (volts by CH, overload by CH)
        self.pending = None         # trigger awaited by an armed acquisition
        self.lab_channels = dict(definition.get("lab_channels", {}))
        self._pushed: dict = {}

    # ---- registration --------------------------------------------------------------
    def register(self, pattern, handler: Callable) -> None:
        """Answer commands matching `pattern` with ``handler(sim, match)``.

        A ``str`` pattern is a regex matched (fullmatch) against the normalised command
        (upper case, short forms, implied nodes); a ``bytes`` pattern against the raw bytes.
        Later registrations take precedence.
        """
        is_bytes = isinstance(pattern, bytes)
        if not isinstance(pattern, str | bytes):
            raise ValueError(f"`pattern` must be str or bytes, got {type(pattern).__name__}.")
        self.handlers.insert(0, (re.compile(pattern), handler, is_bytes))

    # ---- property access (pyvisa-sim private hooks) ------------------------------------
    def prop(self, name):
        """Value of a device-level property."""
        return self.device._properties[name].get_value()

    def channel_prop(self, group, name, ch_id):
        """Value of a channel property for channel `ch_id`."""
        return self.device._channels[group]._properties[name]._value[str(ch_id)]

    def queue_error(self, key_or_message: str) -> None:
        """Put a named error (YAML key) or a literal SCPI error text in every error queue.

        A full queue (:data:`ERROR_QUEUE_LENGTH`) keeps its oldest entries and ends with
        ``-350,"Queue overflow"``, as SCPI requires.
        """
        for queue in self.device._error_queues.values():
            entry = queue._error_map.get(key_or_message, key_or_message.encode())
            if len(queue._queue) >= ERROR_QUEUE_LENGTH:
                queue._queue[-1] = b'-350,"Queue overflow"'
            else:
                queue._queue.append(entry)

    def error_keys(self) -> set:
        keys = set()
        for queue in self.device._error_queues.values():
            keys.update(k.encode() for k in queue._error_map)
        return keys

    def reset(self) -> None:
        """Restore every property to its YAML default (``*RST``) and push it to the lab."""
        for name, pdef in self.definition.get("properties", {}).items():
            self.device._properties[name].init_value(pdef.get("default", ""))
        for group, gdef in self.definition.get("channels", {}).items():
            for name, pdef in gdef.get("properties", {}).items():
                self.device._channels[group]._properties[name].init_value(pdef.get("default", ""))
        self.record = None
        self.pending = None
        self.sync_lab(force=True)

    def clear_status(self) -> None:
        for queue in self.device._error_queues.values():
            queue.clear()

    # ---- normalisation ---------------------------------------------------------------
    def normalise(self, text: str) -> str:
        """Upper case, long forms to short forms, implied nodes, ON/OFF -> 1/0."""
        text = text.strip()
        head, _, args = text.partition(" ")
        head = head.upper().lstrip(":")
        if not head.startswith("*"):
            nodes = []
            for node in head.split(":"):
                m = _NODE.match(node)
                if m is None:
                    nodes.append(node)
                    continue
                alpha, num, q = m.groups()
                nodes.append(self.short_forms.get(alpha, alpha) + num + q)
            head = ":".join(nodes)
        if args.strip():
            toks = []
            for tok in args.split(","):
                tok = tok.strip()
                up = tok.upper()
                toks.append({"ON": "1", "OFF": "0"}.get(up, up if not tok.startswith('"')
                                                       else tok))
            text = head + " " + ",".join(toks)
        else:
            text = head
        for pattern, repl in self.implied:
            text = pattern.sub(repl, text)
        return text

    # ---- command processing ----------------------------------------------------------
    def link(self, session: int) -> _Link:
        """Per-session state (stock reads share pyvisa-sim's single output queue)."""
        link = self.links.get(session)
        if link is None:
            shared = self.device._output_buffers if self.library.read_mode == "stock" else None
            link = self.links[session] = _Link(shared)
        return link

    def process(self, message: bytes, link: _Link) -> None:
        """Execute one program message (``;``-separated commands) and queue its reply."""
        dev = self.device
        if link.replies:  # an unread reply: IEEE 488.2 "Query INTERRUPTED"
            link.replies.clear()
            link.offset = 0
            self.queue_error("query_interrupted")
        replies = []
        drop = False
        faults = self.library.faults
        for raw in message.split(dev.delimiter) if dev.delimiter else [message]:
            raw = raw.strip()
            if not raw:
                continue
            actions = faults.on_command(self.role, raw.decode("ascii", "replace"))
            if actions.disconnect:
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            for err in actions.errors:
                self.queue_error(err)
            drop = drop or actions.drop_reply
            reply = self.respond(raw)
            if isinstance(reply, str):
                reply = reply.encode()
            if self.record_transcript:
                self._log(raw, reply)
            if reply is not None:
                replies.append(reply)
        if replies and not drop:
            if len(replies) == 1:
                out = replies[0] if isinstance(replies[0], bytearray) else bytearray(replies[0])
            else:
                out = bytearray(b";".join(replies))
            out += dev._response_eom
            link.replies.append(out)

    def _log(self, raw: bytes, reply) -> None:
        if reply is not None and len(reply) > TRANSCRIPT_REPLY_BYTES:
            reply = bytes(reply[:TRANSCRIPT_REPLY_BYTES]) + b"...(%d bytes)" % len(reply)
        elif reply is not None:
            reply = bytes(reply)
        self.transcript.append((raw.decode("ascii", "replace"), reply))
        if len(self.transcript) > TRANSCRIPT_LENGTH:
            del self.transcript[:TRANSCRIPT_LENGTH // 2]

    def respond(self, raw: bytes):
        """Reply to one command: bytes/str, or None for no reply (under the lab's lock)."""
        with self.library.lab.lock:
            return self._respond(raw)

    def _respond(self, raw: bytes):
        for pattern, handler, is_bytes in self.handlers:
            if is_bytes:
                m = pattern.fullmatch(raw)
                if m is not None:
                    out = handler(self, m)
                    if out is not FALLTHROUGH:
                        return out
        text = self.normalise(raw.decode("ascii", "replace"))
        for pattern, handler, is_bytes in self.handlers:
            if not is_bytes:
                m = pattern.fullmatch(text)
                if m is not None:
                    out = handler(self, m)
                    if out is not FALLTHROUGH:
                        return out
        response = self.device._match(text.encode())
        if response is None:
            self.queue_error("command_error")
            return None
        if response is NoResponse:
            self.sync_lab()
            return None
        if response in self.error_keys():
            self.queue_error(response.decode())
            return None
        self.sync_lab()
        return bytes(response)

    # ---- lab binding -----------------------------------------------------------------
    def sync_lab(self, force: bool = False) -> None:
        """Push the settings the physics needs into the lab (only what changed)."""
        if self.role == "generator":
            self._sync_generator(force)

    def generator_settings(self, channel: int) -> dict:
        get = self.channel_prop
        return {
            "function": get("source", "function", channel),
            "frequency": get("source", "frequency", channel),
            "amplitude": get("source", "amplitude", channel),
            "offset": get("source", "offset", channel),
            "output": bool(get("source", "output", channel)),
        }

    def _sync_generator(self, force):
        lab = self.library.lab
        with lab.lock:
            for ch in (1, 2):
                new = self.generator_settings(ch)
                old = self._pushed.get(ch)
                if not force and new == old:
                    continue
                if ch == 2 and old is not None and old["output"] and not new["output"]:
                    # output-off trigger: armed ring-down records start now, from the
                    # steady state the lab still holds
                    self.library.output_switched_off(ch)
                changed = {k: v for k, v in new.items()
                           if force or old is None or old[k] != v}
                setter = getattr(lab, "set_generator", None)
                if setter is not None:
                    setter(ch, **{_GEN_FIELDS[k]: v for k, v in changed.items()})
                else:
                    state = _generator_state(lab, ch)
                    for k, v in changed.items():
                        _set_field(state, _GEN_FIELDS[k], v)
                self._pushed[ch] = new

    # ---- acquisition ------------------------------------------------------------------
    def input_ranges(self) -> dict:
        return {lab_name: float(self.channel_prop("input", "range", ch[2:]))
                for ch, lab_name in self.lab_channels.items()}

    def take_record(self, ringdown: bool = False) -> None:
        """Acquire a record of every input from the lab and keep it for ``FETC:WAV?``."""
        lab = self.library.lab
        fs = float(self.prop("sample_rate"))
        n = int(self.prop("record_length"))
        ranges = self.input_ranges()
        names = list(self.lab_channels.values())
        with lab.lock:
            volts, overload = lab.acquire(names, fs, n, ranges, ringdown=ringdown)
        forced = self.library.faults.on_record(self.role, names)
        by_ch, ovl = {}, {}
        for ch, name in self.lab_channels.items():
            v = np.asarray(volts[name], dtype=np.float32)
            flag = bool(overload.get(name, False))
            if name in forced:  # an injected overload: flagged, and the data clipped
                v = np.clip(v, -ranges[name], ranges[name]).astype(np.float32)
                flag = True
            by_ch[ch] = v
            ovl[ch] = flag
        self.record = (by_ch, ovl)
        self.pending = None


# --------------------------------------------------------------------------------------
# Handlers named in the YAML (`dynamic:`)
# --------------------------------------------------------------------------------------


def _h_reset(sim, m):
    sim.reset()
    return None


def _h_clear_status(sim, m):
    sim.clear_status()
    return None


def _h_check_swing(sim, m):
    """Reject a generator amplitude/offset that would exceed the ±5 V swing (-221)."""
    ch, is_offset, value = m.group(1), bool(m.group(2)), m.group(3)
    specs = sim.device._channels["source"]._properties["offset" if is_offset else "amplitude"].specs
    try:
        value = float(value)
    except ValueError:
        return FALLTHROUGH  # the YAML setter queues "data out of range"
    if not specs.min <= value <= specs.max:
        return FALLTHROUGH
    amp = sim.channel_prop("source", "amplitude", ch)
    off = sim.channel_prop("source", "offset", ch)
    if is_offset:
        off = value
    else:
        amp = value
    if abs(off) + amp / 2 > MAX_SWING + 1e-12:
        sim.queue_error("settings_conflict")
        return None
    return FALLTHROUGH


def _h_operation_complete(sim, m):
    return None if sim.pending is not None else "1"


def _h_initiate(sim, m):
    trig = sim.prop("trigger_source")
    sim.record = None
    if trig == "OOFF":
        sim.pending = "OOFF"
        return None
    if trig == "GEN":
        _wait_for_sync(sim.library.lab)
    sim.take_record(ringdown=False)
    return None


def _wait_for_sync(lab) -> None:
    """Advance the clock to the next rising zero of generator channel 1 (its sync output)."""
    try:
        f = float(_generator_state(lab, 1).frequency_hz)
    except (AttributeError, KeyError, TypeError):
        return
    if not f > 0:
        return
    now = lab.clock.time()
    cycles = np.ceil(now * f - 1e-9)
    wait = cycles / f - now
    if wait > 0:
        lab.clock.sleep(wait)


def _h_fetch_waveforms(sim, m):
    spec = m.group(1).strip()
    if sim.record is None:
        sim.queue_error("data_stale")
        return None
    by_ch, _ = sim.record
    chans = [c.strip() for c in spec.split(",")] if spec else list(by_ch)
    if any(c not in by_ch for c in chans):
        sim.queue_error("illegal_parameter")
        return None
    dtype = np.dtype("<f4" if sim.prop("byte_order") == "SWAP" else ">f4")
    n = by_ch[chans[0]].size
    payload = np.empty(n * len(chans), dtype)
    for i, c in enumerate(chans):
        payload[i * n:(i + 1) * n] = by_ch[c]
    size = str(payload.nbytes)
    out = bytearray(b"#" + str(len(size)).encode() + size.encode())
    out += memoryview(payload).cast("B")
    return out


def _h_overload_status(sim, m):
    if sim.record is None:
        flags = {ch: False for ch in sim.lab_channels}
    else:
        flags = sim.record[1]
    return ",".join("1" if flags[ch] else "0" for ch in sim.lab_channels)


#: Handler names usable in a YAML ``dynamic:`` list.
HANDLERS: dict[str, Callable] = {
    "reset": _h_reset,
    "clear_status": _h_clear_status,
    "check_swing": _h_check_swing,
    "operation_complete": _h_operation_complete,
    "initiate": _h_initiate,
    "fetch_waveforms": _h_fetch_waveforms,
    "overload_status": _h_overload_status,
    **DMM_HANDLERS,  # the hygrometer's DMMs (simulators/hygrometer.py)
}


# --------------------------------------------------------------------------------------
# The library
# --------------------------------------------------------------------------------------


class RigVisaLibrary(SimVisaLibrary):
    """pyvisa-sim library serving the rig's instruments from one lab.

    Create it with :meth:`create` (not the constructor): each call gives a fresh library
    (pyvisa caches libraries per path, so every instance gets a unique path) bound to `lab`.
    Pass it to ``pyvisa.ResourceManager(library)``; call :meth:`release` when done.

    Parameters (of :meth:`create`)
    ------------------------------
    lab : object
        The lab model (``.lock``, ``.clock``, ``.generator``, ``.acquire``).
    faults : Faults, optional
        Fault registry (a new one by default).
    files : sequence of path, optional
        Device YAML files (default: the packaged generator and acquisition).
    read_mode : {"whole", "stock"}
        ``"whole"`` copies whole buffers per read; ``"stock"`` keeps pyvisa-sim's
        byte-per-loop read (for the benchmark).
    timeouts : {"virtual", "wall"}
        What a read with no reply costs: the lab clock jumps by the timeout (default), or
        the caller really waits.
    """

    @classmethod
    def create(cls, lab, *, faults: Faults | None = None, files=None, read_mode="whole",
               timeouts="virtual"):
        if read_mode not in ("whole", "stock"):
            raise ValueError(f"`read_mode` must be 'whole' or 'stock', got {read_mode!r}.")
        if timeouts not in ("virtual", "wall"):
            raise ValueError(f"`timeouts` must be 'virtual' or 'wall', got {timeouts!r}.")
        lib = cls(f"shaker-daq-rig-{next(_counter)}")
        lib.lab = lab
        lib.faults = faults if faults is not None else Faults()
        lib.read_mode = read_mode
        lib.timeouts = timeouts
        lib._load([Path(f) for f in files] if files is not None
                  else [yaml_path(f) for f in DEVICE_FILES])
        return lib

    def _init(self) -> None:  # called by VisaLibraryBase.__new__; devices come in _load
        self.sessions = {}
        self.devices = Devices()
        self.instruments: dict[str, SimInstrument] = {}

    def _load(self, files) -> None:
        for path in files:
            data = _definitions(path)
            for rname, rdict in data.get("resources", {}).items():
                canonical = parser.to_canonical_name(rname)
                definition = data["devices"][rdict["device"]]
                # pyvisa-sim's own device builder (``loader`` is only used for `bases`)
                device = parser.get_device(rdict["device"], definition, None, rdict)
                self.devices.add_device(canonical, device)
                self.instruments[canonical] = SimInstrument(self, canonical, device, definition)
        for sim in self.instruments.values():
            sim.sync_lab(force=True)

    def release(self) -> None:
        """Forget this library in pyvisa's cache (call after closing its resource manager)."""
        type(self)._registry.pop((type(self), self.library_path), None)

    # ---- lookup ------------------------------------------------------------------------
    def instrument(self, role_or_name: str) -> SimInstrument:
        """The simulated instrument with this role ("generator") or resource name."""
        if role_or_name in self.instruments:
            return self.instruments[role_or_name]
        for sim in self.instruments.values():
            if sim.role == role_or_name:
                return sim
        raise KeyError(f"no simulated instrument {role_or_name!r}")

    def addresses(self) -> dict:
        """Role -> resource name."""
        return {sim.role: name for name, sim in self.instruments.items()}

    def output_switched_off(self, channel: int) -> None:
        """Generator `channel` output went off: start armed output-off (ring-down) records."""
        for sim in self.instruments.values():
            if sim.pending == "OOFF":
                sim.take_record(ringdown=True)

    def _sim(self, session):
        sess = self.sessions[session]
        return sess, self.instruments[sess.attrs[constants.ResourceAttribute.resource_name]]

    # ---- I/O ---------------------------------------------------------------------------
    def close(self, session):
        sess = self.sessions.get(session)
        if sess is not None and hasattr(sess, "device"):
            name = sess.attrs[constants.ResourceAttribute.resource_name]
            sim = self.instruments.get(name)
            if sim is not None:
                with sim.lock:
                    sim.links.pop(session, None)
        return super().close(session)

    def write(self, session, data: bytes):
        try:
            sess, sim = self._sim(session)
        except KeyError:
            return 0, constants.StatusCode.error_invalid_object
        with sim.lock:
            if self.faults.is_disconnected(sim.role):
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            link = sim.link(session)
            link.input.extend(data)
            eom = sim.device._query_eom
            if link.input.endswith(eom):
                message = bytes(link.input[:-len(eom)])
                link.input = bytearray()
                sim.process(message, link)
        return len(data), constants.StatusCode.success

    def read(self, session, count: int):
        try:
            sess, sim = self._sim(session)
        except KeyError:
            return b"", constants.StatusCode.error_invalid_object
        if self.read_mode == "stock":
            if self.faults.is_disconnected(sim.role):
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            return super().read(session, count)
        with sim.lock:
            if self.faults.is_disconnected(sim.role):
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            link = sim.link(session)
            buffers = link.replies
            if not buffers:
                timeout_ms, _ = sess.get_attribute(constants.ResourceAttribute.timeout_value)
                self._spend_timeout(timeout_ms)
                raise errors.VisaIOError(constants.VI_ERROR_TMO)
            head = buffers[0]
            start = link.offset
            stop = min(len(head), start + count)
            status = constants.StatusCode.success_max_count_read
            term_enabled, _ = sess.get_attribute(constants.ResourceAttribute.termchar_enabled)
            if term_enabled:
                termchar, _ = sess.get_attribute(constants.ResourceAttribute.termchar)
                idx = head.find(termchar, start, stop)
                if idx >= 0:
                    stop = idx + 1
                    status = constants.StatusCode.success_termination_character_read
            chunk = bytes(memoryview(head)[start:stop])
            if stop >= len(head):
                buffers.popleft()
                link.offset = 0
                status = constants.StatusCode.success  # END with the last byte
            else:
                link.offset = stop
            return chunk, status

    def _spend_timeout(self, timeout_ms) -> None:
        seconds = 0.0 if timeout_ms in (None, constants.VI_TMO_INFINITE) else timeout_ms / 1000
        if self.timeouts == "wall":
            time.sleep(seconds)
        else:
            self.lab.clock.sleep(seconds)
