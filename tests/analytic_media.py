"""Analytic media shared by tests (importable from any test: tests/ is on sys.path through
tests/conftest.py)."""

import numpy as np


def two_oscillators(w):
    """A passive M̃ (kg) at ω `w` (rad/s, complex allowed): 0.03 kg rigid plus two damped
    oscillators, 0.09 kg at 2600 Hz Q 6 and 0.03 kg at 3900 Hz Q 12 (e^(−iωt)); static mass
    0.15 kg, poles known in closed form."""
    w = np.asarray(w, complex)
    out = 0.03
    for m_k, f_k, q_k in ((0.09, 2600.0, 6.0), (0.03, 3900.0, 12.0)):
        wk = 2 * np.pi * f_k
        out = out + m_k * wk**2 / (wk**2 - w**2 - 1j * w * wk / q_k)
    return out


def line_of_poles(w, n=16, seed=3):
    """A packing-like passive M̃ (kg) at ω `w` (rad/s): 0.05 kg rigid plus `n` oscillators
    (seeded: 2–4 kHz, 3–15 g, Q 15–35), a line of poles ~60–130 Hz below the axis."""
    rng = np.random.default_rng(seed)
    fk, mk, qk = (rng.uniform(2000, 4000, n), rng.uniform(0.003, 0.015, n),
                  rng.uniform(15, 35, n))
    w = np.asarray(w, complex)
    out = 0.05 + 0 * w
    for m_k, f_k, q_k in zip(mk, np.sort(fk), qk, strict=True):
        wk = 2 * np.pi * f_k
        out = out + m_k * wk**2 / (wk**2 - w**2 - 1j * w * wk / q_k)
    return out
