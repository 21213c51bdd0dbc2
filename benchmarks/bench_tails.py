"""Tails of M₂(ω) above the main resonance (paper Fig. `viscosity`): fitted exponents and bands.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_tails.py            # 600 box + 1000 cup
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_tails.py --cup5k    # also the 5000 cup (~3 min)
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_tails.py --scan     # + drag-rate / β scans

For every packing and damping kind it prints f_g, the band (derived from the packing, not from
the curve), the exponent p of a least-squares fit M₂ ∝ f^p over the band, and the time.

The bands (all from the packing's contacts; `tests/dem/test_tails.py` uses the same ones):

* f_n  = median over grain–grain contacts of √(k_n/m)/2π (contact frequency, k_n = 2E*√(R*δ)).
* f_ev = median k_n/η_n /2π = √2 f_n/β: above it the contact damping η_n = β√(m* k_n)
  dominates the contact stiffness (ω ≫ K/B, Eq. `fdep`), so the packing is an effective
  viscous fluid (Eq. `hfNS1D`, M₂ ∝ ω^-1/2).
* f_x  = median 2η_n/m /2π = √2 β f_n: the viscous skin depth √(2η_eff/ρω) reaches the grain
  spacing b (1-D chain of Eq. `onerow`: η = γb/b², ρ = m/b³ ⇒ δ = b at ω = 2γ/m); above it M₂ ∝
  ω^-1 (Eq. `hflim2` for the wall contacts).
* f_a  = f_x (b/a)²: the skin depth δ = b √(f_x/f) equals the container's half-width a (cup
  radius, half the box width), b = mean grain diameter. Eq. `hfluid`/`hfNS1D` need δ ≪ a.
* local band = [max(2 f_g, 2 f_ev, f_a), f_x/2] (δ between a and √2 b, damping ≫ stiffness,
  above the main resonance). Its width is at most (a/b)²/2 (≈ 7, 12, 34 for the 600 box and the
  1000 and 5000 cups: the packings are only 8–17 grains across) and it needs β² ≳ 4(a/b)² (f_x/
  f_ev = β²). The paper's numbers (ω_ev ≈ 15 kHz, δ = b at 2–8 MHz) give β² ≈ 130–530,
  β ≈ 11–23: β = 10 here. Toy models over such a band: Eq. `onerow` gives −0.50 … −0.62
  (δ/b from ∞ to √2), Model II (Eq. `fluid2`) −0.42 … −0.45 for a/δ = 3 … 6: so ±0.15.
* f_max = top normal-mode frequency of the undamped packing (largest eigenvalue of M⁻¹K).
  Above it the packing carries no wave at all: the grains do not move, and with global damping
  M̃ → i ΣB_w/ω (Eq. `hflim2`, B_w for every grain) exactly. global band = [f_max, 10 f_max].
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

BETA_LOCAL = 10.0          # paper-like overdamped contacts (see the module docstring)
N_BAND = 24                # frequencies per fitted band


def packing(name):
    from simulators.dem import box_scene, cup_scene, prepare

    if name == "box600":
        return prepare(box_scene(600, friction=0.5))
    if name == "cup1000":
        return prepare(cup_scene(1000, seed=0))
    if name == "cup5000":
        return prepare(cup_scene(5000, seed=0))
    raise ValueError(name)


def main_resonance_hz(sysm, f_n, n=40):
    """f_g: the peak of M₂ on a coarse log sweep 0.02–0.5 f_n (direct solves)."""
    f = np.geomspace(0.02 * f_n, 0.5 * f_n, n)
    m2 = sysm.direct(2 * np.pi * f)["total"].imag
    k = int(np.argmax(m2))
    if 0 < k < n - 1:          # parabola through the three points around the peak (log f)
        x = np.log(f[k - 1:k + 2])
        a, b, _ = np.polyfit(x, m2[k - 1:k + 2], 2)
        if a < 0:
            return float(np.exp(-b / (2 * a)))
    return float(f[k])


def fit_exponent(sysm, lo, hi, n=N_BAND):
    """p of M₂ ∝ f^p (least squares in log–log) over [lo, hi] Hz, and the split there."""
    f = np.geomspace(lo, hi, n)
    r = sysm.direct(2 * np.pi * f)
    m2 = r["total"].imag
    if np.any(m2 <= 0):
        raise AssertionError("M₂ ≤ 0 in the band: not passive")
    p = float(np.polyfit(np.log(f), np.log(m2), 1)[0])
    return p, f, r


def container_ratio(pk):
    """(b/a)²: b the mean grain diameter, a the half-width of the container (radius for a cup)."""
    g = pk.geometry
    a = g["radius"] if g["kind"] == "cup" else 0.5 * min(g["lx"], g["ly"])
    return (2 * float(np.mean(pk.radii)) / a) ** 2


def local_band(f_g, f_ev, f_x, ratio):
    return max(2 * f_g, 2 * f_ev, f_x * ratio), f_x / 2


def global_band(f_max):
    return f_max, 10 * f_max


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
    B = gamma * M0 + float(np.sum(6 * np.pi * 1.8e-5 * pk.radii))
    amp = float(np.median(2 * np.pi * f * r["total"].imag / B))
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
