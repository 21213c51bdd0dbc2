"""Tails of M₂(ω) above the main resonance, paper Fig. `viscosity`, on the committed packings.

Bands come from the packing's contacts and container, not from the curve (the derivation is in
`simulators.dem.tails`; `benchmarks/bench_tails.py` prints the same numbers for more packings):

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
from simulators.dem.response import linear_response
from simulators.dem.tails import (
    container_ratio,
    fit_exponent,
    global_band,
    local_band,
    main_resonance_hz,
    wall_drag,
)

BETA = 10.0


@pytest.mark.parametrize("name", ["box300_mu05", "cup500"])
def test_global_tail_minus_one(name):
    t = time.perf_counter()
    pk = committed_packing(name)
    f_n, _, _ = contact_scales(pk, 1.0)
    fg0 = main_resonance_hz(linear_response(pk, damping="local"), f_n)
    gamma = 0.5 * 2 * np.pi * fg0                  # main resonance Q ≈ ω_g/γ = 2
    sysm = linear_response(pk, damping="global", drag_rate=gamma)
    f_max = top_mode_hz(pk)
    lo, hi = global_band(f_max)
    p, f, m = fit_exponent(sysm, lo, hi)
    amp = 2 * np.pi * f * m.imag / wall_drag(pk, gamma)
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
    pk = committed_packing("cup500")
    f_n, f_ev, f_x = contact_scales(pk, BETA)
    sysm = linear_response(pk, damping="local", beta=BETA)
    fg = main_resonance_hz(sysm, f_n)
    lo, hi = local_band(fg, f_ev, f_x, container_ratio(pk))
    assert hi > 4 * lo, "no effective-viscosity band in this packing"
    p, _, _ = fit_exponent(sysm, lo, hi)
    print(f"\ncup500 local damping, beta = {BETA:g}: f_g = {fg:.4g} Hz, f_ev = {f_ev:.4g} Hz, "
          f"f_x = {f_x:.4g} Hz; band {lo:.4g}–{hi:.4g} Hz: M2 ~ f^{p:.3f} "
          f"({time.perf_counter() - t:.1f} s)")
    assert abs(p + 0.5) < 0.15
