"""The engine against closed forms: collisions, restitution, rolling, conservation, history."""

import math

import numba
import numpy as np
import pytest

from simulators.dem import config as C
from simulators.dem import contact_law as law
from simulators.dem import cup_scene
from simulators.dem.detect import plane
from simulators.dem.engine import Simulation
from simulators.dem.protocols import _scene_sim

R = 1e-3
MAT = dict(C.TUNGSTEN, friction=0.5)
WALL = dict(C.ALUMINIUM, friction=0.5)
FLOOR = [plane("bottom", "bottom", (0, 0, 0), (0, 0, 1))]


def hertz_contact_time(Es, Rs, ms, v):
    """Duration of an undamped Hertz impact, 2.94 (m*²/(R* E*² v))^{1/5} (Johnson)."""
    K = 4 / 3 * Es * math.sqrt(Rs)
    # exact: t_c = 2.9432 (m*/K)^{2/5} v^{-1/5} · (5/4)^{2/5}
    return 2.9432 * (5 * ms / (4 * K)) ** 0.4 * v ** -0.2


def head_on(e, wall=False, v0=0.2, steps_per_contact=2000):
    m = MAT["density"] * 4 / 3 * math.pi * R**3
    if wall:
        Es = law.effective_young(MAT["young"], MAT["poisson"], WALL["young"], WALL["poisson"])
        tc = hertz_contact_time(Es, R, m, v0)
        x, v, walls = [[0, 0, R + 1e-7]], [[0, 0, -v0]], FLOOR
    else:
        Es = law.effective_young(MAT["young"], MAT["poisson"], MAT["young"], MAT["poisson"])
        tc = hertz_contact_time(Es, R / 2, m / 2, 2 * v0)
        x, v, walls = [[0, 0, 0], [2 * R + 1e-7, 0, 0]], [[v0, 0, 0], [-v0, 0, 0]], []
    damping = {"ratio": 0.0} if e == 1 else {"restitution": e}
    sim = Simulation(x, [R] * len(x), MAT, WALL, walls, gravity=(0, 0, 0), damping=damping,
                     velocities=v, dt=tc / steps_per_contact, sort=False)
    sim.run(int(1.5 * steps_per_contact + 1e-7 / (v0 * sim.dt) + 10))
    if wall:
        assert sim.x[0, 2] > R  # separated
        return sim.v[0, 2] / v0
    assert sim.x[1, 0] - sim.x[0, 0] > 2 * R
    return (sim.v[1, 0] - sim.v[0, 0]) / (2 * v0)


def test_undamped_collision_conserves_energy():
    for wall in (False, True):
        ratio = head_on(1.0, wall=wall)
        assert abs(ratio**2 - 1) < 1e-6


@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
@pytest.mark.parametrize("wall", [False, True])
def test_restitution_is_met(e, wall):
    got = head_on(e, wall=wall)
    assert got == pytest.approx(e, rel=0.01)
    # and independent of the impact speed (Tsuji form)
    assert head_on(e, wall=wall, v0=0.02) == pytest.approx(e, rel=0.01)


@pytest.mark.parametrize("mu", [0.5, 0.05])
def test_sphere_on_incline_rolls_or_slides(mu):
    th, g = math.radians(20), 9.81
    mat, wall = dict(MAT, friction=mu), dict(WALL, friction=mu)
    sim = Simulation([[0, 0, 2e-3 - 1.5e-8]], [2e-3], mat, wall, FLOOR,
                     gravity=(g * math.sin(th), 0, -g * math.cos(th)), damping={"restitution": 0.5})
    sim.run(20000)
    v1, t1 = sim.v[0, 0], sim.time
    sim.run(20000)
    a = (sim.v[0, 0] - v1) / (sim.time - t1)
    if mu > 2 / 7 * math.tan(th):
        assert a == pytest.approx(5 / 7 * g * math.sin(th), rel=1e-4)  # rolling without slip
    else:
        assert a == pytest.approx(g * (math.sin(th) - mu * math.cos(th)), rel=1e-4)  # sliding


def _oblique(skin=None, sort=False):
    x = [[0, 0, 0], [1.85 * R, 0.8 * R, 0.3 * R], [-0.6 * R, 2.3 * R, 0.1 * R]]
    v = [[0.1, 0, 0], [-0.1, 0.02, 0], [0.03, -0.12, 0.01]]
    w = [[0, 0, 30.0], [5, 0, 0], [0, -7, 2]]
    sim = Simulation(x, [R, 0.9 * R, 1.1 * R], MAT, WALL, [], gravity=(0, 0, 0),
                     damping={"restitution": 0.5}, velocities=v, angular_velocities=w, dt=1e-8,
                     skin=skin, sort=sort)
    return sim


def _momenta(sim):
    L = np.sum(np.cross(sim.x, sim.m[:, None] * sim.v), axis=0) + np.sum(sim.inertia[:, None] * sim.w, axis=0)
    return np.sum(sim.m[:, None] * sim.v, axis=0), L


def test_oblique_collisions_conserve_momenta():
    sim = _oblique()
    P0, L0 = _momenta(sim)
    sim.run(300000)
    P1, L1 = _momenta(sim)
    assert np.abs(sim.w - _oblique().w).max() > 1.0  # the grains did touch and spin changed
    np.testing.assert_allclose(P1, P0, atol=1e-12 * np.abs(P0).max())
    np.testing.assert_allclose(L1, L0, atol=1e-10 * np.abs(L0).max())


def test_history_survives_rebuilds_and_reordering():
    ref = _oblique(skin=2 * R)  # no rebuild needed
    ref.run(300000)
    assert ref.rebuilds == 0
    small = _oblique(skin=2e-6, sort=True)  # rebuilt during the contacts, grains re-sorted
    small.run(300000)
    assert small.rebuilds > 5
    back = np.argsort(small.order)
    np.testing.assert_allclose(small.x[back], ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(small.w[back], ref.w, rtol=1e-9, atol=1e-9)


def test_bad_input():
    with pytest.raises(ValueError, match="radii"):
        Simulation([[0, 0, 0]], [-1.0], MAT, WALL, [])
    with pytest.raises(ValueError, match="material"):
        Simulation([[0, 0, 0]], [1e-3], {"young": 1e9}, WALL, [])
    with pytest.raises(ValueError, match="restitution"):
        Simulation([[0, 0, 0]], [1e-3], MAT, WALL, [], damping={"restitution": 0.0})


def test_a_blown_up_run_raises():
    """A grain squeezed between two plates at 3 Rayleigh times a step (ω dt > 2): its
    oscillation grows every step and `run` raises (the kernel stops once a grain is 100
    diameters from its last neighbour-list build)."""
    plates = FLOOR + [plane("top", "side", (0, 0, 1.8 * R), (0, 0, -1))]
    sim = Simulation([[0, 0, 0.9 * R]], [R], MAT, WALL, plates, dt_fraction=3.0)
    with pytest.raises(FloatingPointError, match="unstable"):
        sim.run(2000)


def _run_on(threads, mode, nsteps=300):
    """A 1 300-grain cup (3 slabs of the parallel loop, `kernels.slab_size`, so that pairs
    cross slabs; rolling friction) poured 3 000 steps on one thread (the same start for every
    count), then `nsteps` steps of `mode` on `threads`: the state (positions, velocities,
    springs, forces, diagnostics, wall forces) and the number of rebuilds."""
    sim = _scene_sim(cup_scene(1300, seed=4, rolling_friction=0.02), 1e-3, 0.3, 0.0)
    sim.run(3000)                        # falling and landing: collisions, walls
    assert 2 < 1300 / sim.slab <= 3
    if mode == "fire":
        sim.start_fire()
    sim.threads = threads
    before = sim.rebuilds
    sim.run(nsteps)                      # few steps: threads wait at every barrier on a busy machine
    return ((sim.x.copy(), sim.v.copy(), sim.w.copy(), sim.hist.copy(), sim.whist.copy(),
             sim.fout.copy(), sim.diag.copy(), sim.wf_sum.copy()), sim.rebuilds - before)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 3,
                    reason="numba's pool has fewer than 3 threads (tests/conftest.py sets 3)")
@pytest.mark.parametrize("mode", ["dynamics", "fire"])
def test_parallel_loop_is_the_same_bit_for_bit_on_2_and_3_threads(mode):
    """The parallel (slab) loop on two threads and on three: the same state bit for bit
    (every grain sums its forces in the same order, global sums go block by block:
    `kernels.run_steps`), through collisions, rebuilds, walls, rolling friction and FIRE."""
    (a, na), (b, nb) = _run_on(2, mode), _run_on(3, mode)
    assert na == nb > 0
    for p, q in zip(a, b, strict=True):
        np.testing.assert_array_equal(p, q)


# one thread against two over 300 steps, measured with the slab loop: in dynamics the state
# is the same bit for bit (within a slab the single pass's order is kept) and only the kinetic
# energy, a global sum taken block by block, differs: 6.5e-16 of itself; under FIRE, whose
# global norms mix every grain's round-off into each velocity, the largest difference relative
# to each array's largest entry is 2.3e-12 (forces). (numba-5's two-phase loop: 5.4e-15 and
# 1.1e-12.)
ROUNDOFF = {"dynamics": 5e-15, "fire": 1e-11}


@pytest.mark.parametrize("mode", ["dynamics", "fire"])
def test_single_pass_and_parallel_loop_agree_to_roundoff(mode):
    """One thread (the single-pass loop) and two (the slab loop) from a common start, the same
    contact laws and integration: in dynamics the state is the same bit for bit and the
    kinetic energy, summed in another order, agrees to round-off; under FIRE everything agrees
    to round-off (`ROUNDOFF`); neither is identical throughout (two loops ran)."""
    (a, na), (b, nb) = _run_on(1, mode), _run_on(2, mode)
    assert na == nb > 0
    if mode == "dynamics":
        for k, (p, q) in enumerate(zip(a, b, strict=True)):
            if k != 6:                   # positions, velocities, springs, forces, wall forces
                np.testing.assert_array_equal(p, q)
        rel = np.abs(a[6] - b[6]) / np.maximum(np.abs(a[6]), 1e-300)  # the diagnostics
        assert 0.0 < rel.max() < ROUNDOFF[mode], rel
        return
    rel = [np.max(np.abs(p - q)) / max(np.max(np.abs(p)), 1e-300) for p, q in zip(a, b, strict=True)]
    assert 0.0 < max(rel) < ROUNDOFF[mode], rel


def test_a_packing_handed_over_mid_run_continues_the_run():
    """A state handed over mid-pour (`to_packing`, then `from_packing(motion=True)`, as
    `lammps.relax_read_back` takes a LAMMPS state) continues the run: grains in flight, their
    velocities (half a step behind the positions, `velocity_lag_steps`) and spins carried
    over, follow the same paths (measured: bit for bit); restarted at rest (`motion=False`,
    the default for static packings) they do not (0.12 r apart after 300 steps). (Grains in
    contact follow to ~1e-2 r over 500 steps: the packing's springs are capped at the
    elastic normal force, the step's at the damped one.)"""
    sc = cup_scene(80, seed=1)
    sim = _scene_sim(sc, 1e-3, 0.3, 0.0)
    sim.run(100)                             # all still falling, none in contact
    pk = sim.to_packing(geometry=dict(sc.geometry))
    assert len(pk.contacts) == 0 and len(pk.wall_contacts) == 0
    assert pk.provenance["velocity_lag_steps"] == 0.5 and np.abs(pk.velocities).max() > 0.05
    kw = dict(dt=sim.dt, damping={"restitution": 0.3})
    moved = Simulation.from_packing(pk, motion=True, **kw)
    rest = Simulation.from_packing(pk, **kw)
    for s in (sim, moved, rest):
        s.run(300)
    x = sim.to_packing(geometry=dict(sc.geometry)).positions
    r = float(sc.radii.mean())
    assert np.abs(moved.to_packing(geometry=dict(sc.geometry)).positions - x).max() < 1e-12 * r
    assert np.abs(rest.to_packing(geometry=dict(sc.geometry)).positions - x).max() > 0.01 * r
