"""Procedures on the virtual rig: numbers checked against the rig's own geometry and the paper."""

import threading
import time

import numpy as np
import pytest

from instruments.infiniivision import INPUT_RANGES
from shaker_daq import (
    BarScan,
    CupSweep,
    EmptyCupCalibration,
    RunControl,
    Settings,
    Station,
)
from shaker_daq.plans import AdaptivePlan, LinearPlan, ListPlan, LogPlan
from shaker_daq.storage import read_run


@pytest.fixture
def station():
    st = Station.virtual("granular", seed=1)
    yield st
    st.close()


def test_empty_cup_calibration_gives_cup_mass(station, tmp_path):
    cal = EmptyCupCalibration(station, LogPlan(50.0, 8000.0, 40), out=tmp_path / "cal.h5").run()
    assert cal.ok, cal.message
    # M_c from the cup's geometry and hardware (independent of F/a)
    assert cal.results["cup_mass"] == pytest.approx(station.rig.lab.cup.mass, rel=1e-5)  # 7e-7
    assert abs(cal.results["cup_mass_imag"]) < 1e-3 * cal.results["cup_mass"]


def test_cup_sweep_400_points(station, tmp_path):
    # (its wall time, budget 10 s: benchmarks/bench_app.py, table 1)
    m_c = station.rig.lab.cup.mass
    res = CupSweep(station, LinearPlan(100.0, 10000.0, 400), cup_mass=m_c,
                   out=tmp_path / "cup.h5").run()
    assert res.ok, res.message
    assert res.n_points == 400
    # ω → 0: M̃ tends to the static mass of the grains (paper §sec:expproc)
    static = station.rig.lab.medium.static_mass
    assert res.results["low_frequency_mass"] == pytest.approx(static, rel=6e-3)  # 6e-4
    # passivity: ω M₂ ≥ 0 (e^(−iωt) convention)
    assert res.results["passive_fraction"] > 0.97
    data = read_run(tmp_path / "cup.h5")
    assert data.status == "complete" and data.n_points == 400
    m = data.points["effective_mass"]
    f_over_a = data.points["force"] / (0.5 * (data.points["accel_a"] + data.points["accel_b"]))
    assert np.allclose(m, f_over_a - m_c)


def test_adaptive_bar_scan_finds_q0(station, tmp_path):
    plan = AdaptivePlan(2500.0, 3500.0)
    res = BarScan(station, plan, contents="empty", settings=Settings(q_hint=1000.0),
                  out=tmp_path / "bar.h5").run()
    assert res.ok, res.message
    uniform = LinearPlan.from_step(2500.0, 3500.0, 0.5).points
    print(f"adaptive empty-bar scan: {res.n_points} points; uniform 0.5 Hz scan: {uniform}")
    assert res.n_points < uniform / 5
    (mode,) = [r for r in res.results["resonances"] if r["kind"] == "bar-like"]
    # the paper's empty bar: f0 = 3014 Hz, Q0 = 1004 (the rig's calibration); tolerances ~10×
    # the errors measured (in brackets): a shift of a tenth of a line width fails
    assert mode["q"] == pytest.approx(1004.0, rel=2e-5)                      # (1.1e-6)
    assert mode["f_hz"] == pytest.approx(3014.0, rel=1e-9)                   # (9e-11)
    assert res.results["half_power"]["q"] == pytest.approx(1004.0, rel=1e-4)  # (7e-6)


def test_bad_plan_refused_before_any_instrument(station, tmp_path):
    transcript = station.rig.transcript("generator")
    n_before = len(transcript)
    with pytest.raises(ValueError, match="outside the generator's range"):
        CupSweep(station, LinearPlan(100.0, 5e7, 10), out=tmp_path / "x.h5")
    with pytest.raises(ValueError, match="sample rate"):
        CupSweep(station, LinearPlan(100.0, 1e5, 10), out=tmp_path / "x.h5",
                 settings={"sample_rate_hz": 25600.0})
    with pytest.raises(ValueError, match="max_drive_vpp"):
        CupSweep(station, LinearPlan(100.0, 200.0, 10),
                 settings={"amplitude_vpp": 8.0, "max_drive_vpp": 5.0})
    with pytest.raises(ValueError, match="must be less than"):
        CupSweep(station, LinearPlan(300.0, 200.0, 10))
    assert len(station.rig.transcript("generator")) == n_before
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("kind", ["timeout", "disconnect"])
def test_fault_mid_run_ends_failed_and_keeps_points(station, tmp_path, kind):
    done = []

    def on_point(proc, i, values):
        done.append(values["frequency"])
        if i == 9:
            station.rig.faults.inject(kind, instrument="scope", after_commands=3,
                                      count=None if kind == "timeout" else 1)

    out = tmp_path / f"{kind}.h5"
    settings = Settings(timeout_ms=200)
    res = CupSweep(station, LinearPlan(100.0, 2000.0, 40), cup_mass=0.15, out=out,
                   settings=settings, on_point=on_point).run()
    assert res.status == "failed"
    assert res.message
    data = read_run(out)
    assert data.status == "failed"
    assert data.message == res.message
    assert data.n_points == len(done) == 10
    assert np.array_equal(data.points["frequency"], np.linspace(100.0, 2000.0, 40)[:10])
    if kind == "disconnect":
        station.rig.faults.reconnect()


def test_queued_instrument_error_fails_run(station, tmp_path):
    def on_point(proc, i, values):
        if i == 4:
            station.rig.faults.inject("error", instrument="generator",
                                      message='-222,"Data out of range"')

    res = CupSweep(station, LinearPlan(100.0, 1000.0, 20), out=tmp_path / "e.h5",
                   on_point=on_point).run()
    assert res.status == "failed"
    assert "Data out of range" in res.message
    assert read_run(tmp_path / "e.h5").n_points == 5


def test_overload_autorange(station, tmp_path):
    # one overloaded record on the force input (fault injection): autorange measures again at
    # the largest range, then fits the range to twice the record's peak (volts at the input)
    station.rig.faults.inject("overload", instrument="scope", channel="force", count=1)
    proc = CupSweep(station, ListPlan([200.0, 400.0]), out=tmp_path / "o.h5")
    proc._restore_ranges = {"force": 0.04}
    r = proc.run()
    assert r.ok, r.message
    # expected: the lab's force at 1 Vpp (8.19 N peak at 200 Hz) × 11.24 mV/N = 92 mV, so the
    # smallest range above 2 × 92 mV
    lab = station.rig.lab
    for k, f in enumerate((200.0, 400.0)):
        peak_v = abs(0.5 * lab.cup_response(2 * np.pi * f)[0]) * 11.24e-3
        want = min(x for x in INPUT_RANGES if x >= 2 * peak_v)
        assert r.points["input_range"][k, 0] == want
    assert not r.points["overload"][:, 0].any()
    sent = [cmd for cmd, _ in station.rig.transcript("scope")]
    assert any(c.startswith(":CHAN1:SCAL ") and float(c.split()[-1]) == INPUT_RANGES[-1] / 4
               for c in sent)  # the largest range in between
    # without autorange the point is kept and flagged
    station.rig.faults.inject("overload", instrument="scope", channel="force", count=1)
    flagged = CupSweep(station, ListPlan([200.0]), out=tmp_path / "o2.h5",
                       settings=Settings(autorange=False))
    r2 = flagged.run()
    assert r2.ok and r2.points["overload"][0, 0]
    assert read_run(tmp_path / "o2.h5").points["overload"][0, 0]


def test_interlock_switches_output_off(station, tmp_path):
    res = CupSweep(station, LinearPlan(100.0, 3000.0, 30), out=tmp_path / "i.h5",
                   settings=Settings(max_accel=1e-3)).run()
    assert res.status == "aborted"
    assert "interlock" in res.message
    lab = station.rig.lab
    assert not lab.generator[1].output and not lab.generator[2].output
    assert read_run(tmp_path / "i.h5").status == "aborted"


def test_pause_resume_abort_from_another_thread(station, tmp_path):
    ctl = RunControl()
    seen = []
    paused_at = threading.Event()

    def on_point(proc, i, values):
        seen.append(i)
        if i == 4:
            ctl.pause()
            paused_at.set()

    proc = CupSweep(station, LinearPlan(100.0, 5000.0, 200), out=tmp_path / "p.h5",
                    control=ctl, on_point=on_point)
    worker = threading.Thread(target=proc.run)
    worker.start()
    assert paused_at.wait(30)
    time.sleep(0.3)
    assert len(seen) == 5  # held while paused
    ctl.resume()
    while len(seen) < 8:
        time.sleep(0.01)
    ctl.abort("operator abort")
    worker.join(30)
    assert proc.result.status == "aborted"
    assert proc.result.message == "operator abort"
    assert 8 <= proc.result.n_points < 200
    assert not station.rig.lab.generator[1].output


def test_settle_includes_ring_up_time(station):
    # settle = settle_periods/f + ringup_times·Q/(πf), then the wait for the next SYNC edge
    # (less than a period) and the record n/fs (virtual clock)
    f, q = 3000.0, 1000.0
    st = Settings(q_hint=q, settle_periods=10, ringup_times=5, sample_rate_hz=25600.0,
                  record_length=2048)
    res = BarScan(station, ListPlan([f, f + 1.0]), settings=st).run()
    assert res.ok
    dt = np.diff(res.points["time"])[0]
    expected = 10 / (f + 1) + 5 * q / (np.pi * (f + 1)) + 2048 / 25600.0
    assert expected - 1e-9 <= dt <= expected + 1 / (f + 1)


def test_under_resolved_half_power_is_flagged():
    # a single mode 3014 Hz, Q 1004 (half-power width 3 Hz): 30 log-spaced points over
    # 2.9–3.1 kHz (step ≈ 7 Hz) against a 0.25 Hz step
    from analysis.bar_scan import analyse_bar

    w0 = 2 * np.pi * 3014.0
    for f, flagged in ((np.geomspace(2900.0, 3100.0, 30), True),
                       (np.arange(2900.0, 3100.0, 0.25), False)):
        w = 2 * np.pi * f
        a = -(w**2) / (w0**2 - w**2 - 1j * w * w0 / 1004.0)
        out = analyse_bar(f, a)
        assert ("warnings" in out) is flagged, f.size
        if flagged:
            assert "not resolved" in out["warnings"][0]
        else:
            assert out["half_power"]["points_in_width"] >= 10
            assert out["half_power"]["q"] == pytest.approx(1004.0, rel=2e-7)  # 1.1e-8
