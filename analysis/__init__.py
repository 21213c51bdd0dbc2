"""Numerics of the dynamic effective mass and of flex-bar resonances.

Pure functions on arrays: no I/O, no instruments (numpy and scipy only). Time dependence
is e^(-iωt) throughout, as in the paper: a phasor X means x(t) = Re[X e^(-iωt)], so a
passive medium has ωM₂ ≥ 0 and resonances lie in the lower half plane.

Public names are imported lazily so that ``import analysis`` stays cheap.
"""

from importlib import import_module

_EXPORTS = {
    "demodulate": "analysis.phasors",
    "effective_mass": "analysis.phasors",
    "continuation": "analysis.rational",
    "Continuation": "analysis.rational",
    "muller": "analysis.roots",
    "MullerResult": "analysis.roots",
    "Resonance": "analysis.resonances",
    "half_power": "analysis.resonances",
    "find_resonances": "analysis.resonances",
    "ringdown_fit": "analysis.ringdown",
    "kelvin_radius": "analysis.contacts",
    "hertz_normal_stiffness": "analysis.contacts",
}
_SUBMODULES = {"beams", "models", "causality", "fits", "contacts", "phasors", "rational",
               "roots", "resonances", "ringdown", "liquids", "pole_residue", "loaded_bar"}

__all__ = sorted(_EXPORTS) + sorted(_SUBMODULES)


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        module = import_module(f"analysis.{name}")
        globals()[name] = module
        return module
    raise AttributeError(f"module 'analysis' has no attribute {name!r}")


def __dir__():
    return __all__
