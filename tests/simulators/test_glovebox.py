"""The glove box: exact piecewise solution against a numerical integration of its ODEs."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from analysis.salts import saturated_salt_humidity
from simulators.glovebox import HOUR, GloveBox

SCHEDULE = [(0, "desiccant"), (6 * HOUR, "K2CO3"), (40 * HOUR, "NaCl"), (80 * HOUR, "KNO3"),
            (105 * HOUR, "desiccant")]


def _rhs(box):
    """dH/dt, dH_cup/dt, dH_bar/dt written from the model's statement (not its code)."""
    def f(t, y):
        h, cup, bar = y
        src = box.source_at(t)
        if src is None:  # open for a swap: pan out, room air in
            dh = (box.room_humidity - h) / box.tau_open_s
        else:
            dh = (saturated_salt_humidity(src, 26.5) - h) / box.tau_source_s
        dh += (box.room_humidity - h) / box.tau_leak_s
        return [dh, (h - cup) / box.tau_cavity_s["cup"], (h - bar) / box.tau_cavity_s["bar"]]
    return f


def test_against_ode_integration():
    box = GloveBox(SCHEDULE)
    h0 = box.humidity(0.0)
    t = np.linspace(0, 125 * HOUR, 400)
    sol = solve_ivp(_rhs(box), (0, t[-1]), [h0, h0, h0], t_eval=t, method="RK45",
                    rtol=1e-8, atol=1e-10, max_step=600.0)
    assert np.max(np.abs(box.humidity(t) - sol.y[0])) < 1e-5
    assert np.max(np.abs(box.cavity_humidity("cup", t) - sol.y[1])) < 1e-5
    assert np.max(np.abs(box.cavity_humidity("bar", t) - sol.y[2])) < 1e-5


def test_paper_levels_swap_dip_and_cavity_lag():
    box = GloveBox(SCHEDULE)
    # closed box settles at (H_s/τ_s + H_room/τ_leak)/(1/τ_s + 1/τ_leak): 43, 73, 90 %
    for t_h, level in ((39, 0.430), (79, 0.732), (104, 0.902)):
        assert box.humidity(t_h * HOUR) == pytest.approx(level, abs=0.002)
    assert box.humidity(4 * HOUR) < 0.03                      # desiccant: "zero"
    # the swap 73 % → 90 %: the open box relaxes toward the room's 40 % first
    dip = box.humidity(np.linspace(80, 81, 601) * HOUR).min()
    tau = 1 / (1 / box.tau_open_s + 1 / box.tau_leak_s)
    expected = 0.40 + (box.humidity(80 * HOUR - 1) - 0.40) * np.exp(-box.swap_s / tau)
    assert dip == pytest.approx(expected, abs=2e-4) and dip < 0.5
    # the cup's grains follow the box faster than the bar's
    assert box.cavity_humidity("cup", 10 * HOUR) > box.cavity_humidity("bar", 10 * HOUR) + 0.1
    assert box.cavity_humidity("bar", 39 * HOUR) == pytest.approx(0.430, abs=0.002)


def test_bad_schedule():
    with pytest.raises(ValueError, match="start at 0"):
        GloveBox([(10, "NaCl")])
    with pytest.raises(ValueError, match="`salt` must be one of"):
        GloveBox([(0, "salt")])
    with pytest.raises(ValueError, match="further apart than"):
        GloveBox([(0, "NaCl"), (100, "KCl")])
    with pytest.raises(ValueError, match="`cavity`"):
        GloveBox(SCHEDULE).cavity_humidity("lid", 0.0)
    with pytest.raises(ValueError, match="`room_humidity`"):
        GloveBox(SCHEDULE, room_humidity=1.5)
