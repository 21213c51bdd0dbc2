"""Preparation protocols against the paper (Fig. `repro`, §`sec:samphand`): f_g and M̃ of fillings.

    OPENBLAS_NUM_THREADS=1 SHAKER_DAQ_CACHE=/tmp/c python benchmarks/bench_protocols.py --run
    python benchmarks/bench_protocols.py                  # table + PNG from the stored results

Every filling is the paper's cup coarse-grained (`cup_scene(n, friction=0.5, seed)`, one seed
per filling) poured, relaxed and cached, then prepared by one protocol from that pour (tap,
vibrate with its plug, compact with the paper's stress schedule, the MD preparation at a
pressure, or nothing: "pour"). For each filling the script stores M̃(f) of the linear response
(`effective_mass`, local contact damping) on 50 Hz–6 kHz and

* f_g: the main resonance, the peak of |M̃| (parabola in log f through the grid points around
  the maximum);
* M̃(100 Hz)/M₀ (the low-frequency effective mass) and M̃(1 Hz)/M₀ (Eq. `zero`: 1);
* the packing fraction, coordination and static side-wall share (`diagnostics`).

The table gives, per protocol, the mean ± sample standard deviation over the fillings, the
relative spread of f_g, and the curve spread (median over 0.5–1.5 f_g of the standard deviation
of |M̃| across fillings over its mean). Paper's statements tested: vibration raises f_g above
tapping; compaction is the most reproducible.

Convergence in cycle count (``--convergence``): the paper holds each of its 11 vibration
amplitudes for 2 min at 1 kHz (1.2e5 cycles; a DEM reaches hundreds) and compacts with 5 sets
of 200 stress cycles; f_g is measured against the cycles per vibration step and per
compaction set to show where it stops changing.

Results (one JSON per filling) go to ``--out`` (default ``$SHAKER_DAQ_CACHE/protocol-study``),
so workers split by ``--only`` can run side by side and a final call prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from simulators.dem.study import SMOOTH, difference, main_resonance, summarise  # noqa: E402

F_GRID = np.geomspace(50.0, 6000.0, 320)      # Hz
F_LOW = 100.0                                  # Hz: the low-frequency M̃
STUDY = ("pour", "tap", "vibrate", "compact", "pressure")
# the paper's labels (Fig. `repro` rows; §`sec:simulations` for the MD preparation)
PAPER = {"pour": "simple filling", "tap": "filling + tapping",
         "vibrate": "sinusoidal vibration, plug", "compact": "mechanical compaction",
         "pressure": "MD: pressure, then friction + gravity"}
# cycle counts of the convergence study: per vibration step, per compaction set
# (the defaults, 15 and 2, are the main table's fillings; 200 per set is the paper's compaction)
CYCLES = {"vibrate": (5, 15, 45), "compact": (2, 20, 200)}


def default_cycles(protocol):
    """The stage's default cycle count (per vibration step, per compaction set)."""
    import inspect

    from simulators.dem.protocols import STAGES

    return inspect.signature(STAGES[protocol]).parameters["cycles"].default


# ---------------------------------------------------------------- running fillings
def _filling(scene, protocol, cache, schedule):
    """The packing of one filling: the cached pour, then `protocol` started from it."""
    from simulators.dem import prepare
    from simulators.dem import protocols as P
    from simulators.dem.packing import Packing

    pour = prepare(scene, "pour", cache=cache)
    if protocol == "pour":
        return pour
    engine = P.NumbaEngine()
    path = Path(cache) / f"{P._key(scene, ('pour', protocol), schedule, engine)}-frompour.h5"
    if path.is_file():
        return Packing.load(path)
    pk = engine.prepare(scene, ("pour", protocol), start=(pour, 1), **schedule)
    pk.save(path)
    return pk


def run_filling(n, seed, protocol, schedule, cache):
    from simulators.dem import cup_scene, effective_mass
    from simulators.dem.diagnostics import diagnostics

    scene = cup_scene(n, friction=0.5, seed=seed)
    t0, c0 = time.perf_counter(), time.process_time()
    pk = _filling(scene, protocol, cache, schedule)
    prep = (time.perf_counter() - t0, time.process_time() - c0)
    m = effective_mass(pk, 2 * np.pi * F_GRID)
    low = effective_mass(pk, 2 * np.pi * np.array([1.0, F_LOW]), method="direct")
    d = diagnostics(pk)
    M0 = pk.total_mass
    row = {"protocol": protocol, "schedule": schedule, "seed": seed, "n": n,
           "f_g": main_resonance(F_GRID, m), "m_low": float(low[1].real / M0),
           "m_1hz": float(low[0].real / M0), "phi": d["packing_fraction"],
           "coordination": d["coordination"], "side_share": d["side_share"],
           "static": pk.provenance.get("static", {}).get("static"), "prep_wall_s": prep[0], "prep_cpu_s": prep[1],
           "f": F_GRID.tolist(), "m_re": (m.real / M0).tolist(), "m_im": (m.imag / M0).tolist()}
    if protocol == "pressure":
        lg = pk.provenance["log"]["pressure"]
        row["pressure"] = {k: lg[k] for k in ("pressure_target", "pressure", "pressure_spread",
                                              "lid_stress")}
    return row


def jobs(args):
    """(label, protocol, schedule, seed) of every filling asked for."""
    out = []
    seeds = np.roll(np.arange(args.seeds), -args.start_seed).tolist()
    if not args.convergence_only:
        for proto in args.only or STUDY:
            for seed in seeds:
                out.append((proto, proto, {}, seed))
    if args.convergence or args.convergence_only:
        for proto, counts in CYCLES.items():
            if args.only and proto not in args.only:
                continue
            for c in args.cycles or counts:
                if c == default_cycles(proto):
                    continue        # the main table's fillings
                for seed in np.roll(np.arange(args.convergence_seeds), -args.start_seed).tolist():
                    out.append((f"{proto}@{c}", proto, {"cycles": c}, seed))
    return out


def run(args):
    from simulators.dem.config import cache_dir

    cache = cache_dir()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    todo = jobs(args)
    for k, (label, proto, sched, seed) in enumerate(todo):
        path = out / f"{label}-n{args.n}-s{seed}.json"
        if path.is_file() or path.with_suffix(".failed").is_file():
            continue
        t0 = time.perf_counter()
        try:
            row = run_filling(args.n, seed, proto, sched, cache)
        except Exception as exc:        # a packing that missed the static criterion, say
            (out / f"{label}-n{args.n}-s{seed}.failed").write_text(f"{type(exc).__name__}: {exc}")
            print(f"[{k + 1}/{len(todo)}] {label} seed {seed}: FAILED {type(exc).__name__}: {exc}",
                  flush=True)
            continue
        row["label"] = label
        path.write_text(json.dumps(row))
        print(f"[{k + 1}/{len(todo)}] {label} seed {seed}: f_g = {row['f_g']:.0f} Hz, "
              f"M(100 Hz)/M0 = {row['m_low']:.4f}, phi = {row['phi']:.4f}, "
              f"prep {row['prep_wall_s']:.0f} s wall / {row['prep_cpu_s']:.0f} s CPU, "
              f"total {time.perf_counter() - t0:.0f} s", flush=True)


# ---------------------------------------------------------------- report
def load(out, n):
    return [json.loads(p.read_text()) for p in sorted(Path(out).glob(f"*-n{n}-s*.json"))]


def table(stats, labels):
    lines = ["| protocol (paper) | fillings | f_g (Hz) | spread | rival peak > 0.9 | "
             "f_g smoothed (Hz) | spread | curve spread | M̃(100 Hz)/M₀ | φ | Z | side share |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in labels:
        if name not in stats:
            continue
        s = stats[name]
        lines.append(
            f"| {name} ({PAPER.get(name.split('@')[0], '')}) | {s['n']} "
            f"| {s['f_g']:.0f} ± {s['f_g_std']:.0f} | {100 * s['f_g_rel']:.1f} % "
            f"| {s['ambiguous']}/{s['n']} | {s['f_s']:.0f} ± {s['f_s_std']:.0f} "
            f"| {100 * s['f_s_rel']:.1f} % | {100 * s.get('curve_spread', np.nan):.1f} % "
            f"| {s['m_low']:.4f} ± {s['m_low_std']:.4f} | {s['phi']:.4f} ± {s['phi_std']:.4f} "
            f"| {s['coordination']:.2f} | {s['side_share']:.2f} ± {s['side_share_std']:.2f} |")
    return "\n".join(lines)


def figure(rows, stats, path):
    """|M̃|/M₀ of every filling per protocol (left); f_g per filling, and against the cycle
    count (right). f_g is the smoothed main resonance (`SMOOTH`); crosses: the raw peak."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    names = [p for p in STUDY if p in stats]
    fig = plt.figure(figsize=(11, 1.9 * max(len(names), 3) + 0.6))
    gs = fig.add_gridspec(max(len(names), 2), 2, width_ratios=(1.5, 1), hspace=0.45, wspace=0.28)
    colours = dict(zip(STUDY, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))

    def curve(r):
        return np.asarray(r["f"]), np.asarray(r["m_re"]) + 1j * np.asarray(r["m_im"])

    for k, name in enumerate(names):
        ax = fig.add_subplot(gs[k, 0])
        for r in (r for r in rows if r["label"] == name):
            f, m = curve(r)
            ax.plot(f / 1e3, np.abs(m), color=colours[name], lw=0.9, alpha=0.8)
        ax.axvline(stats[name]["f_s"] / 1e3, color="0.4", lw=0.7, ls=":")
        ax.set_xscale("log")
        ax.set_xlim(F_GRID[0] / 1e3, F_GRID[-1] / 1e3)
        ax.text(0.02, 0.83, f"{name}: {PAPER[name]} ({stats[name]['n']} fillings)",
                transform=ax.transAxes, fontsize=8)
        ax.set_ylabel("|M̃|/M₀")
        if k < len(names) - 1:
            ax.tick_params(labelbottom=False)
    ax.set_xlabel("frequency (kHz)")
    half = max(len(names) // 2, 1)
    ax1 = fig.add_subplot(gs[:half, 1])
    ax1.set_xlim(-0.5, len(names) - 0.5)
    for k, name in enumerate(names):
        rs = [r for r in rows if r["label"] == name]
        x = np.full(len(rs), k) + np.linspace(-0.15, 0.15, len(rs))
        ax1.plot(x, [main_resonance(*curve(r), SMOOTH) for r in rs], "o", ms=4,
                 color=colours[name], alpha=0.8)
        ax1.plot(x, [r["f_g"] for r in rs], "x", ms=4, color=colours[name], alpha=0.5)
        ax1.errorbar(k + 0.3, stats[name]["f_s"], stats[name]["f_s_std"], fmt="s",
                     color="k", ms=4, capsize=3)
    ax1.set_xticks(range(len(names)), names, fontsize=8)
    ax1.set_ylabel("f_g (Hz)")
    ax1.set_title("main resonance per filling (●) and mean ± s.d.; × raw peak", fontsize=9)
    ax2 = fig.add_subplot(gs[half:, 1])
    for proto, counts in CYCLES.items():
        pts = [(c, stats[f"{proto}@{c}"]) for c in counts if f"{proto}@{c}" in stats]
        if pts:
            c, s = zip(*pts, strict=True)
            ax2.errorbar(c, [x["f_s"] for x in s], [x["f_s_std"] for x in s], marker="o",
                         capsize=3, color=colours[proto],
                         label=f"{proto} (cycles per {'step' if proto == 'vibrate' else 'set'})")
            for cc, x in zip(c, s, strict=True):
                ax2.annotate(f"{x['n']}", (cc, x["f_s"]), textcoords="offset points",
                             xytext=(5, -10), fontsize=7, color=colours[proto])
    ax2.set_xscale("log")
    ax2.xaxis.set_major_formatter(ScalarFormatter())
    ax2.xaxis.set_minor_formatter(NullFormatter())
    ax2.set_xticks(sorted({c for cs in CYCLES.values() for c in cs}))
    ax2.set_xlabel("cycles per vibration step / compaction set (numbers: fillings)")
    ax2.set_ylabel("f_g (Hz)")
    ax2.set_title("convergence in cycle count", fontsize=9)
    if ax2.has_data():
        ax2.legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)


def report(args):
    rows = load(args.out, args.n)
    if not rows:
        raise SystemExit(f"no results in {args.out} for n = {args.n}; run with --run first")
    stats = summarise(rows)
    for proto in CYCLES:
        if proto in stats:
            stats[f"{proto}@{default_cycles(proto)}"] = stats[proto]
    labels = [p for p in STUDY] + [f"{p}@{c}" for p, cs in CYCLES.items() for c in cs]
    print(f"cup_scene({args.n}, friction=0.5), seeds as fillings; results in {args.out}\n")
    print(table(stats, labels))
    print()
    for key, what in (("f_g", "f_g"), ("f_s", "smoothed f_g")):
        if "vibrate" in stats and "tap" in stats:
            d, e = difference(stats, "vibrate", "tap", key)
            print(f"paper: vibration raises f_g above tapping -> DEM ({what}): vibrate - tap = "
                  f"{d:+.0f} ± {e:.0f} Hz ({d / e:+.1f} standard errors)")
        spread = {p: stats[p][key + "_rel"] for p in STUDY if p in stats and stats[p]["n"] > 1}
        if spread:
            best = min(spread, key=spread.get)
            print(f"paper: compaction is the most reproducible -> DEM ({what}): relative spread "
                  + ", ".join(f"{p} {100 * v:.1f} %" for p, v in spread.items())
                  + f"; the smallest: {best}")
    main = [r for r in rows if r["label"] in STUDY]
    if len(main) > 2:
        fs = [main_resonance(np.asarray(r["f"]), np.asarray(r["m_re"]) + 1j * np.asarray(r["m_im"]),
                             SMOOTH) for r in main]
        for key in ("phi", "coordination", "side_share"):
            c = np.corrcoef([r[key] for r in main], fs)[0, 1]
            print(f"all {len(main)} fillings: correlation of smoothed f_g with {key}: {c:+.2f}")
    for r in rows:
        if r["label"] == "pressure":
            p = r["pressure"]
            print(f"pressure seed {r['seed']}: target {p['pressure_target']:.0f} Pa, reached "
                  f"{p['pressure']:.0f} Pa ({100 * (p['pressure'] / p['pressure_target'] - 1):+.2f}"
                  f" %), spread {p['pressure_spread']:.0f} Pa")
    for p in sorted(Path(args.out).glob(f"*-n{args.n}-s*.failed")):
        print(f"failed: {p.stem}: {p.read_text()}")
    cpu = sum(r["prep_cpu_s"] for r in rows)
    print(f"\n{len(rows)} fillings, preparation CPU {cpu / 60:.0f} min in all")
    if args.png:
        figure(rows, stats, args.png)
        print(f"figure: {args.png}")


def main(argv=None):
    from simulators.dem.config import cache_dir

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="prepare and measure missing fillings")
    ap.add_argument("--n", type=int, default=500, help="grains per filling")
    ap.add_argument("--seeds", type=int, default=5, help="fillings per protocol")
    ap.add_argument("--only", nargs="*", choices=STUDY, help="protocols to run")
    ap.add_argument("--convergence", action="store_true", help="also the cycle-count study")
    ap.add_argument("--convergence-only", action="store_true", help="only the cycle-count study")
    ap.add_argument("--cycles", type=int, nargs="*", help="cycle counts (default CYCLES)")
    ap.add_argument("--convergence-seeds", type=int, default=3)
    ap.add_argument("--start-seed", type=int, default=0,
                    help="begin with this seed (workers side by side then pour different seeds)")
    ap.add_argument("--out", default=str(cache_dir().parent / "protocol-study"))
    ap.add_argument("--png", default="protocols.png")
    args = ap.parse_args(argv)
    if args.run:
        run(args)
    report(args)


if __name__ == "__main__":
    main()
