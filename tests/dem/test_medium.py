"""DEMMedium: the rig's medium interface on a small packing, checked against direct solves."""

import numpy as np
import pytest
from test_response import lattice

from simulators.dem.medium import DEMMedium
from simulators.dem.response import linear_response


@pytest.fixture(scope="module")
def packing():
    return lattice(3, 3, 4, overlap=3e-9, wall_overlap=2e-9, jitter=1e-6, seed=11)


def test_medium_interface_matches_direct(packing, tmp_path, monkeypatch):
    monkeypatch.setenv("SHAKER_DAQ_CACHE", str(tmp_path))
    med = DEMMedium(packing, band_hz=(500.0, 40000.0), beta=0.1, n_candidates=120,
                    rom_tol=1e-8)
    assert med.static_mass == pytest.approx(packing.total_mass, rel=1e-15)
    assert isinstance(med.name, str) and med.name
    w = 2 * np.pi * np.array([700.0, 3100.0, 12000.0, 35000.0])
    ref = linear_response(packing, beta=0.1).direct(w)
    got = med.effective_mass(w)
    np.testing.assert_allclose(got, ref["total"], rtol=1e-6)
    # scalar and complex frequencies, and the conjugate symmetry Eq. `symmetry`
    z = 2 * np.pi * 5000 * (1 - 0.01j)
    mz = med.effective_mass(z)
    assert isinstance(mz, complex)
    zref = linear_response(packing, beta=0.1).direct([z])["total"][0]
    assert abs(mz - zref) < 1e-6 * abs(zref)
    assert abs(med.effective_mass(-np.conj(z)) - np.conj(mz)) < 1e-12 * abs(mz)
    # below the band, down to 0 Hz, the model (exact at ω = 0) and above the axis (the
    # ring-down contour); above the band a direct solve
    low = [2 * np.pi * 100.0, 2 * np.pi * 3.0, 2 * np.pi * (2000.0 + 40.0j)]
    np.testing.assert_allclose(med.effective_mass(low),
                               linear_response(packing, beta=0.1).direct(low)["total"], rtol=1e-6)
    assert med.effective_mass(0.0) == pytest.approx(packing.total_mass, rel=1e-12)
    hi = 2 * np.pi * 60000.0
    out = med.effective_mass(hi)
    assert abs(out - linear_response(packing, beta=0.1).direct([hi])["total"][0]) < 1e-9 * abs(out)
    sp = med.split(w)
    np.testing.assert_allclose(sp["bottom"] + sp["side"] + sp["drag"], sp["total"], rtol=1e-9)
    np.testing.assert_allclose(sp["bottom"], ref["bottom"], rtol=1e-5, atol=1e-6 * abs(ref["total"]).max())
    # a second medium finds the reduced model on disk
    assert list(tmp_path.glob("dem/rom_*.npz"))
    med2 = DEMMedium(packing, band_hz=(500.0, 40000.0), beta=0.1, n_candidates=120,
                     rom_tol=1e-8)
    np.testing.assert_allclose(med2.effective_mass(w), got, rtol=1e-12)
    assert med2.rom.V is None


def test_medium_bad_input(packing):
    with pytest.raises(ValueError, match="band_hz"):
        DEMMedium(packing, band_hz=(1000.0, 10.0))
    with pytest.raises(ValueError, match="n_candidates"):
        DEMMedium(packing, n_candidates=2)
    with pytest.raises(ValueError, match="damping"):
        DEMMedium(packing, damping="nope")


@pytest.mark.slow
def test_default_dem_medium_cup():
    """The default cup medium (a 1 000-grain cup here; prepared once and cached)."""
    from simulators.dem.medium import default_dem_medium

    med = default_dem_medium(seed=0, n_particles=1000)
    f = np.geomspace(300, 15000, 120)
    m = med.effective_mass(2 * np.pi * f)
    assert np.all(np.isfinite(m))
    assert abs(med.effective_mass(2 * np.pi * 300.0).real / med.static_mass - 1) < 0.1
    fg = f[int(np.argmax(m.imag))]
    print(f"\ndefault cup medium ({med.packing.n_particles} grains): f_g = {fg:.0f} Hz")
    assert 1000 <= fg <= 6000



def test_granular_dem_scene_through_the_drivers(packing, tmp_path, monkeypatch):
    """open_rig("granular-dem"): F/mean(a) − M_c measured through pyvisa equals the packing's
    M̃(ω) from a direct sparse solve of Eqs. `EoM2`/`EoM3` (Eq. `def`); M_c from an empty-cup
    record, as a user would calibrate it."""
    from analysis.phasors import demodulate
    from instruments import Acquisition, SignalGenerator
    from simulators import open_rig
    from simulators.media import EmptyMedium

    monkeypatch.setenv("SHAKER_DAQ_CACHE", str(tmp_path))
    direct = linear_response(packing)
    # a 36-grain packing weighs 10 mg beside a 150 g cup: compare without sensor noise
    with open_rig("granular-dem", seed=3, packing=packing, noise=False) as rig:
        medium = rig.lab.medium
        assert isinstance(medium, DEMMedium)
        assert medium.static_mass == pytest.approx(packing.total_mass, rel=1e-12)
        gen = SignalGenerator(rig.resource_manager, rig.addresses["generator"])
        daq = Acquisition(rig.resource_manager, rig.addresses["acquisition"])
        daq.sample_rate, daq.record_length = 51200.0, 8192

        def f_over_a(f):
            gen.channel(1).configure(frequency=f, amplitude=0.5, output=True)
            rec = daq.acquire(["force", "accel_a", "accel_b"])
            F, A, B = (complex(demodulate(rec.t, rec.data[k], f))
                       for k in ("force", "accel_a", "accel_b"))
            return 2 * F / (A + B)

        rig.lab.set_medium(EmptyMedium())
        cup_mass = f_over_a(300.0).real
        rig.lab.set_medium(medium)
        for f in (300.0, 3000.0):
            expected = complex(direct.direct([2 * np.pi * f])["total"][0])
            assert abs(f_over_a(f) - cup_mass - expected) < 0.01 * abs(expected)
        gen.close()
        daq.close()


def test_reduced_model_build_reports_progress(packing):
    """The one-off build calls its progress callback once per pass, the shift count growing,
    the estimate down to the tolerance (the bound the model reports, with its round-off
    floor)."""
    calls = []
    system = linear_response(packing, beta=0.2)  # (beta 0.1: a cached system with its model)
    w = 2 * np.pi * np.geomspace(500.0, 40000.0, 60) + 0j
    rom = system.rom(w, tol=1e-8, verbose=lambda n, total, change: calls.append((n, total,
                                                                                 change)))
    assert calls, "no progress reported"
    shifts = [n for n, _, _ in calls]
    assert shifts == sorted(shifts) and all(t == 60 for _, t, _ in calls)
    assert calls[-1][2] <= rom.estimate < 1e-8
