"""The scene registry of the virtual rig — the one list the rig, the CLI and the panel read.

Scenes fill both the cup and the bar's cavity with the same medium:

- ``"empty"``: nothing (the empty-cup calibration of M_c and the empty bar, f₀ = 3014 Hz);
- ``"liquid"``: Model I, default the fluorocarbon N(CF₃(CF₂)₄)₃ (λ/4 resonance near 6 kHz);
  params ``liquid``, ``fill_height``, ``radius``;
- ``"viscous"``: Model II; params ``viscosity``, ``density``, ``fill_height``, ``radius``;
- ``"granular"``: the continuum granular stand-in; params of ``analysis.models.granular_column``;
- ``"granular-dem"``: a DEM packing (``simulators.dem``); params ``packing`` (a `Packing`;
  default the cached 5 000-grain cup) and those of `DEMMedium`.

Keyword arguments of :class:`~simulators.lab.Lab` (``noise``, ``cup``, ``shaker``, ``bar``,
``sensors``, ``clock``) may be mixed in; the rest go to the medium.
"""

from dataclasses import dataclass
from importlib import import_module

__all__ = ["make_lab", "make_medium", "SCENES", "Scene"]

_LAB_KEYS = ("noise", "cup", "shaker", "bar", "sensors", "clock")


@dataclass(frozen=True)
class Scene:
    """A named set-up: its medium factory and what a user should know about it.

    `factory` names the medium's factory as ``"module:callable"``, resolved when the scene is
    built, so that reading the registry costs nothing (``shaker-daq --help`` lists the scenes
    in 0.2 s; importing the media and the DEM stack takes 1.6–2.9 s, measured). The callable
    takes the medium's keyword parameters, and ``seed`` if `seeded`. `quick` is False for a
    scene whose first use runs a long one-off computation (the panel offers only quick
    scenes); `grains` marks the granular scenes (those the demo runs).
    """

    name: str
    description: str
    factory: str
    seeded: bool = False
    quick: bool = True
    grains: bool = False

    def make(self, seed=0, **params):
        """Build the scene's medium."""
        module, name = self.factory.split(":")
        factory = getattr(import_module(module), name)
        return factory(seed=seed, **params) if self.seeded else factory(**params)


#: Scene name → :class:`Scene`.
SCENES = {s.name: s for s in (
    Scene("empty", "nothing in the cup or the bar's cavity", "simulators.media:EmptyMedium"),
    Scene("liquid", "Model I liquid (the fluorocarbon by default)",
          "simulators.media:LiquidMedium"),
    Scene("viscous", "Model II very viscous fluid", "simulators.media:ViscousMedium"),
    Scene("granular", "continuum granular column", "simulators.media:GranularContinuum",
          grains=True),
    Scene("granular-dem", "DEM packing of tungsten grains (the first use prepares it)",
          "simulators.dem.medium:scene_medium", seeded=True, quick=False, grains=True),
)}


def make_medium(scene, seed=0, **params):
    """The medium of `scene` built with `params`."""
    if scene not in SCENES:
        raise ValueError(f"`scene` must be one of {sorted(SCENES)}, got {scene!r}.")
    if scene == "empty" and params:
        raise ValueError(f"scene 'empty' takes no medium parameters, got {sorted(params)}.")
    try:
        return SCENES[scene].make(seed=seed, **params)
    except TypeError as exc:
        raise ValueError(f"bad parameters for scene {scene!r}: {exc}") from None


def make_lab(scene="granular", seed=0, **params):
    """A :class:`~simulators.lab.Lab` holding the medium of `scene`.

    Examples
    --------
    >>> lab = make_lab("liquid", seed=1, liquid="water", noise=False)  # doctest: +SKIP
    """
    from simulators.lab import Lab  # see Scene: the registry itself stays cheap to read

    lab_kwargs = {k: params.pop(k) for k in _LAB_KEYS if k in params}
    return Lab(seed=seed, medium=make_medium(scene, seed=seed, **params), **lab_kwargs)
