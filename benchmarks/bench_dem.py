"""DEM engine against LAMMPS, side by side in one run, on the same settled packings.

Both engines start from ``shared/bench/lammps/settled_n5k.data`` and ``settled_n20k.data``
(tungsten-like spheres, r = 150 µm, E = 400 GPa, ν = 0.28, μ = 0.5, restitution 0.5, box
with a floor), with dt = 0.15 T_R, skin 0.1 d, gravity, five granular walls, one core, full
Hertz–Mindlin with history and rotations; 1 000 warm-up steps then the timed steps (20 000
for N = 5 000 and half that for N = 20 000, as in ``shared/bench/README.md``).
Printed: particle-steps per second of each, their ratio, and the physics after the run
(mean coordination and core packing fraction, as ``in.bench`` reports them) as the check
that both integrate the same packing; with ``--ranks 1 2`` (the default) also LAMMPS on two
MPI ranks (``mpirun -np 2 lmp``) beside ours on two numba threads, and each engine's parallel
speed-up. Wall and CPU seconds of each (LAMMPS' CPU from its "% CPU use" line).

With ``--old COMMIT``, also our engine at that commit on one thread (this file's `run_ours` in
a subprocess on a ``git worktree`` of it, removed after), alternately with this tree's: the
step rate of another version in the same run.

With ``--prep``, the time (wall and CPU) to prepare the default cup scene from scratch by
``pour`` with this tree, and with ``--prep-old COMMIT`` beside it the same call of the tree at
that commit (a ``git worktree`` in a temporary directory, run in a subprocess, then removed),
with the static numbers of each packing (`simulators.dem.static.static_report`): the trees
one after the other, each with the machine to itself, or with ``--prep-together`` at once (the
faster one repeated while the slower runs, so both share the machine all along); with
``--prep-threads 2`` this tree's engine on two threads (the trees then one after the other).

Fixtures: ``$SHAKER_DAQ_BENCH`` (the directory of the LAMMPS packings) or
``../shared/bench/lammps`` beside the project root; the engine comparison is skipped with the
reason when they are missing.

Run: ``python benchmarks/bench_dem.py [--quick] [--ranks 1 2] [--old main] [--prep [--prep-old 88690c9]]``
(the issue-12 figures in one run: ``--sizes 5k --quick --prep --prep-old 88690c9``; with
``--prep-together`` the trees share the machine, see `prep_cups`)
(LAMMPS: ``apt-get install -y lammps``; ``lmp`` must be on PATH, else only ours is timed).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "2")  # the pool; each run sets its own count
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BENCH = Path(os.environ.get("SHAKER_DAQ_BENCH", ROOT.parent / "shared" / "bench" / "lammps"))
SIZES = {"5k": ("settled_n5k.data", 7.0e-3), "20k": ("settled_n20k.data", 14.0e-3)}
E, NU, RHO, MU, E_REST, R = 4.0e11, 0.28, 19300.0, 0.5, 0.5, 1.5e-4


def load():
    return f"{os.getloadavg()[0]:.1f}"


def core_stats(x, r, L, n_contacts_per_grain):
    d = 2 * R
    zt = 0.6 * float(np.max(x[:, 2]))
    lo, hi = 4 * d, L - 4 * d
    core = ((x[:, 0] > lo) & (x[:, 0] < hi) & (x[:, 1] > lo) & (x[:, 1] < hi)
            & (x[:, 2] > 3 * d) & (x[:, 2] < zt))
    phi = core.sum() * 4 / 3 * math.pi * R**3 / ((L - 8 * d) ** 2 * (zt - 3 * d))
    return float(np.mean(n_contacts_per_grain)), float(phi)


def run_ours(name, nsteps, threads=1):
    from simulators.dem import contact_law as law
    from simulators.dem.detect import box_walls
    from simulators.dem.engine import Simulation
    from simulators.dem.lammps import read_lammps_atoms

    fname, L = SIZES[name]
    a = read_lammps_atoms(BENCH / fname)
    mat = {"young": E, "poisson": NU, "density": RHO, "friction": MU}
    sim = Simulation(a["x"], a["radius"], mat, {"young": E, "poisson": NU, "friction": MU},
                     box_walls(L, L), damping={"restitution": E_REST}, velocities=a["v"],
                     angular_velocities=a["omega"], dt_fraction=0.15, skin=0.1 * 2 * R)
    assert abs(sim.dt - 0.15 * law.rayleigh_time(R, RHO, E, NU)) < 1e-18
    sim.threads = threads  # 1: the single-pass loop, ≥ 2: the parallel one (an older tree: unused)
    sim.run(1000)  # warm-up (and compilation, if not cached)
    l0 = load()
    c0 = time.process_time()
    t = sim.timed_run(nsteps)
    cpu = time.process_time() - c0
    n = len(sim.r)
    pk = sim.to_packing()
    cn = np.zeros(n)
    np.add.at(cn, pk.contacts.pairs.ravel(), 1)
    z, phi = core_stats(pk.positions, pk.radii, L, cn)
    return {"n": n, "steps": nsteps, "time": t, "rate": n * nsteps / t, "z": z, "phi": phi,
            "rebuilds": sim.rebuilds, "load": f"{l0}->{load()}", "cpu": cpu}


def run_lammps(name, nsteps, ranks=1):
    lmp = shutil.which("lmp") or shutil.which("lmp_serial")
    if lmp is None or (ranks > 1 and shutil.which("mpirun") is None):
        return None
    fname, L = SIZES[name]
    mpi = ["mpirun", "--allow-run-as-root", "-np", str(ranks)] if ranks > 1 else []
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "log.lammps"
        l0 = load()
        subprocess.run([*mpi, lmp, "-in", str(BENCH / "in.bench"), "-var", "data", str(BENCH / fname),
                        "-var", "L", f"{L:.1e}", "-var", "nrun", str(nsteps), "-log", str(log),
                        "-screen", "none"], cwd=tmp, check=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
        text = log.read_text()
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    t, _, s, n = loops[1]
    t, s, n = float(t), int(s), int(n)
    # "93.5% CPU use with 2 MPI tasks x 1 OpenMP threads" after the timed loop: CPU seconds
    pct = re.findall(r"([0-9.]+)% CPU use with (\d+) MPI tasks", text)
    cpu = t * float(pct[1][0]) / 100 * int(pct[1][1]) if len(pct) > 1 else float("nan")
    # last thermo line of the diagnostics run: step c_cnav v_ncore v_phic
    m = re.findall(r"^\s*\d+\s+([0-9.eE+-]+)\s+(\d+)\s+([0-9.eE+-]+)\s*$", text, re.M)
    z, phi = (float(m[-1][0]), float(m[-1][2])) if m else (float("nan"), float("nan"))
    return {"n": n, "steps": s, "time": t, "rate": n * s / t, "z": z, "phi": phi,
            "load": f"{l0}->{load()}", "cpu": cpu}


OLD_SCRIPT = """
import json, sys
sys.path.insert(0, sys.argv[1])  # bench_dem's folder; the engine is the tree's (PYTHONPATH)
from bench_dem import run_ours
print(json.dumps(run_ours(sys.argv[2], int(sys.argv[3]))))
"""


def run_old(src, name, nsteps):
    """`run_ours` on one thread with the engine of the tree `src` (a subprocess)."""
    out = subprocess.run([sys.executable, "-c", OLD_SCRIPT, str(HERE), name, str(nsteps)],
                         cwd=src, env=dict(os.environ, PYTHONPATH=str(src)), check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


PREP_SCRIPT = """
import json, sys, tempfile, time
from simulators.dem import cup_scene, prepare
from simulators.dem.diagnostics import diagnostics
n = int(sys.argv[1])
t0 = time.perf_counter()
c0 = time.process_time()
pk = prepare(cup_scene(n), "pour", cache=False)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
out = {"wall": wall, "cpu": cpu, "steps": pk.provenance["steps"], "r": float(pk.radii[0]),
       "diagnostics": diagnostics(pk)}
pk.save(sys.argv[2])
print(json.dumps(out, default=float))
"""


def prep_cups(n, sources, save=None, threads=1, together=False):
    """Prepare the default cup of `n` grains by pour with each tree of `sources` (each
    compiles its numba kernels first on an 80-grain cup, not timed); returns per tree the wall
    and CPU times, steps, diagnostics and the static report of its packing. `save` keeps the
    first tree's packing. With `threads` > 1 the first tree (this one) runs its engine on that
    many threads (``SHAKER_DAQ_DEM_THREADS``).

    By default the trees run one after the other, each with the machine to itself.
    `together` (one thread each) runs them at once, and a tree that finishes while another's
    first preparation still runs starts again, so that every timed preparation shared the
    machine all along (a repeat still running when the last first one ends is stopped and not
    counted); each tree's times are the median of its finished runs. Timing the two once each
    at once instead lets the faster tree share the machine over all of its run and the slower
    over part of its own. On the 2-core machine, 5 000 grains against 88690c9: numba-8 one
    after the other 54.1 s / 271.9 s = 5.03× (again in a later session: 54.4 s / 263.2 s =
    4.84×), `together` 66.6 s / 325.9 s = 4.90×, once each at once 65.9 s / 311.8 s = 4.73×;
    numba-10 one after the other 49.8 s / 301.2 s = 6.05×."""
    from simulators.dem.packing import Packing
    from simulators.dem.static import static_report

    with tempfile.TemporaryDirectory(prefix="dem-prep-") as tmp:
        def env(k, src):
            e = dict(os.environ, PYTHONPATH=str(src), SHAKER_DAQ_CACHE=str(Path(tmp) / f"c{k}"))
            if k == 0 and threads > 1:
                e["SHAKER_DAQ_DEM_THREADS"] = str(threads)
            return e

        for k, src in enumerate(sources):
            warm = [sys.executable, "-c", PREP_SCRIPT, "80", str(Path(tmp) / f"warm{k}.h5")]
            subprocess.run(warm, cwd=src, env=env(k, src), check=True, capture_output=True)

        def start(k, rep=0):
            return subprocess.Popen(
                [sys.executable, "-c", PREP_SCRIPT, str(n), str(Path(tmp) / f"pk{k}_{rep}.h5")],
                cwd=sources[k], env=env(k, sources[k]), stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True)

        def result(k, proc, stdout, stderr):
            if proc.returncode:
                raise RuntimeError(f"preparation with {sources[k]} failed:\n{stderr[-2000:]}")
            return json.loads(stdout.strip().splitlines()[-1])

        runs = {k: [] for k in range(len(sources))}
        if together and threads == 1:
            procs = {k: start(k) for k in runs}
            first = set(runs)                   # trees whose first preparation still runs
            while first:
                time.sleep(0.2)
                for k, proc in list(procs.items()):
                    if proc.poll() is None:
                        continue
                    runs[k].append(result(k, proc, *proc.communicate()))
                    first.discard(k)
                    procs[k] = start(k, len(runs[k])) if first else None
                    procs = {q: p for q, p in procs.items() if p is not None}
            for proc in procs.values():          # repeats begun while the last first run ended
                proc.kill()
                proc.communicate()
        else:
            for k in runs:
                proc = start(k)
                runs[k].append(result(k, proc, *proc.communicate()))
        out = []
        for k, rk in runs.items():
            res = dict(rk[0])
            res["runs"] = len(rk)
            res["wall"] = float(np.median([r["wall"] for r in rk]))
            res["cpu"] = float(np.median([r["cpu"] for r in rk]))
            pk = Packing.load(Path(tmp) / f"pk{k}_0.h5")
            if save and k == 0:
                pk.save(save)
            res["static"] = static_report(pk)
            res["velocities"] = pk.velocities is not None
            out.append(res)
    return out


@contextlib.contextmanager
def old_tree(commit):
    """A `git worktree` of `commit` in a temporary directory, removed after (None if no
    commit)."""
    if not commit:
        yield None
        return
    tmp = Path(tempfile.mkdtemp(prefix="dem-old-"))
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tmp / "src"), commit],
                   check=True, capture_output=True)
    try:
        yield tmp / "src"
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "src")],
                       capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)


def print_row(label, r):
    print(f"{label:10s} {r['n']:6d} {r['steps']:6d} {r['time']:8.2f} {r['cpu']:8.2f} "
          f"{r['rate']:10.3e} {r['z']:6.3f} {r['phi']:8.4f} {r['load']:>10s}")


def compare_engines(args, nsteps, old_src):
    """Ours against LAMMPS at each size of `args` (and against the tree `old_src` on one
    thread); prints the table, returns {size: (ours, lammps)} by core count."""
    rows = {}
    for name in args.sizes:
        ns = nsteps if name == "5k" else max(1, nsteps // 2)  # as shared/bench/README.md
        ours, lam = {k: None for k in args.ranks}, {k: None for k in args.ranks}
        old = None
        for _ in range(max(1, args.repeat)):  # alternate: both see the same machine load
            for k in args.ranks:  # ours on k numba threads beside LAMMPS on k MPI ranks
                o = run_ours(name, ns, threads=k)
                ours[k] = o if ours[k] is None or o["rate"] > ours[k]["rate"] else ours[k]
                q = None if args.no_lammps else run_lammps(name, ns, k)
                lam[k] = q if lam[k] is None or (q and q["rate"] > lam[k]["rate"]) else lam[k]
                if k == 1 and old_src is not None:
                    q = run_old(old_src, name, ns)
                    old = q if old is None or q["rate"] > old["rate"] else old
        rows[name] = (ours, lam)
        for k in args.ranks:
            for label, r in ((f"numba x{k}", ours[k]), (f"lammps x{k}", lam[k])):
                if r is None:
                    why = "skipped" if args.no_lammps else "lmp/mpirun not found"
                    print(f"{label:10s} {'(' + why + ')':>30s}")
                else:
                    print_row(label, r)
            if lam[k] is not None:
                o, q = ours[k], lam[k]
                print(f"{'ratio':10s} {'':6s} {'':6s} {'':8s} {'':8s} {o['rate'] / q['rate']:9.2f}x "
                      f"{o['z'] - q['z']:+6.3f} {o['phi'] - q['phi']:+8.4f}  (numba x{k} / lammps x{k}; "
                      f"per CPU second {(o['n'] * o['steps'] / o['cpu']) / (q['n'] * q['steps'] / q['cpu']):.2f}x)")
        if old is not None:
            print_row(f"{args.old[:7]} x1", old)
            if ours.get(1) is not None:
                print(f"# numba x1: this tree / {args.old} {ours[1]['rate'] / old['rate']:.2f}x "
                      f"(per CPU second {old['cpu'] / ours[1]['cpu']:.2f}x)")
        if len(args.ranks) > 1 and args.ranks[0] == 1:
            for k in args.ranks[1:]:
                print(f"# parallel speed-up x{k}: numba {ours[k]['rate'] / ours[1]['rate']:.2f}x"
                      + (f", lammps {lam[k]['rate'] / lam[1]['rate']:.2f}x"
                         if lam[k] is not None and lam[1] is not None else ""))
    return rows


def print_prep(label, res):
    st = res["static"]
    print(f"{label:>10s} {res['runs']:4d} {res['wall']:8.1f} {res['cpu']:8.1f} {res['steps']:9d} "
          f"{st['force']:9.2e} {st['torque']:9.2e} "
          f"{(format(st['kinetic'], '9.2e') if res['velocities'] else '-'):>9s} "
          f"{st['lonely_fraction']:8.1e} {str(st['static']):>6s}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 000 timed steps instead of 20 000")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--sizes", nargs="+", default=["5k", "20k"], choices=list(SIZES))
    ap.add_argument("--prep", action="store_true", help="also time the default cup preparation")
    ap.add_argument("--prep-n", type=int, default=5000)
    ap.add_argument("--prep-old", default=None, metavar="COMMIT",
                    help="time the same preparation with the tree at COMMIT beside it")
    ap.add_argument("--prep-threads", type=int, default=1,
                    help="this tree's engine threads for --prep")
    ap.add_argument("--prep-together", action="store_true",
                    help="run the --prep trees at once (one thread each, the faster repeated "
                         "while the slower runs) instead of one after the other")
    ap.add_argument("--prep-save", default=None, metavar="PATH",
                    help="keep this tree's prepared cup as an HDF5 packing")
    ap.add_argument("--old", default=None, metavar="COMMIT",
                    help="also time our engine at COMMIT on one thread, alternately with this tree's")
    ap.add_argument("--no-lammps", action="store_true")
    ap.add_argument("--ranks", nargs="+", type=int, default=[1, 2],
                    help="cores to time: ours on k numba threads beside LAMMPS on k MPI ranks")
    ap.add_argument("--repeat", type=int, default=1,
                    help="alternate the two engines this many times; report each one's best")
    ap.add_argument("--convergence", nargs="*", type=int, default=None,
                    help="diagnostics of the poured cup against grain count (coarse graining)")
    args = ap.parse_args(argv)
    nsteps = args.steps or (2000 if args.quick else 20000)
    print(f"# DEM benchmark: {nsteps} timed steps, NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']},"
          f" {os.cpu_count()} cores, load average {load()}")
    if not (BENCH / "in.bench").is_file():
        print(f"# engine comparison skipped: no LAMMPS fixtures in {BENCH} (set SHAKER_DAQ_BENCH)")
        args.sizes = []
    else:
        print(f"{'engine':10s} {'N':>6s} {'steps':>6s} {'wall/s':>8s} {'CPU/s':>8s} {'p-steps/s':>10s} "
              f"{'Z':>6s} {'phi_core':>8s} {'load':>10s}")
    with old_tree(args.old if args.sizes else None) as old_src:
        rows = compare_engines(args, nsteps, old_src)
    if args.prep:
        how = ("at once, the faster repeated (median of runs)" if args.prep_together
               and args.prep_threads == 1 else "one after the other")
        print(f"# default cup scene, {args.prep_n} grains, pour, from scratch, the trees {how} "
              f"(load {load()}); static numbers of each first packing (static_report; '-' = no "
              f"velocities stored)")
        print(f"{'tree':>10s} {'runs':>4s} {'wall/s':>8s} {'CPU/s':>8s} {'steps':>9s} {'force':>9s} "
              f"{'torque':>9s} {'kinetic':>9s} {'lonely':>8s} {'static':>6s}")
        with old_tree(args.prep_old) as src:
            res = prep_cups(args.prep_n, [ROOT] + ([src] if src else []), save=args.prep_save,
                            threads=args.prep_threads, together=args.prep_together)
        new = res[0]
        print_prep("this" if args.prep_threads == 1 else f"this x{args.prep_threads}", new)
        if args.prep_old:
            old = res[1]
            print_prep(args.prep_old[:10], old)
            print(f"{'speed-up':>10s} {old['wall'] / new['wall']:7.2f}x {old['cpu'] / new['cpu']:7.2f}x"
                  f" (wall, CPU: {args.prep_old[:10]} / this)")
        for k in ("packing_fraction", "coordination", "rattler_fraction", "side_share",
                  "force_balance"):
            print(f"#   {k:18s} {new['diagnostics'][k]:.4f}")
    if args.convergence is not None:
        from simulators.dem import cup_scene, prepare
        from simulators.dem.diagnostics import diagnostics

        counts = args.convergence or [250, 500, 1000, 2000]
        print("# coarse graining: the poured cup (μ = 0.5) against the number of grains")
        print(f"{'N':>6s} {'r/mm':>6s} {'phi':>7s} {'Z':>6s} {'rattlers':>8s} {'side':>6s} "
              f"{'balance':>8s} {'prep/s':>7s}")
        for n in counts:
            t0 = time.perf_counter()
            pk = prepare(cup_scene(n))
            d = diagnostics(pk)
            print(f"{n:6d} {pk.radii[0] * 1e3:6.3f} {d['packing_fraction']:7.4f} "
                  f"{d['coordination']:6.3f} {d['rattler_fraction']:8.4f} {d['side_share']:6.3f} "
                  f"{d['force_balance']:+8.1e} {time.perf_counter() - t0:7.1f}")
    return rows


if __name__ == "__main__":
    sys.exit(0 if main() is not None else 1)
