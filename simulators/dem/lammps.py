"""LAMMPS: read its data files into a `Packing`, and use it as a preparation engine.

Data files. The benchmark packings in ``shared/bench/lammps/`` are LAMMPS ``write_data``
output: a box header, ``Atoms # sphere`` lines ``id type diameter density x y z [ix iy iz]``
and optionally ``Velocities`` lines ``id vx vy vz wx wy wz``. `read_lammps_data` detects the
contacts from the geometry (`simulators.dem.detect.detect_contacts`): Hertz normal forces from
the overlaps, tangential forces zero — such a packing is floppy (no Mindlin springs).

Engine (`LammpsEngine`, ``prepare(scene, engine="lammps", mpi_ranks=N)``): the scene and the
pour are written as a LAMMPS input (`lammps_input`: ``pair_style granular`` with this engine's
Hertz–Mindlin law and damping, ``fix wall/gran`` floor and cylinder or planes, gravity,
``nve/sphere``), run with ``mpirun -np N lmp``, read back with every pair and wall contact and
its tangential force (`read_lammps_dump`), and brought to the static criterion by this
engine's `protocols.relax` from the soft moduli (`relax_read_back`). The same call on a
cluster prepares packings beyond one machine with more ranks.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from scipy.optimize import brentq

from simulators.dem import config as C
from simulators.dem import contact_law as law
from simulators.dem import protocols as P
from simulators.dem.detect import box_walls, detect_contacts
from simulators.dem.engine import Simulation
from simulators.dem.packing import Packing
from simulators.dem.static import finish

BENCH_MATERIAL = {"young": 4.0e11, "poisson": 0.28, "friction": 0.5}


def read_lammps_atoms(path):
    """Parse a LAMMPS data file: dict with ``id``, ``type``, ``radius``, ``density``, ``x``,
    ``v``, ``omega`` (zeros without a Velocities section) and ``box`` (3 × 2), sorted by id."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"`path` {path} is not a file")
    lines = path.read_text().splitlines()
    box = np.zeros((3, 2))
    n_atoms = None
    sections = {}
    i = 1
    while i < len(lines):
        s = lines[i].split("#")[0].strip()
        head = lines[i].strip()
        if s.endswith("atoms") and n_atoms is None:
            n_atoms = int(s.split()[0])
        for k, ax in enumerate("xyz"):
            if s.endswith(f"{ax}lo {ax}hi"):
                box[k] = [float(v) for v in s.split()[:2]]
        word = head.split("#")[0].strip()
        if word in ("Atoms", "Velocities"):
            if word == "Atoms" and "#" in head and "sphere" not in head.split("#")[1]:
                raise ValueError(f"{path}: only atom_style sphere is supported, got {head!r}")
            rows = []
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            while j < len(lines) and lines[j].strip() and lines[j].strip()[0] in "0123456789-+.":
                rows.append(lines[j].split())
                j += 1
            sections[word] = rows
            i = j
            continue
        i += 1
    if "Atoms" not in sections or n_atoms is None:
        raise ValueError(f"{path}: no atoms found (not a LAMMPS data file?)")
    a = np.array([[float(v) for v in row[:7]] for row in sections["Atoms"]])
    if len(a) != n_atoms:
        raise ValueError(f"{path}: header says {n_atoms} atoms, found {len(a)}")
    order = np.argsort(a[:, 0])
    a = a[order]
    ids = a[:, 0].astype(np.int64)
    v = np.zeros((n_atoms, 3))
    w = np.zeros((n_atoms, 3))
    if "Velocities" in sections:
        vel = np.array([[float(x) for x in row[:7]] for row in sections["Velocities"]])
        pos = np.searchsorted(ids, vel[:, 0].astype(np.int64))
        v[pos] = vel[:, 1:4]
        w[pos] = vel[:, 4:7]
    return {"id": ids, "type": a[:, 1].astype(np.int64), "radius": a[:, 2] / 2,
            "density": a[:, 3], "x": a[:, 4:7].copy(), "v": v, "omega": w, "box": box}


def read_lammps_data(path, walls="box", material=None, wall_material=None,
                     gravity=(0.0, 0.0, -9.81)):
    """A `Packing` from a LAMMPS ``atom_style sphere`` data file.

    Parameters
    ----------
    path : str or Path
    walls : "box" (floor at zlo, kind ``bottom``; planes at xlo/xhi, ylo/yhi, kind ``side``,
        as in ``in.bench``), a float L (the same box with x, y walls at 0 and L), or a list of
        wall dicts (`simulators.dem.detect.plane` / `cylinder`).
    material : dict, default the benchmark's ``young`` 4e11 Pa, ``poisson`` 0.28,
        ``friction`` 0.5; ``density`` is taken from the file.
    wall_material : dict, default equal to `material` (as LAMMPS' ``fix wall/gran``).
    """
    atoms = read_lammps_atoms(path)
    mat = dict(BENCH_MATERIAL)
    mat.update(material or {})
    dens = atoms["density"]
    if "density" not in (material or {}):
        mat["density"] = float(dens[0]) if np.allclose(dens, dens[0]) else float(dens.mean())
    wmat = dict(mat if wall_material is None else wall_material)
    wmat.pop("density", None)
    for key in ("young", "poisson"):
        if key not in wmat:
            raise ValueError(f"`wall_material` lacks {key!r}")
    box = atoms["box"]
    if isinstance(walls, str):
        if walls != "box":
            raise ValueError(f"`walls` must be 'box', a box side L or a list of walls, got {walls!r}")
        wl = box_walls(box[0, 1] - box[0, 0], box[1, 1] - box[1, 0], box[0, 0], box[1, 0], box[2, 0])
        geometry = {"kind": "box", "lx": float(box[0, 1] - box[0, 0]),
                    "ly": float(box[1, 1] - box[1, 0]), "origin": box[:, 0].tolist()}
    elif np.isscalar(walls):
        L = float(walls)
        if L <= 0:
            raise ValueError(f"`walls` as a box side must be positive, got {L}")
        wl = box_walls(L, L)
        geometry = {"kind": "box", "lx": L, "ly": L, "origin": [0.0, 0.0, 0.0]}
    else:
        wl = list(walls)
        geometry = {"kind": "walls"}
    geometry["walls"] = wl
    r = atoms["radius"]
    m = dens * 4.0 / 3.0 * math.pi * r**3
    inertia = 0.4 * m * r**2
    pc, wc = detect_contacts(atoms["x"], r, mat, wmat, wl)
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    return Packing(
        positions=atoms["x"], radii=r, masses=m, inertia=inertia, contacts=pc, wall_contacts=wc,
        wall_names=tuple(w["name"] for w in wl), wall_kinds={w["name"]: w["kind"] for w in wl},
        material=mat, wall_material=wmat, gravity=np.asarray(gravity, float), geometry=geometry,
        provenance={"engine": "lammps-data", "protocol": "read", "seed": None,
                    "parameters": {"path": str(path), "sha256": digest}},
    )


# ------------------------------------------------------------------ the contact law in LAMMPS
def lammps_restitution(e):
    """The restitution to give LAMMPS' ``damping tsuji`` so that its damping ratio is the one
    this engine uses for restitution `e` (`contact_law.damping_from_restitution`): LAMMPS maps
    e to its ratio by a polynomial fit that misses e (`contact_law.lammps_tsuji_beta`; 0.62
    measured for 0.5 asked, ``../shared/bench/README.md``)."""
    beta = law.damping_from_restitution(e)
    if beta == 0.0:
        return 1.0
    if beta > law.lammps_tsuji_beta(0.0):
        raise ValueError(f"restitution {e} is below what LAMMPS' tsuji damping can give")
    return float(brentq(lambda x: law.lammps_tsuji_beta(x) - beta, 0.0, 1.0, xtol=1e-14))


def contact_coefficients(scene, scale=1.0, dt_fraction=C.DT_FRACTION):
    """LAMMPS coefficients of this engine's law at stiffness `scale` (both moduli × `scale`),
    and its step, `dt_fraction` × the Rayleigh time.

    ``hertz kn`` and ``mindlin kt`` take the prefactors (F = kn √(R*δ) δ, k_t = kt √(R*δ)):
    kn = (4/3) E*, kt = 8 G* with this engine's mixing, for pairs and for the walls. This
    avoids ``hertz/material`` in LAMMPS 2021's ``fix wall/gran``, whose E/(2(1 − ν)) makes the
    walls ≈ 28 % too stiff, and its ``mindlin NULL`` for walls. Also: the wall's rolling
    resistance as LAMMPS' SDS spring (``kr_wall``, stiffness k_t at one grain's weight) and
    dashpot (``gr_wall``, critical for one grain), capped at μ_r F_n like this engine's torque.
    """
    m, w = scene.material, scene.wall_material
    E, nu = m["young"] * scale, m["poisson"]
    Ew = w["young"] * scale
    r = float(scene.radii.mean())
    mass = float(np.mean(scene.grain_mass))
    c = {"kn": 4.0 / 3.0 * law.effective_young(E, nu, E, nu),
         "kt": 8.0 * law.effective_shear(E, nu, E, nu),
         "kn_wall": 4.0 / 3.0 * law.effective_young(E, nu, Ew, w["poisson"]),
         "kt_wall": 8.0 * law.effective_shear(E, nu, Ew, w["poisson"]),
         "dt": dt_fraction * law.rayleigh_time(float(scene.radii.min()), m["density"], E, nu)}
    a = math.sqrt(r * (mass * 9.81 / (c["kn_wall"] * math.sqrt(r))) ** (2 / 3))  # √(R δ) at m g
    c["kr_wall"] = c["kt_wall"] * a
    c["gr_wall"] = 2.0 * math.sqrt(c["kr_wall"] * mass)
    c["kr"] = c["kt"] * a
    c["gr"] = 2.0 * math.sqrt(c["kr"] * mass)
    return {k: float(v) for k, v in c.items()}


def crossing_time(scene, scale):
    """`protocols._crossing_time` of `scene` at stiffness `scale` (s)."""
    E, nu = scene.material["young"] * scale, scene.material["poisson"]
    probe = SimpleNamespace(E_star=float(law.effective_young(E, nu, E, nu)), material=scene.material)
    return P._crossing_time(probe, scene)


def _start_state(scene):
    """The numba engine's pour start for the scene's seed (`protocols._scene_sim`)."""
    rng = np.random.default_rng([scene.seed, 2])
    x = P._lattice(scene, rng)
    return x, rng.normal(0.0, 0.02, (len(x), 3))


def initial_data(scene):
    """The LAMMPS data file (text) of the pour's start: the numba engine's loose jittered
    lattice and random velocities for the scene's seed, so both engines pour the same grains
    from the same state. Grain k has id k + 1."""
    x, v = _start_state(scene)
    r = scene.radii
    g = scene.geometry
    margin = 4 * float(r.max())
    if g["kind"] == "cup":
        R = g["radius"]
        lo, hi = [-R - margin, -R - margin], [R + margin, R + margin]
    else:
        lo, hi = [-margin, -margin], [g["lx"] + margin, g["ly"] + margin]
    lo.append(-margin)
    hi.append(float(x[:, 2].max()) + margin)
    rho = scene.material["density"]
    out = ["LAMMPS data file: shaker-daq pour start", "", f"{len(x)} atoms", "1 atom types", ""]
    out += [f"{lo[k]:.17g} {hi[k]:.17g} {a}lo {a}hi" for k, a in enumerate("xyz")]
    out += ["", "Atoms # sphere", ""]
    out += [f"{i + 1} 1 {2 * r[i]:.17g} {rho:.17g} {x[i, 0]:.17g} {x[i, 1]:.17g} {x[i, 2]:.17g}"
            for i in range(len(x))]
    out += ["", "Velocities", ""]
    out += [f"{i + 1} {v[i, 0]:.17g} {v[i, 1]:.17g} {v[i, 2]:.17g} 0 0 0" for i in range(len(x))]
    return "\n".join(out) + "\n"


def _wall_shape(wall):
    if wall["type"] == "cylinder":
        if any(wall["center"]):
            raise ValueError("LAMMPS' zcylinder wall is centred on the z axis")
        return f"zcylinder {wall['radius']:.17g}"
    n = np.asarray(wall["normal"], float)
    ax = int(np.argmax(np.abs(n)))
    if abs(abs(n[ax]) - 1.0) > 1e-12:
        raise ValueError(f"wall {wall['name']!r}: LAMMPS' planes are normal to x, y or z")
    p = f"{wall['point'][ax]:.17g}"
    return f"{'xyz'[ax]}plane {p} NULL" if n[ax] > 0 else f"{'xyz'[ax]}plane NULL {p}"


def _langevin_drag(drag, spins_only=False):
    """LAMMPS' zero-temperature ``fix langevin ... omega yes`` set to this engine's drag at
    the rate `drag` (1/s): it drags the spins 10/3 times faster than the translations
    (measured), so its rate k = 0.3 γ (damp 1/k) drags the spins at γ, and an added force
    m v × `extra` brings its translational drag k m v to γ m v (to zero, `spins_only`).
    Returns (k, extra)."""
    k = 0.3 * drag
    return k, k - (0.0 if spins_only else drag)


class _Script:
    """A LAMMPS input under construction: the contact law, walls and drag of each stage."""

    def __init__(self, scene):
        self.scene = scene
        self.lines = []
        self.walls = None  # (stiffness, friction) of the installed wall fixes
        self.wall_fixes = []  # their commands
        self.walls_ran = False  # whether a run has used them
        self.drag = False  # whether the drag fixes (drag, undrag) are installed
        self.ke_scale = float(np.sum(scene.grain_mass) * 9.81 * 2 * scene.radii.mean())

    def add(self, *lines):
        self.lines += lines

    def law(self, scale, restitution, drag, wall_friction, spins_only=False,
            dt_fraction=C.DT_FRACTION):
        """Contact law at stiffness `scale`, restitution, drag rate (1/s), wall friction and
        step (`dt_fraction` × the Rayleigh time). Pairs keep their Mindlin history; the walls
        are re-made (springs from zero) when their stiffness or friction changes and before
        every run with a setup that follows another (`run`). The drag is this engine's
        global damping (`Simulation.global_damping`): F = −γ m v and T = −γ I ω at the rate
        γ = `drag` (`spins_only`: T alone)."""
        sc = self.scene
        c = contact_coefficients(sc, scale, dt_fraction)
        e = lammps_restitution(restitution)
        gt = C.TANGENTIAL_DAMPING
        pair = (f"pair_coeff * * hertz {c['kn']:.10g} {e:.10g} tangential mindlin "
                f"{c['kt']:.10g} {gt} {sc.material['friction']:.10g}")
        mur = sc.material.get("rolling_friction", 0.0)
        if mur > 0:
            pair += f" rolling sds {c['kr']:.10g} {c['gr']:.10g} {mur:.10g}"
        self.add(f"timestep {c['dt']:.10g}", pair + " damping tsuji")
        murw = sc.wall_material.get("rolling_friction", 0.0) if wall_friction > 0 else 0.0
        if self.walls != (scale, wall_friction):
            fixes = []
            for k, w in enumerate(sc.walls):
                # LAMMPS' zcylinder takes R* = 2Rr/(2R − r) (a wall of radius −2R) where this
                # engine takes R* = r: its stiffnesses × √(1 − r/2R) give this engine's forces
                f = math.sqrt(1 - float(sc.radii.mean()) / (2 * w["radius"])) if (
                    w["type"] == "cylinder") else 1.0
                law = (f"granular hertz {f * c['kn_wall']:.10g} {e:.10g} tangential mindlin "
                       f"{f * c['kt_wall']:.10g} {gt} {wall_friction:.10g}")
                if murw > 0:
                    law += f" rolling sds {c['kr_wall']:.10g} {c['gr_wall']:.10g} {murw:.10g}"
                fixes.append(
                    f"fix w{k} all wall/gran {law} damping tsuji {_wall_shape(w)} contacts")
            self._install_walls(fixes)
            self.walls = (scale, wall_friction)
        if self.drag:
            self.add("unfix drag", "unfix undrag")
        self.drag = drag > 0
        if not self.drag:
            return c
        k, extra = _langevin_drag(drag, spins_only)
        self.add(f"fix drag all langevin 0.0 0.0 {1.0 / k:.10g} 1 omega yes",
                 f"variable undragx atom mass*vx*{extra:.10g}",
                 f"variable undragy atom mass*vy*{extra:.10g}",
                 f"variable undragz atom mass*vz*{extra:.10g}",
                 "fix undrag all addforce v_undragx v_undragy v_undragz")
        return c

    def pour(self, soft, restitution, drags, wall_friction, dt_fraction, fall, land, vland,
             settle_time):
        """`protocols.pour` in two runs and one set of fixes: the fall and landing at the drag
        rate ``drags[0]`` for at most `land` × the `fall` time's steps, stopped at the first
        multiple of a tenth of them after the fall at which no grain moves faster than `vland`
        (m/s); then the settle at ``drags[1]`` for at most `settle_time`, stopped by
        `calm`. The settle runs without setup (``run N pre no``), so the walls keep their
        Mindlin springs and their damping, as in this engine (`run`); the drags of the two
        runs act on dynamic groups that the stage variable fills."""
        c = self.law(soft, restitution, 0.0, wall_friction, dt_fraction=dt_fraction)
        dt = c["dt"]
        nfall = max(1, int(math.ceil(fall / dt)))
        every = max(1, nfall // 10)
        n1 = max(1, int(math.ceil(land * nfall)))
        n2 = max(1, int(math.ceil(settle_time / dt)))
        rates = [_langevin_drag(g) for g in drags]
        self.add("variable stage equal 0")
        for k, (kk, _) in enumerate(rates):
            self.add(f"variable in{k} atom v_stage=={k}", f"group g{k} dynamic all var in{k}",
                     f"fix drag{k} g{k} langevin 0.0 0.0 {1.0 / kk:.10g} 1 omega yes")
        extra = "+".join(f"(v_stage=={k})*({x:.10g})" for k, (_, x) in enumerate(rates))
        self.add(f"variable undrag equal {extra}",
                 "variable undragx atom mass*vx*v_undrag",
                 "variable undragy atom mass*vy*v_undrag",
                 "variable undragz atom mass*vz*v_undrag",
                 "fix undrag all addforce v_undragx v_undragy v_undragz")
        calm = self.calm(1e-6, 1e-1, drags[1]).split()[0]
        self.add(f"variable landed equal (step>={nfall})*(v_vmax<{vland:.6g})",
                 f"variable stop equal (v_stage==0)*v_landed+(v_stage==1)*{calm}",
                 f"fix halt all halt {every} v_stop > 0.5 error continue")
        self.walls_ran = True
        self.add(f'print "STAGE fall {n1}"', f"run {n1}",
                 "variable stage equal 1", f'print "STAGE settle {n2}"', f"run {n2} pre no",
                 "unfix halt", "unfix drag0", "unfix drag1", "unfix undrag")
        return c

    def _install_walls(self, fixes):
        """The wall fixes `fixes` in place of the installed ones, not yet used by a run."""
        self.add(*(f"unfix w{k}" for k in range(len(self.wall_fixes))), *fixes)
        self.wall_fixes = fixes
        self.walls_ran = False

    def calm(self, ke, force, drag):
        """The halt condition of a settle: kinetic energy below `ke` × Σ m g d and, as this
        engine's unbalanced-force criterion, no grain moving faster than `force` × g/drag —
        the speed at which the drag would carry `force` × its weight (a grain sliding or
        falling through the packing at its drag-limited speed has little kinetic energy)."""
        vlim = force * 9.81 / drag if drag > 0 else 1e30
        self.add(f"variable calm equal (v_ker<{ke:.6g})*(v_vmax<{vlim:.6g})")
        return "v_calm > 0.5"

    def run(self, label, seconds, c, halt=None, every=None):
        """Run for `seconds` (s), stopped early when `halt` (a LAMMPS condition) holds.

        LAMMPS 2021's ``fix wall/gran`` changes its damping at every run's setup (one fix
        bouncing a grain in three runs: restitution 0.4983, 0.5995, 0.4911 for 0.5 asked;
        the same in each without setup, ``run N pre no``); walls that a run has used are
        re-made before the next (their Mindlin springs from zero). The pour avoids both
        (`pour`)."""
        n = max(1, int(math.ceil(seconds / c["dt"])))
        if self.walls_ran:
            self._install_walls(self.wall_fixes)
        self.walls_ran = True
        self.add(f'print "STAGE {label} {n}"')
        if halt:
            self.add(f"fix halt all halt {every or max(100, n // 50)} {halt} error continue")
        self.add(f"run {n}")
        if halt:
            self.add("unfix halt")
        return n


def lammps_input(scene, protocol="pour", *, soft=1e-3, prep_restitution=0.3, settle_crossings=20,
                 dt_fraction=P.POUR_DT_FRACTION, land=4.0, stiffen=None, low_gravity=0.05,
                 stage_crossings=25, ramp_crossings=10, final_crossings=40, ramp_drag=3.0,
                 settle_drag=0.5, spin_drag=1.0, settle_ke=C.SETTLE_KE,
                 settle_force=C.SETTLE_FORCE, thermo_every=2000):
    """The LAMMPS input (text) preparing `scene` by `protocol`, stage by stage as this
    engine's `protocols.pour` (parameters of the same names, the same defaults): a fall and a
    landing run (`land` free-fall times in all) at stiffness `soft` and restitution
    `prep_restitution`, and a settle (at most `settle_crossings` crossing times). By default
    (`stiffen` None) the state is then written at the soft moduli, and this engine's
    `protocols.relax` takes it from there (`relax_read_back`), as after its own pour.

    With `stiffen` (a sequence of stiffness scales ending at 1.0) LAMMPS also stiffens, by
    dynamics as `protocols.relax` does with ``exact=False`` (the committed 300-grain run was
    made so): at gravity `low_gravity` × g and with frictionless walls, stiffening in the
    steps `stiffen`; the wall friction back (springs
    from zero) and the scene's restitution, gravity ramped back to g over `ramp_crossings`
    crossing times under a drag `ramp_drag`/crossing time. Where `relax` then minimises
    (FIRE), LAMMPS settles — the heavy part, on its ranks: a drag `settle_drag`/crossing time
    until the kinetic energy is below `settle_ke` × Σ m g d and no grain moves faster than
    the drag lets `settle_force` × its weight carry it (`_Script.calm`; the earlier settles
    stop on the same criteria with `pour`'s and `relax`'s looser thresholds), then without
    drag on translations and a drag `spin_drag`/crossing time on the spins, each for at most
    `final_crossings` and half that. The state read back is then taken to the static
    criterion by `relax_read_back`. Measured on `cup_scene(20000)` on 2 ranks, by default:
    37.7 k steps in 3 min 30 s; its fillings' f_g against this engine's: README (the two
    engines compared step by step and filling by filling).

    Reads ``start.data`` (`initial_data`); writes ``final.data``, ``atoms.dump`` (id, radius,
    position, velocity, spin, net force and torque, and per wall the contact flag and its
    force on the grain) and ``contacts.dump`` (per pair in contact: ids, distance, normal and
    tangential force on the first grain), read back by `read_lammps_dump`.

    Both engines take the same steps (`dt_fraction` × the Rayleigh time, `pour`'s) under the
    same drag (`_Script.law`). Differences that remain with LAMMPS 2021: its slip velocity
    takes the grains' radii as lever arms, r_i ω_i, where this engine takes the distances
    to the contact point, r_i − δ/2, and its wall torque r_i (of order δ/r: up to 4 % in a
    1 m/s impact at moduli × 1e-3, 2e-5 at rest); the walls' rolling resistance is SDS
    (`contact_coefficients`); on stiffening, LAMMPS keeps the Mindlin springs ξ (the
    tangential forces grow with k_t, to Coulomb's limit) where `relax` rescales them to keep
    the forces; the cup wall's R* = 2Rr/(2R − r) in ``zcylinder`` is compensated in its
    stiffness for the mean grain (exact for equal grains).
    """
    protocol = (protocol,) if isinstance(protocol, str) else tuple(protocol)
    if protocol != ("pour",):
        raise ValueError(f"the LAMMPS engine prepares protocol 'pour' only, got {protocol!r}; "
                         "use the numba engine for tap, vibrate, compact")
    stiffen = None if stiffen is None else tuple(float(s) for s in stiffen)
    if not 0 < soft <= 1 or (stiffen is not None and (not stiffen or stiffen[-1] != 1.0)) or (
            not land > 1):
        raise ValueError("need 0 < soft ≤ 1, `stiffen` None or ending at 1.0, and land > 1")
    sc = scene
    g = 9.81
    mu_w = sc.wall_material["friction"]
    e = sc.damping.get("restitution", C.RESTITUTION)
    s = _Script(sc)
    s.add("# shaker-daq: pour and relax (simulators.dem.lammps.lammps_input)",
          "units si", "atom_style sphere", "atom_modify map array", "boundary f f fm",
          "newton off", "comm_modify vel yes", "processors * * 1", "read_data start.data",
          "neigh_modify delay 0 every 1 check yes", "pair_style granular",
          "fix integ all nve/sphere",
          f"variable grav equal {g}", "fix grav all gravity v_grav vector 0 0 -1",
          "compute ke all ke", f"variable ker equal c_ke/{s.ke_scale:.10g}",
          "variable v2 atom vx*vx+vy*vy+vz*vz", "compute v2max all reduce max v_v2",
          "variable vmax equal sqrt(c_v2max)",
          "variable vcmz equal vcm(all,z)",
          "thermo_style custom step time atoms v_ker v_vmax v_vcmz cpu", f"thermo {thermo_every}",
          "thermo_modify flush yes")
    # pour (protocols.pour)
    tc = crossing_time(sc, soft)
    d = 2 * float(sc.radii.mean())
    # falling grains cross a 0.1 d skin in a few steps: a 0.5 d skin (kept in the settle,
    # which runs without setup)
    s.add(f"neighbor {0.5 * d:.10g} bin")
    h0 = float(_start_state(sc)[0][:, 2].max())
    s.pour(soft, prep_restitution, (0.01 / tc, 0.5 / tc), mu_w, dt_fraction, math.sqrt(2 * h0 / g),
           land, 0.05 * math.sqrt(2 * g * h0), settle_crossings * tc)
    if stiffen is not None:  # stiffened by dynamics, as `protocols.relax(exact=False)`
        s.add(f"variable grav equal {low_gravity * g:.10g}")
        for k in stiffen:
            if k > soft or k == stiffen[-1]:
                tc = crossing_time(sc, k)
                c = s.law(k, prep_restitution, 1.0 / tc, 0.0)
                s.run(f"stiffen_{k:g}", stage_crossings * tc, c,
                      halt=s.calm(100 * settle_ke, 10 * settle_force, 1.0 / tc))
        tc = crossing_time(sc, 1.0)
        c = s.law(1.0, e, ramp_drag / tc, mu_w)
        s.add(f"variable grav equal ramp({low_gravity * g:.10g},{g})")
        s.run("ramp", ramp_crossings * tc, c)
        s.add(f"variable grav equal {g}")
        c = s.law(1.0, e, settle_drag / tc, mu_w)
        s.run("final", final_crossings * tc, c, halt=s.calm(settle_ke, settle_force, settle_drag / tc))
        # then no drag on translations (it would carry weight while anything creeps), a drag
        # `spin_drag`/crossing time on the spins (protocols.relax)
        c = s.law(1.0, e, spin_drag / tc, mu_w, spins_only=True)
        s.run("free", final_crossings * tc / 2, c, halt=s.calm(settle_ke, settle_force, settle_drag / tc))
    # the state read back (the forces of the last step, the drag removed)
    walls = " ".join(f"f_w{k}[1] f_w{k}[2] f_w{k}[3] f_w{k}[4]" for k in range(len(sc.walls)))
    s.add(*(["unfix drag", "unfix undrag"] if s.drag else []),
          "write_data final.data",
          "compute pl all pair/local dist fx fy fz p1 p2 p3 cutoff radius",
          "compute pr all property/local patom1 patom2 cutoff radius",
          "dump dc all local 1 contacts.dump c_pr[1] c_pr[2] "
          + " ".join(f"c_pl[{k}]" for k in range(1, 8)),
          "dump da all custom 1 atoms.dump id radius x y z vx vy vz omegax omegay omegaz fx fy fz "
          "tqx tqy tqz " + walls,
          "dump_modify dc format float %.17g", "dump_modify da format float %.17g sort id",
          "run 0")
    return "\n".join(s.lines) + "\n"


# ------------------------------------------------------------------ reading the state back
def _read_dump(path, item):
    """Columns and rows of a one-snapshot LAMMPS dump (``ITEM: ATOMS`` or ``ITEM: ENTRIES``)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path} is not a file")
    lines = path.read_text().splitlines()
    for k, line in enumerate(lines):
        if line.startswith(f"ITEM: {item}"):
            cols = line.split()[2:]
            rows = [ln.split() for ln in lines[k + 1:] if ln.strip() and not ln.startswith("ITEM")]
            data = np.array(rows, float).reshape(-1, len(cols))
            return cols, data
    raise ValueError(f"{path}: no 'ITEM: {item}' section (not a LAMMPS dump?)")


def read_lammps_dump(atoms, contacts, scene, provenance=None, stiffness=1.0):
    """A `Packing` of `scene` from the dumps `lammps_input` writes, with its contact network.
    `stiffness`: the moduli scale LAMMPS ran at last (`lammps_input`'s ``soft`` without
    ``stiffen``); the Packing's moduli are then the scene's × `stiffness`, its provenance
    records ``stiffness`` (`relax_read_back` takes it back to the scene's moduli).

    Positions, radii, velocities and spins from ``atoms.dump``; pair and wall contacts from the overlaps (this
    engine's Hertz forces, `detect_contacts`); the tangential force of each pair from
    ``contacts.dump`` and of each wall contact from the wall fixes' force on the grain (its
    part normal to the wall removed), each with its Mindlin spring ξ = −F_t/k_t (the static
    relation; LAMMPS' springs are not dumped). A pair LAMMPS lists twice (``newton off``
    across ranks) is taken once; a tangential force above μ F_n is capped there.
    """
    cols, a = _read_dump(atoms, "ATOMS")
    need = ["id", "radius", "x", "y", "z"]
    if any(k not in cols for k in need):
        raise ValueError(f"{atoms}: needs columns {need}, got {cols}")
    a = a[np.argsort(a[:, cols.index("id")])]
    ids = a[:, cols.index("id")].astype(np.int64)
    n = scene.n_particles
    if not np.array_equal(ids, np.arange(1, n + 1)):
        raise ValueError(f"{atoms}: expected ids 1..{n} of the scene's grains, got {len(ids)}")
    x = a[:, [cols.index(k) for k in "xyz"]]
    r = a[:, cols.index("radius")]
    if not np.allclose(r, scene.radii, rtol=1e-12, atol=0):
        raise ValueError(f"{atoms}: radii differ from the scene's")
    r = scene.radii.copy()
    mat, wmat = dict(scene.material), dict(scene.wall_material)
    mat["young"] *= stiffness
    wmat["young"] *= stiffness
    E, nu, mu = mat["young"], mat["poisson"], mat["friction"]
    pc, wc = detect_contacts(x, r, mat, wmat, scene.walls)
    # pairs: tangential force on j by i (i < j) from the force on LAMMPS' first grain
    ccols, cd = _read_dump(contacts, "ENTRIES")
    if len(ccols) != 9:
        raise ValueError(f"{contacts}: expected 9 columns (ids, dist, F_n, F_t), got {len(ccols)}")
    p1 = cd[:, 0].astype(np.int64) - 1
    p2 = cd[:, 1].astype(np.int64) - 1
    ft1 = cd[:, 6:9]
    ft_j = np.where((p1 < p2)[:, None], -ft1, ft1)
    lo, hi = np.minimum(p1, p2), np.maximum(p1, p2)
    given = dict(zip(zip(lo.tolist(), hi.tolist(), strict=True), ft_j, strict=True))
    ft = np.array([given.get((int(i), int(j)), np.zeros(3)) for i, j in pc.pairs]).reshape(-1, 3)
    ft -= np.sum(ft * pc.normals, axis=1)[:, None] * pc.normals
    Rs = law.effective_radius(r[pc.pairs[:, 0]], r[pc.pairs[:, 1]]) if len(pc) else np.zeros(0)
    kt = law.mindlin_stiffness(law.effective_shear(E, nu, E, nu), Rs, pc.overlaps)
    pc.tangential_force, pc.tangential_spring, pc.sliding = _elastic(ft, kt, mu, pc.normal_force)
    # walls: the force of wall q on grain p, its tangential part
    ftw = np.zeros((len(wc), 3))
    for q in range(len(scene.walls)):
        name = f"f_w{q}[2]"
        if name not in cols:
            raise ValueError(f"{atoms}: no column {name} (wall {q}'s force)")
        k0 = cols.index(name)
        sel = wc.wall == q
        ftw[sel] = a[wc.particle[sel], k0:k0 + 3]
    ftw -= np.sum(ftw * wc.normals, axis=1)[:, None] * wc.normals
    ktw = law.mindlin_stiffness(law.effective_shear(E, nu, wmat["young"], wmat["poisson"]),
                                law.effective_radius(r[wc.particle]), wc.overlaps)
    wc.tangential_force, wc.tangential_spring, wc.sliding = _elastic(
        ftw, ktw, wmat["friction"], wc.normal_force)
    prov = {"engine": "lammps", "protocol": ["pour"], "seed": scene.seed,
            "parameters": {"scene": scene.params()}, "stiffness": float(stiffness)}
    prov.update(provenance or {})
    return Packing(
        positions=x, radii=r, masses=scene.grain_mass, inertia=0.4 * scene.grain_mass * r**2,
        contacts=pc, wall_contacts=wc, wall_names=tuple(w["name"] for w in scene.walls),
        wall_kinds={w["name"]: w["kind"] for w in scene.walls}, material=mat,
        wall_material=wmat, gravity=np.asarray(scene.gravity, float),
        geometry=dict(scene.geometry, walls=scene.walls), provenance=prov,
        velocities=_columns(a, cols, ("vx", "vy", "vz")),
        angular_velocities=_columns(a, cols, ("omegax", "omegay", "omegaz")))


def _columns(a, cols, names):
    return a[:, [cols.index(k) for k in names]] if all(k in cols for k in names) else None


def _elastic(ft, kt, mu, fn):
    """Tangential force capped at μ F_n, its Mindlin spring −F_t/k_t and the sliding flags."""
    mag = np.linalg.norm(ft, axis=1)
    lim = mu * fn
    over = mag > lim
    ft = np.where(over[:, None], ft * (lim / np.where(mag > 0, mag, 1.0))[:, None], ft)
    xi = -ft / np.where(kt > 0, kt, 1.0)[:, None]
    return ft, xi, (mag > 0) & (mag >= lim * (1 - 1e-6))


# ------------------------------------------------------------------ the engine
class LammpsEngine(P.Engine):
    """Prepare packings with LAMMPS (``mpirun -np mpi_ranks lmp``), then make them static.

    Parameters
    ----------
    mpi_ranks : MPI ranks (1: ``lmp`` alone)
    executable, mpirun : the programs (found on PATH)
    workdir : keep the run's files there (default a temporary directory, removed)
    """

    name = "lammps"

    def __init__(self, mpi_ranks=1, *, executable="lmp", mpirun="mpirun", workdir=None):
        if int(mpi_ranks) != mpi_ranks or mpi_ranks < 1:
            raise ValueError(f"`mpi_ranks` must be a positive integer, got {mpi_ranks!r}")
        self.mpi_ranks = int(mpi_ranks)
        self.executable, self.mpirun = executable, mpirun
        self.workdir = None if workdir is None else Path(workdir)

    def command(self, input_name="in.prepare"):
        """The command line that runs LAMMPS on `input_name` (in the run directory)."""
        lmp = shutil.which(self.executable)
        if lmp is None:
            raise RuntimeError(f"LAMMPS executable {self.executable!r} not found "
                               "(Debian: apt-get install lammps)")
        cmd = [lmp, "-in", input_name, "-log", "log.lammps", "-screen", "none", "-nocite"]
        if self.mpi_ranks == 1:
            return cmd
        mpi = shutil.which(self.mpirun)
        if mpi is None:
            raise RuntimeError(f"{self.mpirun!r} not found for {self.mpi_ranks} MPI ranks")
        root = ["--allow-run-as-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
        return [mpi, *root, "-np", str(self.mpi_ranks), *cmd]

    def run(self, scene, directory, progress=None, **schedule):
        """Write the input and the start into `directory` and run LAMMPS there; returns the
        run log (stages, steps, LAMMPS version, wall and CPU time)."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        text = lammps_input(scene, **schedule)
        (d / "in.prepare").write_text(text)
        (d / "start.data").write_text(initial_data(scene))
        planned = sum(int(m) for m in re.findall(r'STAGE \S+ (\d+)"', text))
        cmd = self.command()
        t0, c0 = time.perf_counter(), _children_cpu()
        proc = subprocess.Popen(cmd, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        done = 0
        log = d / "log.lammps"
        try:
            while proc.poll() is None:
                time.sleep(1.0)
                done = _report(progress, log, planned, done)
        finally:
            if proc.poll() is None:  # interrupted: do not leave LAMMPS running
                proc.kill()
                proc.wait()
        out = proc.stdout.read() if proc.stdout else ""
        info = _parse_log(log) if log.is_file() else {}
        info.update({"command": " ".join(cmd), "mpi_ranks": self.mpi_ranks,
                     "elapsed_s": time.perf_counter() - t0, "cpu_s": _children_cpu() - c0,
                     "planned_steps": planned})
        if proc.returncode != 0 or not (d / "atoms.dump").is_file():
            tail = "\n".join((log.read_text() if log.is_file() else out).splitlines()[-15:])
            raise RuntimeError(f"LAMMPS failed (exit {proc.returncode}) in {d}:\n{tail}")
        return info

    def prepare(self, scene, protocol=("pour",), progress=None, **schedule):
        """Pour `scene` in LAMMPS (`lammps_input` takes the schedule; keys ``relax_*`` go to
        `protocols.relax`), read it back with its contacts and take it to rest
        (`relax_read_back`, at `lammps_input`'s ``soft``)."""
        relax_kw = {k[len("relax_"):]: v for k, v in schedule.items() if k.startswith("relax_")}
        run_kw = {k: v for k, v in schedule.items() if not k.startswith("relax_")}
        unknown = (set(run_kw) - set(inspect.signature(lammps_input).parameters)) | (
            set(relax_kw) - set(inspect.signature(P.relax).parameters) - {"progress"})
        if unknown:
            raise ValueError(f"unknown schedule parameters for the LAMMPS engine {sorted(unknown)}")
        lammps_input(scene, protocol, **run_kw)  # bad input fails before anything runs
        soft = run_kw.get("soft", inspect.signature(lammps_input).parameters["soft"].default)
        t0 = time.perf_counter()
        # without a `workdir`, the run's directory is removed once the packing is static; when
        # LAMMPS or the static step fails it is kept (a long run is not lost) and named
        d = self.workdir if self.workdir is not None else Path(tempfile.mkdtemp(prefix="lammps-"))
        try:
            info = self.run(scene, d, progress=progress, **run_kw)
            pk = read_lammps_dump(d / "atoms.dump", d / "contacts.dump", scene,
                                  stiffness=soft if run_kw.get("stiffen") is None else 1.0)
            pk.provenance.update({"engine_version": info.get("version", "?"),
                                  "protocol": ["pour"],
                                  "parameters": {"scene": scene.params(), "schedule": schedule},
                                  "log": {"lammps": info, "read_back": contact_summary(pk)}})
            pk = relax_read_back(pk, scene, soft=soft, progress=progress, **relax_kw)
        except BaseException as exc:
            exc.add_note(f"LAMMPS' run directory is kept: {d} (atoms.dump and contacts.dump "
                         "read back by simulators.dem.lammps.read_lammps_dump)")
            raise
        if self.workdir is None:
            shutil.rmtree(d, ignore_errors=True)
        pk.provenance["elapsed_s"] = time.perf_counter() - t0
        return pk


def relax_read_back(packing, scene, *, soft=1e-3, strict=None, progress=None, **relax_kw):
    """A LAMMPS state read back (`read_lammps_dump`, near rest; its velocities and spins
    kept, `Simulation.from_packing(motion=True)`) taken to the static criterion the way this
    engine's `prepare` takes its poured packing there: at the scene's moduli ×
    `soft` — a state read at other moduli (LAMMPS stiffened it, ``stiffen``) is first brought
    there in one exact step (`protocols.stiffen_exact`: every overlap and Mindlin spring ×
    (s/soft)^{2/3}, every contact force kept) — then `protocols.relax` (the wall friction
    mobilised by the gravity cycle, static soft, stiffened exactly, final minimisation).
    Measured on the 20 000-grain cup stiffened by LAMMPS (6.6 weights off balance when read
    back): static in 755 s CPU, where `static.make_static` at the true moduli had not reached
    it after 35 min. Returns the Packing at the scene's moduli with ``provenance["static"]``;
    raises `NotStaticError` as `static.finish`."""
    s = float(packing.provenance.get("stiffness", 1.0))
    sim = Simulation.from_packing(packing, motion=True, damping=scene.damping)
    if s != 1.0:
        # read at the scene's moduli × s: the same state as a simulation at the scene's moduli
        # scaled by s. The scale is set before `set_stiffness`, which then rescales no spring
        # (they already are the springs at × s) and only updates E*, G* and the step
        sim.material["young"] = scene.material["young"]
        sim.wall_material["young"] = scene.wall_material["young"]
        sim.stiffness_scale = s
        sim.set_stiffness(s)
    log = {}
    if s != soft:
        log["soften"] = P.stiffen_exact(sim, soft)
    log["relax"] = P.relax(sim, scene, progress=progress, **relax_kw)
    geo = {k: v for k, v in packing.geometry.items() if k != "walls"}
    prov = {k: v for k, v in packing.provenance.items() if k != "stiffness"}
    return finish(sim, geo, prov, log, strict=strict)


def contact_summary(pk):
    """Contacts per grain, grains without contacts and their mass fraction, stuck tangential
    forces: the numbers that say whether a packing read back carries its network."""
    n = len(pk)
    z = np.bincount(pk.contacts.pairs.ravel(), minlength=n) + np.bincount(
        pk.wall_contacts.particle, minlength=n)
    free = z == 0
    return {"contacts_per_grain": float(z.mean()), "pair_contacts": len(pk.contacts),
            "wall_contacts": len(pk.wall_contacts), "grains_without_contact": int(free.sum()),
            "free_mass_fraction": float(pk.masses[free].sum() / pk.total_mass),
            "tangential_nonzero": float(np.mean(np.linalg.norm(pk.contacts.tangential_force, axis=1) > 0))
            if len(pk.contacts) else 0.0}


def _children_cpu():
    t = os.times()
    return t.children_user + t.children_system


def _parse_log(log):
    """Stages run (steps, halted early), the LAMMPS version and its total wall time."""
    text = log.read_text()
    info = {}
    m = re.search(r"LAMMPS \((.+?)\)", text)
    if m:
        info["version"] = m.group(1)
    stages = []
    for block in re.split(r"\nSTAGE ", text)[1:]:
        label, n = block.split()[:2]
        loop = re.search(r"Loop time of (\S+) on (\d+) procs for (\d+) steps", block)
        stages.append({"stage": label, "planned": int(n),
                       "steps": int(loop.group(3)) if loop else None,
                       "loop_s": float(loop.group(1)) if loop else None,
                       "halted": "Fix halt condition" in block})
    info["stages"] = stages
    m = re.search(r"Total wall time: (\S+)", text)
    if m:
        info["total_wall"] = m.group(1)
    return info


def _report(progress, log, planned, done):
    """Pass the steps run so far (parsed from the log) to `progress`: a callable
    f(done, total) or a tqdm-like object; returns the steps counted."""
    if not progress or not log.is_file():
        return done
    steps = 0
    for block in re.split(r"\nSTAGE ", log.read_text())[1:]:
        loop = re.search(r"for (\d+) steps", block)
        if loop:
            steps += int(loop.group(1))
        else:
            rows = [ln.split() for ln in block.splitlines() if re.match(r"\s*\d+\s+\S+\s+\d+\s", ln)]
            first = int(rows[0][0]) if rows else 0
            steps += (int(rows[-1][0]) - first) if rows else 0
    if hasattr(progress, "update"):
        progress.update(max(0, steps - done))
    elif callable(progress):
        progress(steps, planned)
    return steps
