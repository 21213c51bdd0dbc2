"""The IEEE 488.2 core every twin shares, and the command tables that extend it.

:class:`Twin` holds the mandatory common commands (``*CLS *ESE *ESE? *ESR? *IDN? *OPC *OPC?
*RST *SRE *SRE? *STB? *TST? *WAI``, IEEE 488.2 §10), the standard event status register, the
status byte, the SCPI error queue (``SYSTem:ERRor[:NEXT]?``, ``:COUNt?``, ``SYSTem:VERSion?``)
and the dispatch of a program message to a command table. An instrument subclasses it and
lists its commands once in ``COMMANDS`` (see :class:`Setting`, :class:`Action`); adding a
command means adding one row there.

Whatever bytes arrive, :meth:`Twin.execute` answers with replies and queued SCPI errors; a
Python exception in a handler is a bug, queued as -300 "Device-specific error" with the
instrument left working.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from .scpi import (
    Header,
    ScpiError,
    format_real,
    parse_bool,
    parse_message,
    parse_number,
    split_parameters,
)

#: Returned by :meth:`Twin.intercept` (or a registered handler) to let the table answer.
FALLTHROUGH = object()

__all__ = ["FALLTHROUGH", "Twin", "Setting", "Action", "Real", "Integer", "Choice", "Boolean", "Text",
           "ERROR_QUEUE_LENGTH", "clip_with_error"]

#: Entries the error queue holds; on overflow the last becomes -350 (SCPI-99 §21.8).
ERROR_QUEUE_LENGTH = 20

# standard event status register bits (IEEE 488.2 §11.5.1)
OPC, QYE, DDE, EXE, CME, PON = 1, 4, 8, 16, 32, 128
# status byte bits (SCPI-99 §9.1)
EAV, MAV, ESB, MSS = 4, 16, 32, 64


# --------------------------------------------------------------------------------------
# Value kinds: parse a parameter, format a reply, know limits
# --------------------------------------------------------------------------------------


def _limit(bound, twin, ch):
    return bound(twin, ch) if callable(bound) else bound


def clip_with_error(twin, value, low, high):
    """`value` within [low, high]; out of range it is clipped and -222 queued (33500B)."""
    if value < low or value > high:
        twin.error(-222, "Data out of range")
        return min(max(value, low), high)
    return value


@dataclass
class Real:
    """A real setting with limits (numbers or ``f(twin, ch)``), unit suffix and MIN/MAX/DEF."""

    unit: str | None
    low: object
    high: object
    default: object
    allow_inf: bool = False

    def parse(self, twin, ch, text):
        value = parse_number(text, self.unit)
        low, high = _limit(self.low, twin, ch), _limit(self.high, twin, ch)
        if value == "MIN":
            return low
        if value == "MAX":
            return high
        if value == "DEF":
            return _limit(self.default, twin, ch)
        if math.isnan(value):
            raise ScpiError(-222, "Data out of range")
        if math.isinf(value) and self.allow_inf and value > 0:
            return value
        return clip_with_error(twin, value, low, high)

    def format(self, twin, value):
        return twin.format_number(value)

    def limit(self, twin, ch, which):
        bound = {"MIN": self.low, "MAX": self.high, "DEF": self.default}[which]
        return _limit(bound, twin, ch)


class Integer(Real):
    """An integer setting (rounded; replies in the instrument's number format)."""

    def parse(self, twin, ch, text):
        value = super().parse(twin, ch, text)
        return value if math.isinf(value) else int(round(value))


class Choice:
    """One of a set of words, given in SCPI mixed case (``"SINusoid"``); replies the short form."""

    def __init__(self, *words, default=None, reply=None):
        self.words = {}
        for w in words:
            short = "".join(c for c in w if not c.islower())
            self.words[short.upper()] = short.upper()
            self.words[w.upper()] = short.upper()
        self.default = default or "".join(c for c in words[0] if not c.islower()).upper()
        self.reply = reply or {}

    def parse(self, twin, ch, text):
        word = text.strip().upper()
        if word.startswith(('"', "'")):
            raise ScpiError(-104, "Data type error")
        if word not in self.words:
            raise ScpiError(-224, "Illegal parameter value")
        return self.words[word]

    def format(self, twin, value):
        return self.reply.get(value, value)


class Boolean:
    """``ON``/``OFF``/``1``/``0``; replies ``1`` or ``0``."""

    default = False

    def __init__(self, default=False):
        self.default = default

    def parse(self, twin, ch, text):
        return parse_bool(text)

    def format(self, twin, value):
        return "1" if value else "0"


class Text:
    """A quoted string; replied quoted."""

    def __init__(self, default=""):
        self.default = default

    def parse(self, twin, ch, text):
        text = text.strip()
        if len(text) < 2 or text[0] not in "\"'" or text[-1] != text[0]:
            raise ScpiError(-151, "Invalid string data")
        return text[1:-1].replace(text[0] * 2, text[0])

    def format(self, twin, value):
        return '"' + value.replace('"', '""') + '"'


# --------------------------------------------------------------------------------------
# Table rows
# --------------------------------------------------------------------------------------


class Setting:
    """A value that is set by ``HEADER value`` and read by ``HEADER?`` (``HEADER? MIN|MAX|DEF``).

    Parameters
    ----------
    pattern : str
        Header pattern (:class:`~simulators.scpi.Header`); a ``#`` node is the channel.
    name : str
        Key in the twin's per-channel state.
    kind : Real, Integer, Choice, Boolean or Text
    query_only, command_only : bool
    on_set : callable, optional
        ``on_set(twin, ch, value)`` replaces the plain store (coupled settings).
    on_get : callable, optional
        ``on_get(twin, ch)`` replaces the plain read.
    """

    def __init__(self, pattern, name, kind, *, query_only=False, command_only=False,
                 on_set=None, on_get=None):
        self.header = Header(pattern)
        self.name = name
        self.kind = kind
        self.query_only = query_only
        self.command_only = command_only
        self.on_set = on_set
        self.on_get = on_get

    def run(self, twin, ch, query, params):
        if query:
            if self.command_only:
                raise ScpiError(-113, "Undefined header")
            if params:
                which = params[0].strip().upper()
                which = {"MINIMUM": "MIN", "MAXIMUM": "MAX", "DEFAULT": "DEF"}.get(which, which)
                if len(params) > 1 or which not in ("MIN", "MAX", "DEF") \
                        or not hasattr(self.kind, "limit"):
                    raise ScpiError(-108, "Parameter not allowed")
                return self.kind.format(twin, self.kind.limit(twin, ch, which))
            value = self.on_get(twin, ch) if self.on_get else twin.state[ch][self.name]
            return self.kind.format(twin, value)
        if self.query_only:
            raise ScpiError(-113, "Undefined header")
        if len(params) != 1:
            raise ScpiError(-109 if not params else -108,
                            "Missing parameter" if not params else "Parameter not allowed")
        value = self.kind.parse(twin, ch, params[0])
        if self.on_set:
            self.on_set(twin, ch, value)
        else:
            twin.state[ch][self.name] = value
        twin.changed(ch, self.name)
        return None


class Action:
    """A command or query answered by ``handler(twin, ch, params) -> reply | None``."""

    def __init__(self, pattern, handler: Callable, *, query=None):
        self.header = Header(pattern)
        self.handler = handler
        self.query = self.header.query if query is None else query
        self.name = None

    def run(self, twin, ch, query, params):
        if query != self.query:
            raise ScpiError(-113, "Undefined header")
        return self.handler(twin, ch, params)


# --------------------------------------------------------------------------------------
# The core
# --------------------------------------------------------------------------------------


def _common(name):
    return Header(name)


class Twin:
    """An IEEE 488.2 / SCPI instrument with a command table.

    Subclasses set ``IDN`` (the ``*IDN?`` reply), ``CHANNELS`` (valid ``#`` suffixes),
    ``COMMANDS`` (rows) and implement :meth:`defaults` (the ``*RST`` state, a dict per
    channel; channel 0 holds instrument-level settings) and, when settings drive a model,
    :meth:`changed`.
    """

    IDN = "Virtual,Twin,0,0"
    CHANNELS = (1,)
    COMMANDS: tuple = ()
    OPTIONS = "0"
    VERSION = "1999.0"

    def __init__(self):
        self.errors: deque = deque()
        self.esr = PON
        self.ese = 0
        self.sre = 0
        self.state: dict = {}
        self.reply_pending = False  # set by the glue when a reply awaits reading (MAV)
        self._table = self._build_table()
        self._index: dict = {}
        self._resolved: dict = {}   # (node words, query, common) -> row
        for row in self._table:   # rows by the words a command's first node can be
            for word in row.header.first_words:
                self._index.setdefault(word, []).append(row)
        self.reset()

    # ---- table -----------------------------------------------------------------------
    def _build_table(self):
        core = (
            Action("*IDN?", lambda t, c, p: t.IDN),
            Action("*OPT?", lambda t, c, p: t.OPTIONS),
            Action("*RST", lambda t, c, p: t.reset()),
            Action("*CLS", lambda t, c, p: t.clear_status()),
            Action("*ESE", lambda t, c, p: setattr(t, "ese", _register_value(p))),
            Action("*ESE?", lambda t, c, p: str(t.ese)),
            Action("*ESR?", lambda t, c, p: str(t.read_esr())),
            Action("*SRE", lambda t, c, p: setattr(t, "sre", _register_value(p) & ~MSS)),
            Action("*SRE?", lambda t, c, p: str(t.sre)),
            Action("*STB?", lambda t, c, p: str(t.status_byte())),
            Action("*OPC", lambda t, c, p: t.operation_complete_flag()),
            Action("*OPC?", lambda t, c, p: t.operation_complete()),
            Action("*WAI", lambda t, c, p: t.wait()),
            Action("*TST?", lambda t, c, p: "+0"),
            Action("*TRG", lambda t, c, p: t.trigger()),
            Action("SYSTem:ERRor[:NEXT]?", lambda t, c, p: t.next_error()),
            Action("SYSTem:ERRor:COUNt?", lambda t, c, p: f"{len(t.errors):+d}"),
            Action("SYSTem:VERSion?", lambda t, c, p: t.VERSION),
        )
        return core + tuple(self.COMMANDS)

    def command_table(self) -> tuple:
        """Every row (core first): ``.header.pattern``, ``.name`` (None for an action)."""
        return self._table

    # ---- state -----------------------------------------------------------------------
    def defaults(self) -> dict:
        """The ``*RST`` state: ``{channel: {name: value}}`` (channel 0: the instrument)."""
        state = {0: {}}
        for ch in self.CHANNELS:
            state[ch] = {}
        for row in self.COMMANDS:
            if isinstance(row, Setting) and hasattr(row.kind, "default"):
                numbered = any(n.numbered for n in row.header.nodes)
                for ch in (self.CHANNELS if numbered else (0,)):
                    default = row.kind.default
                    state[ch].setdefault(row.name, _limit(default, self, ch)
                                         if callable(default) else default)
        return state

    def reset(self):
        """``*RST``: every setting to its default (status registers are kept, IEEE 488.2)."""
        self.state = self.defaults()
        for ch in list(self.state):
            self.changed(ch, None)

    def changed(self, ch, name):
        """Hook: setting `name` of channel `ch` changed (None: all, after ``*RST``)."""

    def trigger(self):
        """``*TRG``: the instrument's bus trigger (-211 "Trigger ignored" by default)."""
        self.error(-211, "Trigger ignored")

    # ---- status ------------------------------------------------------------------------
    def error(self, code: int, message: str) -> None:
        """Queue a SCPI error and set its ESR bit."""
        if len(self.errors) >= ERROR_QUEUE_LENGTH:
            self.errors[-1] = (-350, "Queue overflow")
            return
        self.errors.append((code, message))
        if -199 <= code <= -100:
            self.esr |= CME
        elif -299 <= code <= -200:
            self.esr |= EXE
        elif -399 <= code <= -300 or code > 0:
            self.esr |= DDE
        elif -499 <= code <= -400:
            self.esr |= QYE

    def queue_error(self, text: str) -> None:
        """Queue a literal ``'-222,"Data out of range"'`` error."""
        code, _, message = text.partition(",")
        try:
            number = int(code)
        except ValueError:
            number = -300
        self.error(number, message.strip().strip('"'))

    def next_error(self) -> str:
        if not self.errors:
            return '+0,"No error"'
        code, message = self.errors.popleft()
        return f'{code:+d},"{message}"'

    def clear_status(self):
        self.errors.clear()
        self.esr = 0

    def read_esr(self) -> int:
        value, self.esr = self.esr, 0
        return value

    def status_byte(self) -> int:
        stb = 0
        if self.errors:
            stb |= EAV
        if self.reply_pending:
            stb |= MAV
        if self.esr & self.ese:
            stb |= ESB
        if stb & self.sre:
            stb |= MSS
        return stb

    def poll(self) -> None:
        """Hook: let an overlapped operation complete (called before a read would block)."""

    def pending_operation(self) -> bool:
        """True while an overlapped operation (an armed acquisition) is not complete."""
        return False

    def operation_complete(self):
        return None if self.pending_operation() else "1"

    def operation_complete_flag(self):
        if not self.pending_operation():
            self.esr |= OPC

    def wait(self):
        return None

    def format_number(self, value) -> str:
        """A numeric reply (the 33500B's ``+1.000000000000000E+03`` by default)."""
        return format_real(float(value))

    # ---- dispatch ------------------------------------------------------------------------
    def execute(self, message: bytes) -> list:
        """Run one program message; return its replies (``str`` or ``bytes``) in order."""
        try:
            text = message.decode("ascii")
        except UnicodeDecodeError:
            self.error(-100, "Command error")  # a character outside IEEE 488.2's set
            text = message.decode("ascii", "replace")
            return self._execute(text, skip=True)
        return self._execute(text)

    def _execute(self, text, skip=False):
        replies = []
        if skip:
            return replies
        for cmd in parse_message(text):
            if isinstance(cmd, ScpiError):
                reply = self.intercept(cmd.text)
                if reply is FALLTHROUGH:
                    self.error(cmd.code, cmd.message)
                    reply = None
                self.log(cmd.text, reply)
                if reply is not None:
                    replies.append(reply)
                continue
            try:
                reply = self.intercept(cmd.text)
                if reply is FALLTHROUGH:
                    reply = self.run(cmd)
            except ScpiError as exc:
                self.error(exc.code, exc.message)
                self.log(cmd.text, None)
                continue
            except Exception as exc:  # noqa: BLE001 - the instrument never dies
                self.error(-300, f"Device-specific error; {type(exc).__name__}")
                self.log(cmd.text, None)
                continue
            self.log(cmd.text, reply)
            if reply is not None:
                replies.append(reply)
        return replies

    def intercept(self, text: str):
        """Hook: answer `text` before the table (:data:`FALLTHROUGH`: let the table answer)."""
        return FALLTHROUGH

    def log(self, text: str, reply) -> None:
        """Hook: one command was executed and gave `reply` (None: no reply)."""

    def run(self, cmd):
        """Execute one parsed command; returns its reply or None; raises ScpiError."""
        key = (tuple(word for word, _ in cmd.nodes), cmd.query, cmd.common)
        row = self._resolved.get(key)
        if row is not None:  # a header seen before: its row, the suffixes read again
            numbers = row.header.match(cmd.nodes) if not cmd.common else ()
            if numbers is not None:
                ch = self._channel(numbers, row.header)
                return row.run(self, ch, cmd.query, split_parameters(cmd.parameters))
        for row in self._index.get(cmd.nodes[0][0], ()):
            header = row.header
            if header.common != cmd.common:
                continue
            if header.common:
                if header.query != cmd.query:
                    continue
                numbers = ()
            else:
                numbers = header.match(cmd.nodes)
                if numbers is None:
                    continue
                if isinstance(row, Action) and row.query != cmd.query:
                    continue
            ch = self._channel(numbers, header)
            params = split_parameters(cmd.parameters)
            if len(self._resolved) < 4096:
                self._resolved[key] = row
            return row.run(self, ch, cmd.query, params)
        raise ScpiError(-113, "Undefined header")

    def _channel(self, numbers, header):
        if not header.numbered:
            return 0
        ch = numbers[0] or 1
        if ch not in self.CHANNELS:
            raise ScpiError(-114, "Header suffix out of range")
        return ch


def _register_value(params):
    if len(params) != 1:
        raise ScpiError(-109, "Missing parameter")
    value = parse_number(params[0], keywords=False)
    if not math.isfinite(value) or not 0 <= round(value) <= 255:
        raise ScpiError(-222, "Data out of range")
    return int(round(value))
