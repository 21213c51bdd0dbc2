"""Scenes: what is in the container before a protocol prepares it (grains, material, walls).

Coarse graining (`cup_scene`): the real cup holds millions of ≈ 164 µm tungsten grains; a
scene holds `n_particles` larger spheres of the same material filling the same volume to the
same height. For Hertz contacts the overlap at a given stress σ scales as δ/r ∝ (σ/E*)^{2/3},
so the contact stiffness per unit area and hence the bulk moduli K, G ∝ E*^{2/3} σ^{1/3} do
not depend on the grain size; the bulk density ρφ and the hydrostatic stress ρφgz are
unchanged, so the sound speed and the cup's resonances are preserved while the grain count
drops. What does change is the number of grains across the cup (finite-size effects) — the
diagnostics' convergence with `n_particles` is the check (`benchmarks/bench_dem.py`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from simulators.dem import config as C
from simulators.dem.detect import box_walls, cup_walls

EXPECTED_FRACTION = 0.60  # used only to size coarse-grained grains
# the walls' rolling resistance per unit wall friction: a real wall is rough on the grain
# scale (the paper's walls were glued grains); without it a sphere rolls freely down a flat
# wall and the wall friction cannot hold the weight (no static Janssen effect)
WALL_ROLLING = 0.2


@dataclass
class Scene:
    """A container with grains to be prepared by a protocol (see `simulators.dem.prepare`)."""

    kind: str
    radii: np.ndarray
    material: dict
    wall_material: dict
    walls: list
    geometry: dict
    seed: int = 0
    damping: dict = field(default_factory=lambda: {"restitution": C.RESTITUTION})
    gravity: tuple = (0.0, 0.0, -9.81)

    @property
    def n_particles(self):
        return len(self.radii)

    @property
    def grain_mass(self):
        return self.material["density"] * 4.0 / 3.0 * math.pi * self.radii**3

    def params(self):
        """Everything that defines the scene, as plain data (the cache key's input)."""
        d = asdict(self)
        d["radii"] = [float(v) for v in self.radii]
        d.pop("walls")
        return d

    def footprint(self):
        """Area of the container's floor (m²)."""
        g = self.geometry
        if g["kind"] == "cup":
            return math.pi * g["radius"] ** 2
        return g["lx"] * g["ly"]

    def inside(self, xy, margin):
        """Mask of horizontal positions at least `margin` inside the side walls."""
        g = self.geometry
        xy = np.asarray(xy, float)
        if g["kind"] == "cup":
            return np.hypot(xy[:, 0], xy[:, 1]) <= g["radius"] - margin
        return ((xy[:, 0] >= margin) & (xy[:, 0] <= g["lx"] - margin)
                & (xy[:, 1] >= margin) & (xy[:, 1] <= g["ly"] - margin))


def _radii(n, radius, polydispersity, seed):
    if not 0 <= polydispersity < 1:
        raise ValueError(f"`polydispersity` must lie in [0, 1), got {polydispersity}")
    if polydispersity == 0:
        return np.full(n, float(radius))
    rng = np.random.default_rng([seed, 1])
    return radius * (1 + polydispersity * rng.uniform(-1, 1, n))


def _material(friction, material):
    mat = dict(C.TUNGSTEN)
    unknown = set(material) - {"young", "poisson", "density", "rolling_friction"}
    if unknown:
        raise ValueError(f"unknown material parameters {sorted(unknown)}")
    mat.update(material)
    if friction < 0:
        raise ValueError(f"`friction` must be ≥ 0, got {friction}")
    mat["friction"] = float(friction)
    return mat


def _count(n_particles):
    n = int(n_particles)
    if n < 1 or n != n_particles:
        raise ValueError(f"`n_particles` must be a positive integer, got {n_particles!r}")
    return n


def coarse_grain_radius(n_particles, cup_radius=C.CUP_RADIUS, fill_height=C.CUP_HEIGHT):
    """Radius of `n_particles` equal grains that fill a cylinder of `cup_radius` to
    `fill_height` at φ = EXPECTED_FRACTION (the coarse-graining rule of the module docstring)."""
    vol = math.pi * cup_radius**2 * fill_height * EXPECTED_FRACTION / n_particles
    return (3 * vol / (4 * math.pi)) ** (1 / 3)


def cup_scene(n_particles, friction=0.5, seed=0, *, cup_radius=C.CUP_RADIUS,
              fill_height=C.CUP_HEIGHT, grain_radius=None, polydispersity=0.0,
              wall_material=None, wall_friction=None, restitution=C.RESTITUTION, **material):
    """The paper's cup (2.54 cm diameter, filled 3.07 cm deep) with coarse-grained tungsten.

    Parameters
    ----------
    n_particles : number of grains
    friction : Coulomb μ between grains (and against the walls unless `wall_friction`)
    seed : random seed of the radii and of the pour
    cup_radius, fill_height : m
    grain_radius : mean radius; default such that `n_particles` at φ ≈ 0.6 fill the cup to
        `fill_height` (the coarse-graining rule of the module docstring)
    polydispersity : radii uniform in r(1 ± p)
    wall_material : dict (default aluminium); **material : ``young``, ``poisson``,
        ``density``, ``rolling_friction`` of the grains (default tungsten)
    """
    n = _count(n_particles)
    if cup_radius <= 0 or fill_height <= 0:
        raise ValueError("`cup_radius` and `fill_height` must be positive")
    mat = _material(friction, material)
    if grain_radius is None:
        grain_radius = coarse_grain_radius(n, cup_radius, fill_height)
    if grain_radius <= 0 or grain_radius * 4 > cup_radius:
        raise ValueError(f"`grain_radius` {grain_radius} does not fit the cup")
    wmat = dict(C.ALUMINIUM if wall_material is None else wall_material)
    wmat["friction"] = float(friction if wall_friction is None else wall_friction)
    wmat.setdefault("rolling_friction", WALL_ROLLING * wmat["friction"])
    return Scene(
        kind="cup", radii=_radii(n, grain_radius, polydispersity, seed), material=mat,
        wall_material=wmat, walls=cup_walls(cup_radius),
        geometry={"kind": "cup", "radius": float(cup_radius), "height": float(C.CUP_HEIGHT),
                  "fill_height": float(fill_height), "real_grain_diameter": C.REAL_GRAIN_DIAMETER,
                  "coarse_graining": float(2 * grain_radius / C.REAL_GRAIN_DIAMETER)},
        seed=int(seed), damping={"restitution": float(restitution)})


def box_scene(n_particles, friction=0.5, seed=0, *, lx=None, ly=None, grain_radius=150e-6,
              polydispersity=0.0, wall_material=None, wall_friction=None,
              restitution=C.RESTITUTION, **material):
    """A rectangular box with a floor (the paper's §`sec:simulations` setting, and the
    benchmark's): floor ``bottom`` and planes ``x_lo``, ``x_hi``, ``y_lo``, ``y_hi`` (``side``).

    Default lx = ly such that the grains fill the box about as high as it is wide; walls of the
    grains' own material (as LAMMPS ``fix wall/gran``) unless `wall_material` is given.
    """
    n = _count(n_particles)
    mat = _material(friction, material)
    if grain_radius <= 0:
        raise ValueError(f"`grain_radius` must be positive, got {grain_radius}")
    if lx is None:
        lx = (n * 4 / 3 * math.pi * grain_radius**3 / EXPECTED_FRACTION) ** (1 / 3)
    ly = lx if ly is None else ly
    if min(lx, ly) < 4 * grain_radius:
        raise ValueError("`lx`, `ly` must be at least four grain radii")
    if wall_material is None:
        wmat = {"young": mat["young"], "poisson": mat["poisson"]}
    else:
        wmat = dict(wall_material)
    wmat["friction"] = float(friction if wall_friction is None else wall_friction)
    wmat.setdefault("rolling_friction", WALL_ROLLING * wmat["friction"])
    return Scene(
        kind="box", radii=_radii(n, grain_radius, polydispersity, seed), material=mat,
        wall_material=wmat, walls=box_walls(lx, ly),
        geometry={"kind": "box", "lx": float(lx), "ly": float(ly)}, seed=int(seed),
        damping={"restitution": float(restitution)})
