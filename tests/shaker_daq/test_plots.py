"""The PNG figures a physicist reads: scales, units, legends, the decay fit of a ring-down."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from analysis.bar_scan import analyse_bar
from shaker_daq import plots


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions lay out, kept open instead of written."""
    kept = []
    monkeypatch.setattr(plots, "_save", lambda fig, path, dpi=110: kept.append(fig) or path)
    yield kept
    for fig in kept:
        plt.close(fig)


def _two_modes(f):
    """A loaded-bar-like response: a sharp mode (Q 46) and a broad one (Q 6), 25 dB lower."""
    w = 2 * np.pi * f
    a = 0j
    for f0, q, c in ((2587.0, 46.0, 1.0), (4136.0, 6.0, 0.45)):
        w0 = 2 * np.pi * f0
        a = a + c * w**2 / (w0**2 - w**2 - 1j * w * w0 / q)
    return a


def test_bar_power_in_db_with_the_half_power_points_at_minus_3_db(figures):
    f = np.arange(1500.0, 4500.1, 10.0)
    a = _two_modes(f)
    pts = {"frequency": f, "accel_bar": a, "drive_bar": np.ones_like(a)}
    res = analyse_bar(f, a)
    plots.plot_bar([("loaded", pts, res)], "x.png", log_x=True)
    ax = figures[0].axes[0]
    assert "dB" in ax.get_ylabel() and ax.get_xscale() == "log"
    curve = ax.lines[0].get_ydata()
    # dB re the (interpolated) peak: the highest sample just below 0 dB on 10 Hz steps; the
    # Q 6 mode stays on the axis, tens of dB down
    assert -0.5 < curve.max() <= 0.0
    assert ax.get_ylim()[0] < curve[np.argmin(abs(f - 4200.0))] < -10
    (markers,) = [ln for ln in ax.lines if ln.get_marker() == "o"]
    np.testing.assert_allclose(markers.get_ydata(), 10 * np.log10(0.5), rtol=1e-12)
    # every marker and line is explained in the legend: measured, half power, both modes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == 4 and any("−3 dB" in t for t in labels)
    assert sum("resonance" in t for t in labels) == 2


def test_ringdown_envelope_on_log_axis_with_the_fitted_decay(figures):
    fs, f0, alpha, amp = 25600.0, 3014.0, 9.43, 30.0
    t = np.arange(16384) / fs
    x = amp * np.exp(-alpha * t) * np.cos(2 * np.pi * f0 * t + 0.3)
    plots.plot_ringdown(t, x, "r.png", fit={"alpha": alpha, "f_hz": f0,
                                             "alpha_scan": math.pi * f0 / 1004.0})
    top, zoom = figures[0].axes
    assert top.get_yscale() == "log"
    env, fit, scan = top.lines[:3]
    # the envelope |x + iH[x]| is the true A e^(−αt) (the record's ends left out; 4.5e-3)
    te, ye = env.get_data()
    np.testing.assert_allclose(ye, amp * np.exp(-alpha * te), rtol=1e-2)
    # the fitted line: slope −α on the log axis, amplitude A
    tf, yf = fit.get_data()
    slope = np.polyfit(tf, np.log(yf), 1)
    assert slope[0] == pytest.approx(-alpha, rel=1e-9)
    assert math.exp(slope[1]) == pytest.approx(amp, rel=2e-3)
    assert "α = 9.43" in top.get_legend().get_texts()[1].get_text()
    assert scan.get_linestyle() == ":"
    # the zoom shows the carrier: about ten periods, in ms
    tz, _ = zoom.lines[0].get_data()
    assert tz[-1] * 1e-3 == pytest.approx(10 / f0, rel=0.05)
    assert "(ms)" in zoom.get_xlabel() and "(m/s²)" in zoom.get_ylabel()


def test_cup_axes_log_frequency_for_a_log_plan(figures):
    f = np.geomspace(50.0, 8000.0, 30)
    m = 0.15 + 0.02 / (1 - (f / 3000.0) ** 2 - 0.1j * f / 3000.0)
    a = np.full(f.shape, 10.0 + 0j)
    pts = {"frequency": f, "force": m * a, "accel": a, "drive": np.ones_like(a),
           "mass_total": m}
    plots.plot_cup(pts, "c.png", cup_mass=0.15, log_x=True)
    for ax in figures[0].axes:
        assert ax.get_xscale() == "log"
        assert ax.get_ylabel().endswith(")"), ax.get_ylabel()  # a unit on every axis
