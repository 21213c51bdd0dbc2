"""The glove-box campaign on the DEM scene (`--scene granular-dem`), on the committed 500-grain
cup: the trends of §`sec:granmdehum` this packing shows, asserted on the campaign's output.

The packing's M̃ is a few broad, overlapping modes (5–6 grains across the cup), so its main
resonance is taken where the measured |M̃| peaks, with the half-power band around it, rather
than as the strongest pole of the continuation (which jumps between those modes). Not shown by
this small packing (see the README): the bar-like mode above f₀ in the first dry state (its
Re M̃(f₀) stays > 0) and the bar's α at 90 % several times its 43–73 % value.
"""

from pathlib import Path

import numpy as np
import pytest

from shaker_daq.campaign import GloveBoxCampaign, paper_plan, read_campaign
from shaker_daq.station import Station

ROOT = Path(__file__).resolve().parents[2]
PACKING = ROOT / "tests" / "data" / "cup500.h5"
EPOCHS = [3.0, 39.0, 79.0, 88.0, 104.0, 124.0]
PLANS = {"cup": {"kind": "lin", "start_hz": 500.0, "stop_hz": 7500.0, "points": 80},
         "bar": {"kind": "adaptive", "start_hz": 1500.0, "stop_hz": 5500.0,
                 "coarse_points": 61}}


def _peak(rec):
    """(f of the peak of the measured |M̃|, its half-power band / f, the peak |M̃|)."""
    f, m = rec["cup"]["frequency"], np.abs(rec["cup"]["effective_mass"])
    k = int(np.argmax(m))
    lo = hi = k
    while lo > 0 and m[lo - 1] >= m[k] / np.sqrt(2):
        lo -= 1
    while hi < m.size - 1 and m[hi + 1] >= m[k] / np.sqrt(2):
        hi += 1
    return f[k], (f[hi] - f[lo]) / f[k], m[k]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    if not PACKING.is_file():
        pytest.skip(f"{PACKING} missing: run python tests/data/make_packings.py cup500")
    out = tmp_path_factory.mktemp("campaign_dem") / "campaign.h5"
    plan = paper_plan(EPOCHS, **PLANS)
    mp = pytest.MonkeyPatch()   # the cache of tests/dem: the same basis is built once
    mp.setenv("SHAKER_DAQ_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
    try:
        with Station.virtual("granular-dem", 0, glovebox=plan.glovebox(),
                             packing=str(PACKING)) as st:
            model = st.rig.lab.environment.model
            res = GloveBoxCampaign(st, plan, out=out).run()
    finally:
        mp.undo()
    assert res.status == "complete", res.message
    data = read_campaign(out)
    by_hour = {r["hour"]: r for r in data["epochs"]}
    return data, {s["hour"]: s for s in data["summary"]}, by_hour, model


def test_the_dem_medium_in_the_box(campaign):
    data, s, rec, model = campaign
    assert model.packing.n_particles == 500
    assert 0 < model.check_error < 0.2      # printed by the CLI (0.097: the final dry state)
    assert s[39.0]["humidity"] == pytest.approx(0.43, abs=0.005)
    assert s[104.0]["humidity"] == pytest.approx(0.90, abs=0.005)
    # the fitted scale puts the first dry |M̃| peak at 2.0 kHz: seen through the rig's sweep
    # (80 points, 89 Hz apart)
    assert _peak(rec[3.0])[0] == pytest.approx(2000.0, abs=200.0)


def test_main_resonance_follows_the_humidity(campaign):
    _, s, rec, _ = campaign
    f, w = ({h: _peak(rec[h])[i] for h in rec} for i in range(2))
    assert f[3.0] < f[39.0] < f[79.0]                  # rises at 43 % and at 73 %
    assert w[3.0] < w[79.0] and w[39.0] < w[79.0]      # ... and broadens
    assert f[88.0] < 0.85 * f[79.0]                    # 90 %: drops, very broad
    assert w[88.0] > 1.3 * w[79.0] and w[104.0] > 1.3 * w[79.0]
    # after the desiccant: much higher and sharper than the first dry state
    assert f[124.0] > 1.6 * f[3.0]
    assert w[124.0] < 0.5 * w[3.0] and s[124.0]["q_g"] > 2 * s[3.0]["q_g"]


def test_bar(campaign):
    data, s, rec, _ = campaign
    a = {h: s[h]["alpha_bar_like"] for h in s}
    assert a[124.0] < 0.2 * a[3.0]                      # dried: far below the first dry state
    assert a[88.0] > 1.3 * a[79.0]                      # 73 % → 90 %: the damping rises
    for h in (79.0, 124.0):                             # the ring-down agrees with the scan
        assert s[h]["alpha_ringdown"] == pytest.approx(a[h], rel=0.12)
    # measured and predicted (from the cup's M̃) agree where both cavities have equilibrated,
    # or the prediction says the mode is unresolved (the broad, overlapping modes of this
    # packing often leave it so)
    for h in (3.0, 39.0, 79.0):
        if np.isnan(s[h]["f_bar_like_predicted"]):
            assert rec[h]["unresolved"]
            continue
        assert s[h]["f_bar_like_predicted"] == pytest.approx(s[h]["f_bar_like"], rel=0.02)
        assert s[h]["alpha_bar_like_predicted"] == pytest.approx(a[h], rel=0.2)


def test_cli_takes_the_dem_scene_and_refuses_bad_input(tmp_path, capsys):
    from shaker_daq.cli import main

    out = str(tmp_path / "x.h5")
    # --packing belongs to the DEM scene; a missing packing file is named before anything runs
    assert main(["campaign", "--scene", "granular", "--packing", str(PACKING), "--out",
                 out]) == 2
    assert "--packing is for --scene granular-dem" in capsys.readouterr().err
    assert main(["campaign", "--scene", "granular-dem", "--packing",
                 str(tmp_path / "none.h5"), "--out", out]) == 2
    assert "no such file" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()
