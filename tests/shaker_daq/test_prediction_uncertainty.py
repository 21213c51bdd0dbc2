"""Prediction (default method "ensemble"): uncertainties in the table, the modes file and the plot."""

from pathlib import Path

import h5py
import numpy as np
import pytest
from analytic_media import two_oscillators

from shaker_daq.modes_file import is_prediction_file, read_modes_file, write_modes_file
from shaker_daq.plots import plot_modes
from shaker_daq.prediction import Prediction, format_table


def test_default_prediction_carries_uncertainties(tmp_path):
    f = np.linspace(100, 10000, 200)
    rng = np.random.default_rng(0)
    m = two_oscillators(2 * np.pi * f)
    m = m + 3e-5 * np.abs(m) * (rng.standard_normal(f.size)
                                + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    aaa = Prediction(f, m, 3014.0, q0=1004, method="aaa").run()["predicted"]
    out = Prediction(f, m, 3014.0, q0=1004).run()
    assert out["unresolved"] == []
    pred = out["predicted"]
    assert pred and all(r["f_hz_err"] > 0 and r["q_err"] > 0 for r in pred)
    # the same modes as the AAA route on this smooth medium, within the uncertainties
    for r in pred:
        near = min(aaa, key=lambda a: abs(a["f_hz"] - r["f_hz"]))
        assert abs(near["f_hz"] - r["f_hz"]) <= r["f_hz_err"] + 1e-3 * r["f_hz"]
    assert "±" in format_table(out["table"])
    write_modes_file(tmp_path / "modes.h5", out)
    with h5py.File(tmp_path / "modes.h5") as h5:
        assert np.allclose(h5["entry/predicted/f_hz_err"][()], [r["f_hz_err"] for r in pred])
        assert "imag_f_errors" in h5["entry/predicted"]
    assert plot_modes([], pred, tmp_path / "modes.png", f0_hz=3014.0).exists()


def test_twenty_points_of_a_dem_cup_are_reported_unresolved(tmp_path):
    # tests/data/dem_cup300_prediction.npz: a poured 300-grain cup's M̃ on 20 points over
    # 100 Hz–10 kHz (520 Hz apart; the cup's resonances are ~300 Hz wide)
    path = Path(__file__).resolve().parents[1] / "data" / "dem_cup300_prediction.npz"
    if not path.is_file():
        pytest.skip(f"fixture {path} missing (tests/data/make_prediction_fixture.py)")
    z = np.load(path)
    out = Prediction(np.linspace(*z["sweep_hz"], 20), z["m20"], 3014.0, q0=1004).run()
    assert out["predicted"] == []
    assert out["unresolved"] and all(u["reason"] for u in out["unresolved"])
    assert "unresolved near" in format_table(out["table"])
    # the file of a prediction with nothing resolved is still a prediction file, and says why
    path = write_modes_file(tmp_path / "modes.h5", out)
    assert is_prediction_file(path)
    back = read_modes_file(path)
    assert back["resonances"] == [] and len(back["unresolved"]) == len(out["unresolved"])
    with h5py.File(path) as h5:
        expected = [u["f_hz_err"] for u in sorted(out["unresolved"], key=lambda u: u["f_hz"])]
        assert np.allclose(h5["entry/unresolved/f_hz_err"][()], expected)


def test_unknown_method_is_refused_up_front():
    f = np.linspace(100, 10000, 50)
    with pytest.raises(ValueError, match="method"):
        Prediction(f, two_oscillators(2 * np.pi * f), 3014.0, method="spline")
