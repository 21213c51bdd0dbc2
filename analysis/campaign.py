"""Analysis of the glove-box campaign (§`sec:granmdehum`): the resonances of each epoch's M̃,
and the trends of the time series (Figs. `glove_box`, `Mvstime`, `decay_rate`).

- :func:`mass_resonances`: the complex resonances of M̃(ω) — poles of its rational
  continuation (Appendix B, :func:`analysis.continuation`) in the lower half plane — ranked by
  the height of their peak in |M̃|, |residue|/|Im ω|: the first is f_g, "the main resonance
  seen in the effective mass", the others weaker ones (the ≈ 4.5 kHz one of the paper).
- :func:`bar_like`: the dominant (bar-like) mode of an epoch's list of bar modes.
"""

from __future__ import annotations

import numpy as np

from analysis._validate import finite_array, frequency_axis
from analysis.rational import continuation
from analysis.resonances import estimate_noise

__all__ = ["mass_resonances", "bar_like", "MIN_Q"]

#: Poles broader than this (Q = Re ω/2|Im ω|) are not resonances of M̃ (the continuation's
#: background poles).
MIN_Q = 0.5


def mass_resonances(freq_hz, effective_mass, *, band_hz=None, min_q=MIN_Q, rtol=None):
    """Complex resonances of a measured M̃(ω), strongest first.

    Parameters
    ----------
    freq_hz : array_like
        Increasing frequencies (Hz).
    effective_mass : array_like of complex
        M̃ at those frequencies (kg).
    band_hz : (float, float), optional
        Keep poles with Re f inside (default: the measured band).
    min_q : float
        Smallest Q kept.
    rtol : float, optional
        AAA tolerance (default 3 × the estimated noise, within [1e-6, 1e-2]).

    Returns
    -------
    list of dict
        ``f_hz`` (Re ω/2π), ``width_hz`` (|Im ω|/2π), ``q``, ``alpha`` (−Im ω, 1/s),
        ``strength`` (|residue|/|Im ω|, kg: the pole's peak in |M̃|), strongest first.
    """
    f = frequency_axis("freq_hz", freq_hz, min_size=8, positive=True)
    m = finite_array("effective_mass", effective_mass, ndim=1).astype(complex)
    if m.size != f.size:
        raise ValueError("`freq_hz` and `effective_mass` must have the same length.")
    lo, hi = (f[0], f[-1]) if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
    if rtol is None:  # a sparse sweep's noise estimate can exceed 1: keep AAA meaningful
        rtol = min(max(1e-6, 3 * estimate_noise(m)), 1e-2)
    g = continuation(2 * np.pi * f, m, method="aaa", rtol=rtol)
    poles = np.atleast_1d(g.poles())
    res = np.atleast_1d(g.residues())
    out = []
    for p, r in zip(poles, res, strict=True):
        if not (p.imag < 0 and lo <= p.real / (2 * np.pi) <= hi):
            continue
        q = p.real / (2 * abs(p.imag))
        if q < min_q:
            continue
        out.append({"f_hz": float(p.real / (2 * np.pi)), "width_hz": float(-p.imag / (2 * np.pi)),
                    "q": float(q), "alpha": float(-p.imag),
                    "strength": float(abs(r) / abs(p.imag))})
    out.sort(key=lambda d: -d["strength"])
    return out


def bar_like(modes):
    """The bar-like mode (``kind == "bar-like"``) of a list of mode dicts, or None."""
    for r in modes:
        if r.get("kind") == "bar-like":
            return r
    return None
