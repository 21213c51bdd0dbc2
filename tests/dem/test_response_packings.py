"""Linear response of real packings: the engine's prepared boxes and cup, LAMMPS's packing.

All slow (preparing a packing takes minutes the first time; `prepare` caches it). Expected
values come from the paper (Fig. `simulations`: about one half of M₁ on the side walls with
μ = 0.5, almost all on the bottom with μ = 0), from Eq. `zero`, from direct sparse solves.
The tails of Fig. `viscosity` are in test_tails.py, the time-domain check in
test_time_domain.py.
"""

from pathlib import Path

import numpy as np
import pytest

from simulators.dem.response import linear_response

pytestmark = pytest.mark.slow

BENCH = Path(__file__).resolve().parents[3] / "shared" / "bench" / "lammps"


def _prepared(kind, n, friction):
    from simulators.dem import box_scene, cup_scene, prepare

    scene = (box_scene if kind == "box" else cup_scene)(n, friction=friction)
    return prepare(scene)


@pytest.fixture(scope="module")
def box05():
    return _prepared("box", 600, 0.5)


@pytest.fixture(scope="module")
def box0():
    return _prepared("box", 600, 0.0)


def _curve(pk, f, **kw):
    sysm = linear_response(pk, **kw)
    rom = sysm.rom(2 * np.pi * f, tol=1e-8, moments=8)
    return sysm, rom, rom.evaluate(2 * np.pi * f)


def _main_resonance(f, m):
    return f[int(np.argmax(m.imag))]


def _share_below_resonance(pk, wall):
    """f_g and the share of M₁ carried by `wall` over 100 Hz–0.8 f_g (Fig. `simulations`)."""
    f = np.geomspace(100, 60000, 240)
    _, _, r = _curve(pk, f)
    fg = _main_resonance(f, r["total"])
    band = (f >= 100) & (f <= 0.8 * fg)
    return fg, r[wall].real[band] / r["total"].real[band]


def test_acoustic_janssen_mu05(box05):
    fg, share = _share_below_resonance(box05, "side")
    inside = np.mean((share >= 0.3) & (share <= 0.7))
    print(f"\nmu=0.5: f_g = {fg:.0f} Hz; side share of M1 over 100-{0.8 * fg:.0f} Hz: median "
          f"{np.median(share):.3f}, range {share.min():.3f}..{share.max():.3f}, "
          f"{100 * inside:.0f} % of points in 30-70 %")
    assert 0.3 <= np.median(share) <= 0.7
    assert inside >= 0.8


def test_acoustic_janssen_mu0(box0):
    fg, share = _share_below_resonance(box0, "bottom")
    print(f"\nmu=0: f_g = {fg:.0f} Hz; bottom share of M1 over 100-{0.8 * fg:.0f} Hz: min "
          f"{share.min():.4f}")
    assert share.min() > 0.85


def test_static_limit_prepared(box05):
    sysm = linear_response(box05)
    m0 = sysm.direct([1e-4])["total"][0]
    assert abs(m0 - box05.total_mass) < 1e-3 * box05.total_mass


def test_lammps_5k_rom_against_direct():
    from simulators.dem import read_lammps_data

    pk = read_lammps_data(BENCH / "settled_n5k.data")
    sysm = linear_response(pk)
    m0 = sysm.direct([1e-4])["total"][0]
    assert abs(m0 - pk.total_mass) < 1e-3 * pk.total_mass
    f = np.geomspace(1000, 8000, 60)
    rom = sysm.rom(2 * np.pi * f, tol=1e-8, moments=10)
    pts = 2 * np.pi * f[[5, 30, 55]]
    ref = sysm.direct(pts)["total"]
    err = np.abs(rom.evaluate(pts)["total"] - ref) / np.abs(ref)
    print(f"\nLAMMPS 5k: ROM {len(rom.shifts)} shifts, basis {rom.size}, error {err.max():.2e}")
    assert err.max() < 1e-6


def test_default_cup_resonance_low_khz():
    pk = _prepared("cup", 1000, 0.5)
    f = np.geomspace(200, 20000, 160)
    _, _, r = _curve(pk, f)
    fg = _main_resonance(f, r["total"])
    print(f"\ncup (1000 grains, mu=0.5): main resonance f_g = {fg:.0f} Hz")
    assert 1000 <= fg <= 6000
