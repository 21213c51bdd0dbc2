"""Tails of M₂(ω) above the main resonance (paper Fig. `viscosity`): fitted exponents and bands.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_tails.py            # 600 box + 1000 cup
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_tails.py --cup5k    # also the 5000 cup (~3 min)
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_tails.py --scan     # + drag-rate / β scans

For every packing and damping kind it prints f_g, the band (derived from the packing, not from
the curve), the exponent p of a least-squares fit M₂ ∝ f^p over the band, and the time.

The bands and their derivation: `simulators.dem.tails` (`tests/dem/test_tails.py` uses the
same functions); `benchmarks/study_tails.py` runs the exponents against packing size.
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

from simulators.dem.diagnostics import contact_scales, top_mode_hz  # noqa: E402
from simulators.dem.response import linear_response  # noqa: E402
from simulators.dem.tails import (  # noqa: E402
    BETA_LOCAL,
    container_ratio,
    fit_exponent,
    global_band,
    local_band,
    main_resonance_hz,
    wall_drag,
)


def packing(name):
    from simulators.dem import box_scene, cup_scene, prepare

    if name == "box600":
        return prepare(box_scene(600, friction=0.5))
    if name == "cup1000":
        return prepare(cup_scene(1000, seed=0))
    if name == "cup5000":
        return prepare(cup_scene(5000, seed=0))
    raise ValueError(name)


def run(name, drag_rate_over_wg=0.5, beta=BETA_LOCAL, verbose=True):
    pk = packing(name)
    M0 = pk.total_mass
    f_n, f_ev, f_x = contact_scales(pk, beta)
    f_max = top_mode_hz(pk)
    rows = []

    t = time.perf_counter()
    s_loc = linear_response(pk, damping="local", beta=beta)
    fg_loc = main_resonance_hz(s_loc, f_n)
    lo, hi = local_band(fg_loc, f_ev, f_x, container_ratio(pk))
    p_loc, f, r = fit_exponent(s_loc, lo, hi)
    rows.append(("local", f"beta={beta:g}", fg_loc, lo, hi, p_loc, time.perf_counter() - t))

    t = time.perf_counter()
    s0 = linear_response(pk, damping="local")           # restitution-based β, to find ω_g
    fg0 = main_resonance_hz(s0, f_n)
    gamma = drag_rate_over_wg * 2 * np.pi * fg0
    s_glob = linear_response(pk, damping="global", drag_rate=gamma)
    fg_glob = main_resonance_hz(s_glob, f_n)
    lo, hi = global_band(f_max)
    p_glob, f, r = fit_exponent(s_glob, lo, hi)
    amp = float(np.median(2 * np.pi * f * r.imag / wall_drag(pk, gamma)))
    rows.append(("global", f"drag_rate={gamma:.3g}/s", fg_glob, lo, hi, p_glob,
                 time.perf_counter() - t))
    if verbose:
        print(f"\n{name}: {pk.n_particles} grains, M0 = {M0:.4g} kg; f_n = {f_n:.4g} Hz, "
              f"f_ev = {f_ev:.4g} Hz, f_x = {f_x:.4g} Hz (beta = {beta:g}), "
              f"f_a = {f_x * container_ratio(pk):.4g} Hz, "
              f"f_max = {f_max:.4g} Hz")
        print(f"  {'damping':7s} {'parameter':22s} {'f_g (Hz)':>9s} {'band (Hz)':>21s} "
              f"{'f_hi/f_lo':>9s} {'exponent':>8s} {'time (s)':>8s}")
        for kind, par, fg, lo_, hi_, p, dt in rows:
            print(f"  {kind:7s} {par:22s} {fg:9.4g} {lo_:10.4g}–{hi_:<10.4g} {hi_ / lo_:9.2f} "
                  f"{p:8.3f} {dt:8.1f}")
        print(f"  global: ω M₂ / ΣB_w over its band (Eq. hflim2 predicts 1): median {amp:.4f}")
    return rows


def scan(name):
    """Exponent over fixed bands for several damping strengths (evidence, not a test)."""
    pk = packing(name)
    f_n, _, _ = contact_scales(pk, 1.0)
    f_max = top_mode_hz(pk)
    s0 = linear_response(pk, damping="local")
    fg0 = main_resonance_hz(s0, f_n)
    print(f"\n{name}: scans (f_g at restitution 0.5 = {fg0:.4g} Hz, f_n = {f_n:.4g} Hz)")
    print("  global damping, exponent of M₂ over [2 f_g, f_n/2] and [f_max, 10 f_max]:")
    for x in (0.1, 0.3, 1.0, 3.0):
        gamma = x * 2 * np.pi * fg0
        s = linear_response(pk, damping="global", drag_rate=gamma)
        fg = main_resonance_hz(s, f_n)
        lo = 2 * fg
        hi = f_n / 2
        p1 = fit_exponent(s, lo, hi)[0] if hi > 1.5 * lo else float("nan")
        p2 = fit_exponent(s, f_max, 10 * f_max)[0]
        print(f"    drag_rate = {x:4.1f} ω_g ({gamma:8.3g}/s): f_g = {fg:8.4g} Hz, "
              f"[{lo:.4g}, {hi:.4g}] p = {p1:6.3f};  [{f_max:.4g}, {10 * f_max:.4g}] "
              f"p = {p2:6.3f}")
    print("  local damping, exponent over the local band [max(2f_g, 2f_ev, f_a), f_x/2]:")
    for beta in (0.39, 1.5, 4.0, 10.0, 20.0):
        _, f_ev, f_x = contact_scales(pk, beta)
        s = linear_response(pk, damping="local", beta=beta)
        fg = main_resonance_hz(s, f_n)
        lo, hi = local_band(fg, f_ev, f_x, container_ratio(pk))
        if hi > 1.5 * lo:
            p = fit_exponent(s, lo, hi)[0]
            band = f"[{lo:.4g}, {hi:.4g}] p = {p:6.3f}"
        else:
            p = fit_exponent(s, 2 * fg, 7 * fg)[0]
            band = f"band empty (f_x/2 ≤ 1.5 × lower edge); over [2, 7] f_g p = {p:6.3f}"
        print(f"    beta = {beta:5.2f}: f_g = {fg:8.4g} Hz, f_ev = {f_ev:.4g}, f_x = {f_x:.4g}:"
              f" {band}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cup5k", action="store_true", help="also the 5000-grain cup")
    ap.add_argument("--scan", action="store_true", help="drag-rate and β scans")
    a = ap.parse_args(argv)
    names = ["box600", "cup1000"] + (["cup5000"] if a.cup5k else [])
    t0 = time.perf_counter()
    for name in names:
        run(name)
    if a.scan:
        for name in names:
            scan(name)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
