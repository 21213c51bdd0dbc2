"""Tails of M₂(ω) above the main resonance (paper Fig. `viscosity`): bands derived from the
packing's contacts and container (not from the curve), and the exponent p of M₂ ∝ f^p there.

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
  above the main resonance). Its width is at most (a/b)²/2, so it widens as N^(2/3) with the
  grain count at a fixed container, and it needs β² ≳ 4(a/b)² (f_x/f_ev = β²). The paper's
  numbers (ω_ev ≈ 15 kHz, δ = b at 2–8 MHz) give β² ≈ 130–530, β ≈ 11–23: β = 10 here. Toy
  models over such a band: Eq. `onerow` gives −0.50 … −0.62 (δ/b from ∞ to √2), Model II (Eq.
  `fluid2`) −0.42 … −0.45 for a/δ = 3 … 6.
* f_max = top normal-mode frequency of the undamped packing (largest eigenvalue of M⁻¹K).
  Above it the packing carries no wave: the grains do not move, and with global damping
  M̃ → i ΣB_w/ω (Eq. `hflim2`, B_w for every grain) exactly. global band = [f_max, 10 f_max].
"""

from __future__ import annotations

import numpy as np

from simulators.dem.diagnostics import contact_scales, top_mode_hz
from simulators.dem.response import AIR_VISCOSITY, linear_response

#: Local contact damping of the tails: paper-like overdamped contacts (module docstring).
BETA_LOCAL = 10.0
#: Global drag rate over ω_g: the main resonance's Q ≈ ω_g/γ = 2.
DRAG_OVER_WG = 0.5
#: Frequencies per fitted band.
N_BAND = 24


def container_ratio(pk):
    """(b/a)²: b the mean grain diameter, a the half-width of the container (radius for a cup)."""
    g = pk.geometry
    a = g["radius"] if g["kind"] == "cup" else 0.5 * min(g["lx"], g["ly"])
    return (2 * float(np.mean(pk.radii)) / a) ** 2


def main_resonance_hz(system, f_n, n=40):
    """f_g: the peak of M₂ on a log sweep 0.02–0.5 f_n (direct solves), refined by a parabola
    in log f through the three points around it."""
    f = np.geomspace(0.02 * f_n, 0.5 * f_n, n)
    m2 = system.direct(2 * np.pi * f)["total"].imag
    k = int(np.argmax(m2))
    if 0 < k < n - 1:
        a, b, _ = np.polyfit(np.log(f[k - 1:k + 2]), m2[k - 1:k + 2], 2)
        if a < 0:
            return float(np.exp(-b / (2 * a)))
    return float(f[k])


def fit_exponent(system, lo, hi, n=N_BAND):
    """p of M₂ ∝ f^p (least squares in log–log) over [lo, hi] Hz, with the grid and M̃ there.

    Raises ValueError if M₂ ≤ 0 anywhere in the band (the response is not passive)."""
    f = np.geomspace(lo, hi, n)
    m = system.direct(2 * np.pi * f)["total"]
    if np.any(m.imag <= 0):
        raise ValueError("M₂ ≤ 0 in the band: the response is not passive")
    return float(np.polyfit(np.log(f), np.log(m.imag), 1)[0]), f, m


def local_band(f_g, f_ev, f_x, ratio):
    """[max(2 f_g, 2 f_ev, f_x (b/a)²), f_x/2] (module docstring)."""
    return max(2 * f_g, 2 * f_ev, f_x * ratio), f_x / 2


def global_band(f_max):
    """[f_max, 10 f_max] (module docstring)."""
    return f_max, 10 * f_max


def wall_drag(pk, drag_rate):
    """ΣB_w (kg/s): every grain's drag γm against the walls plus the air's Stokes drag."""
    return drag_rate * pk.total_mass + float(np.sum(6 * np.pi * AIR_VISCOSITY * pk.radii))


def tail_exponents(pk, beta=BETA_LOCAL, drag_over_wg=DRAG_OVER_WG):
    """Both tails of one packing: a dict with the scales (``f_n``, ``f_ev``, ``f_x``, ``f_a``,
    ``f_max``, Hz), ``p_local`` over the local band (``band_local``; NaN when the band is
    narrower than 1.5×: the container is too few grains across) and ``p_global`` over the
    global band with ``amp_global``, the median of ωM₂/ΣB_w there (Eq. `hflim2`: 1)."""
    f_n, f_ev, f_x = contact_scales(pk, beta)
    ratio = container_ratio(pk)
    out = {"f_n": f_n, "f_ev": f_ev, "f_x": f_x, "f_a": f_x * ratio}
    local = linear_response(pk, damping="local", beta=beta)
    out["f_g_local"] = main_resonance_hz(local, f_n)
    lo, hi = local_band(out["f_g_local"], f_ev, f_x, ratio)
    out["band_local"] = (lo, hi)
    out["p_local"] = fit_exponent(local, lo, hi)[0] if hi > 1.5 * lo else float("nan")
    # the drag rate is set against the main resonance at the engine's own contact damping
    gamma = drag_over_wg * 2 * np.pi * main_resonance_hz(linear_response(pk, damping="local"), f_n)
    out["f_max"] = top_mode_hz(pk)
    lo, hi = global_band(out["f_max"])
    p, f, m = fit_exponent(linear_response(pk, damping="global", drag_rate=gamma), lo, hi)
    out.update(drag_rate=gamma, band_global=(lo, hi), p_global=p,
               amp_global=float(np.median(2 * np.pi * f * m.imag / wall_drag(pk, gamma))))
    return out
