"""Loaded-bar prediction from sampled M̃ against the exact-M̃ reference (issue 15).

For each medium (the continuum granular column and DEM cups), the reference is the loaded
bar's modes with the exact M̃(ω) at complex ω (`analysis.loaded_bar.exact_modes`: direct
sparse solves of the packing's linear response). Each method then predicts them from M̃
sampled on the real axis, 100 Hz–10 kHz, N = 20, 100, 400 points, with complex Gaussian
noise of relative rms 0, the rig's (3e-5, measured on the virtual rig's granular sweep: rms
of measured − true M̃ over |M̃|) and 10 × the rig's, over several noise seeds.

Printed: method × N × noise × medium → largest |Δf_R|/f_R and |ΔQ|/Q over the required
modes (weight ≥ 0.1), modes missed, spurious modes, unresolved modes, whether the reported
uncertainty covers the error (pole-residue), and wall and CPU time per prediction.

    SHAKER_DAQ_CACHE=/tmp/cache OPENBLAS_NUM_THREADS=1 nice python benchmarks/bench_prediction.py [--seeds 3]

Packings are prepared (poured) once and cached (``$SHAKER_DAQ_CACHE``, minutes each), as are
the reference modes (``$SHAKER_DAQ_CACHE/prediction``, ~1–2 min per packing).
"""

import argparse
import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np

from analysis import beams, loaded_bar, paper, rational
from simulators import dem
from simulators.dem.response import linear_response
from simulators.media import GranularContinuum

#: The paper's bar and cavity (analysis.paper), its empty fundamental and Q.
F0_HZ, Q0 = paper.BAR_F0_HZ, paper.BAR_Q0
#: The rig's relative noise on M̃ (module docstring).
RIG_NOISE = 3e-5
POINTS = (20, 100, 400)
SWEEP_HZ = (100.0, 10000.0)
METHODS = ("pole-residue", "aaa", "bulirsch-stoer")
#: DEM cups: (name, cup_scene arguments): f_g from 1.2 to 5 kHz, 0.1–0.18 kg (the first is
#: the tests' fixture, tests/data/make_prediction_fixture.py).
PACKINGS = (
    ("dem-300-fixture", dict(n_particles=300, seed=5, fill_height=0.02)),
    ("dem-600", dict(n_particles=600, seed=1)),
    ("dem-800-shallow", dict(n_particles=800, seed=2, fill_height=0.018)),
    ("dem-1000", dict(n_particles=1000, seed=3, fill_height=0.025)),
    ("dem-800-poly", dict(n_particles=800, seed=4, friction=0.3, polydispersity=0.2,
                          fill_height=0.024)),
)


def cavity_bar():
    bar = beams.Bar(**paper.BAR, loss_factor=1 / Q0)
    return beams.CavityBar(bar, **paper.CAVITY).calibrate_hinge(F0_HZ)


def _cache():
    root = os.environ.get("SHAKER_DAQ_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "shaker-daq"
    path = base / "prediction"
    path.mkdir(parents=True, exist_ok=True)
    return path


def media(names=None):
    """(name, M̃ callable of complex ω, cache key) for each benchmark medium (a generator:
    each packing is prepared when reached)."""
    for preset in ("compacted", "tapped"):
        if names and f"continuum-{preset}" not in names:
            continue
        medium = GranularContinuum(preset)

        def column(w, medium=medium):
            w = np.asarray(w, complex)
            return medium.effective_mass(w.ravel()).reshape(w.shape)
        yield f"continuum-{preset}", column, json.dumps(medium.params, sort_keys=True)
    for name, kw in PACKINGS:
        if names and name not in names:
            continue
        kw = dict(kw)
        n = kw.pop("n_particles")
        friction = kw.pop("friction", 0.5)
        pk = dem.prepare(dem.cup_scene(n, friction=friction, **kw), "pour", progress=True)
        response = linear_response(pk)

        def mass(w, response=response):
            w = np.asarray(w, complex)
            return response.direct(w.ravel())["total"].reshape(w.shape)
        yield name, mass, pk.key()


def reference(name, mass, key, cb):
    """Exact modes and the sampled M̃ of a medium (cached as .npz)."""
    tag = hashlib.sha256(json.dumps([key, F0_HZ, Q0, POINTS, SWEEP_HZ]).encode()).hexdigest()
    path = _cache() / f"{name}-{tag[:12]}.npz"
    if path.is_file():
        z = np.load(path)
        exact = [loaded_bar.Mode(complex(o), float(wt), str(k))
                 for o, wt, k in zip(z["omega"], z["weight"], z["kind"], strict=True)]
        return exact, {n: z[f"m{n}"] for n in POINTS}, float(z["seconds"])
    spath = path.with_suffix(".samples.npz")
    if spath.is_file():
        z = np.load(spath)
        samples = {n: z[f"m{n}"] for n in POINTS}
    else:
        samples = {n: mass(2 * np.pi * np.linspace(*SWEEP_HZ, n)) for n in POINTS}
        np.savez(spath, **{f"m{n}": v for n, v in samples.items()})
    t = time.perf_counter()
    # seeds: the poles of a fine AAA fit of the exact samples, and a coarse grid (seeds
    # only start Muller, which then uses the exact M̃)
    g = rational.continuation(2 * np.pi * np.linspace(*SWEEP_HZ, POINTS[-1]),
                              samples[POINTS[-1]], method="aaa", rtol=1e-6)
    lo, hi = loaded_bar.default_band(F0_HZ)
    seeds = [complex(p) / (2 * np.pi) for p in g.poles()
             if 0.9 * lo < p.real / (2 * np.pi) < 1.1 * hi and p.imag < 0]
    exact = loaded_bar.exact_modes(cb, mass, loaded_bar.default_band(F0_HZ), n_seeds=8,
                                   seeds_hz=[F0_HZ * (1 - 0.05j)] + seeds)
    seconds = time.perf_counter() - t
    np.savez(path, omega=[e.omega for e in exact], weight=[e.weight for e in exact],
             kind=[e.kind for e in exact], seconds=seconds,
             **{f"m{n}": v for n, v in samples.items()})
    return exact, samples, seconds


def covered(pairs):
    """Whether every required mode's predicted error lies within its reported uncertainty."""
    ok = True
    for e, p in pairs:
        if e.weight < loaded_bar.MIN_WEIGHT or p is None or not p.err:
            continue
        ok &= abs(p.f_hz - e.f_hz) <= p.err["f_hz"] and abs(p.q - e.q) <= p.err["q"]
    return ok


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="noise realisations per case")
    ap.add_argument("--media", nargs="*", help="only these media")
    ap.add_argument("--methods", nargs="*", default=METHODS, choices=METHODS)
    ap.add_argument("--points", nargs="*", type=int, default=POINTS, choices=POINTS)
    ap.add_argument("--noise", nargs="*", type=float, default=(0.0, RIG_NOISE, 10 * RIG_NOISE),
                    help="relative noise levels")
    args = ap.parse_args(argv)
    cb = cavity_bar()
    print(f"bar: f0 = {F0_HZ} Hz, Q0 = {Q0}; band {loaded_bar.default_band(F0_HZ)} Hz; "
          f"rig noise {RIG_NOISE:g} (relative rms)")
    cover = []
    rows = []
    for name, mass, key in media(args.media):
        exact, samples, t_ref = reference(name, mass, key, cb)
        m0 = complex(mass(np.array([2 * np.pi * 1.0]))[0]).real
        print(f"\n{name}: M̃(0) = {m0 * 1e3:.1f} g; exact modes ({t_ref:.0f} s): "
              + "; ".join(f"{e.f_hz:.1f} Hz Q {e.q:.2f} w {e.weight:.2f}" for e in exact))
        print(f"{'method':>15} {'N':>4} {'noise':>7} {'df/f max':>9} {'dQ/Q max':>9} "
              f"{'miss':>5} {'spur':>5} {'unres':>5} {'ok':>4} {'cover':>6} {'wall s':>7} {'cpu s':>6}")
        for method in args.methods:
            for n in args.points:
                f = np.linspace(*SWEEP_HZ, n)
                for level in args.noise:
                    stats = []
                    for seed in range(args.seeds if level else 1):
                        rng = np.random.default_rng(seed)
                        m = samples[n]
                        m = m + level * np.abs(m) * (rng.standard_normal(n)
                                                     + 1j * rng.standard_normal(n)) / np.sqrt(2)
                        cpu = time.process_time()
                        pred = loaded_bar.predict_modes(cb, f, m, f0_hz=F0_HZ, method=method,
                                                        noise=None)
                        cpu = time.process_time() - cpu
                        c = loaded_bar.compare(pred.modes, exact)
                        req = [(e, p) for e, p in c["pairs"] if e.weight >= loaded_bar.MIN_WEIGHT]
                        df = max([abs(p.f_hz / e.f_hz - 1) for e, p in req if p] or [np.nan])
                        dq = max([abs(p.q / e.q - 1) for e, p in req if p] or [np.nan])
                        cov = None
                        if method == "pole-residue" and any(p for e, p in req):
                            cov = covered(c["pairs"])
                            cover.append(cov)
                        stats.append((df, dq, sum(p is None for e, p in req), len(c["spurious"]),
                                      len(pred.unresolved), c["ok"], cov, pred.seconds, cpu))
                    s = list(zip(*stats, strict=True))
                    cvs = [v for v in s[6] if v is not None]
                    cv = f"{sum(cvs)}/{len(cvs)}" if cvs else "—"
                    row = (method, n, level, np.nanmax(s[0]) if not np.all(np.isnan(s[0]))
                           else np.nan, np.nanmax(s[1]) if not np.all(np.isnan(s[1])) else np.nan,
                           sum(s[2]), sum(s[3]), sum(s[4]), f"{sum(s[5])}/{len(s[5])}", cv,
                           np.mean(s[7]), np.mean(s[8]))
                    rows.append((name,) + row)
                    print(f"{row[0]:>15} {row[1]:4d} {row[2]:7.0e} {row[3]:9.2e} {row[4]:9.2e} "
                          f"{row[5]:5d} {row[6]:5d} {row[7]:5d} {row[8]:>4} {row[9]:>6} "
                          f"{row[10]:7.2f} {row[11]:6.2f}", flush=True)
    if cover:
        print(f"\nuncertainty (k = {loaded_bar.COVERAGE_K:g}) covers the error in "
              f"{sum(cover)}/{len(cover)} = {np.mean(cover):.0%} of the pole-residue cases "
              "with a predicted mode")

if __name__ == "__main__":
    main()
