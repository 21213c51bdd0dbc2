"""Harmonics of the generator's standard waveforms (exact Fourier series).

A periodic output v(t) = offset + (Vpp/2)·w(x), x = f·(t − t_ref) + φ/360, with w of peak ±1,
drives the linear lab as the sum of its harmonics: w(x) = mean + Re Σₖ cₖ e^(−i2πkx), k ≥ 1
(the e^(−iωt) convention of the paper), cₖ = 2∫₀¹ w(x) e^(i2πkx) dx. Square, triangle, ramp and
pulse are piecewise linear, so cₖ is exact (a closed form per segment); sine is c₁ = i.

Phase 0 of each shape (as the 33500B draws it): sine and triangle/ramp cross zero rising,
a square rises, a pulse starts its rising edge. Noise, PRBS and arbitrary waveforms are not
periodic in this model and give no harmonics (the lab sees only the offset).
"""

from __future__ import annotations

import numpy as np

__all__ = ["harmonics", "breakpoints", "PERIODIC"]

#: Functions with a harmonic series here.
PERIODIC = ("SIN", "SQU", "TRI", "RAMP", "PULS")


def breakpoints(function: str, shape: dict):
    """(x, y) corners of one period of w on [0, 1] (a jump is two corners at one x)."""
    if function == "SQU":
        d = shape.get("duty", 0.5)
        return [0, 0, d, d, 1], [-1, 1, 1, -1, -1]
    if function in ("TRI", "RAMP"):
        s = 0.5 if function == "TRI" else shape.get("symmetry", 1.0)
        return [0, s / 2, 1 - s / 2, 1], [0, 1, -1, 0]
    if function == "PULS":
        width, lead, trail = (shape.get(k, v) for k, v in
                              (("width", 0.1), ("lead", 1e-5), ("trail", 1e-5)))
        fall = min(lead / 2 + width - trail / 2, 1 - trail)
        return [0, lead, fall, fall + trail, 1], [-1, 1, 1, -1, -1]
    raise ValueError(f"`function` {function!r} has no piecewise-linear shape.")


def harmonics(function: str, shape: dict | None, k_max: int):
    """(k, cₖ) for k = 1 … k_max (arrays) and the mean of w.

    Parameters
    ----------
    function : str
        "SIN", "SQU", "TRI", "RAMP", "PULS" (others: no harmonics, mean 0).
    shape : dict
        ``duty`` (square), ``symmetry`` (ramp), ``width``, ``lead``, ``trail`` (pulse), as
        fractions of the period.
    k_max : int
        Highest harmonic wanted (the band's edge over the fundamental).
    """
    k_max = int(k_max)
    if function not in PERIODIC or k_max < 1:
        return np.zeros(0, int), np.zeros(0, complex), 0.0
    if function == "SIN":
        return np.array([1]), np.array([1j]), 0.0
    xs, ys = (np.asarray(v, float) for v in breakpoints(function, shape or {}))
    k = np.arange(1, k_max + 1)
    theta = 2 * np.pi * k
    c = np.zeros(k_max, complex)
    mean = 0.0
    for xa, xb, ya, yb in zip(xs[:-1], xs[1:], ys[:-1], ys[1:], strict=True):
        if xb <= xa:
            continue
        s = (yb - ya) / (xb - xa)
        mean += (ya + yb) / 2 * (xb - xa)

        def antiderivative(x, u, s=s):
            # ∫ (u + s·(x − x₀)) e^{iθx} dx = e^{iθx} [u/(iθ) + s/θ²]
            return np.exp(1j * theta * x) * (u / (1j * theta) + s / theta ** 2)

        c += 2 * (antiderivative(xb, yb) - antiderivative(xa, ya))
    return k, c, mean
