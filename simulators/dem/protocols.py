"""Preparation protocols (paper §`sec:samphand`), scaled in time, and `prepare` with caching.

`prepare(scene, protocol="pour", **schedule)` pours the grains and lets them settle, then
applies the further protocols named (``"tap"``, ``"vibrate"``, ``"compact"``, ``"pressure"``
— the paper's MD preparation, `confine` — or a sequence such as ``("vibrate", "tap")``), and
returns the static `Packing`. Results are cached by a hash
of the scene, protocol, schedule and engine version (`simulators.dem.config.cache_dir`).

Time scaling. The paper's schedules last minutes (2 min per vibration step; 1000 stress cycles
at 0.25 Hz); a DEM step is ≈ 0.1 µs. Every protocol therefore runs at a softened stiffness
(``soft``, Young's moduli × 1e-3 by default, timestep × 1e-3^{-1/2}) with its durations given
in simulation seconds, a few cycles per step instead of hundreds, and the drive frequency
scaled by soft^{1/3} (the packing's resonances scale so at a fixed stress) so that the
drive-to-resonance ratio of the real cup is kept; accelerations and stresses are the paper's.
The final state is always taken to rest at the true stiffness (`relax`: minimised soft,
stiffened quasi-statically, then FIRE-type minimisation and Newton) until it meets the static
criterion of `simulators.dem.static` (recorded as ``provenance["static"]``); `prepare`
raises `NotStaticError` naming the number that missed otherwise.

The engine interface: any object with ``name`` and ``prepare(scene, protocol, **schedule)
-> Packing`` (`Engine`); the default is this module's numba engine (`NumbaEngine`). An
external engine (LAMMPS for packings beyond one machine) implements the same method, e.g. by
writing a data file, running ``lmp`` and reading back with `simulators.dem.read_lammps_data`.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import time
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from simulators.dem import config as C
from simulators.dem import contact_law as law
from simulators.dem.detect import overlapping_pairs, plane, wall_gap
from simulators.dem.diagnostics import stress_tensor
from simulators.dem.engine import Simulation
from simulators.dem.packing import Packing
from simulators.dem.sparse_lu import factor, grain_ordering
from simulators.dem.static import finish, settle_static

ENGINE_VERSION = "numba-10"  # 2: taken to the static criterion; 3: quasi-static relax, raises;
# 4: density-scaled minimisers; wall friction mobilised, static at the soft moduli, then
# stiffened exactly (`stiffen_exact`); pour settles 20 crossing times; 5: pour at 0.3 T_R,
# stiffen_exact's penalty form, the step loop's sweeps reordered (forces summed in another
# order); on ≥ 2 threads (`config.THREADS`) the parallel loop, whose packings differ by
# round-off, cached under their own key (`_key`); 6: `settle_static` balances the last few
# grains alone (`static.balance_grains`), Newton only when a round stalls; 7: a grain whose
# residual keeps growing (leaving an unstable perch) is let fall alone, its neighbours held
# (`static._fall_alone`); the parallel loop cut into slabs of grains (its key "-slabs"; one
# thread's steps unchanged bit for bit); 8: `relax` mobilises the wall friction without a soft
# minimisation before (the gravity cycle undid it); its minimisations aim at half the static
# criterion (0.1 before); 10 (9 was a trial that did not land): the gravity cycle's steps
# 2 crossing times each (3 before; `relax`'s ``mobilise_crossings``), a grain let fall alone
# for up to 400 k steps (40 k before)
PROTOCOLS = ("pour", "tap", "vibrate", "compact", "pressure")
# the pour's time step in Rayleigh times (`pour`; the engine's default is `config.DT_FRACTION`)
POUR_DT_FRACTION = 0.3


# ------------------------------------------------------------------ helpers
def _lattice(scene, rng, spacing_factor=1.3, jitter=0.1):
    """Initial loose lattice (spacing `spacing_factor` diameters, each grain displaced at
    random by up to ± `jitter` spacings along each axis) filling the container upward: a rain
    of grains that arrive one by one rather than a block."""
    r = scene.radii
    s = 2 * r.max() * spacing_factor
    g = scene.geometry
    if g["kind"] == "cup":
        R = g["radius"]
        k = np.arange(-int(R / s) - 1, int(R / s) + 2)
        X, Y = np.meshgrid(k * s, k * s)
    else:
        X, Y = np.meshgrid(np.arange(r.max() * 1.05, g["lx"] - r.max() * 1.05 + 1e-15, s),
                           np.arange(r.max() * 1.05, g["ly"] - r.max() * 1.05 + 1e-15, s))
    xy = np.column_stack([X.ravel(), Y.ravel()])
    xy = xy[scene.inside(xy, (1.05 + jitter * 2 * spacing_factor) * r.max())]
    if len(xy) == 0:
        raise ValueError("the container is too narrow for the grains")
    n = scene.n_particles
    layers = int(math.ceil(n / len(xy)))
    z0 = r.max() * (1.05 + jitter * 2 * spacing_factor)
    pts = np.concatenate([np.column_stack([xy, np.full(len(xy), z0 + k * s)])
                          for k in range(layers)])[:n]
    pts += rng.uniform(-jitter, jitter, (n, 3)) * s
    return pts


def _scene_sim(scene, soft, restitution, drag):
    rng = np.random.default_rng([scene.seed, 2])
    x = _lattice(scene, rng)
    v = rng.normal(0.0, 0.02, (len(x), 3))
    return Simulation(x, scene.radii, scene.material, scene.wall_material, scene.walls,
                      gravity=scene.gravity, damping={"restitution": restitution},
                      global_damping=drag, stiffness_scale=soft, velocities=v)


class _Settled:
    """Callback: stop when kinetic energy and unbalanced force fall below thresholds."""

    def __init__(self, sim, ke, force, min_steps=0):
        g = float(np.linalg.norm(sim.gravity)) or 9.81
        self.scale = float(np.sum(sim.m) * g * 2 * sim.r.mean())
        self.ke, self.force, self.min_steps = ke, force, min_steps
        self.start = sim.steps
        self.history = []

    def __call__(self, sim):
        kr = sim.kinetic_energy / self.scale
        fr = sim.unbalanced_force_ratio
        self.history.append((sim.steps, kr, fr))
        return sim.steps - self.start >= self.min_steps and kr < self.ke and fr < self.force


def _progress_bar(progress, total, desc):
    if progress is True:
        from tqdm.auto import tqdm

        return tqdm(total=total, desc=desc, unit="step", leave=False)
    return progress if progress else None


def _steps(sim, seconds):
    return max(1, int(math.ceil(seconds / sim.dt)))


def _set_damping(sim, restitution, drag):
    sim.beta = law.damping_from_restitution(restitution)
    sim.beta_w = sim.beta
    sim.global_damping = float(drag)


def _crossing_time(sim, scene):
    """A rough time for a sound wave to cross the fill at the current stiffness (s)."""
    h = scene.geometry.get("fill_height", scene.geometry.get("lx", 0.01))
    rho = sim.material["density"]
    # Hertz: K ~ E* (σ/E*)^{1/3}, σ ~ ρ g h / 2
    Es = sim.E_star
    sig = 0.3 * rho * 9.81 * h
    K = Es ** (2 / 3) * sig ** (1 / 3)
    return h / math.sqrt(K / (0.6 * rho))


# ------------------------------------------------------------------ stages
def settle(sim, scene, *, settle_ke=C.SETTLE_KE, settle_force=C.SETTLE_FORCE, max_time=None,
           chunk=None, progress=None):
    """Run until static (criteria in the module docstring) or `max_time` (s, default 600
    sound-crossing times); return info."""
    tc = _crossing_time(sim, scene)
    max_time = 600 * tc if max_time is None else max_time
    nmax = _steps(sim, max_time)
    chunk = chunk or max(200, min(5000, _steps(sim, 2 * tc)))
    cb = _Settled(sim, settle_ke, settle_force, min_steps=min(nmax, 5 * chunk))
    done = sim.run(nmax, chunk=chunk, callback=cb, progress=progress)
    last = cb.history[-1] if cb.history else (sim.steps, np.nan, np.nan)
    return {"steps": int(done), "settled": bool(done < nmax or cb(sim)),
            "kinetic_energy_ratio": float(last[1]), "unbalanced_force_ratio": float(last[2])}


def _scale_load(sim, gravity, stiffness):
    """Set gravity and the stiffness scale, moving the static state with them (`relax`).

    Hertz–Mindlin forces are homogeneous: F_n ∝ E δ^{3/2} and F_t = −k_t ξ ∝ E δ^{1/2} ξ, so a
    packing at rest under g at moduli E is at rest under g' at E' with every overlap δ and
    every Mindlin spring ξ scaled by s = ((g'/g)/(E'/E))^{2/3}. The springs are set to s ξ
    here; the overlaps follow as the grains settle. Without it the tangential forces fall as
    √δ while the normal ones follow the load (at g × 0.05 the ratio F_t/F_n grows 7-fold and
    the contacts slide)."""
    g_old = float(np.linalg.norm(sim.gravity))
    g_new = float(np.linalg.norm(gravity))
    e_old = sim.stiffness_scale
    sim.set_stiffness(stiffness)                 # ξ × e_old/e_new: F_t continuous at fixed δ
    s = ((g_new / g_old) / (stiffness / e_old)) ** (2 / 3) if g_old > 0 else 1.0
    f = s * stiffness / e_old
    sim.hist *= f
    sim.whist *= f
    sim.gravity = np.asarray(gravity, float).copy()


def _contact_overlaps(sim, pairs, wall_p, wall_q):
    """Overlaps and unit normals (pairs i → j; walls into the grain) of the given contacts at
    the simulation's current positions."""
    x, r = sim.x, sim.r
    d = x[pairs[:, 1]] - x[pairs[:, 0]]
    dist = np.linalg.norm(d, axis=1)
    ov = np.empty(len(pairs) + len(wall_p))
    nrm = np.empty((len(ov), 3))
    ov[:len(pairs)] = r[pairs[:, 0]] + r[pairs[:, 1]] - dist
    nrm[:len(pairs)] = d / dist[:, None]
    walls = sim.current_walls()
    for q in np.unique(wall_q):
        k = np.nonzero(wall_q == q)[0]
        gap, n = wall_gap(walls[q], x[wall_p[k]])
        ov[len(pairs) + k] = r[wall_p[k]] - gap
        nrm[len(pairs) + k] = n
    return ov, nrm


def _new_contacts(sim, x_orig, pairs, wall_p, wall_q):
    """Pairs and wall contacts overlapping at the current positions that are not among the
    given ones, with their overlaps at `x_orig` (negative: gaps)."""
    have = set(map(tuple, pairs.tolist()))
    pp = overlapping_pairs(sim.x, sim.r)[0]
    newp = np.array([p for p in pp.tolist() if tuple(p) not in have], np.int64).reshape(-1, 2)
    d = x_orig[newp[:, 1]] - x_orig[newp[:, 0]]
    ovp = sim.r[newp[:, 0]] + sim.r[newp[:, 1]] - np.linalg.norm(d, axis=1)
    haw = set(zip(wall_p.tolist(), wall_q.tolist(), strict=True))
    wp, wq, ovw = [], [], []
    for q, wl in enumerate(sim.current_walls()):
        gap, _ = wall_gap(wl, sim.x)
        gap0, _ = wall_gap(wl, x_orig)
        for p in np.nonzero(sim.r - gap > 0)[0].tolist():
            if (p, q) not in haw:
                wp.append(p)
                wq.append(q)
                ovw.append(sim.r[p] - gap0[p])
    return newp, np.array(wp, np.int64), np.array(wq, np.int64), ovp, np.array(ovw)


def _least_motion(L, A, b, n, r_min, perm):
    """The displacement (3n) of `stiffen_exact`'s step, min uᵀLu subject to A u = b: the
    penalty form (L + εI + AᵀA/δ) u = Aᵀb/δ (δ = 1e-6: the constraints met to ~δ relative,
    the rest left to the next iteration), symmetric positive definite, factorised by SuperLU
    in the nested-dissection order `perm` of the grains' DOFs (`sparse_lu.factor`; measured on
    a default 5 000-grain cup stiffened × 1000: the whole `stiffen_exact` 1.4 s CPU, against
    25 s with three 8 s KKT solves in SuperLU's own order); it is also the least-squares compromise where the constraints are dependent (a
    dense, hyperstatic network after compaction). Where its move is not small, the KKT system
    [[L, Aᵀ], [A, 0]]; None if neither gives one."""
    def small(u):
        return u is not None and np.all(np.isfinite(u)) and np.max(np.abs(u)) < r_min

    delta = 1e-6
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", spla.MatrixRankWarning)
        try:
            Kp = (L + 1e-6 * sp.identity(3 * n) + (A.T @ A) / delta).tocsr()
            u = factor(Kp, perm).solve(A.T @ b / delta)
        except (RuntimeError, ValueError):
            u = None
        if small(u):
            return u
        K = sp.bmat([[L + 1e-9 * sp.identity(3 * n), A.T], [A, None]], format="csc")
        try:
            u = spla.spsolve(K, np.concatenate([np.zeros(3 * n), b]))[:3 * n]
        except (RuntimeError, ValueError):
            u = None
    return u if small(u) else None


def stiffen_exact(sim, stiffness=1.0, iterations=8):
    """Stiffen a static packing to `stiffness` in one step, exactly (`relax`).

    Hertz–Mindlin is homogeneous (`_scale_load`): the packing at rest at moduli E is at rest at
    E' under the same gravity with every overlap δ and Mindlin spring ξ × s = (E/E')^{2/3} and
    every contact force unchanged. The springs are scaled; the grains are moved to the new
    overlaps by the least-norm displacement u with n_c·(u_j − u_i) = δ_c − s δ_c for every
    contact c (walls: n_c·u_p), solved on the contact network (A u = b, u = Aᵀ(AAᵀ)⁻¹b) and
    iterated on the exact overlaps; a pair (or wall) that the move brings into contact is held
    at its gap from then on. No grain slides, so no contact — the wall contacts' friction
    included — is reversed, as stiffening by dynamics does (the packing expands as its
    overlaps shrink). The forces keep their magnitudes, not their directions: near
    isostaticity the least sideways motion to overlaps 100 × smaller is far from affine, and
    the normals turn (the default 5 000-grain cup: 1.4e-3 rad median, 8e-3 at most, leaving
    it 0.57 weights off balance; the exact KKT solve gives the same), which the minimisation
    after it removes. Returns the largest overlap error left relative to the new overlaps."""
    pk = sim.to_packing(original_order=False)
    pc, wc = pk.contacts, pk.wall_contacts
    pairs = np.asarray(pc.pairs, np.int64).reshape(-1, 2)
    wall_p = np.asarray(wc.particle, np.int64)
    wall_q = np.asarray(wc.wall, np.int64)
    s = (sim.stiffness_scale / stiffness) ** (2 / 3)
    ov0, _ = _contact_overlaps(sim, pairs, wall_p, wall_q)
    scale = float(np.median(ov0)) if len(ov0) else 1.0
    tp, tw = s * ov0[:len(pairs)], s * ov0[len(pairs):]
    x_orig = sim.x.copy()
    _scale_load(sim, sim.gravity.copy(), stiffness)
    n = len(sim.r)
    perm = (3 * grain_ordering(pairs, sim.x)[:, None] + np.arange(3)).ravel()
    err = 0.0
    for it in range(iterations + 1):
        newp, wp, wq, ovp, ovw = _new_contacts(sim, x_orig, pairs, wall_p, wall_q)
        if len(newp) or len(wp):
            pairs = np.concatenate([pairs, newp])
            tp = np.concatenate([tp, ovp])
            wall_p, wall_q = np.concatenate([wall_p, wp]), np.concatenate([wall_q, wq])
            tw = np.concatenate([tw, ovw])
        target = np.concatenate([tp, tw])
        ov, nrm = _contact_overlaps(sim, pairs, wall_p, wall_q)
        b = ov - target
        err = float(np.max(np.abs(b)) / (s * scale)) if len(b) else 0.0
        if (err < 1e-6 and not len(newp) and not len(wp)) or it == iterations:
            break
        m_pair = len(pairs)
        rows = np.arange(len(b))
        xyz = np.tile([0, 1, 2], m_pair)
        vals = np.concatenate([nrm[:m_pair].ravel(), -nrm[:m_pair].ravel(), nrm[m_pair:].ravel()])
        r_ = np.concatenate([np.repeat(rows[:m_pair], 3), np.repeat(rows[:m_pair], 3),
                             np.repeat(rows[m_pair:], 3)])
        cols = np.concatenate([3 * np.repeat(pairs[:, 1], 3) + xyz,
                               3 * np.repeat(pairs[:, 0], 3) + xyz,
                               3 * np.repeat(wall_p, 3) + np.tile([0, 1, 2], len(wall_p))])
        A = sp.csr_matrix((vals, (r_, cols)), shape=(len(b), 3 * n))
        # least tangential relative motion: Σ_c |(I − n nᵀ)(u_j − u_i)|² (the normals, hence
        # the force directions, turn by it), subject to A u = b (KKT system)
        P = np.eye(3)[None] - nrm[:m_pair, :, None] * nrm[:m_pair, None, :]
        ii, jj = pairs[:, 0], pairs[:, 1]
        bi = (3 * ii[:, None, None] + np.arange(3)[None, :, None]) * np.ones((1, 1, 3), int)
        bj = (3 * jj[:, None, None] + np.arange(3)[None, :, None]) * np.ones((1, 1, 3), int)
        ci = np.transpose(bi, (0, 2, 1))
        cj = np.transpose(bj, (0, 2, 1))
        L = sp.csr_matrix((np.concatenate([P.ravel(), P.ravel(), -P.ravel(), -P.ravel()]),
                           (np.concatenate([bi.ravel(), bj.ravel(), bi.ravel(), bj.ravel()]),
                            np.concatenate([ci.ravel(), cj.ravel(), cj.ravel(), ci.ravel()]))),
                          shape=(3 * n, 3 * n))
        u = _least_motion(L, A, b, n, float(np.min(sim.r)), perm)
        if u is None:
            break                    # the minimisation that follows takes it from here
        sim.x += u.reshape(n, 3)
    sim._build()                     # neighbour list at the new positions, springs remapped
    return err


def _gravity_cycle(sim, low_gravity, steps, minimise, tol, crossings, up_steps=None,
                   stiffness=None):
    """Walls frictionless, gravity lowered to `low_gravity` × g in `steps` geometric steps
    (`_scale_load`) while the moduli go geometrically from the current scale to `stiffness`
    (default: kept), the wall friction back with its springs from zero, and gravity raised
    back to g in `up_steps` (default `steps`) steps at `stiffness`, each step minimised
    (`relax`). The column then last moved down along the walls, compressed monotonically as
    when it was filled, and the wall friction holds part of its weight (the Janssen effect).
    Returns the steps taken."""
    g0 = sim.gravity.copy()
    e0 = sim.stiffness_scale
    e1 = e0 if stiffness is None else stiffness
    mu_w = sim.wall_material["friction"]
    sim.wall_material["friction"] = 0.0
    sim.whist[:] = 0.0
    done = 0
    for k in range(1, steps + 1):
        u = k / steps
        _scale_load(sim, g0 * low_gravity ** u, e0 if e1 == e0 else e0 ** (1 - u) * e1 ** u)
        done += minimise(tol, crossings)["steps"]
    sim.wall_material["friction"] = mu_w
    sim.whist[:] = 0.0
    up = steps if up_steps is None else up_steps
    for k in range(1, up + 1):
        _scale_load(sim, g0 * low_gravity ** (1 - k / up), e1)
        done += minimise(tol, crossings)["steps"]
    sim.gravity = g0.copy()
    return done


def relax(sim, scene, *, low_gravity=0.05, stiffen_steps=10, ramp_steps=5, step_tol=1e-2,
          step_crossings=3, mobilise_crossings=2, restitution=None,
          soft_tol=0.5 * C.STATIC_FORCE, static_crossings=200,
          static_rounds=20, static_tol=0.5 * C.STATIC_FORCE, method="local", newton_start=1e-3,
          exact=True, soft_rounds=20, mobilise=5, progress=None):
    """Take the packing to rest at the true stiffness (`simulators.dem.static`).

    A packing near jamming is far easier to bring to rest soft than stiff (its slowest modes
    are ∝ √(δ/d) times its fastest, and a step at moduli × 1e-3 covers ≈ 10 × the time of one
    at the true moduli: the grains that must still roll or settle get there in fewer steps).
    So, with ``exact`` (the default):

    1. at the soft moduli, mobilise the wall friction (`_gravity_cycle`, `mobilise` steps down
       to `low_gravity` × g with frictionless walls and back up with friction, each minimised
       (`settle_static`, `method`) to `step_tol`, at most `mobilise_crossings` crossing times:
       the Janssen effect; each step ends on that budget, 0.4–8 weights off balance, so the
       budget is what sets the cycle's cost: 2 crossing times (3 until numba-10) took the
       poured default cup of seeds 0–5 49.4 k steps on average against 54.0 k (seed 0:
       47.7 k against 60.4 k), static alike, side shares 0.290–0.298 against 0.280–0.298,
       f_g 1 873.8 ± 14.0 Hz against 1 877.0 ± 15.6 Hz (README, "Preparation"); without it
       the wall friction is whatever the settling left, on the poured 1 500-grain cup a side
       share of −0.005 against +0.30, and −0.07 on the default 5 000-grain cup); then
       minimise to `soft_tol` × each grain's weight (at most `soft_rounds` rounds): static
       there. (Until numba-8 a minimisation to 1e-3 of a weight came first; the cycle's
       first step, gravity lowered, undoes it: without it the poured
       1 500-grain cups of seeds 0–5 took 217 k steps in all against 272 k, their side shares
       0.26–0.30 as before);
    2. stiffen it to the true moduli in one exact step (`stiffen_exact`: every overlap and
       Mindlin spring × s = soft^{2/3}, every contact force's magnitude kept, no contact
       slides);
    3. minimise to `static_tol` × the weight what the move left (`settle_static`: at most
       `static_rounds` rounds of `static_crossings` crossing times' worth of steps, Newton
       from `newton_start`).

    Measured (CPU, relax alone, the same poured 1 500-grain cup, μ = 0.5, seed 3): 116 s
    stiffened by 30 + 15 dynamic steps, 31 s so (20 s without the gravity cycle); its final
    minimisation 359 k → 34 k steps. The packings keep the soft network (4.45 contacts per
    grain, against 4.25 stiffened by dynamics: contacts at the smallest forces open then).
    Both minimisations aim at half the static criterion (`soft_tol`, `static_tol`; 0.1 of it
    before numba-8): the default 5 000-grain cup of seeds 0–2 then took 162.7 k steps in all
    against 183.7 k (the final stiff round of seed 0, two grains of three contacts leaning on
    each other, 18 k → 1 k), the 1 500-grain cups of seeds 0–5 209.8 k against 217.3 k.

    ``exact=False`` (and any frictionless packing) stiffens by dynamics instead,
    quasi-statically: expanding against frictional walls reverses the wall friction or wedges
    the packing, so after a minimisation at the soft moduli to 1e-3 of a weight the walls are
    made frictionless and, together, gravity is lowered to `low_gravity` × g and the moduli
    raised in `stiffen_steps` geometric steps, the Mindlin
    springs scaled with the overlaps (`_scale_load`), each step minimised to `step_tol` × the
    weight (at most `step_crossings` sound-crossing times' worth of steps); then the wall
    friction comes back (springs from zero) and gravity is raised back to g in `ramp_steps`
    steps, minimised likewise (the column compresses monotonically, as when it was filled,
    mobilising the wall friction: the Janssen effect); then step 3. Its steps end on their
    step budget, not on `step_tol` (the largest imbalance stays ~ a weight), and 10 + 5 steps
    left the final minimisation no longer than 30 + 15 did. A single dynamic jump instead
    (gravity × 0.05 and E × 10 at once) set every contact at 200 times the force its load
    needs: the packing exploded (a poured 300-grain box went from 4.1 to 1.8 contacts per
    grain, a third of its grains without any) and took 10⁵–10⁶ steps to collapse again.
    """
    if stiffen_steps < 1 or ramp_steps < 1 or not 0 < low_gravity <= 1:
        raise ValueError("relax: need stiffen_steps ≥ 1, ramp_steps ≥ 1 and 0 < low_gravity ≤ 1")
    e = scene.damping.get("restitution", C.RESTITUTION) if restitution is None else restitution
    _set_damping(sim, e, 0.0)
    info = []

    def minimise(tol, crossings, rounds=1, start=1e-3, balance=False):
        return settle_static(sim, tol=tol, newton_start=max(tol, start), rounds=rounds,
                             method=method, balance=balance,
                             max_steps=_steps(sim, crossings * _crossing_time(sim, scene)),
                             progress=progress)

    # the exact step needs the tangential springs: a frictionless packing has none, and its
    # contact constraints are dependent (near-isostatic, more contacts than its network can
    # satisfy independently: the move's KKT system is singular, seen on a 300-grain cup), so
    # it is stiffened stepwise
    if exact and sim.material.get("friction", 0.0) > 0:
        if mobilise:
            info.append({"mobilise_steps": _gravity_cycle(sim, low_gravity, mobilise, minimise,
                                                          step_tol, mobilise_crossings)})
        info.append({"soft_static": minimise(soft_tol, static_crossings, soft_rounds,
                                             balance=True)})
        info.append({"stiffen_exact": stiffen_exact(sim, 1.0)})
        info.append(minimise(static_tol, static_crossings, static_rounds, newton_start,
                             balance=True))
        return info
    info.append({"soft": minimise(max(soft_tol, 1e-3), static_crossings)})
    steps = _gravity_cycle(sim, low_gravity, stiffen_steps, minimise, step_tol, step_crossings,
                           up_steps=ramp_steps, stiffness=1.0)
    info.append({"stiffen_and_ramp_steps": steps})
    info.append(minimise(static_tol, static_crossings, static_rounds, newton_start,
                         balance=True))
    return info


def pour(sim, scene, *, soft=1e-3, prep_restitution=0.3, prep_drag=None, settle_crossings=20,
         dt_fraction=POUR_DT_FRACTION, progress=None):
    """Pour: grains start on a loose jittered lattice (random small velocities) and fall into
    the container at the softened stiffness with strong contact damping (restitution
    `prep_restitution`) and a weak drag `prep_drag` (1/s, default 0.01/crossing time) until
    every grain has landed, then settle with a stronger drag (0.5/crossing time).

    The steps are `dt_fraction` × the Rayleigh time (the simulation's own fraction restored
    after): an impact at 1.5 m/s lasts ≈ 14 steps of 0.15 T_R at the soft moduli (Hertz, ω dt
    = 0.23 at its largest overlap), 7 of 0.3 T_R, still far inside the leapfrog's ω dt < 2,
    and the poured grains are damped to restitution 0.3 anyway."""
    frac = sim.dt_fraction
    sim.dt_fraction = dt_fraction
    sim.set_stiffness(soft)
    try:
        return _pour(sim, scene, prep_restitution, prep_drag, settle_crossings, progress)
    finally:
        sim.dt_fraction = frac
        sim.set_stiffness(sim.stiffness_scale)


def _pour(sim, scene, prep_restitution, prep_drag, settle_crossings, progress):
    drag = 0.01 / _crossing_time(sim, scene) if prep_drag is None else prep_drag
    _set_damping(sim, prep_restitution, drag)
    h0 = float(np.max(sim.x[:, 2]))
    fall = math.sqrt(2 * h0 / 9.81)
    vland = 0.05 * math.sqrt(2 * 9.81 * h0)
    start = sim.steps
    nfall = _steps(sim, fall)

    def landed(s):
        return s.steps - start >= nfall and s.diag[4] < vland

    sim.run(4 * nfall, chunk=max(1, nfall // 10), progress=progress, resort_every=2,
            callback=landed)
    _set_damping(sim, prep_restitution, 0.5 / _crossing_time(sim, scene))
    return settle(sim, scene, settle_ke=1e-6, settle_force=1e-1,
                  max_time=settle_crossings * _crossing_time(sim, scene), progress=progress)


class AccelerationMotion:
    """Prescribed container motion along z from an acceleration a(t), integrated exactly as
    velocity Verlet does (offset and velocity continuous across chunks)."""

    def __init__(self, accel, dt, t0=0.0):
        self.accel, self.dt = accel, dt
        self.t, self.z, self.v = t0, 0.0, 0.0

    def __call__(self, tt):
        tt = np.asarray(tt, float)
        a = self.accel(tt)
        z = np.empty_like(tt)
        v = np.empty_like(tt)
        z[0], v[0] = self.z, self.v
        for k in range(1, len(tt)):
            h = tt[k] - tt[k - 1]
            z[k] = z[k - 1] + h * v[k - 1] + 0.5 * h * h * a[k - 1]
            v[k] = v[k - 1] + 0.5 * h * (a[k - 1] + a[k])
        self.z, self.v = float(z[-1]), float(v[-1])
        off = np.zeros((len(tt), 3))
        vel = np.zeros((len(tt), 3))
        off[:, 2] = z
        vel[:, 2] = v
        return off, vel


def _top(sim):
    return float(np.max(sim.x[:, 2] + sim.r))


def _add_lid(sim, name, kind, mass, force, damping=0.0):
    z = _top(sim) + 0.02 * sim.r.mean()
    sim.add_walls([dict(plane(name, kind, (0, 0, z), (0, 0, -1)), body=name)],
                  [{"name": name, "mass": mass, "force": force, "damping": damping}])


def tap(sim, scene, *, taps=4, intensity=20.0, duration=0.02, interval=0.12, soft=1e-3,
        prep_restitution=0.3, progress=None):
    """Tapping: `taps` upward displacement pulses h sin²(πt/τ) of the container (duration τ =
    `duration`, simulation s), each followed by rest up to `interval`; peak acceleration
    `intensity` × g (h = Γ g τ²/2π²). The paper's "filling with occasional tapping"."""
    if taps < 1 or intensity <= 0 or duration <= 0 or interval < duration:
        raise ValueError("tap: need taps ≥ 1, intensity > 0, 0 < duration ≤ interval")
    sim.set_stiffness(soft)
    _set_damping(sim, prep_restitution, 0.0)
    g = 9.81
    h = intensity * g * duration**2 / (2 * math.pi**2)
    t0 = sim.time

    def motion(tt):
        s = np.mod(tt - t0, interval)
        on = s < duration
        z = np.where(on, h * np.sin(math.pi * s / duration) ** 2, 0.0)
        vz = np.where(on, h * math.pi / duration * np.sin(2 * math.pi * s / duration), 0.0)
        off = np.zeros((len(tt), 3))
        vel = np.zeros((len(tt), 3))
        off[:, 2], vel[:, 2] = z, vz
        return off, vel

    n = _steps(sim, taps * interval)
    sim.run(n, motion=motion, chunk=_steps(sim, interval / 4), progress=progress, resort_every=4)
    sim.boff[0] = 0.0
    return {"taps": taps, "intensity": intensity, "height": h, "steps": n}


def vibrate(sim, scene, *, frequency=1000.0, amplitudes=(5, 10, 15, 20, 25, 30, 25, 20, 15, 10, 5),
            cycles=15, plug_mass=0.093, soft=1e-3, scale_frequency=True, prep_restitution=0.3,
            progress=None):
    """Sinusoidal vibration with a plug resting on the surface: the container's acceleration is
    A_k sin(2πft) for `cycles` cycles at each amplitude A_k (m/s²; the paper's 11 steps of
    5 m/s² up to 30 and back), ramped over the first cycle of each step; the plug (a free
    lid of `plug_mass`, 93 g in the paper, scaled by the footprint for other containers) rides
    on the grains. f is scaled by soft^{1/3} when `scale_frequency` (module docstring)."""
    if frequency <= 0 or cycles < 1 or plug_mass <= 0:
        raise ValueError("vibrate: need frequency > 0, cycles ≥ 1, plug_mass > 0")
    sim.set_stiffness(soft)
    _set_damping(sim, prep_restitution, 0.0)
    f = frequency * (soft ** (1 / 3) if scale_frequency else 1.0)
    if scene.geometry["kind"] != "cup":
        plug_mass = plug_mass * scene.footprint() / (math.pi * C.CUP_RADIUS**2)
    _add_lid(sim, "plug", "plug", plug_mass, -plug_mass * 9.81)
    settle(sim, scene, settle_ke=1e-5, settle_force=1e-1, progress=progress)
    T = 1.0 / f
    amps = np.asarray(amplitudes, float)
    t0 = sim.time
    step_len = cycles * T

    def accel(tt):
        s = tt - t0
        k = np.clip((s // step_len).astype(int), 0, len(amps) - 1)
        prev = np.where(k > 0, amps[np.maximum(k - 1, 0)], 0.0)
        u = s - k * step_len
        ramp = np.clip(u / T, 0.0, 1.0)
        A = prev + (amps[k] - prev) * ramp
        return np.where(s < len(amps) * step_len, A * np.sin(2 * math.pi * f * s), 0.0)

    mot = AccelerationMotion(accel, sim.dt, t0)
    n = _steps(sim, len(amps) * step_len)
    sim.run(n, motion=mot, chunk=_steps(sim, T), progress=progress, resort_every=8)
    sim.boff[0] = 0.0
    sim.remove_walls(["plug"])
    return {"frequency_sim": f, "amplitudes": amps.tolist(), "cycles": cycles, "steps": n}


def compact(sim, scene, *, static=59.2e3, peaks=(39.5e3, 79e3, 118.5e3, 79e3, 39.5e3),
            floor=5.92e3, cycles=2, period=0.01, hold=0.01, soft=1e-3, prep_restitution=0.3,
            progress=None):
    """Mechanical compaction by a plunger: a static stress `static` (Pa) held for `hold` s,
    then for each set k the stress cycles `cycles` times between `floor` and the peak P_k
    (39.5 → 79 → 118.5 → 79 → 39.5 kPa, the paper's steps of 39.5 kPa up and back; the floor
    keeps the plunger loaded), period `period` (simulation s; 4 s in the paper), then the
    plunger is lifted."""
    if cycles < 1 or period <= 0 or static < 0:
        raise ValueError("compact: need cycles ≥ 1, period > 0, static ≥ 0")
    sim.set_stiffness(soft)
    _set_damping(sim, prep_restitution, 0.0)
    A = scene.footprint()
    M = float(np.sum(sim.m))
    _add_lid(sim, "plunger", "plug", M, -M * 9.81 - static * A)
    b = sim.body_index("plunger")
    settle(sim, scene, settle_ke=1e-5, settle_force=1e-1, max_time=hold * 20, progress=progress)
    sim.run(_steps(sim, hold), progress=progress)
    ns = _steps(sim, period / 40)
    for P in peaks:
        for _ in range(cycles):
            for k in range(40):
                s = floor + (P - floor) * 0.5 * (1 - math.cos(2 * math.pi * (k + 0.5) / 40))
                sim.bfext[b] = -M * 9.81 - s * A
                sim.run(ns, progress=progress)
    sim.bfext[b] = -M * 9.81 - floor * A
    sim.run(_steps(sim, hold), progress=progress)
    sim.remove_walls(["plunger"])
    return {"peaks": list(peaks), "cycles": cycles, "static": static}


def _mean_stress(sim, scene, lid):
    """Stress tensor (Pa) of the grains below the lid, from their contacts (Love–Weber)."""
    z = next(w["point"][2] for w in sim.current_walls() if w["name"] == lid)
    return stress_tensor(sim.to_packing(geometry=scene.geometry), scene.footprint() * z)


def _compress(sim, scene, pressure, tolerance, soft, overpress, window, max_iterations, drag,
              prep_restitution, progress):
    """`confine`'s first part: frictionless grains without gravity under a servo lid at the
    mean stress `pressure` (at moduli × `soft`, stresses × `soft`); the lid stays on.
    Returns (the friction coefficients switched off, the servo's history)."""
    keep = {k: (sim.material.get(k, 0.0), sim.wall_material.get(k, 0.0))
            for k in ("friction", "rolling_friction")}
    for k in keep:
        sim.material[k] = sim.wall_material[k] = 0.0
    sim.gravity = np.zeros(3)
    sim.set_stiffness(soft)
    A = scene.footprint()
    target = soft * pressure
    _add_lid(sim, "lid", "plug", float(np.sum(sim.m)), -overpress * target * A)
    b = sim.body_index("lid")
    h = _top(sim)
    rho = sim.material["density"]

    def crossing(sig):  # sound crossing of the fill at a stress sig (Hertz: K ~ E*^{2/3} σ^{1/3})
        return h / math.sqrt(sim.E_star ** (2 / 3) * sig ** (1 / 3) / (0.6 * rho))

    tc = crossing(overpress * target)
    _set_damping(sim, prep_restitution, drag / tc)
    sim.run(_steps(sim, 300 * tc), chunk=_steps(sim, 10 * tc), progress=progress)
    sim.bfext[b] = -target * A
    tc = crossing(target)
    _set_damping(sim, prep_restitution, drag / tc)
    sim.run(_steps(sim, 50 * tc), progress=progress)
    history = []
    for _ in range(max_iterations):
        snaps = []
        for _ in range(window):
            sim.run(_steps(sim, 5 * tc), progress=progress)
            snaps.append(_mean_stress(sim, scene, "lid"))
        sig = np.mean(snaps, axis=0)
        p = float(np.trace(sig)) / 3
        history.append({"pressure": p / soft, "spread": float(np.std([np.trace(s) / 3 for s in
                                                                       snaps])) / soft,
                        "stress_diagonal": (np.diag(sig) / soft).tolist(),
                        "lid_stress": float(-sim.bfext[b] / A / soft)})
        if abs(p / target - 1) < tolerance:
            break
        sim.bfext[b] *= target / p
    return keep, history


def confine(sim, scene, *, pressure=100e3, tolerance=0.01, soft=1e-3, overpress=10.0,
            window=6, max_iterations=8, drag=0.3, prep_restitution=0.3, progress=None):
    """The paper's MD preparation (§`sec:simulations`, the method of Makse et al. [mgjs]): a
    frictionless packing at the pressure p = tr σ/3 = `pressure` (Pa), then friction, wall
    friction and gravity are added.

    Gravity and all friction are switched off and a free lid (the grains' mass) pushes the
    grains down: first at `overpress` × P (the frictionless grains jam quickly), then at a
    stress σ_zz servo-adjusted (σ_zz ← σ_zz P/p̄) until the mean p̄ over `window` snapshots,
    5 sound-crossing times apart, of the grains' stress tensor (`stress_tensor` of their
    contacts over the volume under the lid) is within `tolerance` of P; the lid's own σ_zz
    is the check (the stress tensor's σ_zz must equal it). The compression runs at Young's
    moduli × `soft` with every stress × `soft`: Hertz forces scale with E at fixed overlaps,
    so this is the same packing as at the true moduli and P (P/E* sets the distance from
    jamming), to which it is then stiffened exactly. Friction (springs from zero) comes back,
    the lid is lifted and gravity restored; `relax` then brings the column to rest under its
    weight (the side walls take their share as it settles: the Janssen effect)."""
    if not (pressure > 0 and 0 < tolerance <= 0.02 and 0 < soft <= 1 and overpress >= 1
            and window >= 1 and max_iterations >= 1):
        raise ValueError("confine: need pressure > 0 (Pa), 0 < tolerance ≤ 0.02, 0 < soft ≤ 1, "
                         "overpress ≥ 1, window ≥ 1, max_iterations ≥ 1")
    g0 = sim.gravity.copy()
    keep, history = _compress(sim, scene, pressure, tolerance, soft, overpress, window,
                              max_iterations, drag, prep_restitution, progress)
    last = history[-1]
    if not abs(last["pressure"] / pressure - 1) < tolerance:
        raise RuntimeError(f"confine: the pressure reached {last['pressure']:.4g} Pa after "
                           f"{len(history)} servo steps, target {pressure:.4g} Pa ± "
                           f"{100 * tolerance:g} %")
    b = sim.body_index("lid")
    sim.set_stiffness(1.0)
    sim.bfext[b] /= soft
    for k, (mu, mu_w) in keep.items():
        sim.material[k], sim.wall_material[k] = mu, mu_w
    sim.hist[:] = 0.0
    sim.whist[:] = 0.0
    sim.remove_walls(["lid"])
    sim.gravity = g0
    return {"pressure_target": float(pressure), "pressure": last["pressure"],
            "pressure_spread": last["spread"], "stress_diagonal": last["stress_diagonal"],
            "lid_stress": last["lid_stress"], "iterations": history}


STAGES = {"tap": tap, "vibrate": vibrate, "compact": compact, "pressure": confine}


# ------------------------------------------------------------------ engines
class Engine:
    """The engine interface: ``prepare(scene, protocol, **schedule) -> Packing``."""

    name = "abstract"

    def prepare(self, scene, protocol=("pour",), progress=None, **schedule):  # pragma: no cover
        raise NotImplementedError


def _split_schedule(stages, schedule):
    """Distribute keyword arguments to the stage functions that accept them."""
    out = {s: {} for s in ("pour", "relax", *stages)}
    funcs = {"pour": pour, "relax": relax, **{s: STAGES[s] for s in stages}}
    used = set()
    for name, fn in funcs.items():
        params = inspect.signature(fn).parameters
        for key, val in schedule.items():
            if key.startswith(name + "_") and key[len(name) + 1:] in params:
                out[name][key[len(name) + 1:]] = val
                used.add(key)
            elif key in params and key not in ("progress",):
                out[name][key] = val
                used.add(key)
    unknown = set(schedule) - used
    if unknown:
        raise ValueError(f"unknown schedule parameters {sorted(unknown)}")
    return out


class NumbaEngine(Engine):
    """This package's engine (`simulators.dem.engine.Simulation`)."""

    name = "numba"

    def prepare(self, scene, protocol=("pour",), progress=None, start=None, **schedule):
        """Run `protocol` on `scene`; `start` = (packing, n) resumes from a packing prepared
        by the first n stages of the same protocol (a cached prefix)."""
        stages = [p for p in protocol if p != "pour"]
        kw = _split_schedule(stages, schedule)
        t0 = time.perf_counter()
        soft = kw["pour"].get("soft", 1e-3)
        bar = _progress_bar(progress, None, "DEM")
        if start is None:
            sim = _scene_sim(scene, soft, kw["pour"].get("prep_restitution", 0.3), 0.0)
            log = {"pour": pour(sim, scene, progress=bar, **kw["pour"])}
            todo = stages
        else:
            pk0, nstart = start
            sim = Simulation.from_packing(pk0, damping=scene.damping)
            log = {"start": {"from": pk0.provenance.get("protocol"), "key": pk0.key()}}
            todo = stages[nstart - 1:]
        for st in todo:
            log[st] = STAGES[st](sim, scene, progress=bar, **kw[st])
        if start is None or todo:
            log["relax"] = relax(sim, scene, progress=bar, **kw["relax"])
        if bar is not None and hasattr(bar, "close"):
            bar.close()
        elapsed = time.perf_counter() - t0
        prov = {"engine": self.name, "engine_version": ENGINE_VERSION, "protocol": list(protocol),
                "seed": scene.seed, "parameters": {"scene": scene.params(), "schedule": schedule},
                "log": log, "steps": sim.steps, "elapsed_s": elapsed}
        geo = {k: v for k, v in scene.geometry.items()}
        return finish(sim, geo, prov, log.get("relax", [{}])[-1])


ENGINES = {"numba": NumbaEngine}


def _key(scene, protocol, schedule, engine):
    version = ENGINE_VERSION if C.THREADS == 1 else f"{ENGINE_VERSION}-slabs"
    blob = json.dumps({"scene": scene.params(), "protocol": list(protocol), "schedule": schedule,
                       "engine": engine.name, "version": version},
                      sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:20]


def _engine(engine, mpi_ranks):
    """The `Engine` named ("numba", "lammps"), given as an instance, or the default."""
    if engine is not None and not isinstance(engine, str):
        if mpi_ranks is not None:
            raise ValueError("`mpi_ranks` goes with engine='lammps'; an Engine instance has its own")
        return engine
    name = engine or "numba"
    if name == "lammps":
        from simulators.dem.lammps import LammpsEngine  # here: that module builds on this one

        return LammpsEngine(mpi_ranks=1 if mpi_ranks is None else mpi_ranks)
    if name != "numba":
        raise ValueError(f"`engine` must be 'numba', 'lammps' or an Engine, got {engine!r}")
    if mpi_ranks not in (None, 1):
        raise ValueError("`mpi_ranks` goes with engine='lammps' (the numba engine runs on one machine)")
    return NumbaEngine()


def prepare(scene, protocol="pour", *, engine=None, mpi_ranks=None, cache=True, progress=None,
            **schedule):
    """Prepare a static packing of `scene` by `protocol` (module docstring).

    Parameters
    ----------
    scene : `Scene` from `simulators.dem.cup_scene` / `box_scene`
    protocol : "pour", "tap", "vibrate", "compact", "pressure" (`confine`, with
        ``pressure=`` in Pa) or a sequence of them (pouring first is implied), e.g.
        ``("vibrate", "tap")``
    engine : "numba" (default, `NumbaEngine`), "lammps" (`simulators.dem.lammps.LammpsEngine`:
        ``mpirun -np mpi_ranks lmp``, protocol "pour") or an `Engine` instance
    mpi_ranks : MPI ranks of engine="lammps" (default 1)
    cache : True (default cache dir), False, or a directory
    progress : True for a tqdm bar, a tqdm-like object, or a callable ``f(done, total)``
    **schedule : protocol parameters, by name (``taps=4``) or prefixed with the stage
        (``tap_soft=1e-2``, ``relax_static_rounds=20``)

    Returns
    -------
    Packing with provenance (engine, protocol, seed, parameters, run log).
    """
    from pathlib import Path

    if isinstance(protocol, str):
        protocol = (protocol,)
    protocol = tuple(protocol)
    bad = [p for p in protocol if p not in PROTOCOLS]
    if bad or not protocol:
        raise ValueError(f"`protocol` must be among {PROTOCOLS}, got {protocol!r}")
    if protocol[0] != "pour":
        protocol = ("pour", *protocol)
    engine = _engine(engine, mpi_ranks)
    path = None
    start = None
    if cache:
        base = C.cache_dir() if cache is True else Path(cache)
        path = base / f"{_key(scene, protocol, schedule, engine)}.h5"
        if path.is_file():
            return Packing.load(path)
        # resume from the longest cached prefix of the same protocol (numba engine)
        for k in range(len(protocol) - 1, 0, -1):
            pre = base / f"{_key(scene, protocol[:k], schedule, engine)}.h5"
            if pre.is_file() and isinstance(engine, NumbaEngine):
                start = (Packing.load(pre), k)
                break
    if start is not None:
        pk = engine.prepare(scene, protocol, progress=progress, start=start, **schedule)
    else:
        pk = engine.prepare(scene, protocol, progress=progress, **schedule)
    if path is not None:
        pk.save(path)
    return pk
