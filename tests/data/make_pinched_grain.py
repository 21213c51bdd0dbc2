"""Make ``tests/data/pinched_grain.h5``: a grain pinched between a neighbour above and one
below, off balance about the line through its two contact points (run from the project root;
about a minute).

Where it comes from: the poured default cup of seed 2 (`cup_scene(5000, seed=2)`), prepared
as numba-8 did with the gravity cycle's steps at 2 crossing times (`relax`'s
``mobilise_crossings=2``, numba-10's default) and `static._fall_alone` capped at 40 k steps
(numba-8's cap): stopped after `stiffen_exact` and one round of the final minimisation
(1 000 steps), where grain 1440 (the simulation's order) sits on two contacts of ≈ 25
weights each, 6.8e-4 of m g r off balance, and the whole packing then crawled 145 k steps
before it was static. Kept: every grain within 4 diameters of it (268), their contacts among
themselves with their Mindlin springs, and the walls; the pinched grain is grain 0 of the
file. `tests/dem/test_static.py` lets it fall alone.
"""

import functools
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

import simulators.dem.protocols as P  # noqa: E402
import simulators.dem.static as S  # noqa: E402
from simulators.dem import cup_scene  # noqa: E402
from simulators.dem.packing import Packing, PairContacts, WallContacts  # noqa: E402

GRAIN = 1440


class _Stiffened(Exception):
    pass


def stiffened_state(seed=2):
    """The simulation after `stiffen_exact` and one round of the final minimisation."""
    scene = cup_scene(5000, seed=seed)
    fall = S._fall_alone
    S._fall_alone = functools.partial(fall, max_steps=40_000)
    stiffen = P.stiffen_exact
    held = {}

    def stop_after(sim, *a, **k):
        out = stiffen(sim, *a, **k)
        S.settle_static(sim, tol=0.5 * P.C.STATIC_FORCE, newton_start=1e-3, rounds=1,
                        method="local", balance=True,
                        max_steps=P._steps(sim, 200 * P._crossing_time(sim, scene)))
        held["sim"] = sim
        raise _Stiffened(out)

    P.stiffen_exact = stop_after
    try:
        P.prepare(scene, "pour", cache=False, relax_mobilise_crossings=2)
    except _Stiffened:
        pass
    finally:
        P.stiffen_exact, S._fall_alone = stiffen, fall
    return held["sim"]


def neighbourhood(sim, g, diameters=4.0):
    """Grain g (first) and every grain within `diameters` of it, with their contacts."""
    pk = sim.to_packing(original_order=False)
    d = np.linalg.norm(pk.positions - pk.positions[g], axis=1)
    keep = np.flatnonzero(d < diameters * 2 * pk.radii[g])
    keep = np.concatenate([[g], keep[keep != g]])
    where = np.full(len(d), -1)
    where[keep] = np.arange(len(keep))
    pc, wc = pk.contacts, pk.wall_contacts
    m = (where[pc.pairs[:, 0]] >= 0) & (where[pc.pairs[:, 1]] >= 0)
    mw = where[wc.particle] >= 0
    pairs = PairContacts(where[pc.pairs[m]], pc.normals[m], pc.overlaps[m], pc.normal_force[m],
                         pc.tangential_force[m], pc.tangential_spring[m], pc.sliding[m])
    walls = WallContacts(where[wc.particle[mw]], wc.wall[mw], wc.normals[mw], wc.overlaps[mw],
                         wc.normal_force[mw], wc.tangential_force[mw],
                         wc.tangential_spring[mw], wc.sliding[mw])
    geo = dict(pk.geometry, walls=sim.current_walls())
    return Packing(pk.positions[keep], pk.radii[keep], pk.masses[keep], pk.inertia[keep], pairs,
                   walls, pk.wall_names, pk.wall_kinds, dict(pk.material),
                   dict(pk.wall_material), pk.gravity, geo,
                   {"made_by": "tests/data/make_pinched_grain.py", "grain": GRAIN})


if __name__ == "__main__":
    sim = stiffened_state()
    sim.material["rolling_friction"] = sim.wall_material["rolling_friction"] = 0.0
    res = S._grain_residuals(sim, *sim.static_forces())
    print(f"grain {GRAIN}: residual {res[GRAIN]:.4e} of its weight (the largest: grain "
          f"{int(np.argmax(res))}, {res.max():.4e})")
    sub = neighbourhood(sim, GRAIN)
    sub.save(HERE / "pinched_grain.h5")
    print(f"tests/data/pinched_grain.h5: {len(sub)} grains, {len(sub.contacts)} contacts")
