"""`Packing`: a static granular packing, the hand-off from the DEM engine to linear response.

Conventions (SI units):

- Pair contact k joins grains ``pairs[k] = (i, j)``; ``normals[k]`` is the unit vector from
  the centre of i towards the centre of j; ``overlaps[k] = r_i + r_j - |x_j - x_i| > 0``;
  ``normal_force[k] ≥ 0`` is the magnitude of the repulsion; ``tangential_force[k]`` is the
  tangential force exerted **on j by i** (the force on i is its negative), lying in the tangent
  plane; ``tangential_spring[k]`` is the Mindlin history displacement; ``sliding[k]`` is True
  where ``|tangential_force| ≥ μ normal_force`` (within round-off).
- Wall contact k touches grain ``particle[k]`` and wall ``wall[k]`` (an index into
  ``Packing.wall_names``); ``normals[k]`` points from the wall into the grain (the direction in
  which the wall pushes it); the force on the grain is
  ``normal_force[k] * normals[k] + tangential_force[k]`` and the force on the wall its negative.
- Lever arms follow from the geometry: for a pair, the contact point lies at
  ``x_i + (r_i - δ/2) n`` ; for a wall contact at ``x_p - (r_p - δ/2) n``.
- ``wall_kinds[name]`` is one of ``"bottom"``, ``"side"``, ``"plug"``: the grouping used for
  the Janssen split (a box's four side planes are each of kind ``"side"``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1


def _arr(x, dtype, shape_tail=()):
    a = np.ascontiguousarray(x, dtype=dtype)
    if shape_tail and a.shape[1:] != shape_tail:
        raise ValueError(f"expected an array of shape (n, {', '.join(map(str, shape_tail))}), got {a.shape}")
    return a


@dataclass
class PairContacts:
    """Grain–grain contacts of a static packing (see the module docstring)."""

    pairs: np.ndarray
    normals: np.ndarray
    overlaps: np.ndarray
    normal_force: np.ndarray
    tangential_force: np.ndarray
    tangential_spring: np.ndarray
    sliding: np.ndarray

    def __post_init__(self):
        self.pairs = _arr(self.pairs, np.int64).reshape(-1, 2)
        m = len(self.pairs)
        self.normals = _arr(self.normals, float).reshape(m, 3)
        self.overlaps = _arr(self.overlaps, float).reshape(m)
        self.normal_force = _arr(self.normal_force, float).reshape(m)
        self.tangential_force = _arr(self.tangential_force, float).reshape(m, 3)
        self.tangential_spring = _arr(self.tangential_spring, float).reshape(m, 3)
        self.sliding = _arr(self.sliding, bool).reshape(m)

    def __len__(self):
        return len(self.pairs)

    @classmethod
    def empty(cls):
        z3 = np.zeros((0, 3))
        return cls(np.zeros((0, 2), int), z3, np.zeros(0), np.zeros(0), z3, z3, np.zeros(0, bool))


@dataclass
class WallContacts:
    """Grain–wall contacts of a static packing (see the module docstring)."""

    particle: np.ndarray
    wall: np.ndarray
    normals: np.ndarray
    overlaps: np.ndarray
    normal_force: np.ndarray
    tangential_force: np.ndarray
    tangential_spring: np.ndarray
    sliding: np.ndarray

    def __post_init__(self):
        self.particle = _arr(self.particle, np.int64).reshape(-1)
        m = len(self.particle)
        self.wall = _arr(self.wall, np.int64).reshape(m)
        self.normals = _arr(self.normals, float).reshape(m, 3)
        self.overlaps = _arr(self.overlaps, float).reshape(m)
        self.normal_force = _arr(self.normal_force, float).reshape(m)
        self.tangential_force = _arr(self.tangential_force, float).reshape(m, 3)
        self.tangential_spring = _arr(self.tangential_spring, float).reshape(m, 3)
        self.sliding = _arr(self.sliding, bool).reshape(m)

    def __len__(self):
        return len(self.particle)

    @classmethod
    def empty(cls):
        z3 = np.zeros((0, 3))
        z = np.zeros(0)
        return cls(np.zeros(0, int), np.zeros(0, int), z3, z, z, z3, z3, np.zeros(0, bool))


@dataclass
class Packing:
    """A static packing of spheres with its contact network, material and provenance.

    ``material`` holds the grains' ``young`` (Pa), ``poisson``, ``density`` (kg/m³) and
    ``friction``; ``wall_material`` the walls' ``young``, ``poisson`` and ``friction``.
    ``geometry`` describes the container (e.g. ``{"kind": "cup", "radius": ..., "height": ...}``
    or ``{"kind": "box", "lx": ..., "ly": ...}``). ``provenance`` records engine, protocol,
    seed and parameters, and for a prepared packing its static numbers
    (``provenance["static"]``, `simulators.dem.static.static_report`). ``velocities`` and
    ``angular_velocities`` (n, 3), when known, are the grains' motion at hand-off (None: at rest).
    """

    positions: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    inertia: np.ndarray
    contacts: PairContacts
    wall_contacts: WallContacts
    wall_names: tuple[str, ...]
    wall_kinds: dict[str, str]
    material: dict
    wall_material: dict
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    geometry: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    velocities: np.ndarray | None = None
    angular_velocities: np.ndarray | None = None

    def __post_init__(self):
        self.positions = _arr(self.positions, float).reshape(-1, 3)
        n = len(self.positions)
        for name in ("velocities", "angular_velocities"):
            if getattr(self, name) is not None:
                setattr(self, name, _arr(getattr(self, name), float).reshape(n, 3))
        self.radii = _arr(self.radii, float).reshape(n)
        self.masses = _arr(self.masses, float).reshape(n)
        self.inertia = _arr(self.inertia, float).reshape(n)
        self.gravity = _arr(self.gravity, float).reshape(3)
        self.wall_names = tuple(self.wall_names)
        unknown = set(self.wall_names) - set(self.wall_kinds)
        if unknown:
            raise ValueError(f"walls {sorted(unknown)} have no entry in `wall_kinds`")

    def __len__(self):
        return len(self.positions)

    @property
    def n_particles(self):
        return len(self.positions)

    @property
    def total_mass(self):
        """Σ m_i, the static mass M₀ of the grains (kg), Eq. `zero`."""
        return float(self.masses.sum())

    def wall_forces(self, by="kind"):
        """Static force vector (N) that the grains exert on each wall.

        ``by="kind"`` sums walls of the same kind (``"bottom"``, ``"side"``, ``"plug"``);
        ``by="wall"`` reports each wall by name. Walls without contacts report zero.
        """
        if by not in ("kind", "wall"):
            raise ValueError(f"`by` must be 'kind' or 'wall', got {by!r}")
        wc = self.wall_contacts
        on_grain = wc.normal_force[:, None] * wc.normals + wc.tangential_force
        per_wall = np.zeros((len(self.wall_names), 3))
        np.add.at(per_wall, wc.wall, -on_grain)
        if by == "wall":
            return {name: per_wall[k] for k, name in enumerate(self.wall_names)}
        out = {}
        for k, name in enumerate(self.wall_names):
            kind = self.wall_kinds[name]
            out[kind] = out.get(kind, np.zeros(3)) + per_wall[k]
        return out

    # ------------------------------------------------------------------ persistence
    def key(self):
        """A short hash of the packing's provenance: the cache key of its linear response."""
        blob = json.dumps(self.provenance, sort_keys=True, default=str).encode()
        h = hashlib.sha256(blob)
        h.update(np.ascontiguousarray(self.positions).tobytes())
        return h.hexdigest()[:16]

    def save(self, path):
        """Write the packing to an HDF5 file (overwriting it)."""
        import h5py

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".part")
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = "shaker-daq packing"
            f.attrs["format_version"] = FORMAT_VERSION
            for name in ("positions", "radii", "masses", "inertia", "gravity", "velocities",
                         "angular_velocities"):
                if getattr(self, name) is not None:
                    _dataset(f, name, getattr(self, name))
            for group, obj in (("contacts", self.contacts), ("wall_contacts", self.wall_contacts)):
                g = f.create_group(group)
                for fname in obj.__dataclass_fields__:
                    _dataset(g, fname, getattr(obj, fname))
            f.attrs["wall_names"] = json.dumps(list(self.wall_names))
            for name in ("wall_kinds", "material", "wall_material", "geometry", "provenance"):
                f.attrs[name] = json.dumps(getattr(self, name), default=_json_default)
        tmp.replace(path)

    @classmethod
    def load(cls, path):
        """Read a packing written by `save`."""
        import h5py

        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != "shaker-daq packing":
                raise ValueError(f"{path} is not a shaker-daq packing file")
            arrays = {name: f[name][()] for name in ("positions", "radii", "masses", "inertia", "gravity",
                                                     "velocities", "angular_velocities") if name in f}
            contacts = PairContacts(**{k: f["contacts"][k][()] for k in f["contacts"]})
            walls = WallContacts(**{k: f["wall_contacts"][k][()] for k in f["wall_contacts"]})
            meta = {name: json.loads(f.attrs[name]) for name in
                    ("wall_kinds", "material", "wall_material", "geometry", "provenance")}
            wall_names = tuple(json.loads(f.attrs["wall_names"]))
        return cls(contacts=contacts, wall_contacts=walls, wall_names=wall_names, **arrays, **meta)


def _dataset(group, name, data):
    """An HDF5 dataset, compressed (shuffle + gzip, lossless) when it is not tiny."""
    data = np.asarray(data)
    if data.size >= 64:
        return group.create_dataset(name, data=data, compression="gzip", shuffle=True)
    return group.create_dataset(name, data=data)


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"cannot store {type(obj).__name__} in packing metadata")
