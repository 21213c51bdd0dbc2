"""Protocols change the packing fraction in the expected direction; prepare() caches."""

import copy

import numpy as np
import pytest

from simulators.dem import Packing, cup_scene, prepare
from simulators.dem import protocols as P
from simulators.dem.diagnostics import diagnostics, packing_fraction


def _phi(sim, scene):
    """Settle (at the preparation stiffness) and measure the bulk packing fraction."""
    tc = P._crossing_time(sim, scene)
    P._set_damping(sim, 0.3, 0.5 / tc)
    P.settle(sim, scene, settle_ke=1e-6, settle_force=1e-1, max_time=100 * tc)
    return packing_fraction(sim.to_packing(geometry=scene.geometry))


@pytest.fixture(scope="module")
def poured():
    scene = cup_scene(600, friction=0.5, seed=1)
    sim = P._scene_sim(scene, 1e-3, 0.3, 0.0)
    P.pour(sim, scene)
    return scene, sim, _phi(sim, scene)


def test_pour_fills_the_cup(poured):
    scene, sim, phi = poured
    assert 0.45 < phi < 0.64  # random loose packing of frictional spheres, wall layer included
    r = np.hypot(sim.x[:, 0], sim.x[:, 1]) + sim.r
    tol = 0.03 * sim.r.max()  # overlaps with the walls stay small (softened stiffness here)
    assert np.all(r <= scene.geometry["radius"] + tol) and np.all(sim.x[:, 2] - sim.r > -tol)


def test_compaction_densifies(poured):
    scene, sim, phi0 = poured
    s = copy.deepcopy(sim)
    P.compact(s, scene, cycles=1)
    assert "plunger" not in [w["name"] for w in s.walls]
    assert _phi(s, scene) > phi0 + 0.003


@pytest.mark.timeout(900)  # ~1 min alone on 2 cores; 3-5 min measured under load 20
def test_vibration_densifies_and_tapping_loosens_it(poured):
    scene, sim, phi0 = poured
    s = copy.deepcopy(sim)
    P.vibrate(s, scene)  # 15 cycles at each of the 11 amplitudes, plug on top
    phi_v = _phi(s, scene)
    assert phi_v > phi0 + 0.005
    P.tap(s, scene)  # 4 taps of 20 g: the grains fly and land loose
    assert _phi(s, scene) < phi_v - 0.005


def test_prepare_caches_and_reports(tmp_path):
    scene = cup_scene(40, friction=0.3, seed=3, cup_radius=0.005, fill_height=0.005)
    calls = []
    pk = prepare(scene, "pour", cache=tmp_path, progress=lambda done, total: calls.append(done))
    assert calls and isinstance(pk, Packing) and len(pk) == 40
    assert pk.provenance["engine"] == "numba" and pk.provenance["protocol"] == ["pour"]
    assert pk.provenance["seed"] == 3
    files = list(tmp_path.glob("*.h5"))
    assert len(files) == 1
    stamp = files[0].stat().st_mtime_ns
    again_calls = []
    again = prepare(scene, "pour", cache=tmp_path,
                    progress=lambda done, total: again_calls.append(done))
    np.testing.assert_array_equal(again.positions, pk.positions)
    # read from the cache: no step simulated, the file not rewritten
    assert again_calls == [] and files[0].stat().st_mtime_ns == stamp
    d = diagnostics(pk)
    assert d["n_particles"] == 40 and 0 <= d["rattler_fraction"] <= 1
    # static: the elastic contact forces balance the weight within a few per cent
    assert abs(d["force_balance"]) < 0.05
    # a longer protocol resumes from the cached pour (engine restarted from the Packing)
    tapped = prepare(scene, ("pour", "tap"), cache=tmp_path)
    assert "start" in tapped.provenance["log"] and "pour" not in tapped.provenance["log"]
    assert len(list(tmp_path.glob("*.h5"))) == 2
    assert not np.allclose(tapped.positions, pk.positions)
    # a different seed is a different packing
    other = prepare(cup_scene(40, friction=0.3, seed=4, cup_radius=0.005, fill_height=0.005),
                    cache=tmp_path)
    assert not np.allclose(other.positions, pk.positions)


def test_prepare_rejects_bad_input():
    scene = cup_scene(60, cup_radius=0.005, fill_height=0.004)
    with pytest.raises(ValueError, match="protocol"):
        prepare(scene, "shake", cache=False)
    with pytest.raises(ValueError, match="schedule"):
        prepare(scene, "pour", cache=False, bogus=1)
    with pytest.raises(ValueError, match="n_particles"):
        cup_scene(0)
    with pytest.raises(ValueError, match="friction"):
        cup_scene(10, friction=-1)


@pytest.mark.slow
def test_protocols_on_the_default_cup_scene(tmp_path):
    scene = cup_scene(5000)
    phi = {}
    for proto in ("pour", "compact", "vibrate", ("vibrate", "tap")):
        pk = prepare(scene, proto, cache=tmp_path)
        phi[proto if isinstance(proto, str) else "tap"] = packing_fraction(pk)
    assert phi["compact"] > phi["pour"]
    assert phi["vibrate"] > phi["pour"]
    assert phi["tap"] < phi["vibrate"]
