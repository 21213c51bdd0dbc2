"""Loaded-bar modes: the exact-M̃ reference and the prediction from noisy real-axis samples.

The DEM fixtures (tests/data/dem_cup{300,500,600}_prediction.npz and the static 5 000-grain
cups dem_cup5000_s{0,1,2}_prediction.npz, make_prediction_fixture.py): a cup's M̃ on
20/100/400 points over 100 Hz–10 kHz and the loaded bar's modes solved with the exact M̃ at
complex ω (direct solves of the packing's linear response).
"""

from pathlib import Path

import numpy as np
import pytest
from analytic_media import line_of_poles, two_oscillators

from analysis import beams, loaded_bar, paper, pole_residue
from analysis.loaded_bar import Mode

FIXTURE = Path(__file__).resolve().parents[1] / "data" / "dem_cup300_prediction.npz"
#: The rig's relative noise on M̃ (measured on the virtual rig; benchmarks/bench_prediction.py).
RIG_NOISE = 3e-5


@pytest.fixture(scope="module")
def dem():
    if not FIXTURE.is_file():
        pytest.skip(f"fixture {FIXTURE} missing (tests/data/make_prediction_fixture.py)")
    z = np.load(FIXTURE)
    bar = beams.Bar(**paper.BAR, loss_factor=1 / float(z["q0"]))
    cb = beams.CavityBar(bar, **paper.CAVITY).calibrate_hinge(float(z["f0_hz"]))
    exact = [Mode(complex(o), float(w), str(k)) for o, w, k in
             zip(z["omega"], z["weight"], z["kind"], strict=True)]
    return cb, z, exact


def _noisy(m, level, seed):
    rng = np.random.default_rng(seed)
    return m + level * np.abs(m) * (rng.standard_normal(m.size)
                                    + 1j * rng.standard_normal(m.size)) / np.sqrt(2)


@pytest.fixture(scope="module")
def dem_100(dem):
    cb, z, exact = dem
    f = np.linspace(*z["sweep_hz"], 100)
    pred = loaded_bar.predict_modes(cb, f, _noisy(z["m100"], RIG_NOISE, 0),
                                    f0_hz=float(z["f0_hz"]))
    return pred, loaded_bar.compare(pred.modes, exact)


def test_dem_100_points_bar_like_mode_within_the_tolerance(dem_100):
    # measured (default method "ensemble"): +0.26 % in f_R (uncertainty 0.25 %), +3.9 % in Q
    pred, c = dem_100
    assert not c["spurious"]
    (e, p), = [(e, p) for e, p in c["pairs"] if e.kind == "bar-like"]
    assert p is not None
    assert abs(p.f_hz / e.f_hz - 1) < loaded_bar.MAX_REL_ERR_F
    assert abs(p.q / e.q - 1) < loaded_bar.MAX_REL_ERR_Q
    assert 0 < p.err["f_hz"] < loaded_bar.MAX_REL_ERR_F * p.f_hz


@pytest.mark.xfail(strict=True, reason="issue 15 not met on this fixture: the grain-like mode "
                   "at 2996 Hz (weight 0.45, 50 Hz above the bar-like one and 30 Hz above the "
                   "packing's line of poles) is absent from every continuation of 100 samples")
def test_dem_100_points_meets_the_issue_criterion(dem_100):
    pred, c = dem_100
    assert c["ok"]


DEM_FIXTURES = ("dem_cup300",
                pytest.param("dem_cup500", marks=pytest.mark.xfail(
                    strict=True, reason="issue 15 not met on the static cup500: its weakest "
                    "required mode (2556 Hz, weight 0.12, 290 Hz below the bar-like one) is in "
                    "no continuation of 400 noisy samples, so it is neither returned nor "
                    "reported unresolved; the bar-like mode is right (−0.24 %, −1.2 %)")),
                "dem_cup600")


@pytest.mark.parametrize("name", DEM_FIXTURES)
def test_dem_400_points_each_mode_right_or_unresolved(name, bar):
    # three DEM cups (tests/data/make_prediction_fixture.py), 400 points at the rig's noise:
    # every required mode (weight ≥ 0.1) is returned within the tolerance of the exact-M̃
    # mode or reported unresolved, and nothing spurious is returned. Measured: cup300
    # −0.11 %/−0.5 % (bar-like), cup600 unresolved; cup500: see its xfail.
    path = FIXTURE.with_name(f"{name}_prediction.npz")
    if not path.is_file():
        pytest.skip(f"fixture {path} missing")
    z = np.load(path)
    exact = [Mode(complex(o), float(w), str(k)) for o, w, k in
             zip(z["omega"], z["weight"], z["kind"], strict=True)]
    f = np.linspace(*z["sweep_hz"], 400)
    pred = loaded_bar.predict_modes(bar, f, _noisy(z["m400"], RIG_NOISE, 0), f0_hz=3014.0)
    c = loaded_bar.compare(pred.modes, exact)
    assert not c["spurious"]
    for e, p in c["pairs"]:
        if e.weight < loaded_bar.MIN_WEIGHT:
            continue
        if p is None:
            assert any(abs(u["f_hz"] / e.f_hz - 1) < 0.05 for u in pred.unresolved), e
        else:
            assert abs(p.f_hz / e.f_hz - 1) < loaded_bar.MAX_REL_ERR_F
            assert abs(p.q / e.q - 1) < loaded_bar.MAX_REL_ERR_Q
            assert abs(p.f_hz - e.f_hz) <= p.err["f_hz"]


#: The static 5 000-grain cups: the realistic packings (bar-like mode Q ≈ 20, 60 Hz below the
#: axis, against 125–190 Hz for the small cups above).
CUP5000 = ("dem_cup5000_s0", "dem_cup5000_s1", "dem_cup5000_s2")


def _stored(name):
    path = FIXTURE.with_name(f"{name}_prediction.npz")
    if not path.is_file():
        pytest.skip(f"fixture {path} missing (tests/data/make_prediction_fixture.py)")
    z = np.load(path)
    return z, [Mode(complex(o), float(w), str(k)) for o, w, k in
               zip(z["omega"], z["weight"], z["kind"], strict=True)]


def _predict_stored(z, n, bar, seed=0):
    f = np.linspace(*z["sweep_hz"], n)
    return loaded_bar.predict_modes(bar, f, _noisy(z[f"m{n}"], RIG_NOISE, seed),
                                    f0_hz=float(z["f0_hz"]))


@pytest.mark.parametrize("n", (100, 400))
@pytest.mark.parametrize("name", CUP5000)
def test_large_cup_no_mode_returned_wrong(name, n, bar):
    # the rig's noise, seed 0: nothing spurious, every mode returned within the tolerance of
    # its exact-M̃ mode, and the bar-like mode returned or reported unresolved (s0: returned,
    # −0.28 %/−7.8 % at 100 points, −0.17 %/−4.4 % at 400; s1: unresolved, its nominal
    # −0.05 %/−12 % at 400 points; s2: unresolved at 100, returned at 400, −0.02 %/−2.9 %)
    z, exact = _stored(name)
    pred = _predict_stored(z, n, bar)
    c = loaded_bar.compare(pred.modes, exact)
    assert not c["spurious"]
    for e, p in c["pairs"]:
        if p is not None:
            assert abs(p.f_hz / e.f_hz - 1) < loaded_bar.MAX_REL_ERR_F
            assert abs(p.q / e.q - 1) < loaded_bar.MAX_REL_ERR_Q
    (e, p), = [(e, p) for e, p in c["pairs"] if e.kind == "bar-like"]
    assert p is not None or any(abs(u["f_hz"] / e.f_hz - 1) < 0.01 for u in pred.unresolved)
    if name == "dem_cup5000_s0" or (name == "dem_cup5000_s2" and n == 400):
        assert p is not None


@pytest.mark.xfail(strict=True, reason="issue 15 not met on dem_cup5000_s0: two grain-like modes "
                   "(2749.0 Hz Q 21.0, weight 0.16; 2783.5 Hz Q 19.2, weight 0.21) lie 25 and 16 Hz "
                   "from the bar-like one (2773.9 Hz Q 23.2) in the complex plane, 60–73 Hz deep "
                   "among the packing's poles; at the rig's noise the continuation holds one mode "
                   "for the three (exact samples resolve them: README, --exact-band). A third, "
                   "1871.2 Hz Q 34.5 (weight 0.17), is in no nominal continuation either")
def test_large_cup_s0_400_points_meets_the_issue_criterion(bar):
    z, exact = _stored("dem_cup5000_s0")
    assert loaded_bar.compare(_predict_stored(z, 400, bar).modes, exact)["ok"]


@pytest.mark.xfail(strict=True, reason="issue 15 not met: on dem_cup5000_s0 at 400 points and the "
                   "rig's noise the bar-like mode is returned within the tolerance (−0.17 % / "
                   "−4.4 % at worst) but its uncertainty covers the error in 1 of 3 noise "
                   "realisations (seed 0: error −4.7 Hz, uncertainty 2.6 Hz): every continuation "
                   "of the ensemble shares the bias of the merged grain-like pair")
def test_large_cup_s0_uncertainty_covers_the_error(bar):
    z, exact = _stored("dem_cup5000_s0")
    covered = []
    for seed in range(3):
        c = loaded_bar.compare(_predict_stored(z, 400, bar, seed).modes, exact)
        covered += [abs(p.f_hz - e.f_hz) <= p.err["f_hz"] and abs(p.q - e.q) <= p.err["q"]
                    for e, p in c["pairs"] if e.weight >= loaded_bar.MIN_WEIGHT and p is not None]
    assert covered and sum(covered) >= 0.9 * len(covered)


@pytest.mark.parametrize("name", CUP5000)
def test_large_cup_20_points_says_unresolved(name, bar):
    z, _ = _stored(name)
    pred = _predict_stored(z, 20, bar)
    assert not pred.modes
    assert pred.unresolved and all(u["reason"] for u in pred.unresolved)


def test_dem_20_points_says_unresolved(dem):
    cb, z, exact = dem
    f = np.linspace(*z["sweep_hz"], 20)
    pred = loaded_bar.predict_modes(cb, f, _noisy(z["m20"], RIG_NOISE, 2),
                                    f0_hz=float(z["f0_hz"]))
    assert pred.unresolved, "20 points over 100 Hz–10 kHz cannot resolve the cup's resonances"
    assert all(u["reason"] for u in pred.unresolved)
    assert not pred.modes
    # the bar-like mode is among the unresolved, with the uncertainty that disqualified it
    e = max(exact, key=lambda e: e.weight)
    u = min(pred.unresolved, key=lambda u: abs(u["f_hz"] - e.f_hz))
    assert abs(u["f_hz"] / e.f_hz - 1) < 0.05
    assert not u["f_hz_err"] <= loaded_bar.MAX_REL_ERR_F * u["f_hz"] or \
        not u["q_err"] <= loaded_bar.MAX_REL_ERR_Q * u["q"]


def test_very_noisy_sparse_samples_give_unresolved_not_an_error(bar):
    """20 samples at 5 % noise: the noise estimate (several per cent) once made AAA's rtol
    exceed 1 and raised ValueError into the caller; now the answer is "unresolved"."""
    f = np.linspace(100.0, 10_000.0, 20)
    m = _noisy(two_oscillators(2 * np.pi * f), 0.05, 1)
    pred = loaded_bar.predict_modes(bar, f, m, f0_hz=3014.0)
    assert not pred.modes and pred.unresolved


@pytest.fixture(scope="module")
def bar():
    b = beams.Bar(**paper.BAR, loss_factor=1 / 1004)
    return beams.CavityBar(b, **paper.CAVITY).calibrate_hinge(3014.0)


def test_exact_modes_equal_the_continuation_of_a_rational_medium(bar):
    # a rational M̃ of degree 4 is reproduced exactly by AAA from noise-free samples: the
    # modes from the continuation and from the callable must then coincide
    band = loaded_bar.default_band(3014.0)
    exact = loaded_bar.exact_modes(bar, two_oscillators, band, n_seeds=8)
    f = np.linspace(100, 10000, 400)
    pred = loaded_bar.predict_modes(bar, f, two_oscillators(2 * np.pi * f), f0_hz=3014.0,
                                    method="aaa", noise=0.0)
    assert len(exact) >= 2
    assert len(pred.modes) == len(exact)
    for e, p in zip(exact, pred.modes, strict=True):
        assert abs(p.omega - e.omega) < 1e-7 * abs(e.omega)
        assert abs(p.weight - e.weight) < 1e-5
    assert sum(e.kind == "bar-like" for e in exact) == 1
    assert max(e.weight for e in exact) == 1.0


def test_exact_modes_refines_its_seed_grid_until_no_mode_is_added(bar):
    # among a line of poles Muller's basins are small: a fixed grid of 8 seeds per Q misses a
    # required mode (weight >= 0.1) that an exhaustive grid (100 per Q) finds; the default
    # search, doubling the grid from 8 until a doubling adds nothing, finds all of them
    # (measured: 3, 4 and 4 required modes)
    band = loaded_bar.default_band(3014.0)

    def required(**kw):
        return [m for m in loaded_bar.exact_modes(bar, line_of_poles, band, **kw)
                if m.weight >= loaded_bar.MIN_WEIGHT]

    dense = required(n_seeds=100, max_seeds=100)
    fixed = required(n_seeds=8, max_seeds=8)
    refined = required(n_seeds=8)
    assert len(fixed) < len(dense)
    assert len(refined) == len(dense)
    for a, b in zip(refined, dense, strict=True):
        assert abs(a.omega - b.omega) < 1e-8 * abs(b.omega)


def test_ensemble_uncertainty_covers_the_error_on_an_analytic_medium(bar):
    # 100 points at 10 × the rig's noise, 6 noise realisations: the default prediction's
    # modes against the exact ones (Muller on the callable); measured: 18/18 covered
    band = loaded_bar.default_band(3014.0)
    exact = loaded_bar.exact_modes(bar, two_oscillators, band, n_seeds=8)
    f = np.linspace(100, 10000, 100)
    covered = []
    for seed in range(6):
        pred = loaded_bar.predict_modes(bar, f, _noisy(two_oscillators(2 * np.pi * f),
                                                       10 * RIG_NOISE, seed), f0_hz=3014.0)
        c = loaded_bar.compare(pred.modes, exact)
        assert c["ok"] and not pred.unresolved
        covered += [abs(p.f_hz - e.f_hz) <= p.err["f_hz"] and abs(p.q - e.q) <= p.err["q"]
                    for e, p in c["pairs"] if e.weight >= loaded_bar.MIN_WEIGHT]
    assert sum(covered) >= 0.9 * len(covered)


def test_pole_residue_fit_recovers_poles_with_calibrated_covariance():
    w = 2 * np.pi * np.linspace(1500, 4500, 150)
    # poles of ω_k²/(ω_k² − ω² − iωω_k/q_k): ω_k(√(1 − 1/4q²) − i/2q)
    truth = np.array([2 * np.pi * f * (np.sqrt(1 - 0.25 / q**2) - 0.5j / q)
                      for f, q in ((2600.0, 6.0), (3900.0, 12.0))])
    inside = []
    for seed in range(12):
        y = _noisy(two_oscillators(w), 1e-3, seed)
        model = pole_residue.fit(w, y, noise=1e-3)
        assert np.all(model.pole_values.imag < 0)
        # physics: symmetry M̃(−ω*) = M̃*(ω) and passivity Im M̃ ≥ 0 on the window
        z = 2 * np.pi * (3000 - 200j)
        assert abs(model(-np.conj(z)) - np.conj(model(z))) < 1e-12 * abs(model(z))
        assert np.all(model(w).imag > -3e-3 * np.abs(y))
        assert model.pole_values.size == 2
        order = np.argsort(model.pole_values.real)
        p = model.pole_values[order]
        sd = np.sqrt(np.diag(model.covariance))
        k = p.size
        sre, sim = sd[:k][order], sd[k:2 * k][order]
        inside.append(np.all(np.abs(p.real - truth.real) <= 2 * sre)
                      and np.all(np.abs(p.imag - truth.imag) <= 2 * sim))
        assert np.allclose(p, truth, rtol=5e-3)
    # 2σ boxes on four parameters: ~80 % expected; at least 7 of 12
    assert sum(inside) >= 7


def test_bad_input_is_refused(bar):
    f = np.linspace(100, 10000, 50)
    m = two_oscillators(2 * np.pi * f)
    with pytest.raises(ValueError):
        loaded_bar.predict_modes(bar, f, m[:-1])
    with pytest.raises(ValueError):
        loaded_bar.predict_modes(bar, f, m, method="spline")
    with pytest.raises(ValueError):
        loaded_bar.predict_modes(bar, f, m, band_hz=(3000, 2000))
    with pytest.raises(ValueError):
        pole_residue.fit(f, m * np.nan)
