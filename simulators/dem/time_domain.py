"""The dynamic effective mass measured in the time-domain engine, the check of the linear response.

The cup of a static packing is given a small broadband motion W(t) in
`simulators.dem.engine.Simulation`; the force F(t) that the walls exert on the grains (the first
line of paper Eq. `netforce`, summed over every wall, damping forces included) is recorded, and

    M̃(ω) = F̂(ω) / Â(ω),   X̂(ω) = ∫ x(t) e^(+iωt) dt   (the e^(−iωt) convention),

with a = Ẅ the cup's acceleration, because in the linear regime F = −ω² M̃ W, Eq. `netforce`.
The same number is computed by `simulators.dem.response` from the linearised equations of
motion (Eqs. `EoM2`, `EoM3`, `fdep`); the two must agree when the engine stays linear.

What that takes (measured on the engine's frictionless boxes of 20–200 grains):

1. A static reference state. The engine's prepared frictionless packings are not static (their
   provenance says ``settled: False``): they keep compacting, the median grain speed still
   ≈ 1e-4 m/s after 30 ms of extra damped running at tungsten's stiffness, and that creep — not
   the drive — swamped the earlier time-domain measurement. `static_state` therefore drops the
   grains without contacts, runs the engine with contact damping and a global drag until the
   kinetic energy and the unbalanced force are small (≈ 0.2 s of simulated time for 200
   grains; the creep time does not depend on the stiffness, its number of steps grows as √E),
   then minimises the potential energy of the engine's own force law (Hertz normal forces,
   energy (8/15)E*√R* δ^(5/2), and gravity; frictionless contacts are conservative) by
   Levenberg–Marquardt-damped Newton steps with the exact Hessian (Hertz tangent stiffness plus
   the geometric stiffness of the static forces). The largest residual force ends at the
   round-off floor of the overlaps (≈ 1e-10 of a grain's weight) and the Hessian's smallest
   eigenvalue is checked (a minimum, not a saddle; grains resting on the floor alone have exact
   horizontal zero modes, harmless because nothing couples them to a vertical drive).
2. An engine run from that state with the cup driven, less the static force (or, with
   ``reference=True``, less an undriven run, whose drift is then reported: ≈ 1e-10 of the
   signal, i.e. the state is static for the engine too); the drive is a smooth step of the cup, W(t) = (A/2)(1 +
   erf((t − t₀)/σ)) (``drive="step"``, acceleration spectrum ∝ ω e^(−ω²σ²/4), flatter at low
   frequency than a pulse's) or a Gaussian pulse W = A e^(−((t − t₀)/σ)²) (``drive="pulse"``),
   σ = 1/(2π f_max). A is chosen from the physics: below the first resonance the drive modulates
   gravity, so contact forces change by ≈ a/g (``accel_fraction`` of g at the peak), and no
   contact may move by more than ``overlap_fraction`` of the median overlap; the run records the
   largest relative change of every contact's overlap and whether any contact opened or a new
   one closed.
3. Force and acceleration are averaged over the same chunks of steps (a common boxcar filter,
   so nothing aliases and like is compared with like) and transformed at the requested
   frequencies. A record of length T truncates ringing that has not decayed; with ``window`` =
   α > 0 both signals are multiplied by e^(−αt), which is exactly the transform at the complex
   frequency ω + iα (compare with the linear response there, as `time_domain_effective_mass`
   reports in ``info["omega"]``).

4. What remains is the engine's own discretisation: its contact damping acts on the half-step
   velocity v(n − ½) while the positions are at step n, a lag of dt/2, so the damping part of
   the force is off by ≈ ω dt/2 (1 % at 10 kHz on the 20-grain box; halving dt halves it).

The linear system to compare with: ``linear_response(info["packing"], damping="local",
beta=info["beta"], geometric=True, air=False)`` — the engine's contact damping η_n = β√(m* k_n)
on grain pairs and walls alike (m* = m for a wall), no tangential force (μ = 0), no air drag,
and the geometric stiffness of the static normal forces that the engine's rotating normals
carry (negligible here, δ/ℓ ≈ 1e-6).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree
from scipy.special import erf

from simulators.dem import config as C
from simulators.dem import contact_law as law
from simulators.dem.detect import overlapping_pairs, wall_gap

__all__ = ["static_state", "time_domain_effective_mass"]


# ---------------------------------------------------------------- the static state

def _hertz(overlap, e_star, r_star):
    """(force, tangent stiffness, energy) of Hertz contacts (`analysis.contacts`)."""
    from analysis.contacts import hertz_energy, hertz_force, hertz_tangent_stiffness

    if np.size(overlap) == 0:
        z = np.zeros(0)
        return z, z, z
    args = (np.asarray(overlap, float), e_star, np.asarray(r_star, float))
    return (np.atleast_1d(hertz_force(*args)), np.atleast_1d(hertz_tangent_stiffness(*args)),
            np.atleast_1d(hertz_energy(*args)))

class _Energy:
    """Potential energy, forces and Hessian of frictionless Hertz spheres with gravity and walls.

    The engine's force law exactly (`simulators.dem.kernels.run_steps`): pair overlap
    δ = r_i + r_j − |x_j − x_i|, F = (4/3)E*√(R*δ)δ along the centre line; plane wall
    δ = r − (x − p)·n; cylinder side δ = r − (R − ρ).
    """

    def __init__(self, radii, masses, material, wall_material, walls, gravity):
        self.r = np.asarray(radii, float)
        self.m = np.asarray(masses, float)
        E, nu = float(material["young"]), float(material["poisson"])
        Ew, nuw = float(wall_material["young"]), float(wall_material["poisson"])
        self.Es = float(law.effective_young(E, nu, E, nu))
        self.Esw = float(law.effective_young(E, nu, Ew, nuw))
        self.walls = walls
        self.g = np.asarray(gravity, float)
        self.n = len(self.r)

    def pairs(self, x):
        return overlapping_pairs(x, self.r)

    def walls_of(self, x):
        """(grains, inward normals, overlaps, ρ for a cylinder side or None) of every wall."""
        out = []
        for wl in self.walls:
            gap, nrm = wall_gap(wl, x)
            hit = np.flatnonzero(self.r - gap > 0)
            rho = wl["radius"] - gap[hit] if wl["type"] == "cylinder" else None
            out.append((hit, nrm[hit], (self.r - gap)[hit], rho))
        return out

    def evaluate(self, x, x_ref, hessian=True):
        """(energy relative to x_ref's gravity term, force (n, 3), Hessian or None, info)."""
        n = self.n
        f = self.m[:, None] * self.g[None, :]
        energy = -float(np.sum(self.m[:, None] * self.g * (x - x_ref)))
        rows, cols, vals = [], [], []
        p, d, dist, ov = self.pairs(x)
        i, j = p[:, 0], p[:, 1]
        Rs = self.r[i] * self.r[j] / (self.r[i] + self.r[j])
        F, kn, e_pair = _hertz(ov, self.Es, Rs)
        energy += float(np.sum(e_pair))
        nrm = d / dist[:, None]
        np.add.at(f, j, F[:, None] * nrm)
        np.add.at(f, i, -F[:, None] * nrm)
        kmin = np.inf
        if hessian and len(p):
            kmin = min(kmin, float(kn.min()))
            nn = nrm[:, :, None] * nrm[:, None, :]
            blk = kn[:, None, None] * nn - (F / dist)[:, None, None] * (np.eye(3) - nn)
            for a_, b_, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
                rr = (3 * a_[:, None, None] + np.arange(3)[None, :, None]).repeat(3, 2)
                cc = (3 * b_[:, None, None] + np.arange(3)[None, None, :]).repeat(3, 1)
                rows.append(rr.ravel())
                cols.append(cc.ravel())
                vals.append((s * blk).ravel())
        nwc = 0
        for hit, wn, ovw, rho in self.walls_of(x):
            Fw, kn, e_wall = _hertz(ovw, self.Esw, self.r[hit])
            energy += float(np.sum(e_wall))
            np.add.at(f, hit, Fw[:, None] * wn)
            nwc += len(hit)
            if hessian and len(hit):
                kmin = min(kmin, float(kn.min()))
                nn = wn[:, :, None] * wn[:, None, :]
                blk = kn[:, None, None] * nn
                if rho is not None:   # the side of a cylinder: its normal turns with the grain
                    pxy = np.diag([1.0, 1.0, 0.0])
                    blk = blk + (Fw / rho)[:, None, None] * (pxy - nn)
                rr = (3 * hit[:, None, None] + np.arange(3)[None, :, None]).repeat(3, 2)
                cc = (3 * hit[:, None, None] + np.arange(3)[None, None, :]).repeat(3, 1)
                rows.append(rr.ravel())
                cols.append(cc.ravel())
                vals.append(blk.ravel())
        H = None
        if hessian:
            if rows:
                H = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                          np.concatenate(cols))), shape=(3 * n, 3 * n))
            else:
                H = sp.csr_matrix((3 * n, 3 * n))
        info = {"pairs": p, "n_pairs": len(p), "n_walls": nwc, "kmin": kmin}
        return energy, f, H, info


def _frictionless(packing):
    mu = float(packing.material.get("friction", 0.0))
    muw = float((packing.wall_material or {}).get("friction", mu))
    return mu == 0.0 and muw == 0.0


def _settle(packing, keep, settle_time, settle_drag, beta, settle_ke, settle_force):
    """Damped engine run (contact damping β and a global drag) until nearly static."""
    from simulators.dem.engine import Simulation

    sim = Simulation(packing.positions[keep], packing.radii[keep], packing.material,
                     packing.wall_material, packing.geometry["walls"], gravity=packing.gravity,
                     damping={"ratio": beta}, global_damping=settle_drag)
    g = float(np.linalg.norm(packing.gravity)) or 9.81
    scale = float(np.sum(sim.m) * g * 2 * sim.r.mean())
    state = {}

    def done(s):
        state["ke"], state["ufr"] = s.kinetic_energy / scale, s.unbalanced_force_ratio
        return state["ke"] < settle_ke and state["ufr"] < settle_force

    nsteps = int(math.ceil(settle_time / sim.dt))
    chunk = max(1, int(math.ceil(0.5e-3 / sim.dt)))
    taken = sim.run(nsteps, chunk=chunk, callback=done)
    x = sim.x[np.argsort(sim.order)]
    return x, {"steps": int(taken), "time": taken * sim.dt, "kinetic_energy_ratio": state["ke"],
               "unbalanced_force_ratio": state["ufr"],
               "settled": bool(state["ke"] < settle_ke and state["ufr"] < settle_force)}


def static_state(packing, *, tol=1e-12, max_iter=300, drop_rattlers=True, settle_time=0.5,
                 settle_drag=300.0, settle_beta=0.3, settle_ke=1e-9, settle_force=3e-3,
                 verbose=False):
    """A frictionless packing relaxed to mechanical equilibrium of the engine's force law.

    Rattlers (grains without a contact) are removed, then the potential energy (Hertz + gravity)
    is minimised by Levenberg–Marquardt-damped Newton steps with the exact Hessian; the contact
    set is re-detected at every trial step (it may change while the grains settle) and must be
    unchanged over the final steps. Converged when the largest unbalanced force is below `tol`
    × the grain's weight (or stops improving at the round-off floor, reported).

    Returns (Packing, info) — info: ``residual`` (max |F_i|/(m_i g)), ``iterations``,
    ``removed`` (indices of the input's grains dropped), ``min_eigenvalue`` (smallest
    eigenvalue of M^(−1/2) H M^(−1/2), rad²/s², positive at a minimum), ``moved`` (largest
    displacement from the input, m).
    """
    from simulators.dem.engine import Simulation

    if not _frictionless(packing):
        raise ValueError("`static_state` needs a frictionless packing (material and wall "
                         "friction 0): tangential springs are history-dependent, not an energy")
    walls = packing.geometry.get("walls")
    if not walls:
        raise ValueError("`packing.geometry` has no 'walls'")
    keep = np.ones(packing.n_particles, bool)
    if drop_rattlers:
        keep[:] = False
        keep[packing.contacts.pairs.ravel()] = True
        keep[packing.wall_contacts.particle] = True
    settle_info = None
    if settle_time > 0:
        xs, settle_info = _settle(packing, keep, settle_time, settle_drag, settle_beta,
                                  settle_ke, settle_force)
        if verbose:
            print(f"  settle: {settle_info}")
        x0 = xs
    else:
        x0 = packing.positions[keep].copy()
    if drop_rattlers:    # grains that the settling left without a contact
        probe = _Energy(packing.radii[keep], packing.masses[keep], packing.material,
                        packing.wall_material, walls, packing.gravity)
        touch = np.zeros(len(x0), bool)
        touch[probe.pairs(x0)[0].ravel()] = True
        for hit, *_ in probe.walls_of(x0):
            touch[hit] = True
        idx = np.flatnonzero(keep)
        keep[idx[~touch]] = False
        x0 = x0[touch]
    r = packing.radii[keep]
    m = packing.masses[keep]
    en = _Energy(r, m, packing.material, packing.wall_material, walls, packing.gravity)
    g = float(np.linalg.norm(packing.gravity)) or 9.81
    weight = m * g
    x = x0.copy()
    E, f, H, inf = en.evaluate(x, x0)
    kscale = np.median(H.diagonal()[H.diagonal() > 0])
    lam = 1e-3
    res = float(np.max(np.linalg.norm(f, axis=1) / weight))
    best = res
    stall = 0
    it = 0
    history = []
    for it in range(1, max_iter + 1):
        if res < tol:
            break
        accepted = False
        for _ in range(40):
            A = (H + lam * kscale * sp.identity(H.shape[0])).tocsc()
            try:
                dx = spla.spsolve(A, f.ravel()).reshape(-1, 3)
            except RuntimeError:
                lam *= 10
                continue
            if not np.all(np.isfinite(dx)):
                lam *= 10
                continue
            x_new = x + dx
            E_new, f_new, H_new, inf_new = en.evaluate(x_new, x0)
            res_new = float(np.max(np.linalg.norm(f_new, axis=1) / weight))
            # energy descent; at the round-off floor of E (|ΔE| ~ 1e-16 |E|) the force decides
            floor = 1e-13 * (abs(E) + 1e-30)
            if E_new < E - 0.0 or (abs(E_new - E) <= floor and res_new < res):
                accepted = True
                break
            lam *= 4
        if not accepted:
            break
        same_contacts = (inf_new["n_pairs"] == inf["n_pairs"] and inf_new["n_walls"] == inf["n_walls"]
                         and np.array_equal(inf_new["pairs"], inf["pairs"]))
        x, E, f, H, inf, res = x_new, E_new, f_new, H_new, inf_new, res_new
        lam = max(lam / 5, 1e-14)
        history.append((it, res, lam, same_contacts))
        if verbose:
            print(f"  newton {it}: residual {res:.3e} (×weight), λ {lam:.1e}, "
                  f"contacts {inf['n_pairs']}+{inf['n_walls']}{'' if same_contacts else ' changed'}")
        if res < 0.5 * best:
            best = res
            stall = 0
        else:
            stall += 1
            if stall >= 3 and res < 1e-8:
                break      # the round-off floor
    # the Hessian at the final state: a minimum, and the grains that carry no load
    Hd = H.toarray()
    sinv = 1.0 / np.sqrt(np.repeat(m, 3))
    ev = np.linalg.eigvalsh(sinv[:, None] * Hd * sinv[None, :])
    sim = Simulation(x, r, packing.material, packing.wall_material, walls,
                     gravity=packing.gravity, sort=False)
    prov = dict(packing.provenance)
    prov["static_state"] = {"residual": res, "iterations": it, "removed": int((~keep).sum()),
                            "settle": settle_info}
    pk = sim.to_packing(geometry={k: v for k, v in packing.geometry.items() if k != "walls"},
                        provenance=prov)
    info = {"residual": res, "iterations": it, "removed": np.flatnonzero(~keep),
            "min_eigenvalue": float(ev[0]), "eigenvalues": ev,
            "moved": float(np.max(np.linalg.norm(x - x0, axis=1))), "history": history,
            "n_pairs": inf["n_pairs"], "n_walls": inf["n_walls"], "settle": settle_info}
    return pk, info


# ---------------------------------------------------------------- the drive
def _drive(kind, A, sigma, t0):
    """(motion(t) -> (offset, velocity) for the engine, acceleration a(t)) along z."""
    if kind == "step":
        def w(t):
            return 0.5 * A * (1 + erf((t - t0) / sigma))

        def v(t):
            return A / (sigma * math.sqrt(math.pi)) * np.exp(-((t - t0) / sigma) ** 2)

        def acc(t):
            s = (t - t0) / sigma
            return -2 * s / sigma * A / (sigma * math.sqrt(math.pi)) * np.exp(-s * s)
        peak = A * math.sqrt(2) * math.exp(-0.5) / (sigma**2 * math.sqrt(math.pi))
    elif kind == "pulse":
        def w(t):
            return A * np.exp(-((t - t0) / sigma) ** 2)

        def v(t):
            return A * np.exp(-((t - t0) / sigma) ** 2) * (-2 * (t - t0) / sigma**2)

        def acc(t):
            g = np.exp(-((t - t0) / sigma) ** 2)
            return A * g * (4 * (t - t0) ** 2 / sigma**4 - 2 / sigma**2)
        peak = 2 * A / sigma**2
    else:
        raise ValueError(f"`drive` must be 'step' or 'pulse', got {kind!r}")

    def motion(t):
        t = np.asarray(t, float)
        off = np.zeros((t.size, 3))
        vel = np.zeros((t.size, 3))
        off[:, 2] = w(t)
        vel[:, 2] = v(t)
        return off, vel

    return motion, acc, peak


class _Recorder:
    """Callback: the chunk-mean force of the walls on the grains (z), and the contact state."""

    def __init__(self, sim, packing, monitor_every):
        inv = np.argsort(sim.order)
        pc, wc = packing.contacts, packing.wall_contacts
        self.i, self.j = inv[pc.pairs[:, 0]], inv[pc.pairs[:, 1]]
        self.rs = sim.r[self.i] + sim.r[self.j]
        self.d0 = pc.overlaps.copy()
        self.p = inv[wc.particle]
        self.wn = wc.normals.copy()
        self.wpt = np.array([packing.geometry["walls"][q]["point"] for q in wc.wall], float) \
            if len(wc) else np.zeros((0, 3))
        self.dw0 = wc.overlaps.copy()
        if any(wl["type"] != "plane" for wl in packing.geometry["walls"]):
            self.p = self.p[:0]      # overlaps monitored for planes only
        # near pairs that are not in contact: must not close
        tree = cKDTree(sim.x)
        near = np.sort(tree.query_pairs(2 * sim.r.max() * 1.01, output_type="ndarray"), axis=1)
        cont = {(min(a, b), max(a, b)) for a, b in zip(self.i, self.j, strict=True)}
        self.near = np.array([q for q in map(tuple, near) if q not in cont], int).reshape(-1, 2)
        self.every = max(1, int(monitor_every))
        self.forces, self.calls = [], 0
        self.max_rel = 0.0
        self.min_ratio = np.inf
        self.min_gap = np.inf
        self.sim = sim

    def _overlaps(self, s):
        x = s.x
        dp = self.rs - np.linalg.norm(x[self.j] - x[self.i], axis=1)
        gapw = np.einsum("ka,ka->k", x[self.p] - self.wpt - s.boff[0], self.wn)
        dw = s.r[self.p] - gapw
        return dp, dw

    def check(self, s):
        dp, dw = self._overlaps(s)
        rel = np.concatenate([np.abs(dp - self.d0) / self.d0, np.abs(dw - self.dw0[:len(dw)])
                              / self.dw0[:len(dw)]]) if len(dw) else np.abs(dp - self.d0) / self.d0
        self.max_rel = max(self.max_rel, float(rel.max(initial=0.0)))
        ratio = np.concatenate([dp / self.d0, dw / self.dw0[:len(dw)]])
        self.min_ratio = min(self.min_ratio, float(ratio.min(initial=np.inf)))
        if len(self.near):
            x = s.x
            gap = np.linalg.norm(x[self.near[:, 1]] - x[self.near[:, 0]], axis=1) \
                - s.r[self.near[:, 0]] - s.r[self.near[:, 1]]
            self.min_gap = min(self.min_gap, float(gap.min()))

    def __call__(self, s):
        self.forces.append(-sum(v[2] for v in s.mean_wall_force(by="wall").values()))
        s.reset_wall_average()
        self.calls += 1
        if self.calls % self.every == 0:
            self.check(s)
        return False


def _engine_run(packing, beta, nsteps, chunk, motion, monitor_every, dt_fraction):
    from simulators.dem.engine import Simulation

    sim = Simulation.from_packing(packing, damping={"ratio": beta}, wall_damping={"ratio": beta},
                                  global_damping=0.0, dt_fraction=dt_fraction)
    rec = _Recorder(sim, packing, monitor_every)
    rec.check(sim)
    sim.reset_wall_average()
    t0 = time.perf_counter()
    sim.run(nsteps, motion=motion, chunk=chunk, callback=rec)
    rec.check(sim)
    return sim, rec, time.perf_counter() - t0


def time_domain_effective_mass(packing, freq_hz, *, beta=None, drive="step", amplitude=None,
                               accel_fraction=1e-3, overlap_fraction=0.05, f_max=12e3,
                               duration=10e-3, window=0.0, chunk=10, monitor_every=10,
                               relax=True, reference=False, static_tol=1e-12,
                               dt_fraction=None):
    """M̃(ω) of a frictionless packing measured in the time-domain engine (Eq. `netforce`).

    Parameters
    ----------
    packing : Packing (frictionless, prepared by the engine)
    freq_hz : frequencies (Hz) at which to evaluate F̂/Â
    beta : contact damping ratio η_n = β√(m* k_n) of the engine (grains and walls); default
        the one of restitution 0.5 (`simulators.dem.engine.damping_ratio`)
    drive : "step" (smoothed displacement step) or "pulse" (Gaussian), σ = 1/(2π f_max)
    amplitude : drive amplitude A (m); default the largest A with peak acceleration ≤
        `accel_fraction` g and A ≤ `overlap_fraction` × the median overlap
    duration : record length (s), long enough for the response to ring down
    window : α (1/s) of an exponential window e^(−αt) on both signals: the result is then
        M̃ at ω + iα (info["omega"])
    chunk : steps per force sample (the force and the acceleration are averaged over it)
    monitor_every : check every contact's overlap every this many chunks
    dt_fraction : engine timestep as a fraction of the Rayleigh time (default the engine's)
    relax : first take the packing to its static state (`static_state`); False uses it as is
    reference : difference with an undriven run (True, and report its drift), or subtract the
        static force of the first chunk (False: from a static state the undriven engine stays
        put, its force drifting by ≈ 1e-10 of the signal)

    Returns (M̃ (complex, kg, shaped like `freq_hz`), info) — info holds ``packing`` (the static
    state the comparison must use), ``beta``, ``omega`` (the complex frequencies), ``amplitude``,
    ``peak_accel``, ``dt``, ``steps``, ``samples``, ``max_overlap_change`` (largest |Δδ|/δ over
    every contact during the driven run), ``min_overlap_ratio``, ``opened`` (a contact opened),
    ``closed`` (a new contact formed), ``drift`` (largest |F − F(0)| of the undriven run, N),
    ``signal`` (M₀ × peak acceleration, N), ``static`` (the `static_state` info), times.
    """
    from simulators.dem.engine import damping_ratio

    f = np.asarray(freq_hz, float)
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("`freq_hz` must be positive and finite")
    if drive not in ("step", "pulse"):
        raise ValueError(f"`drive` must be 'step' or 'pulse', got {drive!r}")
    for name, v in (("duration", duration), ("f_max", f_max), ("accel_fraction", accel_fraction),
                    ("overlap_fraction", overlap_fraction)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"`{name}` must be positive, got {v}")
    if window < 0:
        raise ValueError(f"`window` must be ≥ 0, got {window}")
    beta = damping_ratio(None) if beta is None else float(beta)
    t_start = time.perf_counter()
    static_info = None
    if relax:
        packing, static_info = static_state(packing, tol=static_tol)
    elif not _frictionless(packing):
        raise ValueError("the time-domain check needs a frictionless packing")
    t_static = time.perf_counter() - t_start
    g = float(np.linalg.norm(packing.gravity)) or 9.81
    dmed = float(np.median(np.concatenate([packing.contacts.overlaps,
                                           packing.wall_contacts.overlaps])))
    sigma = 1.0 / (2 * math.pi * f_max)
    t0 = 5 * sigma
    _, _, unit_peak = _drive(drive, 1.0, sigma, t0)
    if amplitude is None:
        A = min(accel_fraction * g / unit_peak, overlap_fraction * dmed)
    else:
        A = float(amplitude)
    motion, acc, peak = _drive(drive, A, sigma, t0)

    from simulators.dem.engine import Simulation

    dt_fraction = C.DT_FRACTION if dt_fraction is None else float(dt_fraction)
    dt = Simulation.from_packing(packing, dt_fraction=dt_fraction).dt
    nchunks = int(math.ceil(duration / (dt * chunk)))
    nsteps = nchunks * chunk
    sim1, rec1, tw1 = _engine_run(packing, beta, nsteps, chunk, motion, monitor_every,
                                    dt_fraction)
    F1 = np.array(rec1.forces)
    if reference:
        _, rec0, tw0 = _engine_run(packing, beta, nsteps, chunk, None, monitor_every,
                                    dt_fraction)
        F0 = np.array(rec0.forces)
    else:
        rec0, tw0 = None, 0.0
        F0 = np.full_like(F1, F1[0])     # the drive starts at e^(−25) of its peak
    dF = F1 - F0
    # the force of step s is evaluated at t_s = s dt; both signals averaged over each chunk
    ts = dt * np.arange(nsteps)
    a = acc(ts).reshape(nchunks, chunk).mean(axis=1)
    tc = ts.reshape(nchunks, chunk).mean(axis=1)
    om = 2 * math.pi * f.ravel() + 1j * window
    ph = np.exp(1j * np.outer(om, tc))
    step = dt * chunk
    Fh = ph @ dF * step
    Ah = ph @ a * step
    M = (Fh / Ah).reshape(f.shape)
    drift = float(np.max(np.abs(F0 - F0[0]))) if reference else float("nan")
    closed = bool(rec1.min_gap <= 0)
    info = {
        "packing": packing, "beta": beta, "omega": om.reshape(f.shape), "drive": drive,
        "amplitude": A, "peak_accel": peak, "sigma": sigma, "dt": dt, "steps": nsteps,
        "samples": nchunks, "duration": nsteps * dt,
        "max_overlap_change": rec1.max_rel, "min_overlap_ratio": rec1.min_ratio,
        "opened": bool(rec1.min_ratio <= 0), "closed": closed, "min_gap": rec1.min_gap,
        "median_overlap": dmed, "drift": drift, "signal": packing.total_mass * peak,
        "tail": float(np.max(np.abs(dF[-max(1, nchunks // 20):]))),
        "force": dF, "time": tc, "accel": a, "static": static_info,
        "time_static": t_static, "time_engine": tw1 + tw0,
        "time_total": time.perf_counter() - t_start,
    }
    return M, info
