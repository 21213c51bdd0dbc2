"""Hard cases for find_resonances (paper §`sec:resbar`, Eq. `Q2`): dense scans (speed and
accuracy), two near-coincident modes, a mode far from the real axis (Q = 2), modes at the band
edges, strong noise (no spurious modes), and the virtual rig's bar loaded with the granular
medium (truth: the complex modes of the Timoshenko bar, ``CavityBar.modes``, Appendix A).

Synthetic responses a(ω) = Σ r/(ω − p) − r*/(ω + p*) + background with p = 2πf(1 − i/2Q), as
in test_resonances.py; the truth is the p put in.
"""


import numpy as np
import pytest
from test_resonances import pole, response  # the synthetic modes, shared

from analysis.resonances import find_resonances
from simulators.bar import VirtualBar
from simulators.scenes import make_lab


def complex_noise(n, seed):
    rng = np.random.default_rng(seed)
    return (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / np.sqrt(2)


def match(found, f_hz, q):
    """(Δf in Hz, ΔQ/Q) of the found resonance nearest to f_hz."""
    k = int(np.argmin([abs(r.f_hz - f_hz) for r in found]))
    return found[k].f_hz - f_hz, found[k].q / q - 1


@pytest.fixture(scope="module")
def empty_bar():
    """The virtual rig's empty bar (3014 Hz, Q 1004 by calibration) on 2.5–3.5 kHz."""
    bar = VirtualBar()
    (mode,) = [r for r in bar.cavity_bar.modes(0.0, seeds_hz=[3014.0])
               if abs(r.f_hz - 3014.0) < 10]
    return bar, mode


@pytest.mark.parametrize("noise", ["relative", "additive"])
def test_dense_scan_2001_points_accurate(empty_bar, noise):
    bar, mode = empty_bar
    f = np.linspace(2500.0, 3500.0, 2001)  # 0.5 Hz steps
    a0 = bar.transfer(2 * np.pi * f + 0j)
    eps = complex_noise(f.size, 3)
    # relative 1e-3 (drive noise), or additive 1e-5 of the peak (sensor noise: 1e-5 relative
    # at the peak, ~5e-3 far from it)
    a = a0 * (1 + 1e-3 * eps) if noise == "relative" else a0 + 1e-5 * np.abs(a0).max() * eps
    # (time against error: benchmarks/bench_resonances.py, scan-size table)
    plain = find_resonances(f, a, refine=False)
    refined = find_resonances(f, a)
    assert len(plain) == 1 and len(refined) == 1
    df, dq = match(plain, mode.f_hz, mode.q)
    assert abs(df) < 0.01 and abs(dq) < 0.02
    df, dq = match(refined, mode.f_hz, mode.q)
    assert abs(df) < 0.005 and abs(dq) < 0.002


def test_very_dense_scan_20001_points(empty_bar):
    bar, mode = empty_bar
    f = np.linspace(2500.0, 3500.0, 20001)  # 0.05 Hz steps
    a0 = bar.transfer(2 * np.pi * f + 0j)
    a = a0 * (1 + 1e-3 * complex_noise(f.size, 4))
    refined = find_resonances(f, a)
    assert len(refined) == 1
    df, dq = match(refined, mode.f_hz, mode.q)
    assert abs(df) < 0.005 and abs(dq) < 0.002


def test_two_near_coincident_modes():
    # 3000 and 3002 Hz, Q 1000: half-power widths 3 Hz, closer than one width.
    f = np.arange(2950.0, 3050.01, 0.25)
    modes = [(3000.0, 1000.0, 1.0, 0.0), (3002.0, 1000.0, 0.8, 0.5)]
    a0 = response(f, modes, 0.02)
    exact = find_resonances(f, a0)
    assert len(exact) == 2
    for fk, qk, *_ in modes:
        df, dq = match(exact, fk, qk)
        assert abs(df) < 1e-6 and abs(dq) < 1e-6
    for seed in range(5):
        for refine in (False, True):
            # (at 1e-3 noise AAA's tolerance often merges the pair into one zero)
            found = find_resonances(f, a0 * (1 + 3e-4 * complex_noise(f.size, seed)),
                                    refine=refine)
            assert len(found) == 2
            for fk, qk, *_ in modes:
                df, dq = match(found, fk, qk)
                assert abs(df) < 0.02 and abs(dq) < (0.01 if refine else 0.03)


def test_mode_far_from_the_real_axis():
    # Q = 2: α = πf/Q ≈ 4.7e3 /s, a half-power band 1.5 kHz wide, over a 0.5–8 kHz scan.
    f = np.arange(500.0, 8000.01, 5.0)
    a0 = response(f, [(3000.0, 2.0, 1.0, 0.3)])
    (exact,) = find_resonances(f, a0, refine=False)
    assert abs(exact.omega / pole(3000.0, 2.0) - 1) < 1e-8
    for seed in range(3):
        a = a0 * (1 + 1e-3 * complex_noise(f.size, seed))
        (plain,) = find_resonances(f, a, refine=False)
        (refined,) = find_resonances(f, a)
        df, dq = match([plain], 3000.0, 2.0)
        assert abs(df) < 10.0 and abs(dq) < 0.01  # the half-power half-width is 750 Hz
        df, dq = match([refined], 3000.0, 2.0)
        assert abs(df) < 0.5 and abs(dq) < 1e-3


def test_modes_at_the_band_edges():
    # Peaks on the first sample (2500 Hz) and the last (3500 Hz), and one inside.
    f = np.arange(2500.0, 3500.01, 0.5)
    modes = [(2500.0, 1000.0, 0.7, 0.0), (3014.0, 1004.0, 1.0, 0.0), (3500.0, 1000.0, 0.5, 1.0)]
    a0 = response(f, modes, 0.01)
    for seed in range(3):
        a = a0 * (1 + 1e-4 * complex_noise(f.size, seed))
        for refine in (False, True):
            found = find_resonances(f, a, refine=refine)
            assert len(found) == 3
            for fk, qk, *_ in modes:
                df, dq = match(found, fk, qk)
                assert abs(df) < 0.01 and abs(dq) < 0.005


@pytest.mark.parametrize("noise", ["relative", "additive"])
def test_strong_noise_no_spurious_modes(noise):
    f = np.arange(2500.0, 3500.01, 0.5)
    a0 = response(f, [(3014.0, 1004.0, 1.0, 0.0)], 0.01)
    for seed in range(5):
        eps = complex_noise(f.size, seed)
        a = a0 * (1 + 1e-2 * eps) if noise == "relative" else a0 + 1e-2 * eps
        for refine in (False, True):
            found = find_resonances(f, a, refine=refine)
            assert len(found) == 1  # the mode, and nothing made of noise
            df, dq = match(found, 3014.0, 1004.0)
            assert abs(df) < 0.2 and abs(dq) < (0.03 if refine else 0.1)
        # pure noise around a constant: no resonance at all
        assert find_resonances(f, 1 + 1e-2 * eps) == []


@pytest.fixture(scope="module")
def granular_bar():
    """The virtual rig's bar with the granular medium; truth from CavityBar.modes."""
    lab = make_lab("granular", seed=0, noise=False)
    modes = lab.bar.cavity_bar.modes(lab.medium.effective_mass, seeds_hz=[2600.0, 4100.0])
    modes = [r for r in modes if 2000.0 < r.f_hz < 5000.0]
    return lab.bar, modes


def test_granular_loaded_bar(granular_bar):
    bar, modes = granular_bar
    assert len(modes) == 2  # the bar-like mode (≈ 2587 Hz, Q ≈ 46) and a grain-like one
    f = np.arange(2000.0, 5000.01, 10.0)  # the paper's 10 Hz steps
    a0 = bar.transfer(2 * np.pi * f + 0j)
    exact = find_resonances(f, a0, refine=False)
    assert len(exact) == 2
    for m in modes:
        df, dq = match(exact, m.f_hz, m.q)
        assert abs(df) < 0.01 and abs(dq) < 1e-3
    for seed in range(3):
        a = a0 * (1 + 1e-3 * complex_noise(f.size, seed))
        for refine in (False, True):
            found = find_resonances(f, a, refine=refine)
            assert len(found) == 2
            (bar_mode, grain_mode) = sorted(modes, key=lambda r: -r.q)
            df, dq = match(found, bar_mode.f_hz, bar_mode.q)
            assert abs(df) < 0.2 and abs(dq) < 0.01
            # the pole–residue model with a linear background is biased by M̃(ω)'s own
            # frequency dependence on this wide, low-Q mode (≈ 1 % in Q)
            df, dq = match(found, grain_mode.f_hz, grain_mode.q)
            assert abs(df) < 10.0 and abs(dq) < 0.03  # half-power half-width ≈ 350 Hz
