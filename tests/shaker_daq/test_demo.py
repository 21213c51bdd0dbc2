"""The main job end to end (``shaker-daq demo``) and the ring-down procedure.

Reference numbers are the paper's (empty bar 3014 Hz, Q₀ = 1004, α₀ = π f₀/Q₀ ≈ 9.4 1/s) and
the virtual rig's exact complex modes, computed directly from its medium's M̃ (not from the
measured data).
"""

import math

import h5py
import numpy as np
import pytest

from shaker_daq import RingDown, Station


def test_ringdown_empty_bar_matches_pi_f_over_q():
    with Station.virtual("granular", seed=4) as st:
        res = RingDown(st, 3014.0, q_scan=1004.0, contents="empty").run()
        sent = [cmd for cmd, _ in st.rig.transcript("generator")]
        scope = [cmd for cmd, _ in st.rig.transcript("scope")]
    assert res.ok, res.message
    # a burst of N cycles fired by *TRG, the scope's trigger delayed by N/f to its end (N/f
    # at least 10 periods + 5 ring-up times Q/(πf), the settle)
    cycles = int(next(c.split()[-1] for c in sent if c.startswith("SOUR2:BURS:NCYC ")))
    assert cycles >= 10 + 5 * 1004.0 / math.pi
    assert "SOUR2:BURS:STAT 1" in sent and "*TRG" in sent and "OUTP:SYNC:SOUR CH2" in sent
    t = res.extra["ring"][0]
    span = t.size * (t[1] - t[0])
    positions = [float(c.split()[-1]) for c in scope if c.startswith(":TIM:POS ")]
    # :TIMebase:POSition = delay + a tenth of the span (reference LEFT)
    assert max(positions) == pytest.approx(cycles / 3014.0 + 0.1 * span, rel=1e-9)
    assert t[0] == pytest.approx(0.0, abs=1e-9)  # the record starts at the burst's end
    alpha0 = math.pi * 3014.0 / 1004.0
    assert res.results["alpha"] == pytest.approx(alpha0, rel=1e-4)  # (2.6e-5)
    assert res.results["f_hz"] == pytest.approx(3014.0, rel=1e-7)  # (1.0e-8: 12-bit codes)
    t, x = res.extra["ring"]
    # the record decays: late amplitude ≈ early amplitude · e^(−α Δt)
    n = len(t) // 10
    early, late = np.abs(x[:n]).max(), np.abs(x[-n:]).max()
    dt = t[-n // 2] - t[n // 2]
    assert late / early == pytest.approx(math.exp(-alpha0 * dt), rel=0.05)  # (6e-3)


@pytest.mark.timeout(900)  # ~1 min alone on 2 cores; 3-5 min measured under load 20
def test_demo_end_to_end(tmp_path, capsys):
    from silx.io import open as silx_open
    from silx.io.nxdata import get_default

    from shaker_daq.cli import main

    assert main(["demo", "--out", str(tmp_path), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "measured vs predicted" in out
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["q0"] == pytest.approx(1004.0, rel=2e-5)  # (1.7e-6)
    assert summary["bar_empty_points"] < summary["uniform_points"] / 5
    assert summary["ringdown_empty"]["alpha"] == pytest.approx(
        math.pi * summary["f0_hz"] / summary["q0"], rel=5e-5)  # (5.3e-6)

    # exact modes of the virtual loaded bar, from the rig's medium (independent of the data)
    with Station.virtual("granular", seed=0) as st:
        lab = st.rig.lab
        exact = lab.bar.cavity_bar.modes(lab.medium.effective_mass,
                                         seeds_hz=[2600.0, 3000.0, 3500.0, 4000.0])
    exact = [m for m in exact if 1500 <= m.f_hz <= 4500]
    assert exact
    rows = [r for r in summary["table"] if r["measured"] and r["predicted"]]
    assert len(rows) >= len(exact)
    for m in exact:
        row = min(rows, key=lambda r: abs(r["measured"]["f_hz"] - m.f_hz))
        for side in ("measured", "predicted"):
            assert row[side]["f_hz"] == pytest.approx(m.f_hz, rel=2e-3)
            assert row[side]["q"] == pytest.approx(m.q, rel=0.05)
    kinds = [r["measured"]["kind"] for r in rows]
    assert kinds.count("bar-like") == 1

    assert main(["analyze", str(tmp_path / "prediction.h5"), "--json"]) == 0
    pred = json.loads(capsys.readouterr().out)
    assert pred["procedure"] == "Prediction"
    assert {r["kind"] for r in pred["resonances"]} <= {"bar-like", "grain-like"}

    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert {"cup_F_a_m.png", "bar_resonances.png", "modes_complex_plane.png"} <= set(pngs)
    files = sorted(tmp_path.glob("*.h5"))
    assert len(files) == 6  # the empty-cup calibration lives in cup_granular.h5
    for path in files:
        with silx_open(str(path)) as f:
            nx = get_default(f)
            assert nx is not None and nx.is_valid, path.name
        with h5py.File(path, "r") as h5:
            assert h5["entry"].attrs["status"] == "complete", path.name
            _check_all_nxdata(h5, path.name)
        _check_analyze(path, capsys)


def _check_all_nxdata(h5, name):
    """Every NXdata group valid for silx, with units and long_name; log axes flagged;
    complex phasors stored as complex datasets."""
    from silx.io.nxdata import NXdata, is_valid_nxdata

    groups = []
    h5.visititems(lambda n, o: groups.append(o) if isinstance(o, h5py.Group)
                  and o.attrs.get("NX_class") == "NXdata" else None)
    assert groups, name
    log = False
    if "plan" in h5["entry"]:
        log = h5["entry/plan"].attrs["kind"] == "log"
    for g in groups:
        assert is_valid_nxdata(g), f"{name}:{g.name}"
        nx = NXdata(g)
        for ds in [nx.signal, *nx.axes, *nx.auxiliary_signals]:
            assert ds is not None, f"{name}:{g.name}"
            assert "units" in ds.attrs and ds.attrs.get("long_name"), f"{name}:{ds.name}"
        if g.attrs["axes"] == "frequency":
            assert nx.plot_style.axes_scale_types == (("log",) if log else (None,)), g.name
    if "points" in h5["entry"]:
        pts = h5["entry/points"]
        for key in ("accel_bar",):
            assert pts[key].dtype.kind == "c", f"{name}:{key}"
        for key in ("force", "accel_a", "effective_mass", "accel_ref"):
            if key in pts:
                assert pts[key].dtype.kind == "c", f"{name}:{key}"
    else:  # the prediction: complex resonances
        assert h5["entry/predicted/omega"].dtype.kind == "c"


def _check_analyze(path, capsys):
    """``shaker-daq analyze FILE --json`` on each demo file says what the file holds; the
    ring-down and prediction files also plot (record + envelope, complex plane) and
    ``resume`` has nothing to do on any of them."""
    import json

    from shaker_daq.cli import main

    capsys.readouterr()
    assert main(["analyze", str(path), "--json"]) == 0, path.name
    s = json.loads(capsys.readouterr().out)
    if s["procedure"] in ("RingDown", "Prediction"):
        png = path.with_suffix(".analyze.png")
        assert main(["analyze", str(path), "--plot", str(png)]) == 0, path.name
        assert png.stat().st_size > 10_000
    assert main(["resume", str(path)]) == 0, path.name
    assert "nothing to" in capsys.readouterr().out
    assert s["status"] == "complete", path.name
    if s["procedure"] == "EmptyCupCalibration":
        # the empty cup's F/a is flat: M_c at every frequency (DESIGN: ≈ frequency independent)
        assert s["calibration"]["max_relative_deviation"] < 1e-3
        assert "effective_mass" not in s
    elif s["procedure"] == "CupSweep":
        em = s["effective_mass"]
        assert em["passive_fraction"] == 1.0 and em["max_M2"] > 0  # ωM₂ ≥ 0, lossy grains
        assert 2000 <= em["peak_hz"] <= 4300  # the granular resonance f_g (DESIGN table)
    else:
        assert s["resonances"], path.name
        for r in s["resonances"]:
            assert r["q"] == pytest.approx(math.pi * r["f_hz"] / r["alpha"], rel=1e-6)
        if s["procedure"] == "RingDown":
            assert s["ringdown"]["alpha_ratio"] == pytest.approx(1.0, abs=0.02)


def test_log_plan_flags_the_frequency_axis(tmp_path):
    from shaker_daq import BarScan
    from shaker_daq.plans import LogPlan

    with Station.virtual("empty", seed=0) as st:
        res = BarScan(st, LogPlan(2900.0, 3100.0, 12), out=tmp_path / "b.h5").run()
    assert res.ok, res.message
    with h5py.File(tmp_path / "b.h5", "r") as h5:
        _check_all_nxdata(h5, "b.h5")
        assert h5["entry/power_plot"].attrs["SILX_style"]
