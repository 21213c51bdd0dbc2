"""pyvisa-sim glue: serves the twins (one shared lab) through pyvisa as VISA resources.

:class:`RigVisaLibrary` subclasses pyvisa-sim's ``SimVisaLibrary`` for its session machinery
and resource names, and puts a :class:`SimInstrument` behind each name. Each instrument is a
:class:`~simulators.ieee488.Twin` (the command table, the IEEE 488.2 core, the lab binding);
this layer only moves bytes:

- one input buffer and reply queue per session (like a VXI-11 link), one lock per instrument;
- a program message ends at the newline; its replies, ``;``-joined, are read whole;
- an unread reply is discarded with -410 "Query INTERRUPTED" when the next message arrives;
- ``viClear`` (``resource.clear()``) empties the session's buffers (QCoDeS connects with it);
- a read with nothing to answer costs the resource's timeout, virtually by default (the lab
  clock jumps) and raises ``VI_ERROR_TMO``;
- the rig's faults (:mod:`simulators.faults`) act on each command and record.

Private pyvisa-sim / pyvisa names used (pinned ``pyvisa-sim>=0.6,<0.8``, covered by
``tests/simulators/test_visa_hooks.py``): ``Devices.add_device`` (a device needs
``resource_name``), ``Session.attrs``, ``VisaLibraryBase._registry``.
"""

from __future__ import annotations

import itertools
import re
import threading
import time
from collections import deque
from collections.abc import Callable

from pyvisa import constants, errors
from pyvisa_sim.devices import Devices
from pyvisa_sim.highlevel import SimVisaLibrary

from .daq import InventedDAQ
from .faults import Faults
from .hygrometer import HUMIDITY_OUTPUT, TEMPERATURE_OUTPUT
from .ieee488 import FALLTHROUGH, Twin
from .infiniivision import InfiniiVision
from .keysight_33522b import Keysight33522B
from .keysight_34465a import IDN as DMM_IDN
from .keysight_34465a import Keysight34465A

__all__ = ["FALLTHROUGH", "RigVisaLibrary", "SimInstrument", "ADDRESSES"]

#: Resource name of each role on the virtual rig.
ADDRESSES = {"generator": "TCPIP0::sim-generator.local::inst0::INSTR",
             "acquisition": "TCPIP0::sim-daq.local::inst0::INSTR",
             "scope": "TCPIP0::sim-scope.local::inst0::INSTR",
             "dmm_humidity": "TCPIP0::sim-dmm-rh.local::inst0::INSTR",
             "dmm_temperature": "TCPIP0::sim-dmm-t.local::inst0::INSTR"}
#: Commands kept in an instrument's transcript (the older half is dropped beyond this).
TRANSCRIPT_LENGTH = 20000
#: Bytes of a reply kept in the transcript (binary blocks are cut).
TRANSCRIPT_REPLY_BYTES = 256
#: Message terminator of every link.
EOM = b"\n"

_counter = itertools.count(1)


class _Link:
    """One session's input buffer, reply queue and read position."""

    __slots__ = ("input", "replies", "offset")

    def __init__(self):
        self.input = bytearray()
        self.replies = deque()
        self.offset = 0


class SimInstrument:
    """One twin behind one resource name: sessions, lock, transcript, handler overrides.

    Attributes
    ----------
    twin : Twin
        The instrument model (command table, state).
    role : str
        "generator", "acquisition", "scope", "dmm_humidity" or "dmm_temperature".
    transcript : list of (str, bytes or None)
        Each command received and its reply, oldest first.
    """

    resource_name = None  # set by pyvisa-sim's Devices.add_device

    def __init__(self, library, role: str, twin: Twin):
        self.library = library
        self.role = role
        self.twin = twin
        self.lock = threading.RLock()
        self.links: dict[int, _Link] = {}
        self.transcript: list[tuple[str, object]] = []
        self.record_transcript = True
        self.handlers: list[tuple[re.Pattern, Callable, bool]] = []
        twin.intercept = self._intercept
        twin.log = self._log

    # ---- overrides ---------------------------------------------------------------------
    def register(self, pattern, handler: Callable) -> None:
        """Answer commands matching `pattern` with ``handler(sim, match)`` before the table.

        A ``str`` pattern is matched (fullmatch, case-insensitive) against the command as
        received, a ``bytes`` pattern against its bytes; the handler returns ``str``,
        ``bytes``, None (no reply) or :data:`FALLTHROUGH`. Later registrations win.
        """
        if not isinstance(pattern, str | bytes):
            raise ValueError(f"`pattern` must be str or bytes, got {type(pattern).__name__}.")
        flags = re.IGNORECASE
        self.handlers.insert(0, (re.compile(pattern, flags), handler, isinstance(pattern, bytes)))

    def _intercept(self, text):
        for pattern, handler, is_bytes in self.handlers:
            m = pattern.fullmatch(text.encode("ascii", "replace") if is_bytes else text)
            if m is not None:
                out = handler(self, m)
                if out is not FALLTHROUGH:
                    return out
        return FALLTHROUGH

    def _log(self, text, reply):
        if not self.record_transcript:
            return
        if isinstance(reply, str):
            reply = reply.encode()
        if reply is not None and len(reply) > TRANSCRIPT_REPLY_BYTES:
            reply = bytes(reply[:TRANSCRIPT_REPLY_BYTES]) + b"...(%d bytes)" % len(reply)
        self.transcript.append((text, None if reply is None else bytes(reply)))
        if len(self.transcript) > TRANSCRIPT_LENGTH:
            del self.transcript[:TRANSCRIPT_LENGTH // 2]

    # ---- status shortcuts (tests, faults) ----------------------------------------------
    def queue_error(self, text: str) -> None:
        """Queue a literal SCPI error (``'-222,"Data out of range"'``)."""
        self.twin.queue_error(text)

    def reset(self) -> None:
        """``*RST``."""
        self.twin.reset()

    # ---- I/O ---------------------------------------------------------------------------
    def link(self, session: int) -> _Link:
        link = self.links.get(session)
        if link is None:
            link = self.links[session] = _Link()
        return link

    def process(self, message: bytes, link: _Link) -> None:
        """Execute one program message and queue its reply."""
        if link.replies:  # an unread reply: IEEE 488.2 "Query INTERRUPTED"
            link.replies.clear()
            link.offset = 0
            self.twin.error(-410, "Query INTERRUPTED")
        faults = self.library.faults
        drop = False
        texts = [t.strip() for t in message.decode("ascii", "replace").split(";")]
        for text in [t for t in texts if t] or [""]:
            actions = faults.on_command(self.role, text)
            if actions.disconnect:
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            for err in actions.errors:
                self.twin.queue_error(err)
            drop = drop or actions.drop_reply
        self.twin.reply_pending = False
        replies = self.twin.execute(message)
        if replies and not drop:
            parts = [r.encode() if isinstance(r, str) else bytes(r) for r in replies]
            out = bytearray(b";".join(parts))
            out += EOM
            link.replies.append(out)


class RigVisaLibrary(SimVisaLibrary):
    """pyvisa-sim library serving the rig's twins from one lab.

    Create it with :meth:`create` (not the constructor): each call gives a fresh library
    (pyvisa caches libraries per path, so every instance gets a unique path). Pass it to
    ``pyvisa.ResourceManager(library)``; call :meth:`release` when done.

    Parameters (of :meth:`create`)
    ------------------------------
    lab : object
        The lab model (``.lock``, ``.clock``, ``.generator``, ``.acquire``, ``.signals``).
    faults : Faults, optional
        Fault registry (a new one by default).
    timeouts : {"virtual", "wall"}
        What a read with no reply costs: the lab clock jumps by the timeout (default), or
        the caller really waits.
    wiring : dict, optional
        Scope input -> (lab channel, conditioner gain); default
        :data:`simulators.infiniivision.DEFAULT_WIRING`.
    """

    @classmethod
    def create(cls, lab, *, faults: Faults | None = None, timeouts="virtual", wiring=None):
        if timeouts not in ("virtual", "wall"):
            raise ValueError(f"`timeouts` must be 'virtual' or 'wall', got {timeouts!r}.")
        lib = cls(f"shaker-daq-rig-{next(_counter)}")
        lib.lab = lab
        lib.faults = faults if faults is not None else Faults()
        lib.timeouts = timeouts
        generator = Keysight33522B(lab)
        daq = InventedDAQ(lab, generator, on_record=lambda names: lib.faults.on_record(
            "acquisition", names))
        scope = InfiniiVision(lab, generator, wiring=wiring,
                              on_record=lambda names: lib.faults.on_record("scope", names))
        generator.on_output_off = daq.output_switched_off
        # the glove box's transmitter: one 34465A on each of its two outputs
        dmm_humidity = Keysight34465A(lab, HUMIDITY_OUTPUT.volts, idn=DMM_IDN)
        dmm_temperature = Keysight34465A(lab, TEMPERATURE_OUTPUT.volts,
                                         idn=DMM_IDN.replace("SIM0000003", "SIM0000004"))
        for role, twin in (("generator", generator), ("acquisition", daq), ("scope", scope),
                           ("dmm_humidity", dmm_humidity),
                           ("dmm_temperature", dmm_temperature)):
            sim = SimInstrument(lib, role, twin)
            lib.devices.add_device(ADDRESSES[role], sim)
            lib.instruments[ADDRESSES[role]] = sim
        return lib

    def _init(self) -> None:  # called by VisaLibraryBase.__new__
        self.sessions = {}
        self.devices = Devices()
        self.instruments: dict[str, SimInstrument] = {}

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

    def _sim(self, session):
        sess = self.sessions[session]
        return sess, self.instruments[sess.attrs[constants.ResourceAttribute.resource_name]]

    # ---- I/O ---------------------------------------------------------------------------
    def close(self, session):
        sess = self.sessions.get(session)
        if sess is not None and hasattr(sess, "device"):
            sim = self.instruments.get(sess.attrs[constants.ResourceAttribute.resource_name])
            if sim is not None:
                with sim.lock:
                    sim.links.pop(session, None)
        return super().close(session)

    def clear(self, session):
        """viClear: empty the session's input buffer and reply queue (IEEE 488.2 dcas)."""
        try:
            _, sim = self._sim(session)
        except KeyError:
            return constants.StatusCode.error_invalid_object
        with sim.lock:
            if self.faults.is_disconnected(sim.role):
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            sim.links[session] = _Link()
        return constants.StatusCode.success

    def write(self, session, data: bytes):
        try:
            _, sim = self._sim(session)
        except KeyError:
            return 0, constants.StatusCode.error_invalid_object
        with sim.lock:
            if self.faults.is_disconnected(sim.role):
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            link = sim.link(session)
            link.input.extend(data)
            while True:
                end = link.input.find(EOM)
                if end < 0:
                    break
                message = bytes(link.input[:end])
                del link.input[:end + 1]
                sim.process(message, link)
        return len(data), constants.StatusCode.success

    def read(self, session, count: int):
        try:
            sess, sim = self._sim(session)
        except KeyError:
            return b"", constants.StatusCode.error_invalid_object
        with sim.lock:
            if self.faults.is_disconnected(sim.role):
                raise errors.VisaIOError(constants.StatusCode.error_connection_lost)
            link = sim.link(session)
            if not link.replies:
                # an overlapped operation may complete now (the scope's trigger came)
                sim.twin.poll()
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
