"""The paper's MD preparation (`protocol="pressure"`, §`sec:simulations`): the stress tensor, the
pressure the servo lid reaches, and the protocol-study statistics."""

import math
from pathlib import Path

import numpy as np
import pytest

from simulators.dem import box_scene, prepare
from simulators.dem import protocols as P
from simulators.dem.detect import plane
from simulators.dem.diagnostics import stress_tensor
from simulators.dem.engine import Simulation
from simulators.dem.study import curve_spread, difference, main_resonance, rival_peak, summarise

TUNGSTEN = {"young": 411e9, "poisson": 0.28, "density": 19300.0, "friction": 0.0}


def test_stress_tensor_of_a_grain_between_two_plates():
    """One sphere squeezed between a floor and a lid by δ at each: σ_zz V = F_n (2r − δ)
    (the lid's force times the gap between the plates), the other components zero."""
    r, d = 1e-3, 1e-7
    walls = [plane("bottom", "bottom", (0, 0, 0), (0, 0, 1)),
             plane("lid", "plug", (0, 0, 2 * r - 2 * d), (0, 0, -1))]
    sim = Simulation([[0.0, 0.0, r - d]], [r], TUNGSTEN, TUNGSTEN, walls, gravity=(0, 0, 0))
    pk = sim.to_packing()
    fn = pk.wall_contacts.normal_force
    assert len(fn) == 2 and np.allclose(fn, fn[0])
    # Hertz against a rigid-ish plane of the same material: F = 4/3 E* √r δ^{3/2}
    e_star = 411e9 / (2 * (1 - 0.28**2))
    assert fn[0] == pytest.approx(4 / 3 * e_star * math.sqrt(r) * d**1.5, rel=1e-9)
    V = 1e-9
    s = stress_tensor(pk, V)
    # each contact: force F_n along z, lever r − δ/2 (to the middle of the overlap)
    assert s[2, 2] == pytest.approx(fn[0] * (2 * r - d) / V, rel=1e-12)
    assert np.allclose(np.delete(s.ravel(), 8), 0.0, atol=1e-12 * s[2, 2])
    with pytest.raises(ValueError, match="volume"):
        stress_tensor(pk, 0.0)


@pytest.fixture(scope="module")
def compressed():
    """A small box poured, then compressed frictionless to 100 kPa (the lid still on)."""
    scene = box_scene(60, friction=0.5, seed=2)
    sim = P._scene_sim(scene, 1e-3, 0.3, 0.0)
    P.pour(sim, scene, settle_crossings=20)
    keep, history = P._compress(sim, scene, 100e3, 0.01, 1e-3, 10.0, 6, 8, 0.3, 0.3, None)
    return scene, sim, keep, history


def test_pressure_reached_from_the_wall_forces(compressed):
    """The mean stress from the forces the grains exert on the walls and lid, averaged over
    the engine's steps (Cauchy: σ_xx = F_x/(l_y H) on x_hi, …, σ_zz = F_lid/A), not from the
    contacts the servo reads: within 2 % of the target, and σ_zz equal to the lid's stress."""
    scene, sim, keep, history = compressed
    soft = 1e-3
    assert keep["friction"] == (0.5, 0.5) and sim.material["friction"] == 0.0
    assert np.all(sim.gravity == 0.0)
    lx, ly = scene.geometry["lx"], scene.geometry["ly"]
    b = sim.body_index("lid")
    H = next(w["point"][2] for w in sim.current_walls() if w["name"] == "lid")
    sim.reset_wall_average()
    sim.run(4000)
    wf = sim.mean_wall_force()
    sxx = 0.5 * (abs(wf["x_hi"][0]) + abs(wf["x_lo"][0])) / (ly * H)
    syy = 0.5 * (abs(wf["y_hi"][1]) + abs(wf["y_lo"][1])) / (lx * H)
    szz = abs(wf["lid"][2]) / (lx * ly)
    p = (sxx + syy + szz) / 3 / soft
    print(f"\npressure servo: {[round(h['pressure']) for h in history]} Pa; walls: "
          f"p = {p:.0f} Pa, σ_zz/lid = {szz / (-sim.bfext[b] / (lx * ly)):.4f}")
    assert abs(p / 100e3 - 1) < 0.02
    assert abs(szz / (-sim.bfext[b] / (lx * ly)) - 1) < 0.01
    assert abs(history[-1]["pressure"] / 100e3 - 1) < 0.01


def test_pressure_protocol_rejects_bad_input():
    scene = box_scene(20, friction=0.5)
    sim = P._scene_sim(scene, 1e-3, 0.3, 0.0)
    with pytest.raises(ValueError, match="pressure > 0"):
        P.confine(sim, scene, pressure=-1.0)
    with pytest.raises(ValueError, match="tolerance"):
        P.confine(sim, scene, tolerance=0.05)
    with pytest.raises(ValueError, match="protocol"):
        prepare(scene, "press", cache=False)


# ---------------------------------------------------------------- the study's statistics
def test_main_resonance_of_an_oscillator():
    """|M̃| of M₀ω₀²/(ω₀² − ω² − iγω) peaks at ω₀√(1 − γ²/2ω₀²): found on a coarse grid."""
    f0, gam = 1000.0, 0.3 * 2 * np.pi * 1000.0
    f = np.geomspace(100, 10000, 120)
    w, w0 = 2 * np.pi * f, 2 * np.pi * f0
    m = w0**2 / (w0**2 - w**2 - 1j * gam * w)
    exact = f0 * math.sqrt(1 - gam**2 / (2 * w0**2))
    step = f[1] / f[0] - 1      # 3.9 % between grid points
    assert abs(main_resonance(f, m) / exact - 1) < 0.05 * step


def test_smoothed_main_resonance_merges_close_modes():
    """Two equal narrow modes at 950 and 1050 Hz: the raw peak is one of them, the peak
    smoothed over σ = 0.1 in ln f lies between them, at their geometric mean by symmetry."""
    f = np.geomspace(300, 3000, 1500)

    def peak(f0):
        return 1 / (1 - (f / f0) ** 2 - 1j * f / (50 * f0)) / 50

    m = peak(950) + peak(1050)
    assert min(abs(main_resonance(f, m) - 950), abs(main_resonance(f, m) - 1050)) < 5
    assert main_resonance(f, m, smooth=0.1) == pytest.approx(math.sqrt(950 * 1050), rel=0.01)


def test_spread_between_fillings():
    f = np.geomspace(100, 4000, 50)
    base = 1 / (1 + (f / 1000) ** 2)
    eps = 0.01
    # two fillings ± eps: sample std √2 eps over the mean
    assert curve_spread(f, [base * (1 + eps), base * (1 - eps)], 1000) == pytest.approx(
        math.sqrt(2) * eps, rel=1e-9)
    rows = [{"label": lab, "f_g": fg, "m_low": 1.0, "m_1hz": 1.0, "phi": 0.6,
             "coordination": 5.0, "side_share": 0.4, "f": f.tolist(),
             "m_re": base.tolist(), "m_im": (0 * base).tolist()}
            for lab, fg in (("a", 1000), ("a", 1100), ("a", 1200), ("b", 900), ("b", 900))]
    s = summarise(rows)
    assert s["a"]["n"] == 3 and s["a"]["f_g"] == pytest.approx(1100)
    assert s["a"]["f_g_std"] == pytest.approx(100)      # (−100, 0, 100): s.d. 100
    assert s["b"]["f_g_std"] == 0 and s["a"]["curve_spread"] == 0
    d, err = difference(s, "a", "b")
    assert d == pytest.approx(200) and err == pytest.approx(100 / math.sqrt(3))


def test_rival_peak():
    """Two narrow resonances (Q = 50) of heights 1 and 0.8 at 1 and 2 kHz: the rival is 0.8;
    one alone has none."""
    f = np.geomspace(300, 6000, 4000)

    def peak(f0, h):
        return h / (1 - (f / f0) ** 2 - 1j * f / (50 * f0)) / 50

    assert rival_peak(f, peak(1000, 1.0) + peak(2000, 0.8)) == pytest.approx(0.8, abs=0.01)
    assert rival_peak(f, peak(1000, 1.0)) == 0.0


DATA = Path(__file__).resolve().parents[1] / "data"


def test_acoustic_janssen_of_a_pressure_packing():
    """Fig. `simulations` (μ = 0.5): about half of M₁ on the side walls below the main
    resonance. The committed 200-grain box (`prepare(box_scene(200, friction=0.5, seed=1),
    "pressure")`, 100 kPa; f_g ≈ 17 kHz, measured 0.59 over 100 Hz–0.8 f_g): 100 Hz–5 kHz."""
    from simulators.dem import Packing, effective_mass

    pk = Packing.load(DATA / "box200_pressure.h5")
    assert pk.provenance["protocol"] == ["pour", "pressure"]
    log = pk.provenance["log"]["pressure"]
    assert abs(log["pressure"] / log["pressure_target"] - 1) < 0.02
    f = np.geomspace(100, 5000, 6)
    m = effective_mass(pk, 2 * np.pi * f, split=True, method="direct")
    share = m["side"].real / m["total"].real
    print(f"\npressure box: side share of M1 {np.round(share, 3)}")
    assert np.all((share > 0.3) & (share < 0.7))
