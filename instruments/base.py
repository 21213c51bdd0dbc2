"""Common base of the SCPI drivers: one lock per resource, declared settings, error queue.

A driver subclasses :class:`Instrument` and declares each setting once with :class:`Setting`
(query, command, unit, type and validator side by side). Settings of a multi-channel instrument
live on a :class:`Channel` subclass whose commands contain ``{ch}`` (the channel number).
Validation raises ``ValueError`` naming the value and the bounds before any I/O.

The drivers only use pyvisa: the same code runs a real instrument or the virtual rig
(``simulators.open_rig``).
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Callable, Iterable, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np
from pyvisa import constants as _visa_constants
from pyvisa import errors as _visa_errors

__all__ = [
    "Channel",
    "Instrument",
    "InstrumentError",
    "InstrumentIOError",
    "OneOf",
    "Range",
    "Setting",
]

#: Longest run of ``SYST:ERR?`` reads before giving up (a stuck queue).
MAX_ERROR_READS = 64

_ERROR_RE = re.compile(r'^\s*([+-]?\d+)\s*,\s*"?(.*?)"?\s*$')


class InstrumentError(RuntimeError):
    """Errors reported by an instrument's ``SYST:ERR?`` queue.

    Attributes
    ----------
    instrument : str
        Name (address) of the instrument that reported them.
    errors : list of (int, str)
        SCPI error codes and messages, oldest first (code 0: found by the driver).
    """

    def __init__(self, instrument: str, errors: list[tuple[int, str]]):
        self.instrument = instrument
        self.errors = list(errors)
        # code 0: found by the driver (no reply, a malformed block), not the instrument's queue
        text = "; ".join(msg if code == 0 else f'{code},"{msg}"' for code, msg in self.errors)
        verb = "reported" if any(code for code, _ in self.errors) else "error"
        super().__init__(f"{instrument} {verb}: {text}")


_IO_HINTS = {
    _visa_constants.StatusCode.error_timeout: "no reply within {timeout:g} ms{to}",
    _visa_constants.StatusCode.error_connection_lost: "connection lost{at}",
    _visa_constants.StatusCode.error_resource_not_found: "no such resource{at}",
}


class InstrumentIOError(_visa_errors.VisaIOError):
    """A pyvisa I/O error that names the instrument, its address and the command.

    Subclass of :class:`pyvisa.errors.VisaIOError` (same ``error_code``); the message reads
    ``generator (ADDR): no reply within 2000 ms to 'SOUR1:FREQ?' [VI_ERROR_TMO ...]``.
    """

    def __init__(self, instrument: str, address: str, command: str | None,
                 cause: _visa_errors.VisaIOError, timeout_ms: float | None = None):
        super().__init__(cause.error_code)
        self.instrument, self.address, self.command = instrument, address, command
        hint = _IO_HINTS.get(cause.error_code, cause.abbreviation + "{at}")
        hint = hint.format(timeout=timeout_ms if timeout_ms is not None else float("nan"),
                           to=f" to {command!r}" if command is not None else "",
                           at=f" at {command!r}" if command is not None else "")
        where = f"{instrument} ({address})" if address != instrument else instrument
        self.args = (f"{where}: {hint} [{cause}]",)

    def __reduce__(self):
        return (_visa_errors.VisaIOError, (self.error_code,))


# --------------------------------------------------------------------------------------
# Validators
# --------------------------------------------------------------------------------------


class Range:
    """Closed interval validator: a value outside ``[low, high]`` raises ``ValueError``."""

    def __init__(self, low: float, high: float):
        if not low <= high:
            raise ValueError(f"`low` ({low}) must not exceed `high` ({high}).")
        self.low = low
        self.high = high

    def __call__(self, name: str, value, unit: str = ""):
        u = f" {unit}" if unit else ""
        if not self.low <= value <= self.high:
            raise ValueError(
                f"`{name}` = {value:g}{u} is out of range: it must be within "
                f"[{self.low:g}, {self.high:g}]{u}."
            )
        return value

    def __repr__(self):
        return f"Range({self.low!r}, {self.high!r})"


class OneOf:
    """Discrete set validator: anything not in ``values`` raises ``ValueError``."""

    def __init__(self, values: Iterable):
        self.values = tuple(values)

    def __call__(self, name: str, value, unit: str = ""):
        if value not in self.values:
            u = f" {unit}" if unit else ""
            allowed = ", ".join(repr(v) for v in self.values)
            raise ValueError(f"`{name}` = {value!r}{u} is not allowed: choose one of {allowed}.")
        return value

    def __repr__(self):
        return f"OneOf({self.values!r})"


# --------------------------------------------------------------------------------------
# Declared settings
# --------------------------------------------------------------------------------------


def _format_float(value: float) -> str:
    return repr(float(value))


class Setting:
    """A setting declared once: query, command, unit, type and validator side by side.

    Parameters
    ----------
    get_cmd : str or None
        Query that returns the value (``{ch}`` is replaced by the channel number).
    set_cmd : str or None
        Command that sets it; ``{value}`` is replaced by the formatted value.
    unit : str
        SI unit, for messages and snapshots.
    kind : {float, int, bool, str}
        Python type of the value. ``bool`` is sent as ``ON``/``OFF``; ``str`` settings
        normally give ``values``.
    validator : callable, optional
        ``validator(name, value, unit)`` raising ``ValueError`` (e.g. :class:`Range`).
    values : mapping, optional
        Driver value -> instrument token (e.g. ``{"IMMEDIATE": "IMM"}``); implies a
        :class:`OneOf` check on the keys.
    check : str, optional
        Name of a method of the owner called as ``check(name, value)`` after validation and
        before writing: the place for limits spanning two settings.
    doc : str
        Docstring (starts with a verb and states the range).
    """

    def __init__(self, get_cmd: str | None, set_cmd: str | None = None, *, unit: str = "",
                 kind: type = float, validator: Callable | None = None,
                 values: Mapping[Any, str] | None = None, check: str | None = None,
                 doc: str = ""):
        if kind not in (float, int, bool, str):
            raise ValueError(f"`kind` must be float, int, bool or str, got {kind!r}.")
        self.get_cmd = get_cmd
        self.set_cmd = set_cmd
        self.unit = unit
        self.kind = kind
        self.values = dict(values) if values is not None else None
        if self.values is not None and validator is None:
            validator = OneOf(self.values)
        self.validator = validator
        self.check = check
        self.name = "?"
        self.__doc__ = doc

    def __set_name__(self, owner, name):
        self.name = name

    # descriptor protocol
    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return obj._get_setting(self)

    def __set__(self, obj, value):
        obj._set_setting(self, value)

    # conversions
    def validate(self, value):
        """Return `value` converted to the setting's type, or raise ``ValueError``."""
        name, kind = self.name, self.kind
        if kind is bool:
            if isinstance(value, bool | np.bool_) or value in (0, 1):
                value = bool(value)
            else:
                raise ValueError(f"`{name}` must be True or False, got {value!r}.")
        elif kind is float:
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise ValueError(f"`{name}` must be a number, got {value!r}.")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"`{name}` must be finite, got {value!r}.")
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise ValueError(f"`{name}` must be an integer, got {value!r}.")
            if not float(value).is_integer():
                raise ValueError(f"`{name}` must be an integer, got {value!r}.")
            value = int(value)
        else:
            if not isinstance(value, str):
                raise ValueError(f"`{name}` must be a string, got {value!r}.")
            value = value.upper() if self.values is not None else value
        if self.validator is not None:
            self.validator(name, value, self.unit)
        return value

    def format(self, value) -> str:
        """Instrument text for a validated value."""
        if self.values is not None:
            return self.values[value]
        if self.kind is bool:
            return "1" if value else "0"
        if self.kind is float:
            return _format_float(value)
        return str(value)

    def parse(self, reply: str):
        """Driver value for the instrument's reply."""
        text = reply.strip()
        if self.values is not None:
            token = text.strip('"').upper()
            for key, tok in self.values.items():
                if token == tok.upper() or token == str(key).upper():
                    return key
            raise InstrumentError("?", [(0, f"unexpected reply {reply!r} to {self.get_cmd!r}")])
        if self.kind is bool:
            return text.upper() in ("1", "ON", "+1")
        if self.kind is int:
            return int(float(text))
        if self.kind is float:
            return float(text)
        return text.strip('"')


# --------------------------------------------------------------------------------------
# Owners of settings: instruments and their channels
# --------------------------------------------------------------------------------------


class _SettingsOwner:
    """Mixin: reads and writes declared settings through ``query``/``write``."""

    _fmt: dict

    @classmethod
    def settings(cls) -> dict[str, Setting]:
        """Declared settings of this class, in declaration order."""
        out = {}
        for klass in reversed(cls.__mro__):
            for name, attr in vars(klass).items():
                if isinstance(attr, Setting):
                    out[name] = attr
        return out

    def _get_setting(self, setting: Setting):
        if setting.get_cmd is None:
            raise AttributeError(f"`{setting.name}` is write-only.")
        value = setting.parse(self.query(setting.get_cmd.format(**self._fmt)))
        self._cache[setting.name] = value
        return value

    def _set_setting(self, setting: Setting, value):
        if setting.set_cmd is None:
            raise AttributeError(f"`{setting.name}` is read-only.")
        value = setting.validate(value)  # raises before any I/O
        if setting.check is not None:
            getattr(self, setting.check)(setting.name, value)
        self.write(setting.set_cmd.format(value=setting.format(value), **self._fmt))
        self._cache[setting.name] = value

    def _known(self, name: str):
        """Last value set or read for setting `name` (queried if never seen)."""
        if name not in self._cache:
            getattr(self, name)
        return self._cache[name]

    def _read_settings(self) -> tuple[dict, dict]:
        values, units = {}, {}
        for name, setting in self.settings().items():
            if setting.get_cmd is None:
                continue
            values[name] = getattr(self, name)
            units[name] = setting.unit
        return values, units


class Channel(_SettingsOwner):
    """One channel of an instrument; its commands contain ``{ch}``.

    Parameters
    ----------
    parent : Instrument
        The instrument (its lock and resource are shared).
    number : int
        Channel number used in the commands.
    """

    def __init__(self, parent: Instrument, number: int):
        self.parent = parent
        self.number = int(number)
        self._fmt = {"ch": self.number}
        self._cache: dict = {}

    def write(self, command: str) -> None:
        """Send `command` to the parent instrument."""
        self.parent.write(command)

    def query(self, command: str) -> str:
        """Send `command` and return the reply, stripped."""
        return self.parent.query(command)

    def snapshot(self) -> dict:
        """Every declared setting of this channel (read from the instrument) and its unit."""
        values, units = self._read_settings()
        return {"number": self.number, "settings": values, "units": units}

    def __repr__(self):
        return f"<{type(self).__name__} {self.number} of {self.parent.address}>"


class Instrument(_SettingsOwner):
    """A pyvisa message-based instrument with explicit terminations and one lock.

    Parameters
    ----------
    resource_manager : pyvisa.ResourceManager
        Manager that opens `address` (a real VISA library or the virtual rig's).
    address : str
        VISA resource name.
    timeout_ms : int
        I/O timeout in milliseconds.
    name : str, optional
        Label used in error messages and snapshots (defaults to the address).

    Notes
    -----
    Every write or query holds one ``threading.RLock`` per resource, so two threads never
    interleave a command and the reply to another. Both terminations are ``"\\n"``.
    """

    #: Error-queue query (SCPI).
    error_query = "SYST:ERR?"

    def __init__(self, resource_manager, address: str, *, timeout_ms: int = 2000,
                 name: str | None = None):
        if not isinstance(address, str) or not address:
            raise ValueError(f"`address` must be a non-empty VISA resource name, got {address!r}.")
        if isinstance(timeout_ms, bool) or not isinstance(timeout_ms, int | float) \
                or not timeout_ms > 0:
            raise ValueError(f"`timeout_ms` must be a positive number, got {timeout_ms!r}.")
        self.address = address
        self.name = name or address
        self._lock = threading.RLock()
        self._fmt = {}
        self._cache: dict = {}
        try:
            self._resource = resource_manager.open_resource(address)
        except _visa_errors.VisaIOError as exc:
            raise InstrumentIOError(self.name, address, None, exc) from exc
        self._resource.read_termination = "\n"
        self._resource.write_termination = "\n"
        self._resource.timeout = timeout_ms
        self._closed = False

    # ---- low-level I/O (all under the lock) ------------------------------------------
    @property
    def resource(self):
        """The underlying pyvisa resource (use the methods below instead)."""
        return self._resource

    @property
    def timeout_ms(self) -> float:
        """Return the I/O timeout in milliseconds."""
        return self._resource.timeout

    @timeout_ms.setter
    def timeout_ms(self, value: float):
        if not value > 0:
            raise ValueError(f"`timeout_ms` must be positive, got {value!r}.")
        with self._lock:
            self._resource.timeout = value

    @contextmanager
    def timeout_context(self, timeout_ms: float):
        """Temporarily use a longer (or shorter) timeout."""
        with self._lock:
            old = self._resource.timeout
            self._resource.timeout = timeout_ms
            try:
                yield
            finally:
                self._resource.timeout = old

    @contextmanager
    def _io(self, command: str):
        """Re-raise pyvisa I/O errors as :class:`InstrumentIOError` naming `command`."""
        try:
            yield
        except InstrumentIOError:
            raise
        except _visa_errors.VisaIOError as exc:
            try:
                timeout = self._resource.timeout
            except Exception:  # noqa: BLE001 - a dead session
                timeout = None
            raise InstrumentIOError(self.name, self.address, command, exc, timeout) from exc

    def write(self, command: str) -> None:
        """Send one command (no reply expected)."""
        with self._lock, self._io(command):
            self._resource.write(command)

    def query(self, command: str) -> str:
        """Send a query and return its reply without the termination."""
        with self._lock, self._io(command):
            return self._resource.query(command).strip()

    def query_binary_values(self, command: str, *, datatype: str = "f",
                            is_big_endian: bool = False) -> np.ndarray:
        """Send `command` and read one IEEE 488.2 definite-length block as an array.

        The reply is ``#<n><length><data>`` followed by the termination; float32 by default.
        The message is read to its END with the termination character off (a data byte equal
        to it would end each read early), the terminator with it.
        """
        with self._lock, self._io(command):
            with self._resource.read_termination_context(None):
                return self._resource.query_binary_values(
                    command, datatype=datatype, is_big_endian=is_big_endian,
                    container=np.ndarray, header_fmt="ieee", expect_termination=False,
                    chunk_size=1 << 22)

    # ---- IEEE 488.2 common commands -------------------------------------------------
    @property
    def idn(self) -> str:
        """Return the identity string (``*IDN?``)."""
        return self.query("*IDN?")

    def reset(self) -> None:
        """Reset the instrument to its defaults (``*RST``) and wait for completion."""
        with self._lock:
            self.write("*RST")
            self._cache.clear()
            for ch in self._all_channels():
                ch._cache.clear()
            self.wait()

    def clear_status(self) -> None:
        """Clear the status registers and the error queue (``*CLS``)."""
        self.write("*CLS")

    def wait(self) -> None:
        """Block until pending operations complete (``*OPC?``)."""
        reply = self.query("*OPC?")
        if reply.strip() not in ("1", "+1"):
            raise InstrumentError(self.name, [(0, f"unexpected *OPC? reply {reply!r}")])

    def drain_errors(self) -> list[tuple[int, str]]:
        """Read ``SYST:ERR?`` until ``0,"No error"``; return the errors read, oldest first."""
        errors = []
        with self._lock:
            for _ in range(MAX_ERROR_READS):
                reply = self.query(self.error_query)
                m = _ERROR_RE.match(reply)
                if m is None:
                    errors.append((0, f"unparsable error reply {reply!r}"))
                    break
                code, msg = int(m.group(1)), m.group(2)
                if code == 0:
                    break
                errors.append((code, msg))
            else:
                errors.append((0, f"error queue not empty after {MAX_ERROR_READS} reads"))
        return errors

    def check_errors(self) -> None:
        """Raise :class:`InstrumentError` with the instrument's messages if its queue is not empty."""
        errors = self.drain_errors()
        if errors:
            raise InstrumentError(self.name, errors)

    # ---- snapshot, lifetime -----------------------------------------------------------
    def _all_channels(self) -> list[Channel]:
        return []

    def snapshot(self) -> dict:
        """Identity and every declared setting (read from the instrument), for the data file."""
        with self._lock:
            values, units = self._read_settings()
            snap = {
                "driver": f"{type(self).__module__}.{type(self).__qualname__}",
                "name": self.name,
                "address": self.address,
                "idn": self.idn,
                "settings": values,
                "units": units,
            }
            channels = self._all_channels()
            if channels:
                snap["channels"] = {self._channel_label(ch): ch.snapshot() for ch in channels}
            return snap

    def _channel_label(self, channel: Channel) -> str:
        return str(channel.number)

    def close(self) -> None:
        """Close the resource (idempotent)."""
        with self._lock:
            if not self._closed:
                self._closed = True
                try:
                    self._resource.close()
                except Exception:  # noqa: BLE001 - a dead link cannot be closed twice
                    pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self):
        return f"<{type(self).__name__} at {self.address}>"
