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
