"""Parameters of the linearised equations of motion, and the contacts' tangent stiffnesses.

`ResponseParams` says which damping acts (local contact damping, global drag, air), how contacts
at the Coulomb limit behave, and the direction of shaking; the Hertz and Mindlin tangent
stiffnesses of every contact (paper Eq. `sphpart`) come from `analysis.contacts` (one copy of
each formula) through the helpers here, which accept empty contact lists.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.contacts import effective_radius, hertz_tangent_stiffness, mindlin_stiffness
from simulators.dem.contact_law import damping_from_restitution

__all__ = ["ResponseParams", "AIR_VISCOSITY", "contact_radius", "hertz_tangent",
           "mindlin_tangent", "restitution_beta"]

AIR_VISCOSITY = 1.8e-5
"""Dynamic viscosity of air (Pa s) for the default Stokes-drag regularisation."""

_DAMPING = ("local", "global", "both", "none")


# ---------------------------------------------------------------- contact formulas
def contact_radius(r1, r2=None):
    """R* of grain pairs (R₁R₂/(R₁ + R₂)), or R of grains on a plane wall (`r2` None)."""
    if np.size(r1) == 0:
        return np.zeros(0)
    return np.asarray(effective_radius(r1, r2), float).reshape(np.shape(r1))


def hertz_tangent(young_eff, radius_eff, overlap):
    """Normal tangent stiffness k_n = 2E*√(R*δ) of every contact (N/m)."""
    if np.size(overlap) == 0:
        return np.zeros(0)
    return np.asarray(hertz_tangent_stiffness(overlap, young_eff, radius_eff), float).reshape(-1)


def mindlin_tangent(shear_eff, radius_eff, overlap):
    """Tangential (Mindlin) stiffness k_t = 8G*√(R*δ) of every contact (N/m)."""
    if np.size(overlap) == 0:
        return np.zeros(0)
    return np.asarray(mindlin_stiffness(overlap, shear_eff, radius_eff), float).reshape(-1)


def restitution_beta(e):
    """Local damping ratio β of η_n = β √(m* k_n) that gives restitution `e` (Hertz collision)."""
    return float(damping_from_restitution(e))


# ---------------------------------------------------------------- parameters
@dataclass(frozen=True)
class ResponseParams:
    """Parameters of the linearised equations of motion (all SI).

    Parameters
    ----------
    damping : {"local", "global", "both", "none"}
        Local contact damping (per contact, normal and tangential), global damping (every grain
        dragged relative to the walls, K_iw = −iωB_w), both, or neither (air drag only).
    restitution : float
        Sets the local normal damping η_n = β √(m* k_n) with β from the restitution coefficient
        of a Hertz collision (as the time-domain engine does), unless `beta` is given.
    beta : float or None
        Explicit local damping ratio β of η_n = β √(m* k_n).
    tangential_damping : float
        γ_t of η_t = γ_t η_n.
    drag_rate : float
        Global damping rate (1/s): B_w = drag_rate · m for translations and drag_rate · I for
        rotations.
    air : bool
        Stokes drag of air moving with the cup on every grain (the regularisation of rattlers
        and floppy modes).
    relaxation_time, relaxation_strength : float
        Eq. `relaxtime`: K(ω) = K⁰ [1 + s (−iωτ)/(1 − iωτ)] on every contact (K^∞ = (1 + s) K⁰).
    sliding : {"stick", "slip"}
        Contacts flagged at the Coulomb limit keep their Mindlin stiffness and damping
        ("stick", the default) or lose them ("slip"). A contact at the limit sticks on load
        reversal (Mindlin–Deresiewicz: the incremental stiffness on unloading is k_t), so
        under a steady small oscillation it slides at most for the first quarter cycle and
        then sticks — as in the time-domain engine, whose capped spring unloads elastically.
        "slip" is the bound for contacts that keep sliding; it leaves soft, lightly damped
        modes (on the 5 000-grain cup, 8 % of the pair contacts: sharp peaks in M₂ from 40 Hz).
    geometric : bool
        Add the geometric stiffness of the static normal forces, −(F_n/ℓ)(I − n n) on the
        centre–centre displacement of every pair (ℓ the centre distance).
    direction : tuple
        Direction of the cup's motion W (unit vector; vertical shaking by default).
    """

    damping: str = "local"
    restitution: float = 0.5
    beta: float | None = None
    tangential_damping: float = 1.0
    drag_rate: float = 2000.0
    air: bool = True
    air_viscosity: float = AIR_VISCOSITY
    relaxation_time: float = 0.0
    relaxation_strength: float = 0.0
    sliding: str = "stick"
    geometric: bool = False
    direction: tuple = (0.0, 0.0, 1.0)

    def __post_init__(self):
        if self.damping not in _DAMPING:
            raise ValueError(f"`damping` must be one of {_DAMPING}, got {self.damping!r}")
        if self.sliding not in ("slip", "stick"):
            raise ValueError(f"`sliding` must be 'slip' or 'stick', got {self.sliding!r}")
        if self.beta is None and not 0.0 < self.restitution <= 1.0:
            raise ValueError(f"`restitution` must lie in (0, 1], got {self.restitution}")
        for name in ("tangential_damping", "drag_rate", "air_viscosity", "relaxation_time",
                     "relaxation_strength"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"`{name}` must be finite and non-negative, got {v}")
        if self.beta is not None and not (np.isfinite(self.beta) and self.beta >= 0):
            raise ValueError(f"`beta` must be finite and non-negative, got {self.beta}")
        d = np.asarray(self.direction, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
            raise ValueError(f"`direction` must be a non-zero 3-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", tuple(float(x) for x in d / np.linalg.norm(d)))
        if self.relaxation_strength > 0 and self.relaxation_time <= 0:
            raise ValueError("`relaxation_time` must be positive when `relaxation_strength` > 0")

    @property
    def local(self):
        return self.damping in ("local", "both")

    @property
    def global_(self):
        return self.damping in ("global", "both")

    @property
    def relax(self):
        return self.relaxation_strength > 0 and self.relaxation_time > 0
