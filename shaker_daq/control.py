"""Run control: pause, resume and abort from any thread, checked by the engine between points."""

import threading

__all__ = ["RunControl", "Aborted", "Interlock"]


class Aborted(Exception):
    """The run was aborted (by the operator or a safety interlock)."""


class Interlock(Aborted):
    """A safety limit was exceeded; outputs were switched off."""


class RunControl:
    """Thread-safe pause, resume and abort flags, checked by the engine between points."""

    def __init__(self):
        self._run = threading.Event()
        self._run.set()
        self._abort = threading.Event()
        self.reason = ""

    def pause(self):
        """Hold the run before its next point."""
        self._run.clear()

    def resume(self):
        """Continue a paused run."""
        self._run.set()

    def abort(self, reason="aborted by the operator"):
        """End the run before its next point (outputs off, status ``aborted``)."""
        self.reason = str(reason)
        self._abort.set()
        self._run.set()

    @property
    def paused(self):
        return not self._run.is_set()

    @property
    def aborted(self):
        return self._abort.is_set()

    def checkpoint(self, on_pause=None):
        """Block while paused; raise :class:`Aborted` if aborted."""
        if self.paused and on_pause is not None:
            on_pause()
        while not self._run.wait(0.05):
            pass
        if self._abort.is_set():
            raise Aborted(self.reason)


