"""The virtual rig: one lab, its simulated instruments, a pyvisa resource manager.

Examples
--------
>>> import pyvisa
>>> from simulators import open_rig
>>> with open_rig("empty", seed=0) as rig:                       # doctest: +SKIP
...     gen = rig.resource_manager.open_resource(rig.addresses["generator"],
...                                              read_termination="\\n",
...                                              write_termination="\\n")
...     gen.query("*IDN?")
"""

from __future__ import annotations

import pyvisa

from .faults import Faults
from .glovebox import make_scene
from .scenes import _LAB_KEYS, make_lab
from .scenes import SCENES as _REGISTRY
from .visa_library import RigVisaLibrary

__all__ = ["Rig", "open_rig", "SCENES"]

#: Scene names accepted by :func:`open_rig` (the registry is :data:`simulators.scenes.SCENES`).
SCENES = tuple(_REGISTRY)


class Rig:
    """A running virtual rig.

    Attributes
    ----------
    lab : object
        The physical model (``.clock``, ``.lock``, ``.generator``, ``.set_medium``, ...).
    library : RigVisaLibrary
        The pyvisa-sim library serving the instruments.
    resource_manager : pyvisa.ResourceManager
        Opens :attr:`addresses` with plain pyvisa or the drivers.
    addresses : dict
        ``{"generator": ..., "scope": ..., "acquisition": ..., "dmm_humidity": ...,
        "dmm_temperature": ...}`` VISA resource names (the acquisition is the invented DAQ,
        kept until the procedures move to the scope; the DMMs read the glove box's
        transmitter).
    faults : Faults
        Fault injection (``rig.faults.inject("timeout", after_commands=3)``).
    """

    def __init__(self, lab, *, timeouts: str = "virtual", wiring=None):
        self.lab = lab
        self.faults = Faults()
        self.library = RigVisaLibrary.create(lab, faults=self.faults, timeouts=timeouts,
                                             wiring=wiring)
        self.resource_manager = pyvisa.ResourceManager(self.library)
        self.addresses = self.library.addresses()
        self._closed = False

    @property
    def clock(self):
        """The lab's virtual clock (``.time()``, ``.sleep(seconds)``)."""
        return self.lab.clock

    def instrument(self, role: str):
        """The simulated instrument (:class:`~simulators.visa_library.SimInstrument`; its
        ``.twin`` holds the state)."""
        return self.library.instrument(role)

    def transcript(self, role: str) -> list:
        """Commands received by `role` and the replies, oldest first."""
        return self.library.instrument(role).transcript

    def close(self) -> None:
        """Close every resource and forget the library (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.resource_manager.close()
        finally:
            self.library.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self):
        return f"<Rig {self.addresses} lab={type(self.lab).__name__}>"


def _make_lab(scene: str, seed: int, **params):
    if scene not in SCENES:
        raise ValueError(f"`scene` must be one of {SCENES}, got {scene!r}.")
    glovebox = params.pop("glovebox", None)
    if glovebox is not None:
        environment = make_scene(glovebox)
        if scene == "granular-dem":     # the packing's contacts follow the box: its own basis
            from simulators.dem.humid import glovebox_model

            medium = {k: params.pop(k) for k in list(params) if k not in _LAB_KEYS}
            environment.use(glovebox_model(environment, seed=seed, **medium))
            lab = make_lab("empty", seed=seed, **params)
            lab.set_medium(*environment.media(lab.clock.time()))
        else:
            lab = _make_lab(scene, seed, **params)
        lab.environment = environment
        environment.update(lab)
        return lab
    return make_lab(scene, seed=seed, **params)


def open_rig(scene: str = "granular", seed: int = 0, *, lab=None, timeouts: str = "virtual",
             wiring=None, **params) -> Rig:
    """Open the virtual rig.

    Parameters
    ----------
    scene : {"empty", "liquid", "viscous", "granular", "granular-dem"}
        What is in the cup and the bar's cavity.
    seed : int
        Seed of every noise source (a run is reproducible).
    lab : object, optional
        Use this lab instead of building one from `scene` (then `scene`, `seed` and
        `params` are ignored).
    timeouts : {"virtual", "wall"}
        A read with no reply advances the virtual clock (default) or really waits.
    wiring : dict, optional
        Scope input -> (lab channel, conditioner gain), as cabled; default
        :data:`simulators.infiniivision.DEFAULT_WIRING` (force, accel_a, accel_b, accel_bar,
        gain 1).
    **params
        ``glovebox``: put cup and bar in the glove box (``"paper"``, a dict of
        :func:`simulators.glovebox.make_scene` or a ``GloveBoxScene``); then the medium
        follows the humidity (the scene's own medium is replaced).
        ``noise``, ``cup``, ``shaker``, ``bar``, ``sensors``, ``clock`` go to
        :class:`simulators.lab.Lab`; the rest to the scene's medium (see
        :func:`simulators.scenes.make_lab`: ``liquid``, ``fill_height``, ...).

    Returns
    -------
    Rig
        Close it (or use it as a context manager).
    """
    if lab is None:
        lab = _make_lab(scene, seed, **params)
    return Rig(lab, timeouts=timeouts, wiring=wiring)
