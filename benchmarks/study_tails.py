"""The tails of M₂(ω) against packing size (paper Fig. `viscosity`) as a Dask ensemble of poured,
static DEM cups: the paper's cup coarse-grained into N grains, several fillings per N.

For each filling `simulators.dem.tails.tail_exponents` fits M₂ ∝ f^p over two bands derived
from the packing (not from the curve): with local contact damping (β = 10) over the
effective-viscosity band [max(2 f_g, 2 f_ev, f_a), f_x/2], where Eqs. `hfluid`/`hfNS1D` give
p = −1/2 (toy models over such a band: −0.42 … −0.62); with global damping over
[f_max, 10 f_max], where Eq. `hflim2` gives p = −1 and ωM₂/ΣB_w → 1. The local band is at most
(a/b)²/2 wide (a the cup radius, b a grain diameter), so it widens as N^(2/3): the question
the study answers is how the local exponent behaves as the band opens up, and whether the
global one depends on N at all.

Printed per N: fillings, the local band's width f_hi/f_lo, p_local and p_global (mean ± s.d.
of the fillings) and ωM₂/ΣB_w; drawn: ``--png`` (default ``benchmarks/tails_size.png``).
Members are cached (`simulators.dem.ensemble`): a rerun computes only what is missing.

    OPENBLAS_NUM_THREADS=1 python benchmarks/study_tails.py [--sizes 250 500 1000 2000]
        [--seeds 5] [--seeds-for 2000=2 ...] [--workers 2] [--scheduler tcp://host:8786]
        [--out FILE.h5] [--png FILE]

(``--seeds-for N=K``: K fillings at size N instead of ``--seeds``; one ensemble, and one
file ``FILE-K.h5``, per number of fillings.)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from simulators.dem.ensemble import ensemble  # noqa: E402

HERE = Path(__file__).resolve().parent
SIZES = (250, 500, 1000, 2000)
#: The toy models' range of the local exponent over bands like these (`simulators.dem.tails`).
TOY_LOCAL = (-0.62, -0.42)


def stats(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return float("nan"), float("nan"), 0
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else float("nan"), x.size


def table(sizes, res):
    return [{"n": n, **{k: stats(v[i, 0]) for k, v in res.tails.items()}}
            for i, n in enumerate(sizes)]


def show(rows):
    print(f"{'grains':>6} {'fills':>5} {'local band':>12} {'p_local':>15} {'p_global':>15} "
          f"{'ωM₂/ΣB_w':>10}")
    for r in rows:
        def pm(s, fmt="{:.3f}"):
            return (fmt + " ± " + fmt).format(s[0], s[1])
        print(f"{r['n']:6d} {r['p_global'][2]:5d} {pm(r['band_local_ratio'], '{:.1f}'):>12} "
              f"{pm(r['p_local']):>15} {pm(r['p_global']):>15} {r['amp_global'][0]:10.4f}")


def figure(path, rows):
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.array([r["n"] for r in rows], float)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9.5, 3.8))
    for key, mark, lab in (("p_local", "o", "local contact damping (β = 10)"),
                           ("p_global", "s", "global damping (γ = ω_g/2)")):
        ax.errorbar(n, [r[key][0] for r in rows], yerr=[r[key][1] for r in rows], fmt=mark,
                    capsize=3, label=lab)
    ax.axhspan(*TOY_LOCAL, color="0.9", zorder=0, label="toy models over the band (onerow, "
               "Model II)")
    ax.axhline(-0.5, color="C0", ls="--", lw=0.8, label="Eq. hfNS1D: −1/2")
    ax.axhline(-1.0, color="C1", ls="--", lw=0.8, label="Eq. hflim2: −1")
    ax.set_xscale("log")
    ax.set_xlabel("grains in the cup N")
    ax.set_ylabel("exponent p of M₂ ∝ f^p")
    ax.legend(fontsize=7)
    bx.errorbar(n, [r["band_local_ratio"][0] for r in rows],
                yerr=[r["band_local_ratio"][1] for r in rows], fmt="o", capsize=3,
                label="local band f_hi/f_lo")
    ref = rows[0]["band_local_ratio"][0] * (n / n[0]) ** (2 / 3)
    bx.plot(n, ref, "k--", lw=0.8, label="∝ N^(2/3) ((a/b)²)")
    bx.set_xscale("log")
    bx.set_yscale("log")
    bx.set_xlabel("grains in the cup N")
    bx.set_ylabel("width of the fitted band")
    bx.legend(fontsize=7)
    for a in (ax, bx):
        a.set_xticks(n, [f"{int(v)}" for v in n])
        a.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    fig.suptitle("Tails of M₂ (paper Fig. viscosity) in poured DEM cups, mean ± s.d. of the "
                 "fillings", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--seeds", type=int, default=5, help="fillings per size")
    ap.add_argument("--seeds-for", nargs="+", default=[], metavar="N=K",
                    help="K fillings at size N instead of --seeds")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler")
    ap.add_argument("--out", help="NeXus file of the ensemble")
    ap.add_argument("--png", default=str(HERE / "tails_size.png"))
    args = ap.parse_args(argv)
    if min(args.sizes) < 50 or args.seeds < 1:
        ap.error("--sizes must be ≥ 50 and --seeds ≥ 1")
    try:
        fills = {int(a): int(b) for a, b in (x.split("=") for x in args.seeds_for)}
    except ValueError:
        ap.error("--seeds-for takes N=K pairs, e.g. 2000=2")
    sizes = sorted(set(args.sizes))
    groups = {}
    for n in sizes:
        groups.setdefault(fills.get(n, args.seeds), []).append(n)
    rows = []
    for k, ns in sorted(groups.items(), reverse=True):
        t0 = time.perf_counter()
        out = None if args.out is None else (args.out if len(groups) == 1
                                             else f"{Path(args.out).with_suffix('')}-{k}.h5")
        res = ensemble([{"kind": "cup", "n_particles": n} for n in ns], ("pour",), k,
                       scheduler=args.scheduler, n_workers=args.workers, out=out,
                       progress=True, tails=True)
        print(f"\n{len(ns)} sizes × {k} fillings, {res.computed} computed in "
              f"{time.perf_counter() - t0:.0f} s wall; failed: {len(res.errors)}"
              + "".join(f"\n  N = {ns[i[0]]} seed {res.seeds[i[2]]}: {v}"
                        for i, v in res.errors.items()))
        rows += table(ns, res)
    rows.sort(key=lambda r: r["n"])
    show(rows)
    figure(args.png, rows)
    print(f"figure: {args.png}")


if __name__ == "__main__":
    main()
