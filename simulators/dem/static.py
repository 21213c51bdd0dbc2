"""Static packings: the criterion every prepared packing meets, and the solver that reaches it.

A packing is *static* (`static_report`) when

* the largest net force on any grain — its contact forces (Hertz normal, Mindlin tangential
  −k_t ξ capped at μF_n, as stored in the `Packing`) plus its weight — is at most
  ``STATIC_FORCE`` = 1e-4 of its weight, and the largest net torque at most 1e-4 of m g r;
* the kinetic energy is at most ``STATIC_KINETIC`` = 1e-10 of the gravitational potential
  energy above the floor (a packing without velocities is at rest);
* the grains without any contact carry less than ``STATIC_LONELY`` = 1e-3 of the mass M₀.
  Under gravity such a grain cannot be at rest (its net force is its weight, so the force
  criterion fails first): none is "caged" in a static packing, each must be settled onto it.

Why it matters: in the linear response a grain without contacts follows the cup only through
the air (M̃ loses its mass at 1 Hz), and at an imbalance the floppy modes of the contact
network couple to the vertical drive; at a static state Σ m g·φ = 0 for every floppy mode φ
(virtual work), so M̃(ω → 0) = M₀ (paper Eq. `zero`).

`make_static` takes a nearly settled packing at its true stiffness to the criterion
(`settle_static`, rolling resistance off: in the engine it is a damper, not a static torque):

1. a minimiser on the engine itself: FIRE (Bitzek 2006; `make_static`'s default) or Cundall's
   local damping (`relax`'s),
   at a step adapted to the contact network, 1/ω_max by `Simulation.stable_step` (under
   gravity the Hertz contacts are far softer than the Rayleigh time the engine's dt is made
   for: ≈ 10–20 dt), with density scaling (each grain's inertial mass and moment × its own
   contact rate / the largest, at least ``MASS_SCALING``: lightly loaded grains, whose slow
   rolling and settling set the pace, move as fast as the step allows; the statics, weight
   m g included, do not depend on the inertia), until the imbalance is below
   ``newton_start`` of the weight and every grain touches something;
2. Newton's method on the engine's own force law: the tangent `tangent_stiffness` — the
   linearised packing's K⁰ + K_geo (`simulators.dem.response.LinearResponse`: Hertz normal,
   Mindlin tangential, rotations, geometric stiffness of the normal forces) plus the load
   coupling of the Mindlin force (`_load_coupling`) — gives the displacement and rotation that
   cancel the residual forces and torques, K Δq = R; the move is applied by the engine itself
   (`Simulation.displace`: positions moved, Mindlin springs advanced by the contact points'
   tangential displacement and capped at Coulomb, exactly as in a time step), so friction
   and its history stay the engine's. Levenberg–Marquardt damping (K + λ k̄ I), steps
   backtracked (1, ½, ¼) and accepted only when the largest residual falls. With the kink of
   the Coulomb cap, where many contacts of a static packing sit, it converges slowly; since
   numba-6 (``balance=True``) it runs only when a whole round of 1 gained less than 2×, and
   the few grains a round leaves above the aim are balanced one at a time, their neighbours
   held (`balance_grains`: a grain on two contacts rolled about its contact line, then
   Newton on each grain's own 6 × 6 Jacobian, and since numba-7 a grain still off balance
   let fall alone, `_fall_alone`: a grain leaving an unstable perch, its residual growing
   chunk after chunk, is not held by any nearby balance);
3. back to 1 aiming 10 × lower (at most ``rounds`` rounds).

It raises `NotStaticError` naming the number that missed.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from simulators.dem import config as C
from simulators.dem.engine import Simulation
from simulators.dem.linear_system import LinearResponse
from simulators.dem.response_params import ResponseParams
from simulators.dem.sparse_lu import factor

# density scaling in the minimisers (`fire_relax`): each grain's inertial mass and moment ×
# f_i = its contact rate / the largest, at least this (0: off)
MASS_SCALING = 0.05
# `settle_static`'s rounds end when the residual fell by < 10 % over this many chunks (500
# steps each): the grains still moving are then left to `balance_grains`, or to Newton
STALL_CHUNKS = 4
# at most this many `balance_grains` calls per `settle_static`
MAX_BALANCING = 8

__all__ = ["NotStaticError", "static_report", "make_static", "settle_static", "tangent_stiffness"]


class NotStaticError(RuntimeError):
    """A packing could not be brought to the static criterion (the message names the number)."""

    def __init__(self, message, report=None):
        super().__init__(message)
        self.report = report


def _net_loads(packing):
    """Net force (n, 3) and torque (n, 3) on every grain: stored contact forces + weight."""
    n = packing.n_particles
    m, r = packing.masses, packing.radii
    F = m[:, None] * packing.gravity[None, :]
    T = np.zeros((n, 3))
    pc = packing.contacts
    if len(pc):
        i, j = pc.pairs[:, 0], pc.pairs[:, 1]
        on_j = pc.normal_force[:, None] * pc.normals + pc.tangential_force
        np.add.at(F, j, on_j)
        np.add.at(F, i, -on_j)
        c = np.cross(pc.normals, pc.tangential_force)
        np.add.at(T, i, -(r[i] - 0.5 * pc.overlaps)[:, None] * c)
        np.add.at(T, j, -(r[j] - 0.5 * pc.overlaps)[:, None] * c)
    wc = packing.wall_contacts
    if len(wc):
        p = wc.particle
        np.add.at(F, p, wc.normal_force[:, None] * wc.normals + wc.tangential_force)
        c = np.cross(wc.normals, wc.tangential_force)
        np.add.at(T, p, -(r[p] - 0.5 * wc.overlaps)[:, None] * c)
    return F, T


def static_report(packing):
    """The static numbers of `packing` (module docstring) and whether it meets the criterion.

    Returns a dict: ``force`` (max |F_i|/(m_i g)), ``torque`` (max |T_i|/(m_i g r_i)),
    ``kinetic`` (kinetic / potential energy), ``lonely_fraction`` (mass fraction of grains
    without a contact) and ``lonely`` (their number), ``coordination`` (mean contacts per
    grain, walls included), ``few_contacts`` (grains with fewer than 3 contacts — held by
    friction or resting on the floor, reported, not a failure), the thresholds, ``missed``
    (the names of the numbers above their thresholds) and ``static`` (bool).
    """
    m, r = packing.masses, packing.radii
    n = packing.n_particles
    g = float(np.linalg.norm(packing.gravity))
    if g == 0:
        raise ValueError("`packing` has no gravity: the static criterion is relative to weight")
    weight = m * g
    F, T = _net_loads(packing)
    force = float(np.max(np.linalg.norm(F, axis=1) / weight))
    torque = float(np.max(np.linalg.norm(T, axis=1) / (weight * r)))
    up = -packing.gravity / g
    h = packing.positions @ up
    potential = float(np.sum(weight * (h - np.min(h - r))))
    kin = 0.0
    if packing.velocities is not None:
        kin += 0.5 * float(np.sum(m * np.sum(packing.velocities**2, axis=1)))
    if packing.angular_velocities is not None:
        kin += 0.5 * float(np.sum(packing.inertia * np.sum(packing.angular_velocities**2, axis=1)))
    count = np.zeros(n, int)
    np.add.at(count, packing.contacts.pairs.ravel(), 1)
    np.add.at(count, packing.wall_contacts.particle, 1)
    lonely = count == 0
    rep = {
        "force": force, "torque": torque, "kinetic": kin / potential if potential > 0 else 0.0,
        "lonely": int(lonely.sum()), "lonely_fraction": float(m[lonely].sum() / m.sum()),
        "coordination": float(count.mean()), "few_contacts": int(np.sum(count < 3)),
        "thresholds": {"force": C.STATIC_FORCE, "torque": C.STATIC_FORCE,
                       "kinetic": C.STATIC_KINETIC, "lonely_fraction": C.STATIC_LONELY},
    }
    rep["missed"] = [k for k, lim in rep["thresholds"].items()
                     if not rep[k] <= lim or (k == "lonely_fraction" and rep[k] >= lim)]
    rep["static"] = not rep["missed"]
    return rep


def _describe(rep):
    return ", ".join(f"{k} = {rep[k]:.3g} (limit {rep['thresholds'][k]:g})" for k in rep["missed"])


# ---------------------------------------------------------------- the solver
def _weights(sim):
    return sim.m * (float(np.linalg.norm(sim.gravity)) or 9.81)


def _grain_residuals(sim, F, T):
    """max(|F|/(m g), |T|/(m g r)) of every grain."""
    w = _weights(sim)
    return np.maximum(np.linalg.norm(F, axis=1) / w, np.linalg.norm(T, axis=1) / (w * sim.r))


def _residual(sim, F, T, touching):
    """Largest |F|/(m g) and |T|/(m g r) over the grains that touch something."""
    return float(np.max(_grain_residuals(sim, F, T)[touching], initial=0.0))


def _touching(sim):
    pk = sim.to_packing(original_order=False)
    cnt = np.zeros(len(sim.r), int)
    np.add.at(cnt, pk.contacts.pairs.ravel(), 1)
    np.add.at(cnt, pk.wall_contacts.particle, 1)
    return pk, cnt > 0


def _load_coupling(pk):
    """−∂(F, T/r)/∂(u, rθ) of the engine's tangential forces through their normal load.

    The engine's Mindlin force is −k_t ξ with k_t = 8G*√(R*δ) and ξ held: a change of the
    overlap changes it by F_t Δδ/(2δ) (LAMMPS ``mindlin``). The linear response's K⁰ leaves
    this out (its springs are those of the oscillation about the static state); for Newton on
    the engine's force law it is of the order of k_n wherever |F_t| ~ F_n, and without it the
    Newton step misses by several times the residual it cancels. Pair c (i → j, F_t on j):
    Δδ = −n·(u_j − u_i), ΔF_j = −ΔF_i = g Δδ, ΔT_{i,j} = −a_{i,j} n × g Δδ, g = F_t/(2δ);
    a wall contact likewise with Δδ = −n·u_p. Returns a 6n × 6n sparse matrix."""
    n = pk.n_particles
    r = pk.radii
    rows, cols, vals = [], [], []

    def add(grain_rows, coef_rows, grain_cols, sign_cols, normals):
        # entries d(load of grain_rows)/d(u of grain_cols) = coef_rows ⊗ (sign_cols · (−n))
        for a in range(6):
            for b in range(3):
                rows.append(6 * grain_rows + a)
                cols.append(6 * grain_cols + b)
                vals.append(-coef_rows[:, a] * sign_cols * (-normals[:, b]))

    pc = pk.contacts
    if len(pc):
        i, j = pc.pairs[:, 0], pc.pairs[:, 1]
        g = pc.tangential_force / (2 * pc.overlaps)[:, None]
        h = np.cross(pc.normals, g)
        on_j = np.concatenate([g, -(r[j] - 0.5 * pc.overlaps)[:, None] * h / r[j][:, None]], 1)
        on_i = np.concatenate([-g, -(r[i] - 0.5 * pc.overlaps)[:, None] * h / r[i][:, None]], 1)
        one = np.ones(len(pc))
        for gr, coef in ((j, on_j), (i, on_i)):
            add(gr, coef, j, one, pc.normals)      # Δδ = −n·u_j + n·u_i
            add(gr, coef, i, -one, pc.normals)
    wc = pk.wall_contacts
    if len(wc):
        p = wc.particle
        g = wc.tangential_force / (2 * wc.overlaps)[:, None]
        h = np.cross(wc.normals, g)
        coef = np.concatenate([g, -(r[p] - 0.5 * wc.overlaps)[:, None] * h / r[p][:, None]], 1)
        add(p, coef, p, np.ones(len(wc)), wc.normals)
    if not rows:
        return sp.csr_matrix((6 * n, 6 * n))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(6 * n, 6 * n))


def tangent_stiffness(pk):
    """−∂(F, T/r)/∂(u, rθ) of the engine's static forces at the packing `pk`: the linear
    response's K⁰ + K_geo plus `_load_coupling`, over its active DOFs. Returns (K, response)."""
    lr = LinearResponse(pk, ResponseParams(damping="none", air=False, geometric=True))
    K = lr.K0 + lr.Kg if lr.Kg is not None else lr.K0
    return K + _load_coupling(pk).tocsr()[lr.active][:, lr.active], lr


class _Tangent:
    """Factorised (K + λ k̄ I) of the packing `pk` (the simulation's grain order), K from
    `tangent_stiffness`."""

    def __init__(self, pk, lam):
        K, lr = tangent_stiffness(pk)
        d = K.diagonal()
        self.kbar = float(np.median(d[d > 0])) if np.any(d > 0) else 1.0
        self.lu = factor(K + lam * self.kbar * sp.identity(K.shape[0]), lr._ordering())
        self.active, self.n, self.lam = lr.active, pk.n_particles, lam

    def step(self, F, T, r):
        """(du, dθ) solving K Δq = R, rotations in the scaled coordinates θ' = rθ."""
        R = np.concatenate([F, T / r[:, None]], axis=1).ravel()[self.active]
        x = self.lu.solve(R)
        q = np.zeros(6 * self.n)
        q[self.active] = x
        q = q.reshape(self.n, 6)
        return q[:, :3], q[:, 3:] / r[:, None]


def _save(sim, moving=False):
    """The positions, neighbour list and springs (`moving`: also the velocities, FIRE's state,
    the bodies and the wall-force sums) of `sim`, for `_restore`."""
    keys = ("x", "x0", "off", "nbr", "hist", "whist")
    if moving:
        keys += ("v", "w", "boff", "bvel", "wf_sum") + (("fire",) if sim.fire is not None else ())
    return {k: getattr(sim, k).copy() for k in keys}


def _restore(sim, state):
    # copies: the engine moves its arrays in place, and a rejected step must not reach the
    # saved state (backtracking restores it again for the next fraction)
    for k, v in state.items():
        setattr(sim, k, v.copy())


def _newton(sim, tol, max_iter, info, verbose=False):
    """Newton–chord iterations on the engine's static forces (module docstring, step 2)."""
    F, T = sim.static_forces()
    pk, touch = _touching(sim)
    res = _residual(sim, F, T, touch)
    lam = 1e-6
    tangent = None
    it = 0
    while it < max_iter and res > tol:
        it += 1
        if tangent is None or tangent.lam != lam:
            tangent = _Tangent(pk, lam)
            info["factorisations"] += 1
        du, dth = tangent.step(F, T, sim.r)
        state = _save(sim)
        for frac in (1.0, 0.5, 0.25):    # backtracking: Hertz is stiffening at the scale δ
            F2, T2 = sim.displace(frac * du, frac * dth)
            pk2, touch2 = _touching(sim)
            res2 = _residual(sim, F2, T2, touch2)
            ok = res2 < res and not np.any(touch & ~touch2)
            if verbose:
                print(f"  newton {it}: residual {res:.3e} -> {res2:.3e} (λ {lam:.0e}, step {frac:g})")
            if ok:
                break
            _restore(sim, state)
        if ok:
            slow = res2 > 0.5 * res
            F, T, pk, touch, res = F2, T2, pk2, touch2, res2
            if slow:
                tangent = None           # rebuild K at the new state
                lam = max(lam / 10, 1e-9)
        else:
            sim.static_forces()          # the restored springs' forces (and velocities zero)
            lam *= 100
            tangent = None
            if lam > 1e2:
                break
    info["newton_iterations"] += it
    return res, touch


# ---------------------------------------------------------------- single grains
def _lever_arms(pk, g):
    """Vectors from grain g's centre to its contact points (a = r − δ/2 along each normal)."""
    pc, wc = pk.contacts, pk.wall_contacts
    r = pk.radii[g]
    arms = [(r - 0.5 * pc.overlaps[k]) * pc.normals[k] for k in np.flatnonzero(pc.pairs[:, 0] == g)]
    arms += [-(r - 0.5 * pc.overlaps[k]) * pc.normals[k] for k in np.flatnonzero(pc.pairs[:, 1] == g)]
    arms += [-(r - 0.5 * wc.overlaps[k]) * wc.normals[k] for k in np.flatnonzero(wc.particle == g)]
    return arms


def _move_grain(sim, g, du, dth):
    """`Simulation.displace` of grain g alone, its neighbours held."""
    n = len(sim.r)
    u = np.zeros((n, 3))
    t = np.zeros((n, 3))
    u[g], t[g] = du, dth
    return sim.displace(u, t)


def _grain_loads(sim, g, F, T):
    return np.concatenate([F[g], T[g] / sim.r[g]])


def _roll(sim, g, arms, F, T, iterations=12):
    """Roll a two-contact grain about the line through its contact points (u = φ ê × (x − c₁),
    θ = φ ê: neither contact point moves, so no spring changes) to where the virtual work
    along that mode, Q = F·(ê × (x − c₁)) + T·ê, vanishes: secant iterations on the engine's
    own forces; a balance where Q grows along the roll (unstable) is not taken. Returns the
    forces after the roll."""
    e = arms[1] - arms[0]
    e /= np.linalg.norm(e)
    along = np.cross(e, -arms[0])
    scale = _weights(sim)[g] * sim.r[g]

    def work(phi):
        state = _save(sim)
        F2, T2 = _move_grain(sim, g, phi * along, phi * e)
        _restore(sim, state)
        return float(F2[g] @ along + T2[g] @ e)

    pa, qa = 0.0, float(F[g] @ along + T[g] @ e)
    pb = 1e-6
    qb = work(pb)
    for _ in range(iterations):
        if qb == qa or abs(qb) < 1e-9 * scale:
            break
        pa, qa, pb = pb, qb, pb - qb * (pb - pa) / (qb - qa)
        qb = work(pb)
    if qb != qa and (qb - qa) / (pb - pa) > 0:
        return F, T              # a balance the roll moves away from (unstable): not taken
    return _move_grain(sim, g, pb * along, pb * e)


def _stiff_newton(sim, g, F, T, overlap, iterations=4):
    """Newton on grain g's 6 × 6 finite-difference Jacobian (neighbours held); directions it
    hardly resists (a roll) are left out (least squares, rcond 1e-4). Steps are kept only when
    the grain's residual falls. Returns the forces at the state it ends in."""
    r = sim.r[g]
    eps = 1e-3 * overlap
    R = _grain_loads(sim, g, F, T)
    for _ in range(iterations):
        state = _save(sim)
        J = np.empty((6, 6))
        for k in range(6):
            du, dth = np.zeros(3), np.zeros(3)
            if k < 3:
                du[k] = eps
            else:
                dth[k - 3] = eps / r
            F2, T2 = _move_grain(sim, g, du, dth)
            _restore(sim, state)
            J[:, k] = (_grain_loads(sim, g, F2, T2) - R) / eps
        dq = -np.linalg.lstsq(J, R, rcond=1e-4)[0]
        F2, T2 = _move_grain(sim, g, dq[:3], dq[3:] / r)
        R2 = _grain_loads(sim, g, F2, T2)
        if not np.all(np.isfinite(R2)) or np.max(np.abs(R2)) >= np.max(np.abs(R)):
            _restore(sim, state)
            break
        F, T, R = F2, T2, R2
    return F, T


def _fall_alone(sim, g, tol, reach=2.0, max_steps=400_000, chunk=200):
    """Grain g settled alone, its neighbours held: a grain leaving an unstable perch (its
    residual growing chunk after chunk, restored by nothing) falls under gravity's lever alone,
    ≈ √(r/g) — thousands of the packing's steps, which its stiffest contacts keep short. A
    grain pinched between a neighbour above and one below is slower still: it orbits about the
    near-vertical line through its two contact points, a mechanism gravity does not restore,
    driven only by its residual torque, until it meets a third grain (a poured 5 000-grain cup,
    numba-8 with 2 crossing times per gravity step, seed 2, `tests/data/pinched_grain.h5`:
    6.8e-4 of m g r moved it 0.08 r, 145 k steps of the whole packing, 0.4 M here in 2.6 s;
    40 k here, the cap until numba-10, moved it 0.004 r). Here a simulation of g and the
    grains within `reach` diameters of it (held: inverse masses zero; only g's springs
    carried over) steps at g's own contact rate, with local damping, until g is below `tol`
    × its weight at rest (or twice `reach` away); if it ends beyond `reach` the move is
    refused (False); else g is put there in `sim` with the springs it ended with (the
    neighbour list rebuilt). Returns True if g moved."""
    x, r = sim.x, sim.r
    d = np.linalg.norm(x - x[g], axis=1)
    near = np.flatnonzero(d < r + r[g] + reach * 2 * r[g])
    near = np.concatenate([[g], near[near != g]])
    sub = Simulation(x[near], r[near], sim.material, sim.wall_material, sim.current_walls(),
                     gravity=sim.gravity, skin=sim.skin, stiffness_scale=sim.stiffness_scale,
                     dt=sim.dt, sort=False, threads=1)
    sub.beta, sub.beta_w = sim.beta, sim.beta_w
    ii, jj, hh = sim._kernels().list_to_pairs(sim.off, sim.nbr, sim.hist)
    where = np.full(len(r), -1)
    where[near] = np.arange(len(near))
    mine = ((ii == g) | (jj == g)) & (where[ii] >= 0) & (where[jj] >= 0)
    sub._build(pairs=(where[ii[mine]], where[jj[mine]], np.ascontiguousarray(hh[mine])))
    sub.whist[0] = sim.whist[g]
    sub.inv_m[1:] = 0.0
    sub.inv_i[1:] = 0.0
    sub.start_local_damping()
    done = 0
    try:
        while done < max_steps:
            rate = sub.contact_rates()[0]
            if rate > 0:                 # without contacts (falling) the last step is kept
                sub.dt = max(sim.dt, min(1 / math.sqrt(rate), 200 * sim.dt))
            done += sub.run(chunk)
            if (_grain_residuals(sub, sub.fout[:1, :3], sub.fout[:1, 3:])[0] < tol
                    and sub.diag[7] == 0):
                break
            if not np.linalg.norm(sub.x[0] - x[g]) <= 2 * reach * 2 * r[g]:
                break                    # far out of reach (it may pass it and come back)
    except FloatingPointError:
        return False
    # beyond `reach` diameters it could touch a grain left out
    if not np.all(np.isfinite(sub.x[0])) or np.linalg.norm(sub.x[0] - x[g]) > reach * 2 * r[g]:
        return False
    # back into the packing: g where it came to rest, its springs as they ended
    si, sj, sh = sub._kernels().list_to_pairs(sub.off, sub.nbr, sub.hist)
    sim.x[g] = sub.x[0]
    sim.v[g] = sim.w[g] = 0.0
    sim._build()
    sim.hist[sim.off[g]:sim.off[g + 1]] = 0.0      # g's old springs (rows i = g and j = g)
    sim.hist[sim.nbr == g] = 0.0
    for a, b, h in zip(si, sj, sh, strict=True):
        if a != 0 and b != 0:
            continue
        A, B = near[a], near[b]
        if A > B:
            A, B, h = B, A, -h       # ξ belongs to the force on the second grain
        row = slice(sim.off[A], sim.off[A + 1])
        slot = sim.off[A] + np.flatnonzero(sim.nbr[row] == B)
        sim.hist[slot] = h
    sim.whist[g] = sub.whist[0]
    return True


def balance_grains(sim, tol, max_grains=None):
    """The few grains a minimiser leaves above `tol` × their weight, each balanced alone, its
    neighbours held (module docstring, step 2). A grain on two contacts has a mode the contacts
    hardly resist — rolling about the line through its contact points, restored only by
    gravity's lever, ≈ √(mg/(k_n r)) ≈ 1e-3 of its contacts' frequency at the true stiffness —
    along which the minimisers crawl (the default 5 000-grain cup: two such grains took 67 k
    steps to go from 6.6e-5 to 1e-5 of a weight, every other grain below 3e-6 after 2 k): it
    is rolled to balance (`_roll`); then every such grain gets Newton steps on its stiff
    directions (`_stiff_newton`), and one still above `tol` is let fall alone (`_fall_alone`).
    A move is kept when the grain's residual falls; the
    neighbours' small imbalance is left to the minimiser. Only when at most `max_grains`
    (default max(20, n/100)) grains are above `tol`. Returns the number of grains moved."""
    F, T = sim.static_forces()
    res = _grain_residuals(sim, F, T)
    bad = np.flatnonzero(res > tol)
    limit = _few_grains(len(sim.r)) if max_grains is None else max_grains
    if not len(bad) or len(bad) > limit:
        return 0
    pk = sim.to_packing(original_order=False)
    ov = np.concatenate([pk.contacts.overlaps, pk.wall_contacts.overlaps])
    overlap = float(np.median(ov)) if len(ov) else 1e-6 * float(np.min(sim.r))
    moved = 0
    for g in bad[np.argsort(res[bad])[::-1]]:
        state = _save(sim)
        arms = _lever_arms(pk, g)
        F2, T2 = (_roll(sim, g, arms, F, T) if len(arms) == 2 else (F, T))
        F2, T2 = _stiff_newton(sim, g, F2, T2, overlap)
        after = _grain_residuals(sim, F2, T2)[g]
        if after > tol and _fall_alone(sim, g, tol):
            F2, T2 = sim.static_forces()
            after = _grain_residuals(sim, F2, T2)[g]
        if np.isfinite(after) and after < res[g]:
            F, T = F2, T2
            moved += 1
        else:
            _restore(sim, state)     # back to the state whose forces are F, T
    return moved


def _few_grains(n):
    """How many grains `balance_grains` takes on at most (of n)."""
    return max(20, n // 100)


def _few_above(sim, tol):
    """Whether at most `_few_grains` grains were above `tol` at the last step."""
    res = _grain_residuals(sim, sim.fout[:, :3], sim.fout[:, 3:])
    return int(np.sum(res > tol)) <= _few_grains(len(res))


def _loads_residual(sim):
    """Largest |F|/(m g), |T|/(m g r) of the last step (the kernel's `fout`)."""
    return float(np.max(_grain_residuals(sim, sim.fout[:, :3], sim.fout[:, 3:])))


def fire_relax(sim, *, tol, max_steps, max_step=None, chunk=500, progress=None, log=None,
               method="fire", alpha=0.7, mass_scaling=MASS_SCALING, stall=None):
    """Minimise on the running simulation until the largest residual force and torque are
    below `tol` × weight with every grain touching something, or `max_steps`: by Cundall's
    local damping (``method="local"``, factor `alpha`) or FIRE (``"fire"``). FIRE's step grows
    up to `max_step` × dt, or by default (None) up to 1/ω_max of the contact network at its
    current overlaps (`Simulation.stable_step`, re-evaluated every `chunk` steps): under
    gravity the Hertz contacts are far softer than the Rayleigh time dt is made for (a
    300-grain box: 1/ω_max ≈ 20 dt). With `mass_scaling` (> 0, the floor of the factor) and
    the adaptive step, grain k's inertial mass and moment are × f_k = rate_k / max rate
    (`Simulation.contact_rates`; 1 without contacts), re-evaluated with the step, and the
    contact dampers are off (sized for the true masses, they would be unstable at f m). With
    `stall` (chunks) it also stops when the residual fell, but by less than 10 %, over the last
    `stall` chunks with only a few grains (`_few_grains`) above `tol`: a minimiser crawling
    along the soft modes of those grains (`balance_grains`), or when it grew in each of the
    last `stall` chunks with as few above `tol` (a grain leaving an unstable perch: the
    default 5 000-grain cup's soft stage spent 20 k steps so, `_fall_alone`).
    Measured (one filling each): `relax` on a poured 500-grain cup stiffened by 10 + 5 dynamic
    steps, final minimisation 151 k → 61 k steps; the default `relax` on the poured 1 500-grain
    cup (μ = 0.5, seed 3) 111 k → 89 k steps, 35 → 31 s CPU. Returns (steps, residual, FIRE
    stops)."""
    if method == "fire":
        sim.start_fire(2.0 if max_step is None else max_step)
    elif method == "local":
        sim.start_local_damping(alpha)
    else:
        raise ValueError(f"`method` must be 'local' or 'fire', got {method!r}")
    done = 0
    res = np.inf
    history = []
    dt0 = sim.dt
    betas = sim.beta, sim.beta_w
    scaled = bool(mass_scaling) and max_step is None
    if scaled:
        # the contact dampers η = β√(m* k) are sized for the true masses: explicit at the scaled
        # ones they would be unstable (η dt/(f m) > 2); the minimiser dissipates instead
        sim.beta = sim.beta_w = 0.0
    while done < max_steps:
        if scaled:
            rate = sim.contact_rates()
            top = float(rate.max())
            big = max(dt0, min(1 / math.sqrt(top), 200 * dt0)) if top > 0 else dt0
            f = np.clip(rate / top, mass_scaling, 1.0) if top > 0 else np.ones_like(rate)
            f[rate == 0] = 1.0
            sim.scale_masses(f)
            if method == "fire":
                sim.fire[4] = big
                sim.fire[3] = min(sim.fire[3], big)
            else:
                sim.dt = big
        elif max_step is None:
            big = max(dt0, min(sim.stable_step(), 200 * dt0))
            if method == "fire":
                sim.fire[4] = big
                sim.fire[3] = min(sim.fire[3], big)
            else:
                sim.dt = big
        state = _save(sim, moving=True) if scaled else None
        try:
            done += sim.run(min(chunk, max_steps - done), progress=progress)
        except FloatingPointError:
            if not scaled:
                raise
            # the scaled step is stable for the contacts it was sized on: one that closes
            # within the chunk on a grain made light can break it (a frictionless 300-grain
            # cup stiffened by `relax`); the chunk again at the true masses, to the end
            _restore(sim, state)
            scaled = False
            sim.scale_masses(None)
            sim.beta, sim.beta_w = betas
            sim.dt = dt0
            continue
        res = _loads_residual(sim)
        history.append(res)
        if log is not None:
            log.append((sim.steps, res, sim.grains_without_contact))
        if res < tol and sim.grains_without_contact == 0:
            break
        if (stall and len(history) > stall and _few_above(sim, tol)
                and (0.9 * history[-1 - stall] < res <= history[-1 - stall]
                     or all(b > a for a, b in zip(history[-1 - stall:-1], history[-stall:],
                                                  strict=True)))):
            break
    stops = int(sim.fire[7])
    sim.scale_masses(None)
    sim.beta, sim.beta_w = betas
    sim.stop_fire()
    sim.dt = dt0
    return done, res, stops


def settle_static(sim, *, tol=0.1 * C.STATIC_FORCE, max_steps=200_000, newton_start=1e-3,
                  max_newton=20, rounds=4, max_step=None, method="fire", balance=True,
                  progress=None, verbose=False):
    """Take the running simulation `sim` (true stiffness) to a static state in place.

    Rounds (at most `rounds`) of local damping or FIRE (`method`, rolling resistance off, at
    most `max_steps` steps), the first aiming at `newton_start` × the weight, each next one
    10 × lower, down to `tol`, with every grain touching something. With `balance`, between
    rounds, when only a few grains are left above `tol` (or above the round's aim when it ran
    out of steps or stalled), `balance_grains` moves them alone (at most ``MAX_BALANCING``
    times; when the round after it ends above 3 × the residual it started from, it is undone
    and not tried again, and the rounds then run to their aim or step budget), and Newton
    (module docstring) runs when a round gained less than 2×. Without `balance` (`relax`'s
    soft stages) as before numba-6: Newton also once the residual is below `newton_start`, and
    the aim lowered only after Newton. Returns the log: steps, FIRE stops, rounds followed by
    `balance_grains`, Newton iterations and factorisations, the residual reached, seconds.
    """
    t0 = time.perf_counter()
    info = {"steps": 0, "fire_stops": 0, "newton_iterations": 0, "factorisations": 0,
            "rounds": 0, "balanced": 0}
    # rolling resistance is a damper in the engine (viscous below ω_c), not a static torque,
    # and the linear response has none: the static state is the one the springs balance
    rolling = (sim.material.get("rolling_friction"), sim.wall_material.get("rolling_friction"))
    sim.material["rolling_friction"] = sim.wall_material["rolling_friction"] = 0.0
    res = last = np.inf
    aim = max(tol, newton_start)
    balancing, undo = bool(balance), None
    for k in range(rounds):
        info["rounds"] += 1
        steps, res, stops = fire_relax(sim, tol=aim, max_steps=max_steps, max_step=max_step,
                                       method=method, progress=progress,
                                       stall=STALL_CHUNKS if balancing and k < rounds - 1 else None)
        info["steps"] += steps
        info["fire_stops"] += stops
        F, T = sim.static_forces()
        pk, touch = _touching(sim)
        res = _residual(sim, F, T, touch)
        if verbose:
            print(f"  FIRE: {steps} steps, residual {res:.3e}, {int((~touch).sum())} without contact")
        if res <= tol and touch.all():
            break
        if undo is not None and res > 3 * undo[1]:
            # the round after the last balancing ended well above where it started (the moved
            # grains' neighbours did not settle): undone, and left to the minimiser from there
            _restore(sim, undo[0])
            F, T = sim.static_forces()
            pk, touch = _touching(sim)
            res = _residual(sim, F, T, touch)
            balancing = False
            info["balancing_undone"] = True
        undo = None
        if k == rounds - 1:
            break
        # a few grains left above `tol` (or, when the round ended on its step budget, above its
        # aim): balanced one by one, the next round settles their neighbours
        if balancing and info["balanced"] >= MAX_BALANCING:
            balancing = False
        if balancing:
            state = _save(sim, moving=True)
            if balance_grains(sim, tol):
                info["balanced"] += 1
                undo, aim = (state, res), tol
                continue
            if res > aim and balance_grains(sim, aim):
                info["balanced"] += 1
                undo = (state, res)
                continue
        # Newton when a whole round gained less than 2× (many grains stalled); its steps are
        # accepted only when the residual falls
        stalled = res > 0.5 * last
        last = res
        if (stalled or (not balance and res < newton_start)) and touch.all():
            res, touch = _newton(sim, tol, max_newton, info, verbose=verbose)
            if res <= tol and touch.all():
                break
            aim = max(tol, min(res, aim) / 10)
        elif balance:
            aim = max(tol, min(res, aim) / 10)
    for mat, val in zip((sim.material, sim.wall_material), rolling, strict=True):
        if val is None:
            mat.pop("rolling_friction", None)
        else:
            mat["rolling_friction"] = val
    info["residual"] = res
    info["seconds"] = time.perf_counter() - t0
    return info


def make_static(packing, *, tol=0.1 * C.STATIC_FORCE, restitution=None, strict=None,
                progress=None, verbose=False, **kw):
    """`packing` (true stiffness, nearly settled) taken to the static criterion.

    Parameters
    ----------
    packing : Packing with ``geometry["walls"]`` (from `prepare`, or read from LAMMPS)
    tol : residual force aimed at (× weight; the criterion is ``STATIC_FORCE``)
    restitution : contact restitution during the minimisation (default 0.5)
    strict : raise `NotStaticError` when the criterion is missed (default
        `config.REQUIRE_STATIC`); else the report says so
    **kw : passed to `settle_static` (``max_steps``, ``newton_start``, ``max_step``, ...)

    Returns a new Packing at rest, its provenance extended by ``static`` (`static_report`) and
    ``make_static`` (the solver's log). Raises `NotStaticError` naming the number that missed.
    """
    if not packing.geometry.get("walls"):
        raise ValueError("`packing.geometry` has no 'walls'")
    e = restitution if restitution is not None else C.RESTITUTION
    sim = Simulation.from_packing(packing, damping={"restitution": e})
    log = settle_static(sim, tol=tol, progress=progress, verbose=verbose, **kw)
    geo = {k: v for k, v in packing.geometry.items() if k != "walls"}
    return finish(sim, geo, dict(packing.provenance), log, strict=strict)


def finish(sim, geometry, provenance, log, strict=None):
    """The simulation's state as a Packing carrying its static report (``provenance["static"]``)
    and the solver's log; raises `NotStaticError` if not static and `strict` (default
    `config.REQUIRE_STATIC`)."""
    pk = sim.to_packing(geometry=geometry, provenance=provenance)
    rep = static_report(pk)
    pk.provenance["static"] = rep
    pk.provenance["make_static"] = log
    strict = C.REQUIRE_STATIC if strict is None else strict
    if strict and not rep["static"]:
        raise NotStaticError(f"the packing is not static: {_describe(rep)}", rep)
    return pk
