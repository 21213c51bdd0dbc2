"""The glove-box campaign on the virtual rig: every trend of §`sec:granmdehum` asserted on the
campaign's output (its file), not on the model's parameters; resume after kill -9."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from analysis import paper
from analysis.campaign import bar_like
from shaker_daq.campaign import (
    GloveBoxCampaign,
    load_plan,
    paper_plan,
    read_campaign,
    resume_campaign,
)
from shaker_daq.station import Station

ROOT = Path(__file__).resolve().parents[2]
#: A short paper campaign: the end of each stage, and three epochs at 90 %.
EPOCHS = [3.0, 39.0, 79.0, 88.0, 95.0, 104.0, 124.0]
PLANS = {"cup": {"kind": "lin", "start_hz": 500.0, "stop_hz": 7500.0, "points": 80},
         "bar": {"kind": "adaptive", "start_hz": 1500.0, "stop_hz": 5500.0,
                 "coarse_points": 61}}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign") / "campaign.h5"
    plan = paper_plan(EPOCHS, **PLANS)
    with Station.virtual("granular", 0, glovebox=plan.glovebox()) as st:
        res = GloveBoxCampaign(st, plan, out=out).run()
    assert res.status == "complete", res.message
    data = read_campaign(out)
    data["path"] = out
    by_hour = {s["hour"]: s for s in data["summary"]}
    return data, by_hour, {r["hour"]: r for r in data["epochs"]}


def test_hygrometer_reads_the_salts(campaign):
    _, s, _ = campaign
    assert s[3.0]["humidity"] < 0.03                      # desiccant: "zero"
    assert s[39.0]["humidity"] == pytest.approx(0.43, abs=0.005)
    assert s[79.0]["humidity"] == pytest.approx(0.73, abs=0.005)
    assert s[104.0]["humidity"] == pytest.approx(0.90, abs=0.005)
    assert s[104.0]["temperature_c"] == pytest.approx(paper.TEMPERATURE_C, abs=0.01)


def test_main_resonance_of_the_grains(campaign):
    _, s, _ = campaign
    f = {h: s[h]["f_g"] for h in s}
    w = {h: s[h]["width_g"] for h in s}
    assert f[3.0] == pytest.approx(2000, rel=0.05)        # first dry state
    assert f[3.0] < f[39.0] < f[79.0]                     # rises at 43 % and at 73 %
    assert w[3.0] < w[39.0] < w[79.0]                     # ... and broadens
    # 90 %: drops (≈ 2.2 kHz in the paper) and becomes very broad, then rises with time
    assert f[88.0] < 0.85 * f[79.0] and f[88.0] == pytest.approx(2200, rel=0.15)
    assert w[88.0] > 1.5 * w[79.0]
    assert f[88.0] < f[95.0] < f[104.0]
    # ≈ logarithmic: equal rise per ln(t − t_swap) within a factor 2
    ln = np.log(np.array([88.0, 95.0, 104.0]) - 80.0)
    slopes = np.diff([f[88.0], f[95.0], f[104.0]]) / np.diff(ln)
    assert 0.5 < slopes[1] / slopes[0] < 2.0
    # after the desiccant: ≈ 4.3 kHz, much sharper and stronger than the first dry state
    assert f[124.0] == pytest.approx(4300, rel=0.06)
    assert s[124.0]["q_g"] > 2 * s[3.0]["q_g"]


def test_second_weak_resonance_at_43_and_73(campaign):
    _, _, rec = campaign
    for h in (39.0, 79.0):
        main, *others = rec[h]["mass_resonances"]
        weak = [r for r in others if 4000 <= r["f_hz"] <= 5000]
        assert weak, rec[h]["mass_resonances"]
        assert weak[0]["f_hz"] == pytest.approx(4500, rel=0.06)
        assert weak[0]["strength"] < 0.4 * main["strength"]


def test_bar_like_mode_against_f0(campaign):
    _, s, rec = campaign
    f0 = campaign[0]["calibration"]["f0_hz"]
    for h in (3.0, 39.0):          # f_g < f0: Re M̃ < 0 near f0, the bar-like mode above f0
        assert s[h]["f_g"] < f0 < s[h]["f_bar_like"]
    assert s[79.0]["f_g"] > f0 > s[79.0]["f_bar_like"]     # f_g > f0: below
    # the upper branch changes character: bar-like at first, grain-like at 73 %
    upper = max(rec[79.0]["measured"], key=lambda r: r["f_hz"])
    assert upper["kind"] == "grain-like" and upper["f_hz"] > f0


def test_bar_damping(campaign):
    _, s, _ = campaign
    a = {h: s[h]["alpha_bar_like"] for h in s}
    stage = [a[39.0], a[79.0]]
    median = np.median(stage)
    # 43-73 %: "only a small, non-systematic variation" (measured 1.13 apart; ±0.8 % between
    # noise seeds)
    assert max(stage) / min(stage) < 1.2
    # 90 %: "increase enormously" — several times the 43-73 % median at every epoch of the
    # stage, from the first (the bar cavity at 86 %) to the last (equilibrated); measured
    # 5.0, 3.29, 3.14 times, the same to ±0.5 % between noise seeds
    assert min(a[h] for h in (88.0, 95.0, 104.0)) > 3.0 * median
    assert a[124.0] < 0.5 * a[3.0]                               # dried: far below first dry
    # the grains' own damping rises monotonically with humidity
    g = [s[h]["alpha_g"] for h in (3.0, 39.0, 79.0, 104.0)]
    assert np.all(np.diff(g) > 0)
    # the ring-down agrees with the scan's α of the bar-like mode
    for h in (3.0, 79.0):
        assert s[h]["alpha_ringdown"] == pytest.approx(a[h], rel=0.05)


def test_measured_and_predicted_agree_once_equilibrated(campaign):
    data, s, rec = campaign
    log = data["humidity_log"]
    for h in s:
        before = (log["hour"] > h - 15) & (log["hour"] <= h)
        settled = np.ptp(log["humidity"][before]) < 0.005      # 15 h at one humidity
        m, p = bar_like(rec[h]["measured"]), bar_like(rec[h]["predicted"])
        if settled:
            assert p["f_hz"] == pytest.approx(m["f_hz"], rel=0.02), h
            assert p["alpha"] == pytest.approx(m["alpha"], rel=0.20), h
    assert sum(np.ptp(log["humidity"][(log["hour"] > h - 15) & (log["hour"] <= h)]) < 0.005
               for h in s) >= 3
    # the cup equilibrates faster than the bar: right after the 90 % swap the measured bar
    # lags the cup-predicted one more than a day later
    gap = {h: abs(s[h]["alpha_bar_like"] / s[h]["alpha_bar_like_predicted"] - 1)
           for h in (88.0, 104.0)}
    assert gap[88.0] > 2 * gap[104.0]


def test_nexus_default_plot(campaign):
    import h5py
    from silx.io import open as silx_open
    from silx.io.nxdata import get_default, is_valid_nxdata

    with silx_open(str(campaign[0]["path"])) as f:     # silx finds and validates the plot
        nx = get_default(f)
        assert nx is not None and nx.is_valid
        assert nx.signal.attrs["units"] == "Hz" and len(nx.axes) == 1

        def groups(g):
            for v in g.values():
                if hasattr(v, "values"):
                    if v.attrs.get("NX_class") == "NXdata":
                        yield v
                    yield from groups(v)
        every = list(groups(f))
        assert len(every) > len(EPOCHS) and all(is_valid_nxdata(g) for g in every)
    with h5py.File(campaign[0]["path"], "r") as h5:   # what silx and h5web open first
        entry = h5[h5.attrs["default"]]
        nx = entry[entry.attrs["default"]]
        assert nx.attrs["NX_class"] == "NXdata"
        n = len(EPOCHS)
        assert nx[nx.attrs["signal"]].shape == nx[nx.attrs["axes"]].shape == (n,)
        assert nx[nx.attrs["signal"]].attrs["units"] == "Hz"
        assert entry.attrs["status"] == "complete"


def test_figures_and_report(campaign, tmp_path):
    from shaker_daq.campaign_report import format_campaign, plot_campaign

    paths = plot_campaign(campaign[0]["path"], tmp_path)
    assert [Path(p).name for p in paths] == ["glove_box.png", "Mvstime.png", "decay_rate.png"]
    assert all(Path(p).stat().st_size > 20_000 for p in paths)
    text = format_campaign(campaign[0])
    assert text.count("\n") == len(EPOCHS) + 2 and " B" in text and " G" in text


def test_bad_input():
    with pytest.raises(ValueError, match="unknown source"):
        paper_plan().__class__([(0, "sugar")], [1.0])
    with pytest.raises(ValueError, match="increase"):
        paper_plan([5.0, 3.0])
    with pytest.raises(ValueError, match="start at hour 0"):
        paper_plan().__class__([(1, "NaCl")], [2.0])


def test_resume_after_kill_equals_an_uninterrupted_run(tmp_path):
    sched = tmp_path / "short.toml"
    sched.write_text('schedule = [[0, "desiccant"], [6, "K2CO3"]]\nepochs = [3, 20, 30]\n'
                     '[cup]\nkind = "lin"\nstart_hz = 500.0\nstop_hz = 7500.0\npoints = 30\n'
                     '[bar]\nkind = "adaptive"\nstart_hz = 2000.0\nstop_hz = 4500.0\n'
                     'coarse_points = 31\n', encoding="utf-8")
    plan = load_plan(sched)
    assert plan.epochs_h == [3.0, 20.0, 30.0]
    whole = tmp_path / "whole.h5"
    with Station.virtual("granular", 0, glovebox=plan.glovebox()) as st:
        assert GloveBoxCampaign(st, plan, out=whole).run().ok
    cut = tmp_path / "cut.h5"
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from shaker_daq.cli import main; "
                             "sys.exit(main(sys.argv[1:]))", "campaign", "--schedule",
                             str(sched), "--out", str(cut), "--no-progress"], env=env,
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600
    while time.time() < deadline:  # kill -9 once the first epoch is on disk
        try:
            if cut.exists() and len(read_campaign(cut)["epochs"]) >= 1:
                break
        except OSError:
            pass
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = read_campaign(cut)
    assert done["status"] == "running" and 1 <= len(done["epochs"]) < 3
    assert resume_campaign(cut).ok
    a, b = read_campaign(whole), read_campaign(cut)
    assert a["calibration"] == b["calibration"]
    assert json.dumps(a["summary"]) == json.dumps(b["summary"])
    for ra, rb in zip(a["epochs"], b["epochs"], strict=True):
        for part in ("cup", "bar"):
            for k in ra[part]:
                assert np.array_equal(ra[part][k], rb[part][k])
        assert ra["measured"] == rb["measured"] and ra["predicted"] == rb["predicted"]
    assert np.array_equal(a["humidity_log"]["humidity"], b["humidity_log"]["humidity"])
    assert not math.isnan(a["summary"][-1]["f_g"])
