"""Linear response of real packings: the engine's prepared boxes and cup, LAMMPS's packing.

The engine's packings are the small ones committed in tests/data (made by
tests/data/make_packings.py, static numbers in their provenance), so these run in the default
suite. Expected values come from the paper (Fig. `simulations`: about one half of M₁ on the
side walls with μ = 0.5, almost all on the bottom with μ = 0), from Eq. `zero` (M̃ → M₀ for a
packing at rest: every grain touches something and the forces balance), from direct sparse
solves. The tails of Fig. `viscosity` are in test_tails.py, the time-domain check in
test_time_domain.py; the LAMMPS 5 000-grain packing stays slow.
"""

from pathlib import Path

import numpy as np
import pytest
from committed import committed_packing

from simulators.dem import cup_scene, prepare
from simulators.dem.config import bench_dir
from simulators.dem.response import linear_response

ROOT = Path(__file__).resolve().parents[2]
BENCH = bench_dir()


@pytest.fixture(scope="module")
def box05():
    return committed_packing("box300_mu05")


@pytest.fixture(scope="module")
def box0():
    return committed_packing("box300_mu0")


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


def _static_limit(name):
    pk = committed_packing(name)
    st = pk.provenance["static"]
    m1 = linear_response(pk).direct([2 * np.pi * 1.0])["total"][0]
    print(f"\n{name}: M(1 Hz)/M0 - 1 = {m1.real / pk.total_mass - 1:+.2e}; static numbers: "
          f"force {st['force']:.2e}, torque {st['torque']:.2e}, lonely {st['lonely_fraction']:.1e}")
    return pk, st, m1


@pytest.mark.parametrize("name", ["box300_mu05", "box300_mu0", "cup500"])
def test_static_criterion_and_limit_1e3(name):
    """Static by the criterion (`simulators.dem.static`: force and torque ≤ 1e-4 of a weight,
    every grain touching something) and M̃(2π·1 Hz) = M₀ within 1e-3 (Eq. `zero`): grains
    without contact follow the cup only through the air, an imbalance couples floppy modes to
    the drive. Before (not static): −0.49 % on a poured 1 500-grain cup, −18 % on a 600-grain
    frictionless box. Measured on these: |M̃/M₀ − 1| ≤ 1e-7 (tests/data/make_packings.py)."""
    pk, st, m1 = _static_limit(name)
    assert st["static"] and st["lonely_fraction"] < 1e-3
    assert abs(m1 - pk.total_mass) < 1e-3 * pk.total_mass


@pytest.mark.slow
@pytest.mark.parametrize("n", [1500, 5000])
def test_poured_cups_static_limit(n):
    """Issue 12's scenes: poured cups of 1 500 and 5 000 grains (μ = 0.5) are static and
    M̃(2π·1 Hz) = M₀ within 1e-3."""
    pk = prepare(cup_scene(n, friction=0.5, seed=3), cache=False)
    st = pk.provenance["static"]
    m1 = linear_response(pk).direct([2 * np.pi * 1.0])["total"][0]
    print(f"\ncup {n}: M(1 Hz)/M0 - 1 = {m1.real / pk.total_mass - 1:+.2e}, force "
          f"{st['force']:.2e}, {pk.provenance['steps']} steps, {pk.provenance['elapsed_s']:.0f} s")
    assert st["static"]
    assert abs(m1 - pk.total_mass) < 1e-3 * pk.total_mass


def test_freshly_poured_small_cup_static_limit():
    """The fast version of the slow check above: `prepare` (pour, quasi-static relax, Newton)
    on an 80-grain cup (4 mm × 4 mm, μ = 0.5; 4 s) returns a packing that meets the static
    criterion, and M̃(2π·1 Hz) is its grain mass (measured 1.3e-8; the bound is 10×)."""
    pk = prepare(cup_scene(80, friction=0.5, seed=3, cup_radius=2e-3, fill_height=4e-3),
                 cache=False)
    st = pk.provenance["static"]
    assert st["static"] and st["force"] <= st["thresholds"]["force"]
    assert st["lonely_fraction"] <= st["thresholds"]["lonely_fraction"]
    m1 = linear_response(pk).direct([2 * np.pi * 1.0])["total"][0]
    assert abs(m1 / pk.total_mass - 1) < 1.5e-7


@pytest.mark.slow
def test_lammps_5k_rom_against_direct():
    from simulators.dem import read_lammps_data

    if not (BENCH / "settled_n5k.data").is_file():
        pytest.skip(f"LAMMPS bench packings not found in {BENCH} (set SHAKER_DAQ_BENCH)")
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


def test_rom_against_direct_on_committed_box(box05):
    """The fast guard of the slow 5 000-grain check above: the reduced model asked for 1e-8
    matches direct sparse solves through the band on the committed 300-grain box (1.3e-13
    measured on the static packing, 3.8e-11 on its creeping predecessor; the bound is 10×)."""
    sysm = linear_response(box05)
    f = np.geomspace(1000, 8000, 60)
    rom = sysm.rom(2 * np.pi * f, tol=1e-8, moments=10)
    pts = 2 * np.pi * f[[5, 30, 55]]
    ref = sysm.direct(pts)["total"]
    err = np.abs(rom.evaluate(pts)["total"] - ref) / np.abs(ref)
    print(f"\nbox300: ROM {len(rom.shifts)} shifts, basis {rom.size}, error {err.max():.2e}")
    assert err.max() < 1.5e-12


def test_default_cup_resonance_low_khz():
    pk = committed_packing("cup500")
    f = np.geomspace(200, 20000, 160)
    _, _, r = _curve(pk, f)
    fg = _main_resonance(f, r["total"])
    print(f"\ncup (500 grains, mu=0.5): main resonance f_g = {fg:.0f} Hz")
    assert 1000 <= fg <= 6000
