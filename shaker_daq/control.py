"""Run control: pause, resume and abort from any thread or a signal handler, checked by the
engine between points; SIGINT and SIGTERM routed to an abort (:func:`abort_on_signals`)."""

import signal
import threading
import time
from contextlib import contextmanager

__all__ = ["RunControl", "Aborted", "Interlock", "abort_on_signals"]

#: How often a paused run looks at its flags (s).
POLL_S = 0.02


class Aborted(Exception):
    """The run was aborted (by the operator or a safety interlock)."""


class Interlock(Aborted):
    """A safety limit was exceeded; outputs were switched off."""


class RunControl:
    """Pause, resume and abort flags, checked by the engine between points.

    Safe from any thread and from a signal handler: the methods only set flags (no lock is
    taken), and a paused run polls them, so an abort always ends a pause. An abort is final
    for this control: :meth:`pause` after it does nothing, and a run started with an aborted
    control ends ``aborted`` before its first point, until :meth:`reset`. One run at a time:
    starting a second run while one holds the control raises RuntimeError.
    """

    def __init__(self):
        self._paused = False
        self._aborted = False
        self._owner = None  # thread running a procedure with this control
        self.reason = ""

    def pause(self):
        """Hold the run before its next point (a no-op once aborted)."""
        if not self._aborted:
            self._paused = True

    def resume(self):
        """Continue a paused run."""
        self._paused = False

    def abort(self, reason="aborted by the operator"):
        """End the run before its next point (outputs off, status ``aborted``); the first
        reason given is kept."""
        if not self._aborted:
            self.reason = str(reason)
            self._aborted = True
        self._paused = False

    def reset(self):
        """Clear an abort or a pause so the control can run again; refused during a run."""
        if self._owner is not None:
            raise RuntimeError("this RunControl is in use by a running procedure; reset it "
                               "after the run returns.")
        self._paused = self._aborted = False
        self.reason = ""

    @property
    def paused(self):
        return self._paused and not self._aborted

    @property
    def aborted(self):
        return self._aborted

    @contextmanager
    def running(self):
        """Hold the control for one run (procedures do this in ``run()``)."""
        me = threading.get_ident()
        if self._owner is not None and self._owner != me:
            raise RuntimeError("this RunControl already controls a running procedure; give "
                               "each concurrent run its own RunControl.")
        outer = self._owner is None
        self._owner = me
        try:
            yield self
        finally:
            if outer:
                self._owner = None

    def checkpoint(self, on_pause=None):
        """Block while paused; raise :class:`Aborted` if aborted (also during a pause)."""
        if self.paused and on_pause is not None:
            on_pause()
        while self._paused and not self._aborted:
            time.sleep(POLL_S)
        if self._aborted:
            raise Aborted(self.reason)


@contextmanager
def abort_on_signals(control, signals=(signal.SIGINT, signal.SIGTERM)):
    """Route `signals` to ``control.abort`` while the block runs (in the main thread; a
    no-op in others).

    The run then stops between points, switches its outputs off and ends ``aborted``: a
    KeyboardInterrupt can no longer land inside h5py or a driver (or be swallowed by a
    finaliser). The previous handlers are restored on exit.
    """
    def handler(signum, frame):
        control.abort(f"interrupted by {signal.Signals(signum).name}")

    previous = {}
    if threading.current_thread() is not threading.main_thread():
        signals = ()  # Python delivers signals to the main thread only
    try:
        for s in signals:
            previous[s] = signal.signal(s, handler)
        yield control
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
