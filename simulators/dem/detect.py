"""Contacts of a packing from its geometry alone (cKDTree), and walls as simple shapes.

Used by the LAMMPS reader and to turn an engine's final state into a `Packing`. A wall is a
dict ``{"name", "kind", "type", ...}``: ``type="plane"`` with ``point`` and unit ``normal``
(pointing into the grains), or ``type="cylinder"`` (inner side of a vertical cylinder) with
``center`` (x, y) and ``radius``. For the contact law a cylinder wall counts as a plane
(R* = r): the cup's radius is many grain radii.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from simulators.dem import contact_law as law
from simulators.dem.packing import PairContacts, WallContacts


def plane(name, kind, point, normal):
    """A plane wall through `point` whose unit `normal` points into the grains."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    return {"name": name, "kind": kind, "type": "plane", "point": [float(v) for v in point],
            "normal": [float(v) for v in n]}


def cylinder(name, kind, center, radius):
    """The inner side of a vertical (z-axis) cylinder of `radius` about `center` = (x, y)."""
    if radius <= 0:
        raise ValueError(f"`radius` must be positive, got {radius}")
    return {"name": name, "kind": kind, "type": "cylinder",
            "center": [float(center[0]), float(center[1])], "radius": float(radius)}


def box_walls(lx, ly, x0=0.0, y0=0.0, z0=0.0):
    """Floor at z = z0 (kind ``bottom``) and four side planes x, y = lo/hi (kind ``side``)."""
    return [
        plane("bottom", "bottom", (0, 0, z0), (0, 0, 1)),
        plane("x_lo", "side", (x0, 0, 0), (1, 0, 0)),
        plane("x_hi", "side", (x0 + lx, 0, 0), (-1, 0, 0)),
        plane("y_lo", "side", (0, y0, 0), (0, 1, 0)),
        plane("y_hi", "side", (0, y0 + ly, 0), (0, -1, 0)),
    ]


def cup_walls(radius, center=(0.0, 0.0), z0=0.0):
    """The cup: a floor at z = z0 (``bottom``) and a cylindrical side wall (``side``)."""
    return [plane("bottom", "bottom", (center[0], center[1], z0), (0, 0, 1)),
            cylinder("side", "side", center, radius)]


def wall_gap(wall, positions):
    """Distance from each centre to the wall along its inward normal, and that normal."""
    x = np.asarray(positions, float)
    if wall["type"] == "plane":
        n = np.asarray(wall["normal"], float)
        d = (x - np.asarray(wall["point"], float)) @ n
        return d, np.broadcast_to(n, x.shape).copy()
    if wall["type"] == "cylinder":
        c = np.asarray(wall["center"], float)
        dxy = x[:, :2] - c
        rho = np.hypot(dxy[:, 0], dxy[:, 1])
        nrm = np.zeros_like(x)
        safe = np.where(rho > 0, rho, 1.0)
        nrm[:, 0] = -dxy[:, 0] / safe
        nrm[:, 1] = -dxy[:, 1] / safe
        return wall["radius"] - rho, nrm
    raise ValueError(f"unknown wall type {wall['type']!r}")


def overlapping_pairs(positions, radii):
    """Pairs (i < j, sorted) whose spheres overlap: (pairs, x_j − x_i, centre distance, δ)."""
    x = np.asarray(positions, float)
    r = np.asarray(radii, float)
    if len(x) < 2:
        return np.zeros((0, 2), int), np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    pairs = np.sort(cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray").reshape(-1, 2),
                    axis=1)
    d = x[pairs[:, 1]] - x[pairs[:, 0]]
    dist = np.linalg.norm(d, axis=1)
    ov = r[pairs[:, 0]] + r[pairs[:, 1]] - dist
    keep = ov > 0
    pairs, d, dist, ov = pairs[keep], d[keep], dist[keep], ov[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order], d[order], dist[order], ov[order]


def detect_contacts(positions, radii, material, wall_material, walls, *, tangential=None):
    """Pair and wall contacts with Hertz normal forces from overlaps (tangential force zero).

    Parameters
    ----------
    positions, radii : arrays (n, 3), (n,)
    material, wall_material : dict with ``young``, ``poisson`` (and ``friction``)
    walls : list of wall dicts (`plane`, `cylinder`)
    tangential : optional dict with ``pair`` {(i, j): (spring, force)} and ``wall``
        {(p, w): (spring, force)} to carry the engine's tangential state over.

    Returns
    -------
    (PairContacts, WallContacts)
    """
    x = np.asarray(positions, float)
    r = np.asarray(radii, float)
    E, nu = material["young"], material["poisson"]
    mu = material.get("friction", 0.0)
    Es = law.effective_young(E, nu, E, nu)
    pairs, d, dist, ov = overlapping_pairs(x, r)
    nrm = d / dist[:, None] if len(pairs) else np.zeros((0, 3))
    Rs = law.effective_radius(r[pairs[:, 0]], r[pairs[:, 1]]) if len(pairs) else np.zeros(0)
    fn = law.hertz_force(Es, Rs, ov)
    ft = np.zeros((len(pairs), 3))
    xi = np.zeros((len(pairs), 3))
    if tangential and tangential.get("pair"):
        tp = tangential["pair"]
        for k, (i, j) in enumerate(pairs):
            if (i, j) in tp:
                xi[k], ft[k] = tp[(i, j)]
    slide = np.linalg.norm(ft, axis=1) >= mu * fn * (1 - 1e-9)
    slide &= np.linalg.norm(ft, axis=1) > 0
    pc = PairContacts(pairs, nrm, ov, fn, ft, xi, slide)

    Ew, nuw = wall_material["young"], wall_material["poisson"]
    muw = wall_material.get("friction", mu)
    Esw = law.effective_young(E, nu, Ew, nuw)
    parts, widx, wn, wov = [], [], [], []
    for w, wall in enumerate(walls):
        gap, n = wall_gap(wall, x)
        ovw = r - gap
        hit = np.nonzero(ovw > 0)[0]
        parts.append(hit)
        widx.append(np.full(len(hit), w))
        wn.append(n[hit])
        wov.append(ovw[hit])
    parts = np.concatenate(parts) if parts else np.zeros(0, int)
    widx = np.concatenate(widx) if widx else np.zeros(0, int)
    wn = np.concatenate(wn) if wn else np.zeros((0, 3))
    wov = np.concatenate(wov) if wov else np.zeros(0)
    fnw = law.hertz_force(Esw, law.effective_radius(r[parts]), wov)
    ftw = np.zeros((len(parts), 3))
    xiw = np.zeros((len(parts), 3))
    if tangential and tangential.get("wall"):
        tw = tangential["wall"]
        for k, (p, w) in enumerate(zip(parts, widx, strict=True)):
            if (p, w) in tw:
                xiw[k], ftw[k] = tw[(p, w)]
    slidew = (np.linalg.norm(ftw, axis=1) >= muw * fnw * (1 - 1e-9)) & (np.linalg.norm(ftw, axis=1) > 0)
    wc = WallContacts(parts, widx, wn, wov, fnw, ftw, xiw, slidew)
    return pc, wc
