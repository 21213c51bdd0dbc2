"""Media of the virtual rig: limits, passivity, splits, caching, the bar with a loaded cavity."""

import numpy as np
import pytest

from simulators.media import (
    EmptyMedium,
    GranularContinuum,
    LiquidMedium,
    ViscousMedium,
)

A, L = 0.0127, 0.0307  # the paper's cavity
VOLUME = np.pi * A**2 * L
W = 2 * np.pi * np.geomspace(10.0, 40e3, 400)


def test_empty():
    m = EmptyMedium()
    assert m.static_mass == 0 and m.name == "empty"
    assert np.all(m.effective_mass(W) == 0)
    assert m.effective_mass(1000.0 + 5j) == 0


def test_liquid_static_mass_and_quarter_wave():
    water = LiquidMedium("water", fill_height=0.02)
    assert np.isclose(water.static_mass, 997.05 * np.pi * A**2 * 0.02, rtol=1e-3)
    assert np.isclose(water.effective_mass(2 * np.pi * 1.0).real, water.static_mass, rtol=1e-6)
    fc = LiquidMedium("fluorocarbon")
    assert np.isclose(fc.fill_height, 687.0 / (4 * 6000.0), rtol=1e-3)  # FC-70: V = 687 m/s
    assert np.isclose(fc.quarter_wave_hz, 6000.0, rtol=1e-3)
    # tan(qL)/(qL) changes sign through its pole at qL = π/2 (Eq. fluid1)
    below, above = (fc.effective_mass(2 * np.pi * f).real for f in (5700.0, 6300.0))
    assert below > 5 * fc.static_mass and above < -2 * fc.static_mass
    assert all(fc.split(1e4)[k] == v for k, v in (("bottom", fc.effective_mass(1e4)),
                                                   ("side", 0)))


def test_viscous_limits():
    eta, rho = 5e3, 0.6 * 19300
    m = ViscousMedium(viscosity=eta, density=rho)
    assert np.isclose(m.static_mass, rho * VOLUME)
    assert np.isclose(m.effective_mass(2 * np.pi * 0.01).real, m.static_mass, rtol=1e-4)
    w = 2 * np.pi * 2e5  # skin depth 0.5 mm ≪ a: Eq. hfluid, 2πaL√(iηρ/ω)
    hf = 2 * np.pi * A * L * np.sqrt(1j * eta * rho / w)
    assert abs(m.effective_mass(w) / hf - 1) < 0.05


@pytest.mark.parametrize("preset", ["compacted", "tapped"])
def test_granular_continuum(preset):
    g = GranularContinuum(preset)
    assert np.isclose(g.static_mass, 0.6 * 19300 * VOLUME, rtol=1e-6)
    m = g.effective_mass(W)
    assert abs(m[0] / g.static_mass - 1) < 1e-3  # ω → 0: the static mass
    assert np.all(W * m.imag >= -1e-12 * g.static_mass * W)  # passive
    f = W / (2 * np.pi)
    f_peak = f[np.argmax(m.imag)]
    assert 1500 < f_peak < 4500  # f_g in the low kHz (paper 2–4.3 kHz)
    # a tail falling between ω^-1/2 and ω^-1 (Fig. viscosity)
    hi = f > 12e3
    slope = np.polyfit(np.log(f[hi]), np.log(m.imag[hi]), 1)[0]
    assert -1.3 < slope < -0.4
    parts = g.split(W[:50])
    assert np.allclose(parts["bottom"] + parts["side"], parts["total"])
    assert np.allclose(parts["total"], m[:50])
    # scalar calls agree with the vectorised path and are cached: the model is evaluated once
    # per frequency, however often it is asked
    calls = []
    model = g._effective_mass
    g._effective_mass = lambda w: calls.append(w) or model(w)
    w = W[100] * (1 + 1e-9)  # a frequency nothing asked for yet
    first = g.effective_mass(w)
    assert g.effective_mass(w) == first and len(calls) == 1
    g.effective_mass(W[101] * (1 + 1e-9))
    assert len(calls) == 2
    del g._effective_mass
    assert np.isclose(g.effective_mass(W[100]), m[100], rtol=1e-12)
    # complex ω (analytic continuation) is accepted
    assert np.isfinite(g.effective_mass(2 * np.pi * (3000 - 200j)))


def test_presets_differ_as_protocols_do():
    tapped, compacted = GranularContinuum("tapped"), GranularContinuum("compacted")
    f = W / (2 * np.pi)
    f_t = f[np.argmax(tapped.effective_mass(W).imag)]
    f_c = f[np.argmax(compacted.effective_mass(W).imag)]
    assert f_c > 1.2 * f_t  # compaction stiffens: the main resonance moves up (Fig. F_a_m)


def test_granular_bar_has_main_and_grain_like_modes():
    """The compacted fill loads the paper's bar like §sec:resbar's example (2600 Hz, Q 46)."""
    from simulators.bar import paper_cavity_bar

    g = GranularContinuum()
    modes = paper_cavity_bar().modes(g.effective_mass, seeds_hz=[2600.0, 4000.0])
    main = min(modes, key=lambda r: abs(r.f_hz - 2600))
    assert abs(main.f_hz - 2600) < 100 and 30 < main.q < 65
    assert any(3500 < r.f_hz < 5000 and r.q < 15 for r in modes)  # the grain-like mode


def test_bad_media_parameters():
    with pytest.raises(ValueError, match="liquid"):
        LiquidMedium("mercury-ish")
    with pytest.raises(ValueError, match="fill_height"):
        LiquidMedium("water", fill_height=-1)
    with pytest.raises(ValueError, match="tau"):
        LiquidMedium("water", tau=-1e-6)
    with pytest.raises(ValueError, match="viscosity"):
        ViscousMedium(viscosity=0)
    with pytest.raises(ValueError, match="preset"):
        GranularContinuum("shaken")
    with pytest.raises(ValueError, match="split"):
        GranularContinuum(split=True)
    with pytest.raises(ValueError, match="sound_speed"):
        GranularContinuum(sound_speed=-3)
    with pytest.raises(ValueError, match="omega"):
        GranularContinuum().effective_mass(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="omega"):
        LiquidMedium().effective_mass(float("inf"))
