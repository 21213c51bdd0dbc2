"""The LAMMPS engine against the numba engine: the same poured cup, several fillings of each.

For each seed, `cup_scene(N, seed=s)` is prepared by ``prepare(scene)`` (the numba engine) and
by ``prepare(scene, engine="lammps", mpi_ranks=R)``: both pour the same grains from the same
start (the numba engine's jittered lattice and velocities) with the same stages and defaults,
and both end in this engine's `protocols.relax` at the soft moduli (FIRE and Newton on this
engine's force law) — LAMMPS' state is read back with every contact and its tangential force
(`simulators.dem.lammps.read_lammps_dump`) and softened exactly first
(`simulators.dem.lammps.relax_read_back`). A filling that misses the static criterion is
reported (`NotStaticError`) and left out. Printed per packing: preparation wall and CPU time
(LAMMPS' CPU is its processes' plus ours), contacts per grain (all grains; grains with a
contact), grains without contacts, the fraction of grains with fewer than 4 contacts, the
largest net force on a grain over its weight, f_g (the peak of |M̃| on 50 Hz–6 kHz,
`simulators.dem.study.main_resonance`) and M̃(2π·1 Hz)/M₀; then per engine f_g mean ± the
spread between fillings (sample standard deviation) and range, and the difference of the means
against that spread (the engines agree when the difference is within the spread) and against
its standard error (Welch: whether the fillings of the two engines differ by more than their
spread explains).

Run: ``python benchmarks/bench_lammps_engine.py [--n 2000] [--seeds 0 1 2] [--ranks 1]
[--out DIR]`` (packings cached in DIR, default a temporary directory; LAMMPS: ``apt-get
install lammps``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from simulators.dem import cup_scene, effective_mass, prepare
from simulators.dem.static import NotStaticError, static_report
from simulators.dem.study import main_resonance

F_GRID = np.geomspace(50.0, 6000.0, 320)  # Hz


def prepared(n, seed, engine, ranks, out):
    """One filling by one engine (cached in `out`), or None when it is not static."""
    sc = cup_scene(n, seed=seed)
    kw = {"engine": "lammps", "mpi_ranks": ranks} if engine == "lammps" else {}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        pk = prepare(sc, cache=out, **kw)
    except NotStaticError as e:
        print(f"{engine:7s} {seed:4d} not static: {e}", flush=True)
        return None
    lam = pk.provenance.get("log", {}).get("lammps", {})
    # a cached packing keeps its preparation's wall time (provenance), not its CPU time
    pk.provenance["bench"] = {"wall_s": pk.provenance.get("elapsed_s", time.perf_counter() - t0),
                              "cpu_s": time.process_time() - c0 + lam.get("cpu_s", 0.0)}
    return pk


def measure(pk, rom_tol):
    m = effective_mass(pk, 2 * np.pi * F_GRID, rom_tol=rom_tol)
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
    ap.add_argument("--lammps-seeds", type=int, nargs="*", default=None,
                    help="the seeds LAMMPS prepares (default all of --seeds)")
    ap.add_argument("--rom-tol", type=float, default=1e-3,
                    help="tolerance of the reduced model giving f_g (default 1e-3: the peak of |M̃|"
                         " needs no more)")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    if shutil.which("lmp") is None:
        print("LAMMPS (lmp) is not installed: nothing to compare")
        return 0
    out = a.out or Path(tempfile.mkdtemp(prefix="bench-lammps-"))
    out.mkdir(parents=True, exist_ok=True)
    print(f"cup_scene({a.n}), seeds {a.seeds}, LAMMPS on {a.ranks} rank(s)")
    print(f"{'engine':7s} {'seed':>4s} {'prep s':>8s} {'cpu s':>8s} {'z':>5s} {'z>0':>5s} "
          f"{'lonely':>6s} {'<4':>6s} {'force/w':>8s} {'f_g Hz':>8s} {'M(1Hz)/M0':>10s}")
    res = {"numba": [], "lammps": []}
    for seed in a.seeds:
        for engine in ("numba", "lammps"):
            if engine == "lammps" and a.lammps_seeds is not None and seed not in a.lammps_seeds:
                continue
            pk = prepared(a.n, seed, engine, a.ranks, out)
            if pk is None:
                continue
            t0, c0 = time.perf_counter(), time.process_time()
            r = measure(pk, a.rom_tol)
            r["seed"] = seed
            res[engine].append(r)
            b = pk.provenance["bench"]
            print(f"{engine:7s} {seed:4d} {b['wall_s']:8.0f} {b['cpu_s']:8.0f} {r['z']:5.2f} "
                  f"{r['z_touching']:5.2f} {r['lonely']:6d} {r['below4']:6.3f} "
                  f"{r['force']:8.2g} {r['f_g']:8.1f} {r['m_1hz']:10.5f}"
                  f"   (response {time.perf_counter() - t0:.0f} s, {time.process_time() - c0:.0f} s CPU)",
                  flush=True)
    stats = {}
    for engine, rs in res.items():
        if not rs:
            print(f"{engine}: no static filling")
            return 1
        fg = np.array([r["f_g"] for r in rs])
        stats[engine] = (fg.mean(), fg.std(ddof=1) if len(fg) > 1 else float("nan"), len(fg))
        print(f"{engine}: f_g = {stats[engine][0]:.1f} ± {stats[engine][1]:.1f} Hz "
              f"({len(fg)} fillings, range {fg.min():.1f}–{fg.max():.1f} Hz)")
    spread = np.nanmax([stats["lammps"][1], stats["numba"][1]])
    d = stats["lammps"][0] - stats["numba"][0]
    # the standard error of the difference of the means (Welch): whether the engines' fillings
    # differ beyond what the spread between fillings explains
    se = float(np.hypot(*(s / np.sqrt(k) for _, s, k in stats.values())))
    print(f"difference of the means lammps − numba: {d:+.1f} Hz against a spread of {spread:.1f} Hz "
          f"({'within' if abs(d) <= spread else 'outside'} the spread); {d / se:+.1f} standard "
          f"errors of the difference ({se:.1f} Hz)")
    numba_by_seed = {r["seed"]: r["f_g"] for r in res["numba"]}
    for r in res["lammps"]:
        if r["seed"] in numba_by_seed:
            d = r["f_g"] - numba_by_seed[r["seed"]]
            print(f"seed {r['seed']}: lammps − numba (the same scene) {d:+.1f} Hz against the spread "
                  f"{spread:.1f} Hz ({'within' if abs(d) <= spread else 'outside'})")
    print(f"packings in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
