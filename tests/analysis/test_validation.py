"""Bad input raises ValueError naming what is wrong: one test per branch."""

import numpy as np
import pytest

from analysis.phasors import demodulate, effective_mass
from analysis.rational import continuation
from analysis.resonances import Resonance, find_resonances, half_power
from analysis.ringdown import ringdown_fit

F = np.linspace(1000.0, 1100.0, 11)
A = 1.0 / (1050.0**2 - F**2 - 1j * F * 10.0)


@pytest.mark.parametrize("func", [half_power, find_resonances,
                                  lambda f, a: continuation(2 * np.pi * f, a)])
class TestFrequencyAxis:
    def test_nan_frequency(self, func):
        f = F.copy()
        f[3] = np.nan
        with pytest.raises(ValueError, match="finite"):
            func(f, A)

    def test_nan_response(self, func):
        a = A.copy()
        a[2] = np.nan
        with pytest.raises(ValueError, match="finite"):
            func(F, a)

    def test_unsorted(self, func):
        f = F.copy()
        f[[2, 3]] = f[[3, 2]]
        with pytest.raises(ValueError, match="sorted"):
            func(f, A)

    def test_duplicate(self, func):
        f = F.copy()
        f[4] = f[3]
        with pytest.raises(ValueError, match="duplicate"):
            func(f, A)

    def test_too_few_points(self, func):
        with pytest.raises(ValueError, match="at least 3"):
            func(F[:2], A[:2])

    def test_empty(self, func):
        with pytest.raises(ValueError, match="empty"):
            func(np.array([]), np.array([]))

    def test_length_mismatch(self, func):
        with pytest.raises(ValueError, match="same length"):
            func(F, A[:-1])


def test_zero_acceleration():
    with pytest.raises(ValueError, match="`accel` is zero"):
        effective_mass(np.ones(3), np.array([1.0, 0.0, 2.0]))
    # after averaging: the two accelerometers cancel exactly
    with pytest.raises(ValueError, match="`accel` is zero"):
        effective_mass(np.ones(2), np.array([[1.0, 1.0], [-1.0, 1.0]]))


def test_effective_mass_shapes_and_nan():
    with pytest.raises(ValueError, match="shape"):
        effective_mass(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="finite"):
        effective_mass(np.array([1.0, np.nan]), np.ones(2))
    with pytest.raises(ValueError, match="empty"):
        effective_mass(np.array([]), np.array([]))


def test_zero_response_for_find_resonances():
    a = A.copy()
    a[5] = 0
    with pytest.raises(ValueError, match="`response` is zero"):
        find_resonances(F, a)


def test_negative_frequency():
    with pytest.raises(ValueError, match="positive"):
        half_power(F - 1050.0, A)


def test_half_power_unbracketed_peak():
    with pytest.raises(ValueError, match="edge"):
        half_power(F[6:], A[6:])
    # A broad peak that the scan cuts before P falls to half its maximum.
    f = np.linspace(1040.0, 1060.0, 5)
    broad = f**2 / (1050.0**2 - f**2 - 1j * f * 200.0)
    with pytest.raises(ValueError, match="half-power"):
        half_power(f, broad)


def test_bad_method_and_rtol():
    with pytest.raises(ValueError, match="method"):
        continuation(F, A, method="pade")
    with pytest.raises(ValueError, match="rtol"):
        continuation(F, A, rtol=-1.0)
    with pytest.raises(ValueError, match="aaa"):
        continuation(F, A, method="bulirsch-stoer", rtol=1e-3)
    with pytest.raises(ValueError, match="method"):
        find_resonances(F, A, method="pade")


def test_demodulate_inputs():
    t = np.linspace(0, 1e-2, 100)
    with pytest.raises(ValueError, match="freq_hz"):
        demodulate(t, np.sin(t), 0.0)
    with pytest.raises(ValueError, match="samples on its last axis"):
        demodulate(t, np.ones(99), 100.0)
    with pytest.raises(ValueError, match="finite"):
        demodulate(t, np.full(100, np.nan), 100.0)
    with pytest.raises(ValueError, match="at least 3"):
        demodulate(t[:2], np.ones(2), 100.0)
    with pytest.raises(ValueError, match="empty"):
        demodulate(np.array([]), np.array([]), 100.0)


def test_ringdown_inputs():
    t = np.arange(100) / 1000.0
    x = np.exp(-t) * np.cos(200 * t)
    with pytest.raises(ValueError, match="uniformly"):
        ringdown_fit(t**2, x)
    with pytest.raises(ValueError, match="n_modes"):
        ringdown_fit(t, x, n_modes=0)
    with pytest.raises(ValueError, match="constant"):
        ringdown_fit(t, np.zeros(100))
    with pytest.raises(ValueError, match="finite"):
        ringdown_fit(t, np.where(t > 0.05, np.nan, x))
    with pytest.raises(ValueError, match="same length"):
        ringdown_fit(t, x[:-1])
    with pytest.raises(ValueError, match="empty"):
        ringdown_fit(np.array([]), np.array([]))


def test_resonance_inputs():
    with pytest.raises(ValueError, match="finite"):
        Resonance(complex(np.nan, 1.0))
    with pytest.raises(ValueError, match="positive"):
        Resonance.from_f_q(1000.0, -5.0)
