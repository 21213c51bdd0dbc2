"""f_g and the effective sound speed v = 4 L f_g against fill depth and cup diameter (paper
Fig. `depthdep`, Eq. `res`) as a Dask ensemble of poured, static DEM cups.

The paper (§`sec:granmd`, Fig. `depthdep`): f_g rises as the filling depth L is reduced, and
v(L) = 4 L f_g rises with L (the gravity-set stiffness grows with depth: v ≈ 100–300 m/s);
at a fixed depth v depends on the cup diameter D — "if the side walls did not support the
effective mass one would expect the effective sound speed to be independent of cavity
diameter" (the acoustic Janssen effect).

Every filling is `cup_scene(n, friction, seed, cup_radius=D/2, fill_height=L,
grain_radius=r)` with one grain radius r for the whole study (that of `--n` grains filling
the paper's cup, 2.54 cm × 3.07 cm), so the grain count follows L D², poured and brought to
the static criterion by `prepare` (one `simulators.dem.ensemble` task each, cached: a rerun
computes only what is missing). L is measured on each packing (twice the mean grain height);
f_g is the peak of |M̃| and, because a cup a few grains wide has several modes of similar
weight under its resonance, also the peak of |M̃| smoothed over σ = 0.1 in ln f
(`simulators.dem.study.main_resonance`, as in `bench_protocols.py`). Printed: per depth and
per diameter the fillings, mean ± s.d. of f_g, smoothed f_g, v and the static side-wall share;
`--frictionless` repeats the diameter series at μ = 0 (grains and walls), where the paper's
MD finds the side walls carry almost nothing. Drawn: ``--png`` (default
``benchmarks/depth_diameter.png``).

    OPENBLAS_NUM_THREADS=1 python benchmarks/study_depth_diameter.py [--seeds 5] [--workers 2]
        [--scheduler tcp://host:8786] [--frictionless] [--out FILE.h5] [--png FILE.png]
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

from analysis import paper  # noqa: E402
from simulators.dem.ensemble import DEFAULT_FREQ_HZ, ensemble  # noqa: E402
from simulators.dem.scenes import coarse_grain_radius  # noqa: E402
from simulators.dem.study import SMOOTH, main_resonance  # noqa: E402

HERE = Path(__file__).resolve().parent
#: Depths (× the paper's 3.07 cm) at the paper's diameter, and diameters (m) at the paper's
#: depth of the diameter series, 3.05 cm.
DEPTH_FACTORS = (0.4, 0.6, 0.8, 1.0)
DIAMETERS = (0.016, 0.020, 0.0254, 0.030)
DIAMETER_SERIES_DEPTH = 0.0305


def scenes(n, friction, depths=True, diameters=True):
    """(label, series, scene spec) of the study; grain counts ∝ L D² at one grain radius."""
    r = coarse_grain_radius(n)     # that of n grains filling the paper's cup
    out = []

    def count(radius, depth):
        return max(20, round(n * (radius / paper.CAVITY_RADIUS) ** 2 * depth / paper.CAVITY_DEPTH))

    if depths:
        for k in DEPTH_FACTORS:
            L = k * paper.CAVITY_DEPTH
            out.append((f"L = {L * 100:.2f} cm", "depth",
                        {"kind": "cup", "n_particles": count(paper.CAVITY_RADIUS, L),
                         "friction": friction, "fill_height": L, "grain_radius": r}))
    if diameters:
        for D in DIAMETERS:
            out.append((f"D = {D * 100:.2f} cm", "diameter",
                        {"kind": "cup", "n_particles": count(D / 2, DIAMETER_SERIES_DEPTH),
                         "friction": friction, "cup_radius": D / 2,
                         "fill_height": DIAMETER_SERIES_DEPTH, "grain_radius": r,
                         **({"wall_friction": 0.0} if friction == 0 else {})}))
    return out


def stats(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return (float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else float("nan"), x.size)


def table(rows, res, f):
    """Per scene: fillings, f_g, smoothed f_g, L, v = 4 L f_g (raw and smoothed), side share."""
    out = []
    for i, (label, series, spec) in enumerate(rows):
        fg = res.f_g[i, 0]
        fs = np.array([main_resonance(f, m, SMOOTH) if np.all(np.isfinite(m)) else np.nan
                       for m in res.m_total[i, 0]])
        L = res.height[i, 0]
        out.append({"label": label, "series": series, "n": spec["n_particles"],
                    "mu": spec["friction"], "D": 2 * spec.get("cup_radius", paper.CAVITY_RADIUS),
                    "f_g": stats(fg), "f_s": stats(fs), "L": stats(L), "v": stats(4 * L * fg),
                    "v_s": stats(4 * L * fs), "side": stats(res.side_share[i, 0])})
    return out


def show(rows):
    print(f"{'scene':>14} {'μ':>4} {'grains':>6} {'fills':>5} {'L (cm)':>12} {'f_g (Hz)':>12} "
          f"{'smoothed (Hz)':>13} {'v (m/s)':>10} {'v smoothed':>10} {'side share':>11}")
    for r in rows:
        def pm(s, fmt="{:.0f}", scale=1.0):
            return (fmt + " ± " + fmt).format(s[0] * scale, s[1] * scale)
        print(f"{r['label']:>14} {r['mu']:4.1f} {r['n']:6d} {r['f_g'][2]:5d} "
              f"{pm(r['L'], '{:.2f}', 100):>12} {pm(r['f_g']):>12} {pm(r['f_s']):>13} "
              f"{pm(r['v']):>10} {pm(r['v_s']):>10} {pm(r['side'], '{:.2f}'):>11}")


def trend(rows, series, x, key="v_s"):
    """Least-squares slope of `key` against `x` over the fillings' means, with its standard
    error from the scatter of the means (None when fewer than 3 points)."""
    pts = [(xv, r[key][0]) for r in rows if r["series"] == series
           for xv in [x(r)] if np.isfinite(r[key][0])]
    if len(pts) < 3:
        return None
    X, Y = np.array(pts).T
    A = np.vstack([X, np.ones_like(X)]).T
    coef, res, *_ = np.linalg.lstsq(A, Y, rcond=None)
    dof = len(X) - 2
    s2 = float(res[0]) / dof if res.size and dof > 0 else 0.0
    cov = s2 * np.linalg.inv(A.T @ A)
    return float(coef[0]), float(np.sqrt(cov[0, 0]))


def figure(path, groups):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(9.5, 6.4), sharex="col")
    for rows, mark, name in groups:
        for col, series, xkey in ((0, "depth", "L"), (1, "diameter", "D")):
            rs = [r for r in rows if r["series"] == series]
            if not rs:
                continue
            x = [100 * (r["L"][0] if xkey == "L" else r["D"]) for r in rs]
            for row, (keys, unit) in enumerate(((("v_s", "v"), 1.0), (("f_s", "f_g"), 1e-3))):
                for key, face, lab in zip(keys, (None, "none"), ("smoothed f_g", "peak of |M̃|"),
                                          strict=True):
                    axes[row, col].errorbar(x, [r[key][0] * unit for r in rs],
                                            yerr=[r[key][1] * unit for r in rs], fmt=mark,
                                            mfc=face, capsize=3, label=f"{name}, {lab}")
    axes[1, 0].set_xlabel("fill depth L (cm)   [D = 2.54 cm]")
    axes[1, 1].set_xlabel(f"cup diameter D (cm)   [L = {DIAMETER_SERIES_DEPTH * 100:.2f} cm]")
    for ax in axes[0]:
        ax.set_ylabel("v = 4 L f_g (m/s)")
        ax.axhspan(100, 300, color="0.9", zorder=0, label="paper: 100–300 m/s")
    for ax in axes[1]:
        ax.set_ylabel("f_g (kHz)")
    for ax in axes.ravel():
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle("Poured DEM cups, one grain size (mean ± s.d. of the fillings; paper Fig. "
                 "depthdep, Eq. res)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400, help="grains that fill the paper's cup "
                    "(sets the one grain radius of the study)")
    ap.add_argument("--seeds", type=int, default=5, help="fillings per scene")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler")
    ap.add_argument("--frictionless", action="store_true",
                    help="also the diameter series at μ = 0")
    ap.add_argument("--only", choices=("depth", "diameter"), help="one series only")
    ap.add_argument("--out", help="NeXus file of the ensemble (μ = 0.5)")
    ap.add_argument("--png", default=str(HERE / "depth_diameter.png"))
    args = ap.parse_args(argv)
    if args.n < 50 or args.seeds < 1:
        ap.error("--n must be ≥ 50 and --seeds ≥ 1")
    f = DEFAULT_FREQ_HZ
    groups = []
    runs = [(0.5, "o", "μ = 0.5", args.only != "diameter", args.only != "depth")]
    if args.frictionless:
        runs.append((0.0, "s", "μ = 0", False, args.only != "depth"))
    for mu, mark, name, dep, dia in runs:
        rows = scenes(args.n, mu, depths=dep, diameters=dia)
        t0 = time.perf_counter()
        res = ensemble([s for _, _, s in rows], ("pour",), args.seeds, freq_hz=f,
                       scheduler=args.scheduler, n_workers=args.workers,
                       out=args.out if mu == 0.5 else None, progress=True)
        print(f"\n{name}: {len(rows)} scenes × {args.seeds} fillings, {res.computed} computed "
              f"in {time.perf_counter() - t0:.0f} s wall; failed: {len(res.errors)}"
              + "".join(f"\n  {rows[k[0]][0]} seed {res.seeds[k[2]]}: {v}"
                        for k, v in res.errors.items()))
        tab = table(rows, res, f)
        show(tab)
        for series, x, unit in (("depth", lambda r: r["L"][0], "m"), ("diameter", lambda r: r["D"], "m")):
            for key in ("v_s", "v"):
                t = trend(tab, series, x, key)
                if t:
                    print(f"  d{key}/d{'L' if series == 'depth' else 'D'} = {t[0]:.3g} ± "
                          f"{t[1]:.2g} (m/s)/{unit} ({t[0] / t[1]:+.1f} σ)")
        groups.append((tab, mark, name))
    figure(args.png, groups)
    print(f"figure: {args.png}")


if __name__ == "__main__":
    main()
