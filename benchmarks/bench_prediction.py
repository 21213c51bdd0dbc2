"""Loaded-bar prediction from sampled M̃ against the exact-M̃ reference (issue 15).

For each medium (the continuum granular column and DEM cups), the reference is the loaded
bar's modes with the exact M̃(ω) at complex ω (`analysis.loaded_bar.exact_modes`: direct
sparse solves of the packing's linear response). Each method then predicts them from M̃
sampled on the real axis, 100 Hz–10 kHz, N = 20, 100, 400 points, with complex Gaussian
noise of relative rms 0, the rig's (3e-5, measured on the virtual rig's granular sweep: rms
of measured − true M̃ over |M̃|) and 10 × the rig's, over several noise seeds.

The references are stored in tests/data/*_prediction.npz (M̃ on the three grids and the
exact modes; made by tests/data/make_prediction_fixture.py with :func:`reference`): the
compacted and tapped continuum columns, three small DEM cups (300, 500 and 600 grains: modes
125–190 Hz below the axis, among the packing's own poles, out of reach of real-axis data) and
three static 5 000-grain cups (:data:`LARGE`, the realistic packings: bar-like mode Q ≈ 20,
60 Hz below the axis; M̃ on the axis from the reduced model, modes from direct solves).

Printed: method × N × noise × medium → largest |Δf_R|/f_R and |ΔQ|/Q over the required modes
(weight ≥ 0.1) returned; how many were returned within the tolerance (0.5 % in f_R, 10 % in
Q) or outside it, reported unresolved, or missed; spurious modes; how many returned modes'
uncertainty covers their error; wall and CPU time per prediction (wall > CPU under load).

The default's table at the rig's noise, and what it shows: README, "Loaded-bar predictions".

    OPENBLAS_NUM_THREADS=1 nice python benchmarks/bench_prediction.py [--seeds 3] [--methods ...]
    OPENBLAS_NUM_THREADS=1 nice python benchmarks/bench_prediction.py --depth   # continuability
    SHAKER_DAQ_PACKINGS=dir python benchmarks/bench_prediction.py --exact-band   # dense exact data
"""

import argparse
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analysis import beams, loaded_bar, paper, rational
from simulators import dem
from simulators.dem.packing import Packing
from simulators.dem.response import linear_response
from simulators.media import GranularContinuum

#: The paper's bar and cavity (analysis.paper), its empty fundamental and Q.
F0_HZ, Q0 = paper.BAR_F0_HZ, paper.BAR_Q0
#: The rig's relative noise on M̃ (module docstring).
RIG_NOISE = 3e-5
POINTS = (20, 100, 400)
SWEEP_HZ = (100.0, 10000.0)
METHODS = loaded_bar.METHODS
#: DEM cups to pour: (name, cup_scene arguments), 0.1–0.18 kg (the first two are stored in
#: tests/data, tests/data/make_prediction_fixture.py).
PACKINGS = (
    ("dem-cup300", dict(n_particles=300, seed=5, fill_height=0.02)),
    ("dem-cup600", dict(n_particles=600, seed=1)),
    ("dem-800-shallow", dict(n_particles=800, seed=2, fill_height=0.018)),
    ("dem-1000", dict(n_particles=1000, seed=3, fill_height=0.025)),
    ("dem-800-poly", dict(n_particles=800, seed=4, friction=0.3, polydispersity=0.2,
                          fill_height=0.024)),
)
#: Committed packings (tests/data, tests/data/make_packings.py) that load the bar: the
#: 500-grain cup (the boxes hold 0.08 g, which leaves the bar's modes unchanged).
COMMITTED = ("cup500",)
#: Static 5 000-grain cups, ``cup_scene(5000, seed=s)`` poured (numba engine): the realistic
#: packings (bar-like mode Q ≈ 20). Their real-axis samples come from the reduced model
#: (`simulators.dem.reduced_model`, error bound :data:`ROM_TOL`, checked against direct solves
#: at its build's largest estimates and at :data:`ROM_CHECK_HZ`), their modes from direct solves.
LARGE = tuple((f"dem-cup5000-s{s}", s) for s in (0, 1, 2))
ROM_TOL = 1e-9
ROM_CHECK_HZ = (1500.0, 2500.0, 3000.0, 3500.0, 4500.0)
#: Bumped when the reference's mode search changes (cached references are then made anew):
#: 2 = seed grid doubled until a doubling adds no mode (`loaded_bar.exact_modes`).
REFERENCE_VERSION = 2
DATA = Path(__file__).resolve().parents[1] / "tests" / "data"


def cavity_bar():
    bar = beams.Bar(**paper.BAR, loss_factor=1 / Q0)
    return beams.CavityBar(bar, **paper.CAVITY).calibrate_hinge(F0_HZ)


def _cache():
    root = os.environ.get("SHAKER_DAQ_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "shaker-daq"
    path = base / "prediction"
    path.mkdir(parents=True, exist_ok=True)
    return path


@dataclass
class Medium:
    """A medium to make a reference of: `mass` is M̃ at complex ω (exact); `sampled` gives the
    real-axis samples and `search` the function Muller is first run on (default: `mass`)."""

    name: str
    mass: object
    key: str
    sampled: object = None
    search: object = None
    checks: dict = field(default_factory=dict)


def _large_cup(seed):
    """A static 5 000-grain cup (:data:`LARGE`): loaded from ``$SHAKER_DAQ_PACKINGS`` if it
    holds ``cup5000_s<seed>.h5``, else prepared (pour, numba engine, packing cache)."""
    root = os.environ.get("SHAKER_DAQ_PACKINGS")
    path = Path(root) / f"cup5000_s{seed}.h5" if root else None
    if path is not None and path.is_file():
        return Packing.load(path)
    return dem.prepare(dem.cup_scene(5000, seed=seed), progress=True)


def _direct(response):
    def mass(w, response=response):
        w = np.asarray(w, complex)
        mass.solves += w.size
        return response.direct(w.ravel())["total"].reshape(w.shape)
    mass.solves = 0
    return mass


def _reduced(response, f_hz):
    """M̃ of the reduced model of `response` over the real-axis samples at `f_hz`
    (error bound :data:`ROM_TOL`), with its check against direct solves: ``checks`` holds the
    build's (at its largest estimates) and :data:`ROM_CHECK_HZ` (nearest samples)."""
    rom = response.rom(2 * np.pi * f_hz, tol=ROM_TOL)
    at = f_hz[np.unique([np.argmin(np.abs(f_hz - c)) for c in ROM_CHECK_HZ])]
    direct = response.direct(2 * np.pi * at)["total"]
    err = np.abs(rom.evaluate(2 * np.pi * at)["total"] - direct) / np.abs(direct)
    checks = {"rom_estimate": rom.estimate, "rom_size": rom.size,
              "rom_check_hz": np.r_[[w.real / (2 * np.pi) for w, _, _ in rom.checks], at],
              "rom_check_err": np.r_[[e for _, _, e in rom.checks], err]}

    def mass(w, rom=rom):
        w = np.asarray(w, complex)
        return rom.evaluate(w.ravel())["total"].reshape(w.shape)
    return mass, checks


def media(names=None):
    """The media to make a reference of (:class:`Medium`; tests/data/make_prediction_fixture.py;
    a generator: each packing is poured when reached)."""
    for preset in ("compacted", "tapped"):
        if names and f"continuum-{preset}" not in names:
            continue
        medium = GranularContinuum(preset)

        def column(w, medium=medium):
            w = np.asarray(w, complex)
            return medium.effective_mass(w.ravel()).reshape(w.shape)
        yield Medium(f"continuum-{preset}", column, json.dumps(medium.params, sort_keys=True))
    for name, kw in [(f"dem-{c}", None) for c in COMMITTED] + list(PACKINGS):
        if names and name not in names:
            continue
        if kw is None:
            pk = Packing.load(DATA / f"{name[4:]}.h5")
        else:
            kw = dict(kw)
            n = kw.pop("n_particles")
            friction = kw.pop("friction", 0.5)
            pk = dem.prepare(dem.cup_scene(n, friction=friction, **kw), "pour", progress=True)
        yield Medium(name, _direct(linear_response(pk)), pk.key())
    for name, seed in LARGE:
        if names and name not in names:
            continue
        pk = _large_cup(seed)
        response = linear_response(pk)
        rom, checks = _reduced(response, np.unique(np.concatenate(
            [np.linspace(*SWEEP_HZ, n) for n in POINTS])))
        yield Medium(name, _direct(response), f"{pk.key()} rom {ROM_TOL:g}", rom, rom, checks)


def reference(medium, cb):
    """Exact modes and the sampled M̃ of a medium (cached as .npz): (exact, samples, seconds,
    direct solves made for the modes).

    Muller is seeded with the poles of a fine AAA fit of the 400 samples, f₀ and a grid of the
    band doubled until a doubling adds no mode (`loaded_bar.exact_modes`); with
    ``medium.search`` (the DEM cups' reduced model) the grid runs on that and its roots are
    polished on the exact M̃.
    """
    tag = hashlib.sha256(json.dumps([medium.key, F0_HZ, Q0, POINTS, SWEEP_HZ,
                                     REFERENCE_VERSION]).encode())
    path = _cache() / f"{medium.name}-{tag.hexdigest()[:12]}.npz"
    if path.is_file():
        z = np.load(path)
        exact = [loaded_bar.Mode(complex(o), float(wt), str(k))
                 for o, wt, k in zip(z["omega"], z["weight"], z["kind"], strict=True)]
        return exact, {n: z[f"m{n}"] for n in POINTS}, float(z["seconds"]), int(z["solves"])
    sampled = medium.sampled or medium.mass
    spath = path.with_suffix(".samples.npz")
    if spath.is_file():
        z = np.load(spath)
        samples = {n: z[f"m{n}"] for n in POINTS}
    else:
        samples = {n: sampled(2 * np.pi * np.linspace(*SWEEP_HZ, n)) for n in POINTS}
        np.savez(spath, **{f"m{n}": v for n, v in samples.items()})
    t = time.perf_counter()
    # seeds: the poles of a fine AAA fit of the samples, and a coarse grid (seeds only start
    # Muller, which then uses the exact M̃)
    g = rational.continuation(2 * np.pi * np.linspace(*SWEEP_HZ, POINTS[-1]),
                              samples[POINTS[-1]], method="aaa", rtol=1e-6)
    band = loaded_bar.default_band(F0_HZ)
    lo, hi = band
    seeds = [F0_HZ * (1 - 0.05j)] + [complex(p) / (2 * np.pi) for p in g.poles()
                                     if 0.9 * lo < p.real / (2 * np.pi) < 1.1 * hi
                                     and p.imag < 0]
    solves0 = getattr(medium.mass, "solves", 0)
    exact = loaded_bar.exact_modes(cb, medium.mass, band, n_seeds=8, seeds_hz=seeds,
                                   search=medium.search)
    if medium.search is not None:
        rough = loaded_bar.bar_modes(cb, medium.search, [e.omega / (2 * np.pi) for e in exact],
                                     band, min_weight=0.0)
        medium.checks["mode_check_err"] = np.array(
            [min(abs(r.omega - e.omega) / abs(e.omega) for r in rough) for e in exact])
    seconds = time.perf_counter() - t
    solves = getattr(medium.mass, "solves", 0) - solves0
    np.savez(path, omega=[e.omega for e in exact], weight=[e.weight for e in exact],
             kind=[e.kind for e in exact], seconds=seconds, solves=solves,
             **{f"m{n}": v for n, v in samples.items()})
    return exact, samples, seconds, solves


def stored_media(names=None):
    """(name, exact modes, samples {N: M̃}) of the stored references tests/data/*_prediction.npz
    (made by tests/data/make_prediction_fixture.py with :func:`reference`)."""
    for path in sorted(DATA.glob("*_prediction.npz")):
        name = path.name[:-len("_prediction.npz")]
        if names and name not in names:
            continue
        z = np.load(path)
        exact = [loaded_bar.Mode(complex(o), float(wt), str(k))
                 for o, wt, k in zip(z["omega"], z["weight"], z["kind"], strict=True)]
        yield name, exact, {n: z[f"m{n}"] for n in POINTS}, float(z["static_mass"])


def covered(pairs):
    """Per required mode returned with an uncertainty: whether its error lies within it."""
    return [abs(p.f_hz - e.f_hz) <= p.err["f_hz"] and abs(p.q - e.q) <= p.err["q"]
            for e, p in pairs if e.weight >= loaded_bar.MIN_WEIGHT and p is not None and p.err]


def figure(path, cb, names=None, n=400, level=RIG_NOISE):
    """The complex plane of each medium: exact modes and the default prediction (N points,
    rig noise, seed 0) with its uncertainty, returned (filled) and unresolved (open)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    media_ = list(stored_media(names))
    cols = min(len(media_), 4)
    rows = -(-len(media_) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.flat[len(media_):]:
        ax.set_visible(False)
    for ax, (name, exact, samples, _) in zip(axes.flat, media_, strict=False):
        rng = np.random.default_rng(0)
        m = samples[n]
        m = m + level * np.abs(m) * (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / 2**0.5
        pred = loaded_bar.predict_modes(cb, np.linspace(*SWEEP_HZ, n), m, f0_hz=F0_HZ)
        for e in exact:
            ax.plot(e.f_hz, e.q, "kx", ms=8 if e.weight >= loaded_bar.MIN_WEIGHT else 4)
        for p in pred.modes:
            ax.errorbar(p.f_hz, p.q, xerr=p.err["f_hz"], yerr=p.err["q"], fmt="o", color="C0")
        for u in pred.unresolved:
            ax.errorbar(u["f_hz"], u["q"], xerr=min(u["f_hz_err"], 500),
                        yerr=min(u["q_err"], 50), fmt="o", mfc="none", color="C3")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("f_R (Hz)")
        ax.set_ylim(0, 1.6 * max(e.q for e in exact))
    for row in axes:
        row[0].set_ylabel("Q")
    fig.suptitle(f"exact (x; small: weight < {loaded_bar.MIN_WEIGHT}), predicted (blue), "
                 f"unresolved (red, open): N = {n}, noise {level:g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def continuability(names=COMMITTED, depths_hz=(0, 50, 100, 150, 250), band_hz=(2000.0, 4000.0)):
    """How deep below the real axis a continuation of exact samples still holds, against the
    depth of the loaded bar's modes (``--depth``): M̃ of a committed packing on 400 points
    over the sweep (direct solves, no noise), AAA at rtol 1e-8 and 1e-6, and its relative
    error against the exact M̃ at f − i·depth across `band_hz` (direct solves at complex ω);
    beside it the exact modes' depths α/2π (the stored reference) and the continuation's
    own poles in the band (a packing's M̃ is a line of poles; modes beyond it are out of
    reach of any real-axis data)."""
    f_s = np.linspace(*SWEEP_HZ, POINTS[-1])
    f_l = np.linspace(*band_hz, 41)
    for name in names:
        response = linear_response(Packing.load(DATA / f"{name}.h5"))
        m = response.direct(2 * np.pi * f_s)["total"]
        ref = DATA / f"dem_{name}_prediction.npz"
        if ref.is_file():
            z = np.load(ref)
            print(f"\n{name}: exact modes (weight ≥ {loaded_bar.MIN_WEIGHT}), f_R and depth "
                  "α/2π (Hz): " + "; ".join(
                      f"{o.real / (2 * np.pi):.0f} / {-o.imag / (2 * np.pi):.0f}"
                      for o, w in zip(z["omega"], z["weight"], strict=True)
                      if w >= loaded_bar.MIN_WEIGHT))
        for rtol in (1e-8, 1e-6):
            g = rational.continuation(2 * np.pi * f_s, m, method="aaa", rtol=rtol)
            p = np.asarray(g.poles()) / (2 * np.pi)
            p = p[(p.real > band_hz[0]) & (p.real < band_hz[1])]
            print(f"  AAA rtol {rtol:g}: {len(np.atleast_1d(g.poles()))} poles; in the band, "
                  "depth −Im p (Hz): " + ", ".join(f"{-q.imag:.0f}" for q in np.sort_complex(p)))
            for d in depths_hz:
                w = 2 * np.pi * (f_l - 1j * d)
                ex = response.direct(w)["total"]
                err = np.abs(g(w) - ex) / np.abs(ex)
                print(f"    depth {d:4.0f} Hz: relative error median {np.median(err):.1e}, "
                      f"max {np.max(err):.1e}", flush=True)


def exact_band(names=None, grids=(400, 1000, 2000), band_hz=(1500.0, 4500.0)):
    """Whether denser samples carry the 5 000-grain cups' close modes (``--exact-band``): M̃
    from the reduced model at bound 1e-10 on 400–2 000 points over `band_hz` only (spacing
    down to 1.5 Hz), exact (AAA at rtol 1e-12) and at the rig's noise (rtol 3 and 1 × the
    noise), the default's Muller seeds; the modes found against the stored reference
    (required: weight ≥ 0.1)."""
    cb = cavity_bar()
    band = loaded_bar.default_band(F0_HZ)
    for name, seed in LARGE:
        if names and name.replace("-", "_") not in names:
            continue
        ref = DATA / f"{name.replace('-', '_')}_prediction.npz"
        if not ref.is_file():
            continue
        z = np.load(ref)
        exact = [loaded_bar.Mode(complex(o), float(w), str(k))
                 for o, w, k in zip(z["omega"], z["weight"], z["kind"], strict=True)]
        need = [e for e in exact if e.weight >= loaded_bar.MIN_WEIGHT]
        response = linear_response(_large_cup(seed))
        f = {n: np.linspace(*band_hz, n) for n in grids}
        rom = response.rom(2 * np.pi * np.unique(np.concatenate(list(f.values()))), tol=1e-10)
        print(f"\n{name}: required exact modes " + "; ".join(
            f"{e.f_hz:.1f} Hz Q {e.q:.1f} w {e.weight:.2f}" for e in need)
            + f" (reduced model: bound {rom.estimate:.1e})")
        rng = np.random.default_rng(0)
        for n, fn in f.items():
            m = rom.evaluate(2 * np.pi * fn)["total"]
            for level, rtols in ((0.0, (1e-12,)), (RIG_NOISE, (3 * RIG_NOISE, RIG_NOISE))):
                y = m + level * np.abs(m) * (rng.standard_normal(n)
                                             + 1j * rng.standard_normal(n)) / np.sqrt(2)
                for rtol in rtols:
                    g = rational.continuation(2 * np.pi * fn, y, method="aaa", rtol=rtol,
                                              max_terms=min(n // 2, 200))
                    found = loaded_bar.bar_modes(
                        cb, g, loaded_bar.continuation_seeds(g, band, F0_HZ), band)
                    c = loaded_bar.compare(found, exact)
                    missed = [e for e, p in c["pairs"]
                              if p is None and e.weight >= loaded_bar.MIN_WEIGHT]
                    print(f"  {n:5d} points ({fn[1] - fn[0]:.1f} Hz apart), noise {level:g}, "
                          f"rtol {rtol:g}: {len(found)} modes, missed {len(missed)} ("
                          + ", ".join(f"{e.f_hz:.1f}" for e in missed)
                          + f"), spurious {len(c['spurious'])}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="noise realisations per case")
    ap.add_argument("--media", nargs="*", help="only these media (stored reference names)")
    ap.add_argument("--methods", nargs="*", default=METHODS, choices=METHODS)
    ap.add_argument("--points", nargs="*", type=int, default=POINTS, choices=POINTS)
    ap.add_argument("--noise", nargs="*", type=float, default=(0.0, RIG_NOISE, 10 * RIG_NOISE),
                    help="relative noise levels")
    ap.add_argument("--png", help="also draw the complex plane of each medium (N = 400, "
                    "rig noise) to this file")
    ap.add_argument("--depth", action="store_true", help="only the continuability table "
                    "(continuation of exact samples against depth below the axis)")
    ap.add_argument("--exact-band", action="store_true", help="only whether dense exact samples "
                    "in the band carry the 5 000-grain cups' close modes")
    args = ap.parse_args(argv)
    if args.exact_band:
        exact_band(args.media)
        return
    if args.depth:
        continuability()
        return
    cb = cavity_bar()
    if args.png:
        figure(args.png, cb, args.media)
        print(f"figure: {args.png}")
    print(f"bar: f0 = {F0_HZ} Hz, Q0 = {Q0}; band {loaded_bar.default_band(F0_HZ)} Hz; "
          f"rig noise {RIG_NOISE:g} (relative rms); tolerance {loaded_bar.MAX_REL_ERR_F:.1%} "
          f"in f_R, {loaded_bar.MAX_REL_ERR_Q:.0%} in Q")
    print("columns: largest |df/f|, |dQ/Q| of the required modes returned (weight >= "
          f"{loaded_bar.MIN_WEIGHT}); good = returned within the tolerance, bad = returned "
          "outside it, unres = required modes reported unresolved, miss = neither, spur = "
          "spurious modes; cover = returned modes whose error is within their uncertainty")
    cover = {}
    for name, exact, samples, m0 in stored_media(args.media):
        print(f"\n{name}: M̃(0) = {m0 * 1e3:.1f} g; exact modes: "
              + "; ".join(f"{e.f_hz:.1f} Hz Q {e.q:.2f} w {e.weight:.2f}" for e in exact))
        print(f"{'method':>15} {'N':>4} {'noise':>7} {'df/f max':>9} {'dQ/Q max':>9} "
              f"{'good':>5} {'bad':>4} {'unres':>5} {'miss':>5} {'spur':>5} {'cover':>6} "
              f"{'wall s':>7} {'cpu s':>6}")
        for method in args.methods:
            for n in args.points:
                f = np.linspace(*SWEEP_HZ, n)
                for level in args.noise:
                    tot = dict(good=0, bad=0, unres=0, miss=0, spur=0, wall=0.0, cpu=0.0)
                    df, dq, cv = [], [], []
                    runs = args.seeds if level else 1
                    for seed in range(runs):
                        rng = np.random.default_rng(seed)
                        m = samples[n]
                        m = m + level * np.abs(m) * (rng.standard_normal(n)
                                                     + 1j * rng.standard_normal(n)) / np.sqrt(2)
                        cpu = time.process_time()
                        pred = loaded_bar.predict_modes(cb, f, m, f0_hz=F0_HZ, method=method)
                        tot["cpu"] += time.process_time() - cpu
                        tot["wall"] += pred.seconds
                        c = loaded_bar.compare(pred.modes, exact)
                        tot["spur"] += len(c["spurious"])
                        for e, p in c["pairs"]:
                            if e.weight < loaded_bar.MIN_WEIGHT:
                                continue
                            if p is None:
                                near = any(abs(u["f_hz"] / e.f_hz - 1) < 0.05
                                           for u in pred.unresolved)
                                tot["unres" if near else "miss"] += 1
                                continue
                            df.append(abs(p.f_hz / e.f_hz - 1))
                            dq.append(abs(p.q / e.q - 1))
                            good = (df[-1] <= loaded_bar.MAX_REL_ERR_F
                                    and dq[-1] <= loaded_bar.MAX_REL_ERR_Q)
                            tot["good" if good else "bad"] += 1
                        cv += covered(c["pairs"])
                    cover.setdefault(method, []).extend(cv)
                    mx = (f"{max(df):9.2e} {max(dq):9.2e}" if df else f"{'—':>9} {'—':>9}")
                    cvs = f"{sum(cv)}/{len(cv)}" if cv else "—"
                    print(f"{method:>15} {n:4d} {level:7.0e} {mx} {tot['good']:5d} "
                          f"{tot['bad']:4d} {tot['unres']:5d} {tot['miss']:5d} "
                          f"{tot['spur']:5d} {cvs:>6} {tot['wall'] / runs:7.2f} "
                          f"{tot['cpu'] / runs:6.2f}", flush=True)
    for method, cv in cover.items():
        if cv:
            print(f"\n{method}: the uncertainty covers the error of {sum(cv)}/{len(cv)} = "
                  f"{np.mean(cv):.0%} of the required modes returned")


if __name__ == "__main__":
    main()
