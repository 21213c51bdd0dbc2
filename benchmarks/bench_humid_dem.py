"""The DEM packing in the glove box: the parametric reduced model against direct solves.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_humid_dem.py                # tests/data/cup500
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_humid_dem.py --packing default  # 5 000 grains

`simulators.dem.humid.HumidDEM` puts the contact law of `analysis.humidity` on the packing's
contacts (8 classes) and builds one reduced basis over the contact states of the paper's
glove-box schedule (`simulators.glovebox.GloveBoxScene`, both cavities). For several designs
of that basis (shifts per training state, Arnoldi steps, training states) it prints the build
time (wall and CPU), the basis size r, the time of one epoch's medium (its 2r eigenproblem
and 1 000 frequencies in pole–residue form) and the error against direct sparse solves at the
states of the paper's epochs (cup at 3, 39, 79, 88, 95, 104, 124 h, bar at 88 and 110 h; 8
frequencies over 500 Hz–8 kHz): max |M̃_r − M̃|/max |M̃| per state, and the largest. All
designs are compared at one stiffness scale S (the first design's fit); the reference solves
are made once.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from simulators.dem.humid import _STATE_STEP_S, HumidDEM
from simulators.dem.medium import default_packing
from simulators.dem.packing import Packing
from simulators.glovebox import HOUR, GloveBoxScene

ROOT = Path(__file__).resolve().parents[1]
EPOCHS = [("cup", 3), ("cup", 39), ("cup", 79), ("cup", 88), ("cup", 95), ("cup", 104),
          ("cup", 124), ("bar", 88), ("bar", 110)]
FREQ = np.geomspace(530.0, 7600.0, 8)
DESIGNS = [(2, 8, 4), (3, 8, 6), (3, 12, 6), (4, 12, 8)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packing", default=str(ROOT / "tests" / "data" / "cup500.h5"),
                    help="a Packing .h5 file, or 'default' (the cached 5 000-grain cup)")
    ap.add_argument("--designs", default=None,
                    help="shifts,steps,train;... (default " +
                         ";".join(",".join(map(str, d)) for d in DESIGNS) + ")")
    args = ap.parse_args(argv)
    designs = DESIGNS if args.designs is None else [
        tuple(int(x) for x in d.split(",")) for d in args.designs.split(";")]
    if args.packing != "default":   # the basis must not land in the user's cache
        os.environ.setdefault("SHAKER_DAQ_CACHE", tempfile.mkdtemp(prefix="bench_humid_"))
    pk = default_packing() if args.packing == "default" else Packing.load(args.packing)
    scene = GloveBoxScene()
    t = np.arange(0.0, scene.duration_s, _STATE_STEP_S)
    pool = [scene.contacts("cup", 0.0)] + [scene.contacts(c, ti) for c in ("cup", "bar")
                                           for ti in t]
    targets = [scene.contacts(c, h * HOUR) for c, h in EPOCHS]
    print(f"{pk.n_particles} grains; {len(pool)} contact states offered; "
          f"{len(EPOCHS)} epoch states x {FREQ.size} frequencies checked")
    print(f"{'shifts':>6} {'steps':>5} {'train':>5} {'r':>5} {'build wall':>10} "
          f"{'CPU':>6} {'epoch':>6}  {'S':>7} {'max error':>9}  per state")
    ref, s_ref = None, None
    for shifts, steps, n_train in designs:
        model = HumidDEM(pk, shifts=shifts, steps=steps)
        t0, c0 = time.perf_counter(), time.process_time()
        model.build(pool, check=[], n_train=n_train, disk_cache=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if ref is None:
            s_ref = model.scale
            t1 = time.perf_counter()
            ref = [model.direct(st, 2 * np.pi * FREQ, scale=s_ref) for st in targets]
            t_ref = (time.perf_counter() - t1) / (len(targets) * FREQ.size)
        c1 = time.process_time()
        model.medium(targets[0]).effective_mass(2 * np.pi * np.linspace(100, 12000, 1000))
        t_epoch = time.process_time() - c1
        errs = [float(np.max(np.abs(model.reduced(st, 2 * np.pi * FREQ, scale=s_ref) - r))
                      / np.max(np.abs(r))) for st, r in zip(targets, ref, strict=True)]
        print(f"{shifts:6d} {steps:5d} {n_train:5d} {model.info['size']:5d} {wall:9.1f}s "
              f"{cpu:5.1f}s {t_epoch:5.2f}s  {model.scale:7.4f} {max(errs):9.1e}  "
              + " ".join(f"{e:.0e}" for e in errs), flush=True)
    print(f"direct solve: {t_ref:.2f} s per (state, frequency) (one sparse LU each); "
          f"states: " + ", ".join(f"{c} {h} h" for c, h in EPOCHS))


if __name__ == "__main__":
    main()
