"""Run files: NeXus default-plot chain, metadata, kill -9 robustness and exact resume."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from shaker_daq import BarScan, CupSweep, Station, resume
from shaker_daq.plans import LinearPlan, LogPlan
from shaker_daq.storage import read_run


@pytest.fixture
def station():
    st = Station.virtual("granular", seed=2)
    yield st
    st.close()


def _every_dataset(group, out):
    for v in group.values():
        if isinstance(v, h5py.Group):
            _every_dataset(v, out)
        else:
            out.append(v)
    return out


def test_nexus_default_chain_and_metadata(station, tmp_path):
    from silx.io import open as silx_open
    from silx.io.nxdata import get_default

    path = tmp_path / "log.h5"
    res = CupSweep(station, LogPlan(100.0, 5000.0, 12), cup_mass=0.15, out=path,
                   sample={"fill_height": 0.0307, "relative_humidity": 0.43,
                           "temperature": 26.5}).run()
    assert res.ok
    with silx_open(str(path)) as f:
        nx = get_default(f)
        assert nx is not None and nx.is_valid
        assert nx.signal.name.endswith("/M1")
        assert nx.axes_dataset_names == ["frequency"]
        assert nx.plot_style.axes_scale_types == ("log",)
    with h5py.File(path, "r") as h5:
        assert h5.attrs["default"] == "entry"
        entry = h5["entry"]
        assert entry.attrs["NX_class"] == "NXentry"
        assert entry.attrs["status"] == "complete"
        nxd = entry[entry.attrs["default"]]
        assert nxd.attrs["NX_class"] == "NXdata"
        assert list(nxd.attrs["axes_scale_types"]) == ["log"]
        assert json.loads(nxd.attrs["SILX_style"])["axes_scale_type"] == "log"
        # every dataset carries units and a long name
        for ds in _every_dataset(entry, []):
            assert "units" in ds.attrs and "long_name" in ds.attrs, ds.name
        assert entry["points"]["force"].dtype.kind == "c"
        assert entry["instrument"].attrs["NX_class"] == "NXinstrument"
        idn = entry["instrument"]["generator"]["idn"].asstr()[()]
        assert "," in idn
        snap = json.loads(entry["instrument"]["scope"]["snapshot_json"].asstr()[()])
        assert snap["recorder"]["sample_rate"] > 0 and snap["recorder"]["trigger_source"] == "SYNC"
        assert "force" in snap["channels"]
        sample = entry["sample"]
        assert sample.attrs["NX_class"] == "NXsample"
        assert sample["relative_humidity"][()] == 0.43
        assert sample["fill_height"].attrs["units"] == "m"
        assert sample["mass"][()] == pytest.approx(station.rig.lab.medium.static_mass)
        assert json.loads(entry["plan"]["plan_json"].asstr()[()]) == res_plan_dict()
        assert entry["program_name"].attrs["version"]


def res_plan_dict():
    return LogPlan(100.0, 5000.0, 12).to_dict()


def test_raw_records_are_chunked_and_compressed(station, tmp_path):
    path = tmp_path / "raw.h5"
    res = BarScan(station, LinearPlan(2900.0, 3100.0, 5), out=path,
                  settings={"raw": True}).run()
    assert res.ok
    with h5py.File(path, "r") as h5:
        raw = h5["entry"]["raw"]["records"]
        assert raw.shape[:2] == (5, 4)  # one record holds every scope channel
        assert raw.compression == "gzip" and raw.chunks is not None
    # the raw record (it starts at the SYNC, the drive's phase 0) demodulates to the stored
    # phasor, which is referred to the drive's phase: a·|d|/d with d = i (v ∝ sin ωt)
    from analysis.phasors import demodulate

    data = read_run(path, raw=True)
    fs = data.settings["sample_rate_hz_used"]
    t = np.arange(data.raw.shape[2]) / fs
    (a,) = demodulate(t, data.raw[2, :1].astype(float), data.points["frequency"][2])
    assert a / 1j == pytest.approx(data.points["accel_bar"][2], rel=1e-4)


_CHILD = textwrap.dedent("""
    import sys
    from shaker_daq.plans import LinearPlan
    from shaker_daq import CupSweep, Station
    st = Station.virtual("granular", seed=5)
    def on_point(proc, i, values):
        print(i, flush=True)
    CupSweep(st, LinearPlan(100.0, 6000.0, {n}), cup_mass=0.15, out=sys.argv[1],
             on_point=on_point).run()
    print("finished", flush=True)
""")


def test_kill9_then_resume_equals_uninterrupted(tmp_path):
    n = 150
    killed = tmp_path / "killed.h5"
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-c", _CHILD.format(n=n), str(killed)],
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        for line in proc.stdout:
            if line.strip().isdigit() and int(line) >= 40:
                break
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    partial = read_run(killed)
    assert partial.status == "running"  # not complete
    assert 41 <= partial.n_points < n
    assert np.array_equal(partial.points["frequency"],
                          np.linspace(100.0, 6000.0, n)[:partial.n_points])
    done = resume(killed)
    assert done.status == "complete"
    assert done.n_points == n

    ref_path = tmp_path / "ref.h5"
    st = Station.virtual("granular", seed=5)
    try:
        CupSweep(st, LinearPlan(100.0, 6000.0, n), cup_mass=0.15, out=ref_path).run()
    finally:
        st.close()
    a, b = read_run(ref_path), read_run(killed)
    assert b.status == "complete"
    for key in a.points:
        assert np.array_equal(a.points[key], b.points[key]), key
    assert a.results == b.results


def test_resume_cli_on_complete_file(station, tmp_path):
    from shaker_daq.cli import main

    path = tmp_path / "c.h5"
    CupSweep(station, LinearPlan(100.0, 500.0, 5), out=path).run()
    assert main(["resume", str(path)]) == 0


def test_adaptive_run_interrupted_in_refinement_resumes_exactly(tmp_path):
    from shaker_daq import RunControl
    from shaker_daq.plans import AdaptivePlan

    def run(path, stop_at=None):
        ctl = RunControl()

        def on_point(proc, i, values):
            if stop_at is not None and i + 1 >= stop_at:
                ctl.abort("stopped by the test")

        with Station.virtual("granular", seed=7) as st:
            return BarScan(st, AdaptivePlan(2500.0, 3500.0), contents="empty", out=path,
                           control=ctl, on_point=on_point).run()

    full = run(tmp_path / "full.h5")
    part = run(tmp_path / "part.h5", stop_at=115)  # after the coarse pass, mid-refinement
    assert part.status == "aborted" and part.n_points == 115 < full.n_points
    assert read_run(tmp_path / "part.h5").status == "aborted"
    done = resume(tmp_path / "part.h5")
    assert done.status == "complete" and done.n_points == full.n_points
    a, b = read_run(tmp_path / "full.h5"), read_run(tmp_path / "part.h5")
    for key in a.points:
        assert np.array_equal(a.points[key], b.points[key]), key


def test_empty_contents_recorded_in_nxsample(station, tmp_path):
    path = tmp_path / "e.h5"
    BarScan(station, LinearPlan(3000.0, 3020.0, 5), contents="empty", out=path).run()
    data = read_run(path)
    assert data.sample["mass"] == 0.0
    assert data.settings["contents"] == "empty"


def test_result_warnings_round_trip(station, tmp_path):
    # 5 points 5 Hz apart across a 3 Hz-wide line: the analysis warns, the file keeps it
    path = tmp_path / "coarse.h5"
    res = BarScan(station, LinearPlan(3004.0, 3024.0, 5), contents="empty", out=path).run()
    assert res.ok, res.message
    warnings = read_run(path).results.get("warnings")
    assert warnings == res.results["warnings"] and "not resolved" in warnings[0]
