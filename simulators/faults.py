"""Faults on demand for the virtual instruments: timeout, disconnect, queued error, overload.

A fault is armed with :meth:`Faults.inject` and takes effect on the command that follows
`after_commands` commands on the instrument it targets (every instrument when
``instrument=None``). The serving layer (``simulators.visa_library``) asks this object what to
do with each command; nothing here touches pyvisa.

Examples
--------
>>> faults = Faults()
>>> f = faults.inject("timeout", instrument="acquisition", after_commands=3)
>>> [faults.on_command("acquisition", q).drop_reply for q in ("A", "B", "C", "D?")]
[False, False, False, True]
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

__all__ = ["Fault", "Faults", "FAULT_KINDS", "CommandActions"]

#: Kinds of fault that can be injected.
FAULT_KINDS = ("timeout", "disconnect", "error", "overload")

#: Error queued by an ``"error"`` fault unless a message is given.
DEFAULT_ERROR = '-310,"System error; injected fault"'


@dataclass
class Fault:
    """One armed fault.

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS`.
    instrument : str or None
        Target ("generator", "scope", "acquisition"), or None for any instrument.
    after_commands : int
        Commands let through before the fault acts.
    count : int or None
        How many times it acts (replies dropped, errors queued, records overloaded);
        None for "until cleared". A disconnect lasts until :meth:`Faults.reconnect`.
    message : str or None
        SCPI error text for ``"error"`` (``'-310,"System error"'`` form).
    channel : str or None
        Lab channel for ``"overload"`` ("force", "accel_a", ...), None for all channels.
    """

    kind: str
    instrument: str | None = None
    after_commands: int = 0
    count: int | None = 1
    message: str | None = None
    channel: str | None = None
    fired: int = 0
    _seen: int = field(default=0, repr=False)

    @property
    def exhausted(self) -> bool:
        """True once the fault has acted `count` times."""
        return self.count is not None and self.fired >= self.count

    def targets(self, instrument: str) -> bool:
        return self.instrument is None or self.instrument == instrument


@dataclass
class CommandActions:
    """What the serving layer must do with one command."""

    drop_reply: bool = False
    disconnect: bool = False
    errors: list = field(default_factory=list)


class Faults:
    """Registry of armed faults shared by the instruments of one rig (thread-safe)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._faults: list[Fault] = []
        self._disconnected: set[str] = set()
        self.log: list[tuple[str, str, str]] = []  # (kind, instrument, command)

    def inject(self, kind: str, *, instrument: str | None = None, after_commands: int = 0,
               count: int | None = 1, message: str | None = None,
               channel: str | None = None) -> Fault:
        """Arm a fault.

        Parameters
        ----------
        kind : {"timeout", "disconnect", "error", "overload"}
            ``"timeout"``: the reply to a query is lost (the read times out);
            ``"disconnect"``: the instrument vanishes (I/O raises "connection lost") until
            :meth:`reconnect`; ``"error"``: `message` is put in the error queue;
            ``"overload"``: the next `count` records flag (and clip) `channel`.
        instrument : str, optional
            "generator", "scope" or "acquisition"; default any instrument.
        after_commands : int
            Commands let through first (0: the very next command).
        count : int or None
            Times the fault acts; None until cleared.
        message : str, optional
            SCPI error for ``"error"``, e.g. ``'-310,"System error"'``.
        channel : str, optional
            Lab channel name for ``"overload"`` (default all).
        """
        if kind not in FAULT_KINDS:
            raise ValueError(f"`kind` must be one of {FAULT_KINDS}, got {kind!r}.")
        if isinstance(after_commands, bool) or not isinstance(after_commands, int) \
                or after_commands < 0:
            raise ValueError(f"`after_commands` must be an integer >= 0, got {after_commands!r}.")
        if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                                  or count < 1):
            raise ValueError(f"`count` must be a positive integer or None, got {count!r}.")
        if instrument is not None and not isinstance(instrument, str):
            raise ValueError(f"`instrument` must be a name or None, got {instrument!r}.")
        fault = Fault(kind, instrument, after_commands, count,
                      message if message is not None else (DEFAULT_ERROR if kind == "error"
                                                           else None),
                      channel)
        with self._lock:
            self._faults.append(fault)
        return fault

    @property
    def active(self) -> list[Fault]:
        """Armed faults that have not yet acted `count` times."""
        with self._lock:
            return [f for f in self._faults if not f.exhausted]

    def clear(self, kind: str | None = None) -> None:
        """Disarm faults (of `kind`, or all) and reconnect everything when clearing all."""
        with self._lock:
            self._faults = [f for f in self._faults if kind is not None and f.kind != kind]
            if kind in (None, "disconnect"):
                self._disconnected.clear()

    def reconnect(self, instrument: str | None = None) -> None:
        """Bring a disconnected instrument (or all) back."""
        with self._lock:
            if instrument is None:
                self._disconnected.clear()
            else:
                self._disconnected.discard(instrument)

    def is_disconnected(self, instrument: str) -> bool:
        """True while `instrument` is disconnected."""
        with self._lock:
            return instrument in self._disconnected

    # ---- hooks used by the serving layer ---------------------------------------------
    def on_command(self, instrument: str, command: str) -> CommandActions:
        """Count one command on `instrument` and return what the faults do to it."""
        actions = CommandActions()
        is_query = "?" in command
        with self._lock:
            for f in self._faults:
                if f.exhausted or not f.targets(instrument):
                    continue
                if f.kind == "overload":
                    f._seen = min(f._seen + 1, f.after_commands)
                    continue
                if f._seen < f.after_commands:
                    f._seen += 1
                    continue
                if f.kind == "timeout":
                    if not is_query or actions.drop_reply:
                        continue
                    actions.drop_reply = True
                elif f.kind == "disconnect":
                    self._disconnected.add(instrument)
                    actions.disconnect = True
                    f.count = f.fired + 1
                elif f.kind == "error":
                    actions.errors.append(f.message)
                f.fired += 1
                self.log.append((f.kind, instrument, command))
            self._faults = [f for f in self._faults if not f.exhausted]
        return actions

    def on_record(self, instrument: str, channels) -> set:
        """Channels whose overload is forced in the record being taken (counts commands too)."""
        forced = set()
        with self._lock:
            for f in self._faults:
                if f.kind != "overload" or f.exhausted or not f.targets(instrument):
                    continue
                if f._seen < f.after_commands:
                    continue
                forced.update(channels if f.channel is None else [f.channel])
                f.fired += 1
                self.log.append(("overload", instrument, f.channel or "*"))
            self._faults = [f for f in self._faults if not f.exhausted]
        return forced

    def __repr__(self):
        return f"Faults(active={self.active!r}, disconnected={sorted(self._disconnected)!r})"
