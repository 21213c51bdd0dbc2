"""Half-power on under-sampled peaks, and find_resonances' warning for unresolved modes.

Truth: the synthetic resonance itself, a(ω) = 1/(ω − p) − 1/(ω + p*) with
p = 2π·3014(1 − i/2008) (f_R = 3014 Hz, Q = 1004, half-power width f_R/Q ≈ 3.0 Hz).
"""

import warnings

import numpy as np
import pytest
import scipy.optimize

from analysis.resonances import find_resonances, half_power

F_R, Q = 3014.0, 1004.0


def pole(f_hz, q):
    return 2 * np.pi * f_hz * (1 - 0.5j / q)


def response(f, modes=((F_R, Q),)):
    w = 2 * np.pi * np.asarray(f, float)
    return sum(1 / (w - pole(fr, q)) - 1 / (w + np.conj(pole(fr, q))) for fr, q in modes)


def power(f):
    return np.abs(response(f)) ** 2 / (2 * np.pi * f) ** 2


def exact_half_power_points():
    """f₋, f_peak, f₊ of P = |a|²/ω² by direct root finding on the closed form."""
    res = scipy.optimize.minimize_scalar(lambda x: -power(x), bracket=(3010.0, 3014.0, 3018.0),
                                         tol=1e-12)
    fp = float(res.x)
    half = 0.5 * power(fp)
    lo = scipy.optimize.brentq(lambda x: power(x) - half, fp - 10.0, fp, xtol=1e-10)
    hi = scipy.optimize.brentq(lambda x: power(x) - half, fp, fp + 10.0, xtol=1e-10)
    return lo, fp, hi


@pytest.mark.parametrize("f", [np.geomspace(2900.0, 3100.0, 30),     # step ≈ 6.9 Hz
                               np.arange(2900.0, 3100.0, 7.0)],
                         ids=["log-30", "uniform-7Hz"])
def test_under_sampled_peak_raises_not_resolved(f):
    with pytest.raises(ValueError, match=r"half-power width not resolved: the peak spans "
                                         r"\d+ sample.*near f ≈ 301[0-9.]* Hz"):
        half_power(f, response(f))


def test_one_sample_above_half_raises_two_samples_return():
    # half-power half-width ≈ 1.5 Hz: on a 2 Hz grid through 3014 only that sample is above
    # half maximum; on the grid through 3013 and 3015 two are.
    f1 = np.arange(2990.0, 3040.0, 2.0)
    with pytest.raises(ValueError, match="spans 1 sample"):
        half_power(f1, response(f1))
    f2 = f1 + 1.0
    hp = half_power(f2, response(f2))
    assert hp.f_low_hz < hp.f_peak_hz < hp.f_high_hz
    assert hp.f_hz == pytest.approx(F_R, abs=0.05)
    assert hp.q == pytest.approx(Q, rel=0.01)


def test_returned_result_always_ordered_and_accurate():
    # Any grid: either "not resolved" or f₋ < f_R < f₊ with Q close to the truth.
    returned = 0
    for step in np.linspace(0.4, 9.0, 25):
        for offset in np.linspace(0.0, 1.0, 7, endpoint=False):
            f = np.arange(2950.0 + offset * step, 3080.0, step)
            try:
                hp = half_power(f, response(f))
            except ValueError as exc:
                assert "half-power width not resolved" in str(exc)
                assert step > 0.7  # ≥ 4 samples in the 3 Hz width always resolve
                continue
            returned += 1
            assert hp.f_low_hz < hp.f_peak_hz < hp.f_high_hz
            assert hp.q == pytest.approx(Q, rel=0.01)
            assert hp.f_hz == pytest.approx(F_R, abs=0.1)
    assert returned >= 30


def test_fine_grid_matches_exact_half_power_points():
    lo, fp, hi = exact_half_power_points()
    f = np.arange(3000.0, 3030.0, 0.25)
    hp = half_power(f, response(f))
    assert hp.f_low_hz == pytest.approx(lo, abs=2e-3)
    assert hp.f_high_hz == pytest.approx(hi, abs=2e-3)
    assert hp.f_peak_hz == pytest.approx(fp, abs=2e-3)
    assert hp.q == pytest.approx(fp / (hi - lo), rel=1e-3)


def test_find_resonances_warns_once_for_modes_narrower_than_the_step():
    f = np.geomspace(2900.0, 3100.0, 30)
    with pytest.warns(UserWarning, match=r"f ≈ 3014 Hz.*step 6\.9") as rec:
        found = find_resonances(f, response(f))
    assert found == []
    assert len([w for w in rec if issubclass(w.category, UserWarning)]) == 1


def test_find_resonances_warning_names_only_the_dropped_modes():
    # 2600 Hz, Q 50 (width 52 Hz) is resolved on 2 Hz steps; 2800 and 3014 Hz at Q 5000
    # (widths 0.56 and 0.60 Hz) are not: one warning naming both, the wide mode returned.
    f = np.arange(2400.0, 3200.0, 2.0)
    modes = ((2600.0, 50.0), (2800.0, 5000.0), (3014.0, 5000.0))
    with pytest.warns(UserWarning) as rec:
        found, det = find_resonances(f, response(f, modes), return_details=True)
    msgs = [str(w.message) for w in rec if issubclass(w.category, UserWarning)]
    assert len(msgs) == 1
    assert "2800 Hz" in msgs[0] and "3014 Hz" in msgs[0] and "2600" not in msgs[0]
    assert "step 2 Hz" in msgs[0]
    assert [round(u[0]) for u in det["unresolved"]] == [2800, 3014]
    assert len(found) == 1
    assert found[0].f_hz == pytest.approx(2600.0, rel=1e-6)
    assert found[0].q == pytest.approx(50.0, rel=1e-5)


def test_find_resonances_silent_when_resolved():
    f = np.arange(2990.0, 3040.0, 0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (r,) = find_resonances(f, response(f))
    assert r.f_hz == pytest.approx(F_R, rel=1e-9)
    assert r.q == pytest.approx(Q, rel=1e-7)


def test_analyse_bar_records_warnings_instead_of_raising():
    from analysis.bar_scan import analyse_bar

    f = np.geomspace(2900.0, 3100.0, 30)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = analyse_bar(f, response(f))
    assert "half_power" not in out
    assert "half-power width not resolved" in out["half_power_error"]
    assert out["resonances"] == []
    text = " ".join(out["warnings"])
    assert "half power:" in text and "resonances:" in text and "3014" in text
