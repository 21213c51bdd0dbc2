"""Ensembles on Dask (`simulators.dem.ensemble`): a LocalCluster and a separately started
`dask scheduler` + two `dask worker` processes give the same numbers as the member run in
this process; a rerun comes from the cache; the file opens in silx."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from simulators.dem.ensemble import Member, ensemble, members, read_ensemble, run_member

ROOT = Path(__file__).resolve().parents[2]
#: Two small cups (60 and 80 grains in a 4 mm × 4 mm cup: seconds each), one filling each.
SCENES = [{"kind": "cup", "n_particles": n, "cup_radius": 2e-3, "fill_height": 4e-3}
          for n in (60, 80)]
FREQ = np.geomspace(200.0, 40_000.0, 30)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """`dask scheduler` and two `dask worker` processes, started as a user would."""
    d = tmp_path_factory.mktemp("dask")
    file = d / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen([*dask, "--scheduler-file", str(file), "--port", "0",
                               "--no-dashboard"], env=env, cwd=d,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 60
        while not file.is_file() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        worker = [sys.executable, "-m", "distributed.cli.dask_worker", address,
                  "--nthreads", "1", "--no-dashboard"]
        procs += [subprocess.Popen(worker, env=env, cwd=d, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL) for _ in range(2)]
        from distributed import Client

        with Client(address) as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


@pytest.mark.timeout(600)
def test_local_cluster_external_scheduler_and_cache_agree(tmp_path, dask_cluster):
    local = ensemble(SCENES, ["pour"], [1], freq_hz=FREQ, cache=tmp_path / "a",
                     out=tmp_path / "a.h5")
    assert local.computed == 2 and not local.errors
    # the same member run in this process, without Dask: the same numbers
    direct = run_member(Member(SCENES[1], "pour", 1), FREQ, cache=tmp_path / "direct")
    assert local.f_g[1, 0, 0] == direct["f_g"]
    assert np.array_equal(local.m_total[1, 0, 0], direct["m_total"])
    # bottom + side + the air drag is the total, member by member
    parts = local.m_bottom + local.m_side + local.m_drag
    assert np.max(np.abs(parts - local.m_total) / np.abs(local.m_total)) < 1e-9
    # a separately started scheduler and two workers, own (empty) cache: the same numbers
    remote = ensemble(SCENES, ["pour"], [1], freq_hz=FREQ, cache=tmp_path / "b",
                      scheduler=dask_cluster)
    assert remote.computed == 2
    for k in ("f_g", "m_total", "m_bottom", "m_side", "m_drag", "mass", "m_1hz", "side_share",
              "height"):
        assert np.array_equal(getattr(local, k), getattr(remote, k)), k
    # a rerun on the first cache computes nothing and gives the same file contents
    again = ensemble(SCENES, ["pour"], [1], freq_hz=FREQ, cache=tmp_path / "a",
                     out=tmp_path / "again.h5")
    assert again.computed == 0
    a, b = read_ensemble(tmp_path / "a.h5"), read_ensemble(tmp_path / "again.h5")
    for k in ("f_g", "m_total", "m_side", "mass"):
        assert np.array_equal(a[k], b[k]), k
    assert a["protocols"] == ["pour"] and a["seeds"] == [1] and a["scenes"] == SCENES
    # the grain mass is the scene's (n grains of the scene's grain mass)
    for i, sc in enumerate(SCENES):
        scene = Member(sc).build()
        assert local.mass[i, 0, 0] == pytest.approx(scene.n_particles * scene.grain_mass,
                                                    rel=1e-12)
        # the fill depth L = 2 z̄: the grains' volume over π R² L is a random packing's
        # fraction (a loose one of a few grains per diameter: 0.45–0.64)
        volume = np.sum(4 / 3 * np.pi * scene.radii**3)
        phi = volume / (np.pi * sc["cup_radius"] ** 2 * local.height[i, 0, 0])
        assert 0.45 < phi < 0.64, phi


    _opens_in_silx(tmp_path / "a.h5")


def _opens_in_silx(path):
    from silx.io import open as silx_open
    from silx.io.nxdata import get_default, is_valid_nxdata

    with silx_open(str(path)) as f:
        nx = get_default(f)
        assert nx is not None and nx.is_valid and nx.signal.attrs["units"] == "Hz"
        assert all(is_valid_nxdata(f["entry"][k]) for k in ("m_total", "m_side", "side_share"))
        assert f["entry/m_total/m_total"].shape == (len(SCENES), 1, 1, FREQ.size)


def test_a_failed_member_is_recorded_not_raised():
    res = run_member(Member(SCENES[0], "tap", 0, {"no_such_parameter": 1}), FREQ, cache=False)
    assert set(res) == {"error"} and "no_such_parameter" in res["error"]


@pytest.mark.parametrize("kwargs, message", [
    ({"scenes": [{"kind": "jar", "n_particles": 10}]}, "kind"),
    ({"scenes": [{"kind": "cup"}]}, "n_particles"),
    ({"scenes": [{"kind": "cup", "n_particles": 10, "seed": 3}]}, "member's `seed`"),
    ({"protocols": ["shake"]}, "protocol"),
    ({"seeds": 0}, "empty"),
    ({"freq_hz": [1.0, 2.0]}, "freq_hz"),
    ({"scenes": [{"kind": "cup", "n_particles": 40, "cup_radius": 2e-3,
                  "fill_height": 3e-3}]}, "does not fit"),
])
def test_bad_input_is_refused_before_any_task(tmp_path, kwargs, message):
    args = {"scenes": SCENES, "protocols": ["pour"], "seeds": 1, **kwargs}
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=message):
        ensemble(args.pop("scenes"), args.pop("protocols"), args.pop("seeds"), cache=tmp_path,
                 **args)
    assert time.perf_counter() - t0 < 2.0      # no cluster was started
    assert not (tmp_path / "ensemble").exists() or not any((tmp_path / "ensemble").iterdir())


def test_grid_is_row_major():
    grid = members(SCENES, ["pour", "tap"], [3, 5])
    assert [(SCENES.index(m.scene), m.protocol, m.seed) for m in grid][:3] == \
        [(0, "pour", 3), (0, "pour", 5), (0, "tap", 3)]


@pytest.mark.parametrize("flags, message", [
    (["--seeds", "0"], "--seeds must be ≥ 1"),
    (["--fmin", "100", "--fmax", "50"], "--fmin < --fmax"),
    (["--kind", "box", "--fill-height", "0.01"], "for --kind cup"),
])
def test_cli_refuses_bad_input(tmp_path, capsys, flags, message):
    from shaker_daq.cli import main

    assert main(["ensemble", "--grains", "60", "--out", str(tmp_path / "e.h5"), *flags]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "e.h5").exists()


def test_tails_of_every_member_are_fitted_kept_and_cached(tmp_path):
    """`tails=True`: each member's global-damping tail is Eq. `hflim2`'s (M₂ ∝ 1/f, ωM₂/ΣB_w
    → 1; `simulators.dem.tails`), stored in the file and read back; a rerun computes nothing."""
    kw = dict(freq_hz=FREQ, cache=tmp_path / "c", n_workers=1, tails=True)
    res = ensemble(SCENES[:1], ["pour"], [1], out=tmp_path / "t.h5", **kw)
    p, amp = res.tails["p_global"][0, 0, 0], res.tails["amp_global"][0, 0, 0]
    assert abs(p + 1) < 0.05 and abs(amp - 1) < 0.01
    assert np.isfinite(res.tails["band_local_ratio"][0, 0, 0])
    back = read_ensemble(tmp_path / "t.h5")
    assert back["p_global"][0, 0, 0] == p and "p_local" in back
    again = ensemble(SCENES[:1], ["pour"], [1], **kw)
    assert again.computed == 0 and again.tails["p_global"][0, 0, 0] == p
    plain = ensemble(SCENES[:1], ["pour"], [1], freq_hz=FREQ, cache=tmp_path / "c", n_workers=1,
                     out=tmp_path / "plain.h5")
    assert plain.tails is None and "p_global" not in read_ensemble(tmp_path / "plain.h5")
