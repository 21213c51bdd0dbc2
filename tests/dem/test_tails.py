"""Tails of M₂(ω) above the main resonance, paper Fig. `viscosity`, on the committed packings.

Bands come from the packing's contacts and container, not from the curve (the derivation is in
`benchmarks/bench_tails.py`, which prints the same numbers for more packings):

* global damping (every grain dragged at rate γ relative to the walls): above f_max, the top
  normal-mode frequency of the undamped packing, no wave enters the packing, the grains stay
  still and M̃ → iΣB_w/ω (Eq. `hflim2`): exponent −1 and ωM₂/ΣB_w → 1 over [f_max, 10 f_max].
  Between f_g and f_max the wall contacts radiate into the packing and dominate M₂ unless the
  main resonance is overdamped (γ ≳ ω_g); there the exponent is −0.6 … −0.9, not −1.
* local contact damping η_n = β√(m* k_n): effective viscosity (Eqs. `hfluid`, `hfNS1D`,
  M₂ ∝ ω^-1/2) where damping dominates stiffness (f ≥ 2 f_ev, f_ev = k_n/η_n/2π), the skin
  depth δ = b√(f_x/f) lies between the grain size b and the container half-width a
  (f_x (b/a)² ≤ f ≤ f_x/2, f_x = 2η_n/m/2π, Eq. `onerow`: δ = b at ω = 2γ/m) and f ≥ 2 f_g.
  β = 10 (the paper's ω_ev ≈ 15 kHz and δ = b at 2–8 MHz mean β² = f_x/f_ev ≈ 130–530); with the
  engine's restitution 0.5 (β ≈ 0.39) the band is empty. Tolerance ±0.15: over such a band the
  toy models give −0.50 … −0.62 (Eq. `onerow`) and −0.42 … −0.45 (Model II), and the packing
  is only ≈ 5 grains across the cup's radius.
"""

import time

import numpy as np
import pytest
from committed import committed_packing

from simulators.dem.diagnostics import contact_scales, top_mode_hz
from simulators.dem.response import AIR_VISCOSITY, linear_response

BETA = 10.0


def _packing(name):
    return committed_packing(name)


def _container_ratio(pk):
    g = pk.geometry
    a = g["radius"] if g["kind"] == "cup" else 0.5 * min(g["lx"], g["ly"])
    return (2 * float(np.mean(pk.radii)) / a) ** 2


def _f_g(sysm, f_n, n=40):
    f = np.geomspace(0.02 * f_n, 0.5 * f_n, n)
    return float(f[int(np.argmax(sysm.direct(2 * np.pi * f)["total"].imag))])


def _exponent(sysm, lo, hi, n=24):
    f = np.geomspace(lo, hi, n)
    m = sysm.direct(2 * np.pi * f)["total"]
    assert np.all(m.imag > 0)                      # passive: ωM₂ ≥ 0
    return float(np.polyfit(np.log(f), np.log(m.imag), 1)[0]), f, m


@pytest.mark.parametrize("name", ["box300_mu05", "cup500"])
def test_global_tail_minus_one(name):
    t = time.perf_counter()
    pk = _packing(name)
    f_n, _, _ = contact_scales(pk, 1.0)
    fg0 = _f_g(linear_response(pk, damping="local"), f_n)
    gamma = 0.5 * 2 * np.pi * fg0                  # main resonance Q ≈ ω_g/γ = 2
    sysm = linear_response(pk, damping="global", drag_rate=gamma)
    f_max = top_mode_hz(pk)
    lo, hi = f_max, 10 * f_max
    p, f, m = _exponent(sysm, lo, hi)
    B = gamma * pk.total_mass + np.sum(6 * np.pi * AIR_VISCOSITY * pk.radii)
    amp = 2 * np.pi * f * m.imag / B
    print(f"\n{name} global damping, drag_rate = {gamma:.4g}/s (0.5 ω_g): f_g = {fg0:.4g} Hz, "
          f"band f_max–10 f_max = {lo:.4g}–{hi:.4g} Hz: M2 ~ f^{p:.3f}; ωM2/ΣB_w "
          f"{amp.min():.4f}–{amp.max():.4f} ({time.perf_counter() - t:.1f} s)")
    assert abs(p + 1) < 0.05
    # Eq. hflim2 is the limit: the wall contacts' residue (≈ 5 % at f_max, ∝ ω⁻² relative)
    # dies away, so ωM₂/ΣB_w falls monotonically to 1
    assert np.all(np.diff(amp) < 0) and np.all(amp > 1 - 1e-3)
    assert abs(amp[-1] - 1) < 0.01


def test_local_tail_minus_half():
    t = time.perf_counter()
    pk = _packing("cup500")
    f_n, f_ev, f_x = contact_scales(pk, BETA)
    sysm = linear_response(pk, damping="local", beta=BETA)
    fg = _f_g(sysm, f_n)
    lo = max(2 * fg, 2 * f_ev, f_x * _container_ratio(pk))
    hi = f_x / 2
    assert hi > 4 * lo, "no effective-viscosity band in this packing"
    p, _, _ = _exponent(sysm, lo, hi)
    print(f"\ncup500 local damping, beta = {BETA:g}: f_g = {fg:.4g} Hz, f_ev = {f_ev:.4g} Hz, "
          f"f_x = {f_x:.4g} Hz; band {lo:.4g}–{hi:.4g} Hz: M2 ~ f^{p:.3f} "
          f"({time.perf_counter() - t:.1f} s)")
    assert abs(p + 0.5) < 0.15
