"""Diagnostics of a packing: packing fraction, coordination, rattlers, static wall stresses,
and its acoustic scales (contact frequencies, top normal mode)."""

from __future__ import annotations

import math

import numpy as np


def _footprint(packing):
    g = packing.geometry
    if g.get("kind") == "cup":
        return math.pi * g["radius"] ** 2
    if g.get("kind") == "box":
        return g["lx"] * g["ly"]
    raise ValueError("packing geometry has no footprint (kind must be 'cup' or 'box')")


def fraction_profile(packing, bin_width=None):
    """Solid fraction φ(z) in horizontal slabs (exact sphere–slab volumes): (z centres, φ)."""
    x, r = packing.positions, packing.radii
    area = _footprint(packing)
    w = bin_width or 0.25 * r.mean()
    top = float(np.max(x[:, 2] + r))
    edges = np.arange(0.0, top + w, w)

    def below(h):  # volume of each sphere below height h
        u = np.clip(h - (x[:, 2] - r), 0.0, 2 * r)
        return math.pi * u**2 * (3 * r - u) / 3

    cum = np.array([below(e).sum() for e in edges])
    phi = np.diff(cum) / (area * w)
    return 0.5 * (edges[1:] + edges[:-1]), phi


def surface_height(packing):
    """Height of the free surface: where φ(z) falls below half its bulk value."""
    z, phi = fraction_profile(packing)
    bulk = np.median(phi[: max(1, len(phi) // 2)])
    above = np.nonzero(phi >= 0.5 * bulk)[0]
    return float(z[above[-1]]) if len(above) else float(z[-1])


def packing_fraction(packing, margin=2.0):
    """Bulk solid fraction between `margin` mean diameters above the floor and below the
    surface (the whole cross-section, so the wall layer counts as in a real cup)."""
    d = 2 * packing.radii.mean()
    h = surface_height(packing)
    z, phi = fraction_profile(packing)
    sel = (z > margin * d) & (z < h - margin * d)
    if not np.any(sel):
        sel = z < h
    return float(phi[sel].mean())


def stress_tensor(packing, volume):
    """Mean stress of the grains in `volume` (m³), Pa, compression positive (Love–Weber):
    σ = (1/V) Σ_c f_c ⊗ l_c over pair contacts (force on j, branch x_j − x_i) and wall
    contacts (force on the grain, lever x_p − contact point); symmetric part. Its trace/3 is
    the pressure p of a packing without body forces (§`sec:simulations`)."""
    if not volume > 0:
        raise ValueError(f"`volume` must be positive, got {volume!r}")
    pc, wc = packing.contacts, packing.wall_contacts
    x, r = packing.positions, packing.radii
    fp = pc.normal_force[:, None] * pc.normals + pc.tangential_force
    lp = x[pc.pairs[:, 1]] - x[pc.pairs[:, 0]]
    fw = wc.normal_force[:, None] * wc.normals + wc.tangential_force
    lw = (r[wc.particle] - 0.5 * wc.overlaps)[:, None] * wc.normals
    s = (fp.T @ lp + fw.T @ lw) / volume
    return 0.5 * (s + s.T)


def contact_counts(packing, force_floor=1e-6):
    """Number of load-bearing contacts (pairs and walls) of each grain: normal force above
    `force_floor` × the mean contact force."""
    pc, wc = packing.contacts, packing.wall_contacts
    allf = np.concatenate([pc.normal_force, wc.normal_force])
    mean = allf.mean() if len(allf) else 0.0
    n = np.zeros(len(packing), np.int64)
    ok = pc.normal_force > force_floor * mean
    np.add.at(n, pc.pairs[ok, 0], 1)
    np.add.at(n, pc.pairs[ok, 1], 1)
    okw = wc.normal_force > force_floor * mean
    np.add.at(n, wc.particle[okw], 1)
    return n


def diagnostics(packing, min_contacts=2):
    """Summary of a static packing.

    Returns a dict: ``packing_fraction``, ``surface_height`` (m), ``coordination`` (mean
    contacts per non-rattler, walls included), ``coordination_all``, ``rattler_fraction``
    (grains with fewer than `min_contacts` load-bearing contacts), ``weight`` (N),
    ``wall_force_z`` (N, by kind), ``side_share`` (fraction of the weight carried by the side
    walls: the static Janssen effect), ``force_balance`` ((Σ wall forces_z + weight)/weight).
    """
    n = contact_counts(packing)
    ratt = n < min_contacts
    W = float(-packing.total_mass * packing.gravity[2])
    wf = packing.wall_forces()
    fz = {k: float(-v[2]) for k, v in wf.items()}
    total = sum(fz.values())
    return {
        "n_particles": len(packing),
        "packing_fraction": packing_fraction(packing),
        "surface_height": surface_height(packing),
        "coordination": float(n[~ratt].mean()) if np.any(~ratt) else 0.0,
        "coordination_all": float(n.mean()),
        "rattler_fraction": float(ratt.mean()),
        "weight": W,
        "wall_force_z": fz,
        "side_share": fz.get("side", 0.0) / W if W else float("nan"),
        "force_balance": (total - W) / W if W else float("nan"),
    }


def contact_scales(packing, beta):
    """Medians over grain pairs (Hz) of f_n = √(k_n/m), f_ev = k_n/η_n (damping overtakes
    stiffness, Eq. `fdep`) and f_x = 2η_n/m (the skin depth reaches the grain size, Eq.
    `onerow`), for local damping η_n = β√(m* k_n)."""
    from analysis.contacts import effective_radius, effective_young, hertz_tangent_stiffness

    mat = packing.material
    E = effective_young(mat["young"], mat["poisson"])
    c = packing.contacts
    i, j = c.pairs.T
    kn = hertz_tangent_stiffness(c.overlaps, E, effective_radius(packing.radii[i],
                                                                 packing.radii[j]))
    m = packing.masses
    eta = beta * np.sqrt(m[i] * m[j] / (m[i] + m[j]) * kn)
    two_pi = 2 * np.pi
    f_n = np.median(np.sqrt(kn / m[i])) / two_pi
    f_ev = np.median(kn / eta) / two_pi if beta > 0 else np.inf
    f_x = np.median(2 * eta / m[i]) / two_pi
    return float(f_n), float(f_ev), float(f_x)


def top_mode_hz(packing):
    """Highest normal-mode frequency of the undamped linearised packing (Hz): above it no wave
    enters the packing (`simulators.dem.response`)."""
    import scipy.sparse.linalg as spla

    from simulators.dem.response import linear_response

    s = linear_response(packing, damping="none")
    lam = spla.eigsh(s.K0, k=1, M=s.M, which="LA", return_eigenvectors=False, tol=1e-4)[0]
    return float(np.sqrt(lam) / (2 * np.pi))
