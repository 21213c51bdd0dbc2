"""The sign convention e^(−iωt), pinned by real-time physics.

A mass m on a spring k and dashpot b inside a cup shaken with W(t) = W₀ cos ωt is integrated in
the time domain; the force it exerts on the cup and the cup's acceleration are demodulated.
Then M̃ = F/a must have M₂ > 0 at ω > 0 (passive), and the oscillator's resonance must lie in
the lower half plane (and decay at α = b/2m in a ring-down).
"""

import numpy as np
import scipy.integrate

from analysis.phasors import demodulate, effective_mass
from analysis.rational import continuation
from analysis.resonances import Resonance, find_resonances
from analysis.ringdown import ringdown_fit

M, K, B = 0.1, 4.0e5, 40.0  # kg, N/m, N·s/m: f0 ≈ 318 Hz, Q ≈ 5


def _steady_state(f):
    w = 2 * np.pi * f
    W0 = 1e-6

    def rhs(t, y):
        u, v = y
        W, Wd = W0 * np.cos(w * t), -W0 * w * np.sin(w * t)
        return [v, (K * (W - u) + B * (Wd - v)) / M]

    T = 2 * np.pi / w
    periods = int(np.ceil(30 * (2 * M / B) / T)) + 10  # 30 decay times, then 10 periods
    t_eval = np.linspace((periods - 10) * T, periods * T, 2001)
    sol = scipy.integrate.solve_ivp(rhs, (0, periods * T), [0.0, 0.0], t_eval=t_eval,
                                    rtol=1e-9, atol=1e-17, method="DOP853")
    u, v = sol.y
    W, Wd = W0 * np.cos(w * sol.t), -W0 * w * np.sin(w * sol.t)
    force = K * (W - u) + B * (Wd - v)  # on the contents = −(on the cup): m ü
    accel = -(w**2) * W
    return sol.t, force, accel


def test_damped_oscillator_m2_positive_and_closed_form():
    for f in (150.0, 318.0, 600.0):
        t, force, accel = _steady_state(f)
        Mt = effective_mass(demodulate(t, force, f), demodulate(t, accel, f))
        w = 2 * np.pi * f
        closed = M * (K - 1j * w * B) / (K - 1j * w * B - M * w**2)
        assert Mt.imag > 0
        assert abs(Mt - closed) < 1e-5 * abs(closed)


def test_resonance_in_lower_half_plane():
    f = np.linspace(200, 450, 126)
    w = 2 * np.pi * f
    Mt = M * (K - 1j * w * B) / (K - 1j * w * B - M * w**2)
    # The continuation of M̃ has its pole where K − iωB − Mω² = 0, below the real axis.
    poles = continuation(w, Mt).poles()
    near = poles[np.argmin(np.abs(poles - 2 * np.pi * 318))]
    exact = (-1j * B + np.sqrt(-(B**2) + 4 * M * K)) / (2 * M)
    assert near.imag < 0 and abs(near - exact) < 1e-6 * abs(exact)
    res = find_resonances(f, Mt)
    assert len(res) == 1 and res[0].omega.imag < 0
    assert abs(res[0].alpha - B / (2 * M)) < 1e-6 * B / (2 * M)


def test_ringdown_decays_at_alpha():
    r = Resonance((-1j * B + np.sqrt(-(B**2) + 4 * M * K)) / (2 * M))
    t = np.arange(4000) / 20000.0
    x = np.exp(-B / (2 * M) * t) * np.cos(r.omega.real * t + 0.4)
    (fit,) = ringdown_fit(t, x)
    assert fit.alpha > 0 and abs(fit.alpha - B / (2 * M)) < 1e-8 * B / M
    assert abs(fit.omega - r.omega) < 1e-9 * abs(r.omega)
