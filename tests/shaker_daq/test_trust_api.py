"""The safe API: an existing `out` is refused, Settings cannot change under a caller,
RunControl cannot deadlock, a run file appears only complete, one run is one file."""

import dataclasses
import threading

import h5py
import numpy as np
import pytest

import shaker_daq as sd
from shaker_daq import storage
from shaker_daq.plans import AdaptivePlan, LinearPlan
from shaker_daq.storage import read_run

PLAN = LinearPlan(100.0, 2000.0, 6)


@pytest.fixture
def station():
    with sd.Station.virtual("granular", seed=4) as st:
        yield st


def test_existing_out_is_refused_unless_overwrite(station, tmp_path):
    out = tmp_path / "run.h5"
    assert sd.CupSweep(station, PLAN, cup_mass=0.15, out=out).run().ok
    before = out.read_bytes()
    with pytest.raises(ValueError, match=r"`out` .*run.h5 exists \(an earlier run\)"):
        sd.CupSweep(station, PLAN, cup_mass=0.15, out=out)
    with pytest.raises(ValueError, match="exists"):
        sd.BarScan(station, PLAN, out=out)
    assert out.read_bytes() == before
    res = sd.CupSweep(station, LinearPlan(100.0, 2000.0, 3), cup_mass=0.15, out=out,
                      overwrite=True).run()
    assert res.ok and read_run(out).n_points == 3
    # the storage layer refuses too (no silent h5py "w")
    with pytest.raises(FileExistsError, match="exists"):
        storage.RunFile.create(out, procedure="X", plan={}, settings={},
                               quantities=[storage.Quantity("frequency")],
                               nxdata=[{"name": "p", "signal": "frequency"}])


def test_settings_are_immutable_and_ringdown_leaves_the_callers_alone(station, tmp_path):
    s = sd.Settings(averages=2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.averages = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.q_hint = 1000.0
    rd = sd.RingDown(station, 3014.0, q_scan=1004.0, settings=s)
    assert rd.settings.q_hint == 1004.0 and rd.settings.sample_rate_hz == 25600.0
    assert s.q_hint is None and s.sample_rate_hz is None  # the caller's, unchanged
    assert sd.BarScan(station, PLAN, settings=s).settings.q_hint is None
    assert s.replace(averages=4).averages == 4 and s.averages == 2
    with pytest.raises(ValueError, match="`averages` must be a positive number"):
        s.replace(averages=0)


def _run_in_thread(proc, timeout=60):
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("r", proc.run()), daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), "the run did not return (deadlock)"
    return box["r"]


def test_abort_then_pause_returns_within_one_point(station):
    ctl = sd.RunControl()

    def on_point(proc, i, values):
        if i == 2:
            ctl.abort("stop")
            ctl.pause()  # a no-op once aborted

    res = _run_in_thread(sd.CupSweep(station, PLAN, cup_mass=0.15, control=ctl,
                                     on_point=on_point))
    assert res.status == "aborted" and res.message == "stop" and res.n_points == 3
    assert not ctl.paused and not station.rig.lab.generator[1].output


def test_abort_during_a_pause_ends_the_run(station):
    ctl = sd.RunControl()
    paused = threading.Event()

    def on_point(proc, i, values):
        if i == 1:
            ctl.pause()
            paused.set()

    box = {}
    t = threading.Thread(target=lambda: box.setdefault("r", sd.CupSweep(
        station, PLAN, cup_mass=0.15, control=ctl, on_point=on_point).run()), daemon=True)
    t.start()
    assert paused.wait(60)
    ctl.abort("operator")
    t.join(30)
    assert not t.is_alive()
    assert box["r"].status == "aborted" and box["r"].n_points == 2


def test_run_control_reuse(station):
    ctl = sd.RunControl()
    ctl.abort("earlier")
    # an aborted control says so: the next run ends before its first point
    res = sd.CupSweep(station, PLAN, cup_mass=0.15, control=ctl).run()
    assert res.status == "aborted" and res.message == "earlier" and res.n_points == 0
    ctl.reset()
    assert sd.CupSweep(station, PLAN, cup_mass=0.15, control=ctl).run().ok
    # one run at a time: a second run on the same control while one goes is refused
    started, release = threading.Event(), threading.Event()

    def hold(proc, i, values):
        started.set()
        release.wait(30)

    t = threading.Thread(target=sd.CupSweep(station, PLAN, cup_mass=0.15, control=ctl,
                                            on_point=hold).run, daemon=True)
    t.start()
    assert started.wait(60)
    with sd.Station.virtual("empty") as other:
        with pytest.raises(RuntimeError, match="already controls a running procedure"):
            sd.CupSweep(other, PLAN, cup_mass=0.15, control=ctl).run()
        with pytest.raises(RuntimeError, match="in use"):
            ctl.reset()
    release.set()
    t.join(60)


def test_the_skeleton_is_published_whole_or_not_at_all(station, tmp_path, monkeypatch):
    out = tmp_path / "s.h5"

    def killed(tmp, path, replace):  # the writer dies just before the rename
        raise KeyboardInterrupt

    monkeypatch.setattr(storage, "_publish", killed)
    with pytest.raises(KeyboardInterrupt):
        sd.CupSweep(station, PLAN, cup_mass=0.15, out=out).run()
    assert not out.exists()
    monkeypatch.undo()
    # a dead writer's temporary skeleton is cleared by the next run, which just works
    stale = tmp_path / ".s.h5.999999999.partial"
    stale.write_bytes(b"half a skeleton")
    assert sd.CupSweep(station, PLAN, cup_mass=0.15, out=out).run().ok
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.h5"]


def _sweep(path, stop_at=None, seed=6):
    ctl = sd.RunControl()

    def on_point(proc, i, values):
        if stop_at is not None and (proc.name, i) == stop_at:
            ctl.abort("stopped by the test")

    with sd.Station.virtual("granular", seed=seed) as st:
        return sd.CupSweep(st, PLAN, calibration=LinearPlan(100.0, 2000.0, 8), out=path,
                           control=ctl, on_point=on_point).run()


def test_calibration_and_sweep_in_one_file_resume_either_stage(tmp_path):
    from silx.io import open as silx_open
    from silx.io.nxdata import get_default

    full = _sweep(tmp_path / "full.h5")
    assert full.ok and full.extra["prelude"].ok
    with h5py.File(tmp_path / "full.h5", "r") as h5:
        assert sorted(h5) == ["calibration", "entry"] and h5.attrs["default"] == "entry"
        assert h5["calibration"].attrs["NX_class"] == "NXentry"
        assert h5["calibration"].attrs["status"] == h5["entry"].attrs["status"] == "complete"
    with silx_open(str(tmp_path / "full.h5")) as f:
        nx = get_default(f)
        assert nx.is_valid and nx.signal.name == "/entry/effective_mass_plot/M1"
    cal = read_run(tmp_path / "full.h5", entry="calibration")
    sweep = read_run(tmp_path / "full.h5")
    assert sweep.settings["extra"]["cup_mass"] == cal.results["cup_mass"] == \
        full.results["cup_mass"]
    # M̃ = F/a − M_c with the calibration's M_c (Eq. def)
    assert np.allclose(sweep.points["effective_mass"],
                       sweep.points["force"] / sweep.points["accel"] - cal.results["cup_mass"],
                       rtol=1e-12, atol=0)

    for stop in (("EmptyCupCalibration", 3), ("CupSweep", 2)):
        path = tmp_path / f"{stop[0]}.h5"
        part = _sweep(path, stop_at=stop)
        assert part.status == "aborted"
        assert read_run(path).status == "aborted" and read_run(path).procedure == stop[0]
        done = sd.resume(path)
        assert done.ok and done.procedure == "CupSweep"
        for entry in ("calibration", "entry"):
            a, b = read_run(tmp_path / "full.h5", entry=entry), read_run(path, entry=entry)
            assert b.status == "complete"
            for key in a.points:
                assert np.array_equal(a.points[key], b.points[key]), (stop, entry, key)
            assert a.results == b.results


def test_ringdown_scan_in_one_file(tmp_path):
    path = tmp_path / "rd.h5"
    with sd.Station.virtual("empty", seed=0) as st:
        res = sd.RingDown(st, scan=AdaptivePlan(2990.0, 3040.0, coarse_points=26),
                          contents="empty", out=path).run()
    assert res.ok, res.message
    scan = res.extra["prelude"]
    (mode,) = scan.results["resonances"]
    assert res.results["f_hz"] == pytest.approx(mode["f_hz"], abs=0.05)
    with h5py.File(path, "r") as h5:
        assert sorted(h5) == ["entry", "scan"] and h5.attrs["default"] == "entry"
    # the paper's empty bar: α₀ = π f₀/Q₀ (3014 Hz, Q 1004)
    assert res.results["alpha"] == pytest.approx(np.pi * 3014.0 / 1004.0, rel=0.02)
    with pytest.raises(ValueError, match="give `frequency_hz` or `scan`"):
        sd.RingDown(st, 3014.0, scan=AdaptivePlan(2990.0, 3040.0))


def test_resume_may_change_the_safety_limits(station, tmp_path):
    path = tmp_path / "il.h5"
    res = sd.CupSweep(station, PLAN, cup_mass=0.15, out=path,
                      settings=sd.Settings(max_accel=1.0)).run()
    assert res.status == "aborted" and "max_accel 1 m/s^2" in res.message
    done = sd.resume(path, max_accel=100.0)
    assert done.ok and done.n_points == 6
    data = read_run(path)
    assert data.settings["max_accel"] == 100.0
    with h5py.File(path, "r") as h5:
        import json

        (change,) = json.loads(h5["entry/procedure/changes_json"].asstr()[()])
        assert change["changes"] == {"max_accel": {"old": 1.0, "new": 100.0}}
        assert change["points_done"] == 0
    with pytest.raises(ValueError, match="resume can change only"):
        sd.resume(path, averages=4)
