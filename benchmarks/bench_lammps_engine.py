"""The LAMMPS engine against the numba engine: the same poured cup, several fillings of each.

For each seed, `cup_scene(N, seed=s)` is poured by both engines from the same start (the numba
engine's jittered lattice and velocities) with the same schedule (``SCHEDULE``: a pour at
Young's moduli × 1e-4, stiffening in decades, a gravity ramp and a settle at the true
moduli), LAMMPS on ``--ranks`` MPI ranks, its state read back with every contact and its
tangential force (`simulators.dem.lammps.read_lammps_dump`). Each packing is then taken to the
static criterion (`simulators.dem.static.make_static`; if it misses, the packing as prepared
is kept and the miss printed). Printed per packing: preparation wall and CPU time (LAMMPS'
CPU is its processes'), contacts per grain, grains without contacts, grains with fewer than
4 contacts, the static numbers, f_g (the peak of |M̃| on 50 Hz–6 kHz,
`simulators.dem.study.main_resonance`) and M̃(2π·1 Hz)/M₀; then per engine f_g mean ± the
spread between fillings (sample standard deviation), and the difference of the means against
that spread: the engines agree when the difference is within the spread.

Run: ``python benchmarks/bench_lammps_engine.py [--n 2000] [--seeds 0 1 2] [--ranks 1]
[--out DIR]`` (packings kept in DIR, default a temporary directory; LAMMPS: ``apt-get install
lammps``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from simulators.dem import Packing, cup_scene, effective_mass
from simulators.dem.lammps import LammpsEngine, read_lammps_dump
from simulators.dem.static import NotStaticError, make_static, static_report
from simulators.dem.study import main_resonance

SCHEDULE = dict(soft=1e-4, stiffen=(1e-3, 1e-2, 1e-1, 1.0), ramp_crossings=20, final_crossings=40)
F_GRID = np.geomspace(50.0, 6000.0, 320)  # Hz


def _static(pk, label):
    try:
        return make_static(pk), "static"
    except NotStaticError as e:
        print(f"  {label}: make_static missed ({e}); the packing as prepared is used", flush=True)
        return pk, "not static"


def prepare_both(n, seed, ranks, out):
    """The two packings of one filling (cached in `out`), with their preparation times."""
    sc = cup_scene(n, seed=seed)
    rows = {}
    for engine in ("numba", "lammps"):
        path = out / f"{engine}_cup{n}_s{seed}.h5"
        if not path.is_file():
            t0, c0 = time.perf_counter(), time.process_time()
            if engine == "numba":
                pk = _numba(sc)
                cpu = time.process_time() - c0
            else:
                d = out / f"lammps_cup{n}_s{seed}"
                info = LammpsEngine(ranks).run(sc, d, **SCHEDULE)
                pk = read_lammps_dump(d / "atoms.dump", d / "contacts.dump", sc,
                                      provenance={"log": {"lammps": info}})
                cpu = info["cpu_s"]
            pk.provenance["prep_wall_s"] = time.perf_counter() - t0
            pk.provenance["prep_cpu_s"] = cpu
            pk.save(path)
        rows[engine] = Packing.load(path)
    return rows


def _numba(sc):
    """The numba engine's pour and relax with `SCHEDULE`, before its static step (the
    LAMMPS packing gets the same static step)."""
    from simulators.dem import protocols as P

    eng = P.NumbaEngine()
    stages = P._split_schedule([], SCHEDULE)
    sim = P._scene_sim(sc, SCHEDULE["soft"], 0.3, 0.0)
    log = {"pour": P.pour(sim, sc, **stages["pour"]), "relax": P.relax(sim, sc, **stages["relax"])}
    return sim.to_packing(geometry=dict(sc.geometry),
                          provenance={"engine": eng.name, "protocol": ["pour"], "seed": sc.seed,
                                      "log": log})


def measure(pk):
    m = effective_mass(pk, 2 * np.pi * F_GRID)
    m1 = effective_mass(pk, 2 * np.pi * np.array([1.0]), method="direct")[0]
    n = len(pk)
    z = np.bincount(pk.contacts.pairs.ravel(), minlength=n) + np.bincount(
        pk.wall_contacts.particle, minlength=n)
    rep = static_report(pk)
    return {"f_g": main_resonance(F_GRID, m), "m_1hz": float(m1.real / pk.total_mass),
            "z": float(z.mean()), "z_touching": float(z[z > 0].mean()), "lonely": int(np.sum(z == 0)),
            "below4": float(np.mean(z[z > 0] < 4)), "force": rep["force"], "kinetic": rep["kinetic"],
            "lonely_fraction": rep["lonely_fraction"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-static", action="store_true", help="skip make_static")
    a = ap.parse_args(argv)
    if shutil.which("lmp") is None:
        print("LAMMPS (lmp) is not installed: nothing to compare")
        return 0
    out = a.out or Path(tempfile.mkdtemp(prefix="bench-lammps-"))
    out.mkdir(parents=True, exist_ok=True)
    print(f"cup_scene({a.n}), seeds {a.seeds}, LAMMPS on {a.ranks} rank(s), schedule {SCHEDULE}")
    print(f"{'engine':7s} {'seed':>4s} {'prep s':>8s} {'cpu s':>8s} {'z':>5s} {'z>0':>5s} "
          f"{'lonely':>6s} {'<4':>6s} {'static':>10s} {'force/w':>8s} {'f_g Hz':>8s} {'M(1Hz)/M0':>10s}")
    res = {"numba": [], "lammps": []}
    for seed in a.seeds:
        for engine, pk in prepare_both(a.n, seed, a.ranks, out).items():
            state = "as read"
            if not a.no_static:
                pk, state = _static(pk, f"{engine} seed {seed}")
            r = measure(pk)
            res[engine].append(r)
            print(f"{engine:7s} {seed:4d} {pk.provenance.get('prep_wall_s', float('nan')):8.0f} "
                  f"{pk.provenance.get('prep_cpu_s', float('nan')):8.0f} {r['z']:5.2f} "
                  f"{r['z_touching']:5.2f} {r['lonely']:6d} {r['below4']:6.3f} {state:>10s} "
                  f"{r['force']:8.2g} {r['f_g']:8.1f} {r['m_1hz']:10.5f}", flush=True)
    stats = {}
    for engine, rs in res.items():
        fg = np.array([r["f_g"] for r in rs])
        stats[engine] = (fg.mean(), fg.std(ddof=1) if len(fg) > 1 else float("nan"))
        print(f"{engine}: f_g = {stats[engine][0]:.1f} ± {stats[engine][1]:.1f} Hz "
              f"({len(fg)} fillings)")
    d = stats["lammps"][0] - stats["numba"][0]
    spread = max(stats["lammps"][1], stats["numba"][1])
    print(f"difference lammps − numba: {d:+.1f} Hz against a spread of {spread:.1f} Hz "
          f"({'within' if abs(d) <= spread else 'outside'} the spread)")
    print(f"packings in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
