"""Settled columns: wall forces carry the weight; Janssen: frictional walls carry a share.

A frictionless column (μ = 0) behaves like a liquid: its free surface sloshes for a long time
(only the normal contact damping acts), so its weight balance is checked loosely only.
"""

import numpy as np
import pytest

from simulators.dem import box_scene, cup_scene
from simulators.dem import protocols as P
from simulators.dem.diagnostics import diagnostics


def _prepared(mu):
    scene = cup_scene(300, friction=mu, seed=0)
    sim = P._scene_sim(scene, 1e-3, 0.3, 0.0)
    P.pour(sim, scene)
    P.relax(sim, scene)
    return scene, sim


@pytest.fixture(scope="module")
def rough():
    return _prepared(0.5)


@pytest.fixture(scope="module")
def smooth():
    return _prepared(0.0)


def test_settled_column_wall_forces_equal_the_weight(rough):
    """The packing `relax` hands over is static (`simulators.dem.static`): over the next
    20 000 steps the walls carry its weight to 1e-3, and its elastic forces balance it."""
    scene, sim = rough
    W = float(np.sum(sim.m) * 9.81)
    sim.reset_wall_average()
    sim.run(20000)
    total = sum(f[2] for f in sim.mean_wall_force().values())
    assert -total == pytest.approx(W, rel=1e-3)
    # the static packing handed over (elastic forces only, one instant) balances too
    d = diagnostics(sim.to_packing(geometry=scene.geometry))
    assert abs(d["force_balance"]) < 1e-3


def test_janssen_side_walls_carry_weight_only_with_friction(rough, smooth):
    d = diagnostics(rough[1].to_packing(geometry=rough[0].geometry))
    assert d["side_share"] > 0.08  # substantial (Janssen)
    d0 = diagnostics(smooth[1].to_packing(geometry=smooth[0].geometry))
    assert abs(d0["side_share"]) < 1e-9  # frictionless walls carry no weight
    assert abs(d0["force_balance"]) < 0.2
    assert d0["packing_fraction"] > d["packing_fraction"]  # frictionless grains pack denser


def test_box_scene_is_a_box():
    sc = box_scene(100, friction=0.2)
    assert sc.geometry["kind"] == "box" and len(sc.walls) == 5
    assert {w["kind"] for w in sc.walls} == {"bottom", "side"}
    lx = sc.geometry["lx"]
    # default width: the grains fill the box about as high as it is wide at φ ≈ 0.6
    assert lx**3 * 0.6 == pytest.approx(100 * 4 / 3 * np.pi * 150e-6**3, rel=1e-9)
