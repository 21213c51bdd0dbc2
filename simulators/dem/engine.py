"""The DEM engine: a Python front (`Simulation`) over the numba step loop (`kernels`).

`Simulation` validates and prepares (material mixing and coefficients from
`simulators.dem.contact_law`, the Rayleigh timestep, cell-ordered particles, the half Verlet
list), then advances many steps per compiled call. Walls move as rigid bodies: body 0 is the
container (fixed, or a prescribed displacement series, e.g. shaking or tapping), further
bodies are free along z (a plug resting on the grains, or a stress-controlled plunger).
Each wall keeps its own force sum. `Simulation.to_packing` hands the state over as a `Packing`.
"""

from __future__ import annotations

import math
import time as _time

import numba
import numpy as np

from simulators.dem import config as C
from simulators.dem import contact_law as law
from simulators.dem.detect import detect_contacts, wall_gap
from simulators.dem.packing import Packing


def _positive(name, value):
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"`{name}` must be a positive finite number, got {value!r}")
    return v


def damping_ratio(damping):
    """β of η_n = β √(m* k_n) from ``{"restitution": e}`` or ``{"ratio": β}`` (or a number e)."""
    if damping is None:
        return law.damping_from_restitution(C.RESTITUTION)
    if isinstance(damping, int | float):
        return law.damping_from_restitution(float(damping))
    if "restitution" in damping:
        return law.damping_from_restitution(float(damping["restitution"]))
    if "ratio" in damping:
        b = float(damping["ratio"])
        if b < 0:
            raise ValueError(f"`damping['ratio']` must be ≥ 0, got {b}")
        return b
    raise ValueError(f"`damping` must give 'restitution' or 'ratio', got {damping!r}")


class Simulation:
    """Spheres with Hertz–Mindlin contacts, Coulomb friction, gravity and walls.

    Parameters
    ----------
    positions, radii : (n, 3), (n,) arrays (m)
    material : dict ``young`` (Pa), ``poisson``, ``density`` (kg/m³), ``friction`` and
        optionally ``rolling_friction`` (dimensionless, torque μ_r R* F_n).
    wall_material : dict ``young``, ``poisson``, ``friction`` (``rolling_friction``).
    walls : list of wall dicts (`simulators.dem.detect.plane` / `cylinder`); a wall may name a
        ``body`` (default ``"container"``).
    bodies : optional list of free bodies ``{"name", "mass", "force"}`` (force along z
        including the body's weight, N; ``"damping"`` N s/m) that walls can be attached to.
    damping : ``{"restitution": e}`` (default e = 0.5, met exactly by the Hertz–damped
        collision), ``{"ratio": β}`` explicit, or 0 (``{"ratio": 0}``) for none; applies to
        grain–grain contacts; ``wall_damping`` likewise for walls (default the same).
    global_damping : drag rate γ (1/s): F = −γ m (v − v_container), T = −γ I ω (the rotational
        rate can be set apart through the attribute ``rotational_damping``).
    tangential_damping : η_t/η_n (default 1, as LAMMPS' ``mindlin NULL 1.0``).
    dt : timestep (s); default ``dt_fraction`` × T_R of the smallest grain.
    skin : neighbour skin (m); default 0.1 × the mean diameter.
    stiffness_scale : factor on both Young's moduli (softened preparation; see
        `set_stiffness`).
    threads : numba threads of the step loop (default `config.THREADS`, at most numba's
        pool, ``NUMBA_NUM_THREADS``): 1, the single-pass loop (the fastest on one core); 2 or
        more, the parallel loop (the same pass cut into slabs of grains), whose results are
        the same bit for bit for any number ≥ 2 and differ from one thread's by round-off
        (`kernels.run_steps`).
    """

    def __init__(self, positions, radii, material, wall_material, walls, *, bodies=(),
                 gravity=(0.0, 0.0, -9.81), damping=None, wall_damping=None,
                 global_damping=0.0, tangential_damping=C.TANGENTIAL_DAMPING, dt=None,
                 dt_fraction=C.DT_FRACTION, skin=None, stiffness_scale=1.0,
                 velocities=None, angular_velocities=None, sort=True, threads=None):
        x = np.array(positions, float).reshape(-1, 3)
        n = len(x)
        if n == 0:
            raise ValueError("`positions` is empty")
        r = np.broadcast_to(np.asarray(radii, float), (n,)).copy()
        if np.any(~np.isfinite(r)) or np.any(r <= 0):
            raise ValueError("`radii` must be positive and finite")
        if not np.all(np.isfinite(x)):
            raise ValueError("`positions` must be finite")
        self.threads = C.THREADS if threads is None else int(threads)
        if self.threads < 1:
            raise ValueError(f"`threads` must be ≥ 1, got {threads}")
        self.material = dict(material)
        self.wall_material = dict(wall_material)
        for key in ("young", "poisson", "density"):
            if key not in self.material:
                raise ValueError(f"`material` lacks {key!r}")
        for key in ("young", "poisson"):
            if key not in self.wall_material:
                raise ValueError(f"`wall_material` lacks {key!r}")
        _positive("material['young']", self.material["young"])
        _positive("material['density']", self.material["density"])
        self.material.setdefault("friction", 0.0)
        self.wall_material.setdefault("friction", self.material["friction"])
        rho = self.material["density"]
        self.r = r
        self.m = rho * 4.0 / 3.0 * math.pi * r**3
        self.inertia = 0.4 * self.m * r**2
        self.x = x
        self.v = np.zeros((n, 3)) if velocities is None else np.array(velocities, float).reshape(n, 3)
        self.w = (np.zeros((n, 3)) if angular_velocities is None
                  else np.array(angular_velocities, float).reshape(n, 3))
        self.gravity = np.asarray(gravity, float).reshape(3)
        self.beta = damping_ratio(damping)
        self.beta_w = damping_ratio(wall_damping) if wall_damping is not None else self.beta
        self.global_damping = float(global_damping)
        self.rotational_damping = None  # None: the same rate as `global_damping`
        if self.global_damping < 0:
            raise ValueError(f"`global_damping` must be ≥ 0, got {global_damping}")
        self.gamma_t = float(tangential_damping)
        self.dt_fraction = _positive("dt_fraction", dt_fraction)
        self._dt_given = None if dt is None else _positive("dt", dt)
        self.skin = _positive("skin", skin) if skin is not None else C.SKIN_DIAMETERS * 2 * r.mean()
        self.walls = []
        self.bodies = [{"name": "container", "kind": "fixed"}]
        self.whist = np.zeros((n, 0, 3))
        self.boff = np.zeros((1, 3))
        self.bvel = np.zeros((1, 3))
        self._set_walls(walls, bodies)
        self.f = np.zeros((n, 3))
        self.t = np.zeros((n, 3))
        self.fout = np.zeros((n, 6))
        self.fire = None  # FIRE state (`start_fire`), None: plain velocity Verlet
        self.diag = np.zeros(8)
        self.time = 0.0
        self.steps = 0
        self.rebuilds = 0
        self._first_kick = True
        self.set_stiffness(stiffness_scale)
        self._kernels()
        if sort:
            self._sort()
        else:
            self._build()

    # ------------------------------------------------------------------ setup
    def _set_walls(self, walls, bodies=()):
        """Install walls and free bodies (history and positions kept for unchanged names)."""
        walls = [dict(wl) for wl in walls]
        names = [wl["name"] for wl in walls]
        if len(set(names)) != len(names):
            raise ValueError(f"`walls` have duplicate names: {names}")
        old_names = [wl["name"] for wl in self.walls]
        old_bodies = {b["name"]: (self.boff[k].copy(), self.bvel[k].copy())
                      for k, b in enumerate(self.bodies)}
        old_hist = self.whist
        self.walls = walls
        self.bodies = [{"name": "container", "kind": "fixed"}] + [dict(b) for b in bodies]
        bnames = [b["name"] for b in self.bodies]
        nw = len(walls)
        n = len(self.r)
        self.wtype = np.zeros(nw, np.int64)
        self.wpt = np.zeros((nw, 3))
        self.wnrm = np.zeros((nw, 3))
        self.wrad = np.zeros(nw)
        self.wbody = np.zeros(nw, np.int64)
        self.whist = np.zeros((n, nw, 3))
        for q, wl in enumerate(walls):
            body = wl.get("body", "container")
            if body not in bnames:
                raise ValueError(f"wall {wl['name']!r} names an unknown body {body!r}")
            self.wbody[q] = bnames.index(body)
            if wl["type"] == "plane":
                self.wpt[q] = wl["point"]
                self.wnrm[q] = wl["normal"]
            elif wl["type"] == "cylinder":
                self.wtype[q] = 1
                self.wpt[q, :2] = wl["center"]
                self.wrad[q] = wl["radius"]
            else:
                raise ValueError(f"wall {wl['name']!r} has unknown type {wl['type']!r}")
            if wl["name"] in old_names:
                self.whist[:, q] = old_hist[:, old_names.index(wl["name"])]
        nb = len(self.bodies)
        self.boff = np.zeros((nb, 3))
        self.bvel = np.zeros((nb, 3))
        self.bkind = np.zeros(nb, np.int64)
        self.bmass = np.ones(nb)
        self.bfext = np.zeros(nb)
        self.bdamp = np.zeros(nb)
        for b, body in enumerate(self.bodies):
            if body["name"] in old_bodies:
                self.boff[b], self.bvel[b] = old_bodies[body["name"]]
            if b == 0:
                continue
            self.bkind[b] = 2
            self.bmass[b] = _positive(f"bodies[{b - 1}]['mass']", body["mass"])
            self.bfext[b] = float(body.get("force", -body["mass"] * 9.81))
            self.bdamp[b] = float(body.get("damping", 0.0))
        self.wf_now = np.zeros((nw, 3))
        self.wf_sum = np.zeros((nw, 3))
        self.wf_count = 0

    def reset_wall_average(self):
        """Start a new averaging window for `mean_wall_force`."""
        self.wf_sum[:] = 0.0
        self.wf_count = 0

    def mean_wall_force(self, by="wall"):
        """Force of the grains on each wall averaged over the steps since
        `reset_wall_average` (N) — what a force gauge under the wall reads."""
        if self.wf_count == 0:
            raise ValueError("no steps in the averaging window yet")
        out = {}
        for q, wl in enumerate(self.walls):
            key = wl["name"] if by == "wall" else wl["kind"]
            out[key] = out.get(key, np.zeros(3)) + self.wf_sum[q] / self.wf_count
        return out

    def add_walls(self, walls, bodies=()):
        """Add walls (and the free bodies they ride on) to the running simulation."""
        self._set_walls(self.walls + list(walls), self.bodies[1:] + list(bodies))

    def remove_walls(self, names):
        """Remove the named walls, and bodies that no wall rides on any more."""
        names = set(names)
        keep = [wl for wl in self.walls if wl["name"] not in names]
        used = {wl.get("body", "container") for wl in keep}
        self._set_walls(keep, [b for b in self.bodies[1:] if b["name"] in used])

    def body_index(self, name):
        return [b["name"] for b in self.bodies].index(name)

    @staticmethod
    def _kernels():
        from simulators.dem import kernels

        return kernels

    def set_stiffness(self, scale=1.0):
        """Scale both Young's moduli by `scale` (softened preparation) and reset the timestep.

        The Mindlin springs ξ are rescaled by old/new modulus, so that every tangential force
        k_t ξ (k_t ∝ G) is continuous across the change, as the normal forces are."""
        old = getattr(self, "stiffness_scale", None)
        scale = _positive("scale", scale)
        if old is not None and old != scale:
            self.whist *= old / scale
            if hasattr(self, "hist"):
                self.hist *= old / scale
        self.stiffness_scale = scale
        E, nu = self.material["young"] * scale, self.material["poisson"]
        Ew, nuw = self.wall_material["young"] * scale, self.wall_material["poisson"]
        self.E_star = float(law.effective_young(E, nu, E, nu))
        self.G_star = float(law.effective_shear(E, nu, E, nu))
        self.E_star_w = float(law.effective_young(E, nu, Ew, nuw))
        self.G_star_w = float(law.effective_shear(E, nu, Ew, nuw))
        self.rayleigh_time = law.rayleigh_time(self.r.min(), self.material["density"], E, nu)
        self.dt = self._dt_given if self._dt_given is not None else self.dt_fraction * self.rayleigh_time

    def _params(self):
        P = np.zeros(C.N_PARAMS)
        P[C.DT] = self.dt
        P[C.E_STAR] = self.E_star
        P[C.G_STAR] = self.G_star
        P[C.BETA] = self.beta
        P[C.GAMMA_T] = self.gamma_t
        P[C.MU] = self.material["friction"]
        P[C.MU_ROLL] = self.material.get("rolling_friction", 0.0)
        P[C.E_STAR_W] = self.E_star_w
        P[C.G_STAR_W] = self.G_star_w
        P[C.BETA_W] = self.beta_w
        P[C.MU_W] = self.wall_material["friction"]
        P[C.MU_ROLL_W] = self.wall_material.get("rolling_friction", 0.0)
        P[C.SKIN] = self.skin
        P[C.GLOBAL_DAMP] = self.global_damping
        P[C.GLOBAL_DAMP_ROT] = (self.global_damping if self.rotational_damping is None
                                else self.rotational_damping)
        P[C.GX:C.GZ + 1] = self.gravity
        P[C.ROLL_OMEGA] = C.ROLL_OMEGA_C
        return P

    def _sort(self):
        """Put the grains in cell order (locality); pair history follows, wall history too."""
        k = self._kernels()
        perm = k.cell_order(self.x, 2 * self.r.max() + self.skin)
        self._permute(perm)

    def _permute(self, perm):
        k = self._kernels()
        n = len(self.r)
        pairs = None
        if hasattr(self, "off"):
            pairs = k.list_to_pairs(self.off, self.nbr, self.hist)
        inv = np.empty(n, np.int64)
        inv[perm] = np.arange(n)
        for name in ("x", "v", "w", "r", "m", "inertia", "whist", "f", "t", "fout"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[perm]))
        if hasattr(self, "order"):
            self.order = self.order[perm]
        else:
            self.order = perm.copy()
        self._build(pairs=None if pairs is None else (inv[pairs[0]], inv[pairs[1]], pairs[2]))

    def _build(self, pairs=None):
        k = self._kernels()
        self.inv_m = 1.0 / self.m
        self.inv_i = 1.0 / self.inertia
        off, nbr = k.build_list(self.x, self.r, self.skin)
        if pairs is None and hasattr(self, "off"):
            hist = k.remap_history(self.off, self.nbr, self.hist, off, nbr)
        elif pairs is not None:
            ii, jj, hh = pairs
            swap = ii > jj
            # ξ belongs to the force on j: swapping i and j flips its sign
            hh = np.where(swap[:, None], -hh, hh)
            ii, jj = np.where(swap, jj, ii), np.where(swap, ii, jj)
            hist = k.pairs_to_list(len(self.r), ii, jj, np.ascontiguousarray(hh), off, nbr)
        else:
            hist = np.zeros((len(nbr), 3))
        self.off, self.nbr, self.hist = off, nbr, hist
        self.x0 = self.x.copy()
        self.slab = k.slab_size(self.x, self.r, self.skin)   # the parallel loop's slabs

    # ------------------------------------------------------------------ running
    def _step_kernel(self, *args):
        """`kernels.run_steps`: one thread, the single-pass loop; more, the slab loop on
        `threads` numba threads (at most numba's pool; numba's count restored after)."""
        k = self._kernels()
        before = numba.get_num_threads()
        numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
        try:
            return k.run_steps(*args, self.threads > 1, self.slab)
        finally:
            numba.set_num_threads(before)

    def run(self, nsteps, *, motion=None, chunk=None, callback=None, progress=None,
            resort_every=None):
        """Advance `nsteps` steps.

        Parameters
        ----------
        motion : optional callable ``motion(t) -> (offset (k, 3), velocity (k, 3))`` giving the
            container's prescribed displacement and velocity at times t (array, s).
        chunk : steps per compiled call (diagnostics and callbacks between chunks).
        callback : ``callback(sim) -> bool``; True stops the run (e.g. settled).
        progress : a tqdm-like object with ``update(n)`` or a callable ``progress(done, total)``.
        resort_every : re-sort grains in cell order every this many chunks.

        Returns the number of steps taken.
        """
        nsteps = int(nsteps)
        if nsteps < 0:
            raise ValueError(f"`nsteps` must be ≥ 0, got {nsteps}")
        chunk = nsteps if chunk is None else max(1, int(chunk))
        P = self._params()
        if motion is not None:
            self.bkind[0] = 1
        done = 0
        nchunk = 0
        while done < nsteps:
            ns = min(chunk, nsteps - done)
            nb = len(self.bodies)
            if motion is not None:
                tt = self.time + self.dt * np.arange(ns + 1)
                off, vel = motion(tt)
                series = np.zeros((ns + 1, nb, 6))
                series[:, 0, :3] = np.asarray(off, float).reshape(ns + 1, 3)
                series[:, 0, 3:] = np.asarray(vel, float).reshape(ns + 1, 3)
                for b in range(1, nb):
                    series[:, b, :3] = self.boff[b]
                self.boff[0] = series[0, 0, :3]
                self.bvel[0] = series[0, 0, 3:]
            else:
                series = np.zeros((1, nb, 6))
            first = 0.5 * self.dt if self._first_kick else self.dt
            self.off, self.nbr, self.hist, nreb = self._step_kernel(
                ns, self.x, self.v, self.w, self.f, self.t, self.r, self.m, self.inv_m,
                self.inv_i, self.x0, self.off, self.nbr, self.hist, self.wtype, self.wpt,
                self.wnrm, self.wrad, self.wbody, self.whist, self.boff, self.bvel, self.bkind,
                self.bmass, self.bfext, self.bdamp, series, P, first, self.wf_now, self.wf_sum,
                self.diag, 0, self.fout, self._fire_state())
            if nreb < 0 or not np.all(np.isfinite(self.x)):
                raise FloatingPointError(f"non-finite positions within steps {self.steps} to "
                                         f"{self.steps + ns}: the step is unstable")
            self._first_kick = False
            self.wf_count += ns
            self.rebuilds += nreb
            done += ns
            self.steps += ns
            self.time += ns * self.dt
            nchunk += 1
            if progress is not None:
                if hasattr(progress, "update"):
                    progress.update(ns)
                else:
                    progress(done, nsteps)
            if resort_every and nchunk % resort_every == 0:
                self._sort()
            if callback is not None and callback(self):
                break
        if motion is not None:
            self.bkind[0] = 0
            self.bvel[0] = 0.0
        return done

    def timed_run(self, nsteps):
        """Run `nsteps` in one compiled call; return wall-clock seconds (excluding compilation)."""
        t0 = _time.perf_counter()
        self.run(nsteps)
        return _time.perf_counter() - t0

    def start_fire(self, max_step=2.0):
        """Switch `run` to FIRE minimisation (`kernels.run_steps`), starting at the current
        timestep and growing up to `max_step` × it; `stop_fire` returns to dynamics."""
        k = self._kernels()
        self.fire = np.zeros(k.FIRE_LEN)
        self.fire[0] = 1.0
        self.fire[1] = k.FIRE_ALPHA
        self.fire[3] = self.dt
        self.fire[4] = max_step * self.dt

    def stable_step(self, safety=1.0):
        """`safety` / ω_max of the contact network at its current overlaps (s), ω_max bounded
        from above by `kernels.max_contact_rate`; inf without contacts."""
        k = self._kernels()
        w2 = k.max_contact_rate(self.x, self.r, self.m, 1.0 / self.inertia, self.off, self.nbr,
                                self.wtype, self.wpt, self.wnrm, self.wrad, self.wbody,
                                self.boff, self.E_star, self.G_star, self.E_star_w,
                                self.G_star_w, self.material["friction"],
                                self.wall_material["friction"])
        return safety / math.sqrt(w2) if w2 > 0 else math.inf

    def contact_rates(self):
        """Per grain, the bound of its squared contact frequency (1/s², `kernels.contact_rates`,
        with the true masses): the largest bounds ω²_max; 0 for a grain without contacts."""
        k = self._kernels()
        return k.contact_rates(self.x, self.r, self.m, 1.0 / self.inertia, self.off, self.nbr,
                               self.wtype, self.wpt, self.wnrm, self.wrad, self.wbody, self.boff,
                               self.E_star, self.G_star, self.E_star_w, self.G_star_w,
                               self.material["friction"], self.wall_material["friction"])

    def scale_masses(self, factor=None):
        """Inertial masses and moments × `factor` (n,) for a minimisation (density scaling:
        the statics, gravity m g included, are unchanged; only the path to rest changes);
        None restores the true ones."""
        f = 1.0 if factor is None else np.asarray(factor, float)
        self.inv_m = 1.0 / (self.m * f)
        self.inv_i = 1.0 / (self.inertia * f)

    def start_local_damping(self, alpha=0.7):
        """Switch `run` to Cundall's local damping (`kernels.run_steps`); `stop_fire` ends it."""
        self.fire = np.zeros(self._kernels().FIRE_LEN)
        self.fire[0] = 2.0
        self.fire[1] = alpha

    def stop_fire(self):
        self.fire = None
        self.v[:] = 0.0
        self.w[:] = 0.0

    def _fire_state(self):
        if self.fire is None:
            return np.zeros(self._kernels().FIRE_LEN)
        return self.fire

    def _still_sweep(self, du=None, dth=None):
        """One kernel sweep with nothing integrated (inverse masses zero, no damping): the
        contact forces of the current state, or — given displacements `du` (n, 3) and
        rotations `dth` (n, 3) — the state moved by them, Mindlin springs advanced by the
        contact points' relative tangential displacement exactly as a step of velocity du/dt
        would. Velocities end at zero. Returns (force, torque) per grain (gravity included)."""
        k = self._kernels()
        n = len(self.r)
        P = self._params()
        P[C.BETA] = P[C.BETA_W] = P[C.GLOBAL_DAMP] = P[C.GLOBAL_DAMP_ROT] = 0.0
        self.v[:] = 0.0 if du is None else du / self.dt
        self.w[:] = 0.0 if dth is None else dth / self.dt
        zero = np.zeros(n)
        bkind = np.zeros_like(self.bkind)  # walls held where they are
        self.off, self.nbr, self.hist, nreb = self._step_kernel(
            1, self.x, self.v, self.w, self.f, self.t, self.r, self.m, zero, zero, self.x0,
            self.off, self.nbr, self.hist, self.wtype, self.wpt, self.wnrm, self.wrad, self.wbody,
            self.whist, self.boff, self.bvel, bkind, self.bmass, self.bfext, self.bdamp,
            np.zeros((1, len(self.bodies), 6)), P, self.dt, self.wf_now, self.wf_sum,
            self.diag, 0, self.fout, np.zeros(k.FIRE_LEN))
        self.rebuilds += nreb
        self.v[:] = 0.0
        self.w[:] = 0.0
        return self.fout[:, :3].copy(), self.fout[:, 3:].copy()

    def static_forces(self):
        """Net force and torque on each grain at rest (contacts and gravity; no damping, the
        Mindlin springs as they are), in the simulation's grain order; velocities set to zero."""
        return self._still_sweep()

    def displace(self, du, dth):
        """Move every grain by `du` and turn it by `dth` (rad) quasi-statically (one
        `static_forces`-like sweep); returns the net force and torque after the move."""
        du = np.asarray(du, float).reshape(-1, 3)
        dth = np.asarray(dth, float).reshape(-1, 3)
        self._still_sweep(du, dth)
        return self._still_sweep()

    @property
    def grains_without_contact(self):
        """Grains that touched nothing at the last step."""
        return int(self.diag[7])

    # ------------------------------------------------------------------ diagnostics
    @property
    def kinetic_energy(self):
        """Translational + rotational kinetic energy at the last step (J)."""
        return float(self.diag[0] + self.diag[6])

    @property
    def unbalanced_force_ratio(self):
        """max |F_i| / mean contact normal force at the last step."""
        nc = self.diag[3]
        if nc == 0:
            return np.inf
        return float(self.diag[1] / (self.diag[2] / nc))

    def wall_force(self, by="wall"):
        """Force of the grains on each wall at the last step (N), by wall name or kind."""
        out = {}
        for q, wl in enumerate(self.walls):
            key = wl["name"] if by == "wall" else wl["kind"]
            out[key] = out.get(key, np.zeros(3)) + self.wf_now[q]
        return out

    def current_walls(self):
        """Wall dicts at their current (moved) positions."""
        out = []
        for q, wl in enumerate(self.walls):
            wl2 = dict(wl)
            off = self.boff[self.wbody[q]]
            if wl["type"] == "plane":
                wl2["point"] = (np.asarray(wl["point"]) + off).tolist()
            else:
                wl2["center"] = (np.asarray(wl["center"]) + off[:2]).tolist()
            out.append(wl2)
        return out

    def wall_gaps(self):
        """Per wall: min over grains of (gap − r) (negative = overlapping)."""
        return {wl["name"]: float(np.min(wall_gap(wl, self.x)[0] - self.r))
                for wl in self.current_walls()}

    # ------------------------------------------------------------------ hand-off
    @classmethod
    def from_packing(cls, packing, *, motion=False, **kwargs):
        """Restart from a static `Packing` (positions, walls, Mindlin springs carried over);
        `motion`: with its velocities and spins as well, where it has them (a state handed
        over mid-run, `lammps.relax_read_back`), else at rest. This engine's steps leave the
        velocities half a step behind the positions (``provenance["velocity_lag_steps"]``,
        `to_packing`): such a state continues with a whole kick, one at the positions' time
        (LAMMPS') with the half kick of a start."""
        walls = packing.geometry.get("walls")
        if walls is None:
            raise ValueError("`packing.geometry` has no 'walls' to restart from")
        mat = dict(packing.material)
        motion = motion and packing.velocities is not None
        if motion:
            kwargs.setdefault("velocities", packing.velocities)
            kwargs.setdefault("angular_velocities", packing.angular_velocities)
        sim = cls(packing.positions, packing.radii, mat, dict(packing.wall_material), walls,
                  gravity=packing.gravity, **kwargs)
        if motion:
            sim._first_kick = packing.provenance.get("velocity_lag_steps", 0.0) == 0.0
        inv = np.argsort(sim.order)
        pc = packing.contacts
        if len(pc):
            sim._build(pairs=(inv[pc.pairs[:, 0]], inv[pc.pairs[:, 1]],
                              np.ascontiguousarray(pc.tangential_spring)))
        wc = packing.wall_contacts
        for p, q, xi in zip(wc.particle, wc.wall, wc.tangential_spring, strict=True):
            sim.whist[inv[p], q] = xi
        return sim

    def to_packing(self, *, geometry=None, provenance=None, original_order=True):
        """The current state as a `Packing` (elastic contact forces: Hertz normal, −k_t ξ)."""
        k = self._kernels()
        x, r = self.x, self.r
        order = np.arange(len(r))
        if original_order and hasattr(self, "order"):
            order = np.argsort(self.order)  # back to the caller's grain numbering
        x, r = x[order], r[order]
        perm_to_orig = np.empty(len(order), np.int64)
        perm_to_orig[order] = np.arange(len(order))  # internal index -> output index
        n = len(r)
        ii, jj, hh = k.list_to_pairs(self.off, self.nbr, self.hist)
        a, b = perm_to_orig[ii], perm_to_orig[jj]
        swap = a > b
        # ξ belongs to the force on the second grain: swapping the pair flips its sign
        hh = np.where(swap[:, None], -hh, hh)
        key_h = np.where(swap, b * n + a, a * n + b)
        E, nu = self.material["young"] * self.stiffness_scale, self.material["poisson"]
        mu = self.material["friction"]
        walls = self.current_walls()
        nw = len(walls)
        pp, qq = np.nonzero(np.any(self.whist != 0, axis=2))
        key_w = perm_to_orig[pp] * max(nw, 1) + qq
        hw = self.whist[pp, qq]
        mat = dict(self.material)
        mat["young"] = E
        wmat = dict(self.wall_material)
        wmat["young"] = self.wall_material["young"] * self.stiffness_scale
        pc, wc = detect_contacts(x, r, mat, wmat, walls)
        # tangential: F_t = −k_t ξ, capped at μ F_n (the static, elastic part)
        Gs = law.effective_shear(E, nu, E, nu)
        Rs = law.effective_radius(r[pc.pairs[:, 0]], r[pc.pairs[:, 1]]) if len(pc) else np.zeros(0)
        xi = _lookup(key_h, hh, pc.pairs[:, 0].astype(np.int64) * n + pc.pairs[:, 1])
        xi -= np.sum(xi * pc.normals, axis=1)[:, None] * pc.normals
        kt = law.mindlin_stiffness(Gs, Rs, pc.overlaps)
        pc.tangential_spring, pc.tangential_force, pc.sliding = _cap(xi, kt, mu, pc.normal_force)
        Gsw = law.effective_shear(E, nu, wmat["young"], wmat["poisson"])
        xiw = _lookup(key_w, hw, np.asarray(wc.particle, np.int64) * max(nw, 1) + wc.wall)
        xiw -= np.sum(xiw * wc.normals, axis=1)[:, None] * wc.normals
        ktw = law.mindlin_stiffness(Gsw, law.effective_radius(r[wc.particle]), wc.overlaps)
        wc.tangential_spring, wc.tangential_force, wc.sliding = _cap(
            xiw, ktw, self.wall_material["friction"], wc.normal_force)
        m = self.m[order]
        return Packing(
            positions=x, radii=r, masses=m, inertia=self.inertia[order], contacts=pc,
            wall_contacts=wc, wall_names=tuple(wl["name"] for wl in walls),
            wall_kinds={wl["name"]: wl["kind"] for wl in walls}, material=mat,
            wall_material=wmat, gravity=self.gravity.copy(),
            geometry=dict(geometry or {}, walls=walls),
            provenance=dict(provenance or {}, velocity_lag_steps=0.0 if self._first_kick else 0.5),
            velocities=self.v[order].copy(), angular_velocities=self.w[order].copy(),
        )


def _lookup(keys, values, want):
    """Rows of `values` (k, 3) at the `keys` (unique integers) equal to `want`; zero where
    absent."""
    out = np.zeros((len(want), 3))
    if len(keys) == 0 or len(want) == 0:
        return out
    o = np.argsort(keys)
    ks = keys[o]
    pos = np.minimum(np.searchsorted(ks, want), len(ks) - 1)
    hit = ks[pos] == want
    out[hit] = values[o[pos[hit]]]
    return out


def _cap(xi, kt, mu, fn):
    ft = -kt[:, None] * xi
    mag = np.linalg.norm(ft, axis=1)
    lim = mu * fn
    over = mag > lim
    scale = np.where(over & (mag > 0), lim / np.where(mag > 0, mag, 1.0), 1.0)
    ft = ft * scale[:, None]
    xi = xi * scale[:, None]
    sliding = (mag > 0) & (mag >= lim * (1 - 1e-6))
    return xi, ft, sliding
