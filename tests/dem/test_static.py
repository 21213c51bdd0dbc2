"""The static criterion (`simulators.dem.static`) on packings whose statics is known by hand.

Expected numbers are textbook ones, written out here: the Hertz overlap of a sphere of weight
m g on a plane, δ = (3 m g / (4 E* √r))^(2/3) with 1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂; a
grain without a contact has a net force equal to its weight; a Mindlin spring stretched by a
tangential slip s carries k_t s, k_t = 8 G* √(R* δ), 1/G* = (2 − ν₁)/G₁ + (2 − ν₂)/G₂.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from committed import committed_packing

from simulators.dem.detect import box_walls
from simulators.dem.engine import Simulation
from simulators.dem.protocols import _scale_load, stiffen_exact
from simulators.dem.response import linear_response
from simulators.dem.static import (
    NotStaticError,
    _fall_alone,
    _lever_arms,
    _load_coupling,
    _move_grain,
    _net_loads,
    _restore,
    _save,
    balance_grains,
    fire_relax,
    make_static,
    static_report,
    tangent_stiffness,
)

E, NU, RHO, R = 4.11e9, 0.28, 19300.0, 1e-3
WALL = {"young": 7e9, "poisson": 0.33, "friction": 0.5}
MAT = {"young": E, "poisson": NU, "density": RHO, "friction": 0.5}
M = RHO * 4 / 3 * math.pi * R**3
E_W = 1 / ((1 - NU**2) / E + (1 - WALL["poisson"] ** 2) / WALL["young"])
DELTA = (3 * M * 9.81 / (4 * E_W * math.sqrt(R))) ** (2 / 3)


def _floor_grains(heights):
    """Grains 3 radii apart on the floor of a 12 × 3 mm box, centres at `heights`."""
    x = np.array([[1.5e-3 + 3e-3 * k, 1.5e-3, h] for k, h in enumerate(heights)])
    sim = Simulation(x, R, MAT, WALL, box_walls(12e-3, 3e-3), sort=False)
    return sim.to_packing(geometry={"kind": "box", "lx": 12e-3, "ly": 3e-3})


def test_report_of_grains_at_the_hertz_overlap():
    pk = _floor_grains([R - DELTA] * 3)
    rep = static_report(pk)
    assert rep["force"] < 1e-9 and rep["torque"] < 1e-9
    assert rep["static"] and rep["lonely"] == 0 and rep["kinetic"] == 0.0


def test_report_names_a_grain_without_contact():
    pk = _floor_grains([R - DELTA, R - DELTA, 3 * R])
    rep = static_report(pk)
    assert rep["lonely"] == 1
    assert rep["lonely_fraction"] == pytest.approx(1 / 3, rel=1e-12)
    assert rep["force"] == pytest.approx(1.0, rel=1e-12)      # its net force is its weight
    assert set(rep["missed"]) == {"force", "lonely_fraction"} and not rep["static"]


def test_make_static_settles_grains_onto_the_floor():
    """Off-balance grains and one in the air end at the Hertz overlap, M̃(1 Hz) = M₀."""
    pk = _floor_grains([R - 3 * DELTA, R - 0.2 * DELTA, 1.3 * R])
    st = make_static(pk, strict=True)
    rep = st.provenance["static"]
    assert rep["static"] and rep["force"] <= 1e-5
    ov = st.wall_contacts.overlaps
    assert len(ov) == 3 and np.all(np.abs(ov / DELTA - 1) < 1e-4)   # δ ∝ F^(2/3): 1e-5 → 7e-6
    m1 = linear_response(st).direct([2 * math.pi * 1.0])["total"][0]
    assert abs(m1 / st.total_mass - 1) < 1e-6


def test_make_static_raises_naming_the_number():
    pk = _floor_grains([R - DELTA, R - DELTA, 2 * R])
    with pytest.raises(NotStaticError, match="force"):
        make_static(pk, strict=True, max_steps=10, rounds=1)


def test_displace_advances_the_mindlin_spring_by_the_slip():
    """A grain on the floor slid by s: the wall's tangential force is −k_t s (Mindlin)."""
    pk = _floor_grains([R - DELTA])
    sim = Simulation.from_packing(pk)
    s = 1e-3 * DELTA
    du = np.array([[s, 0.0, 0.0]])
    F, T = sim.displace(du, np.zeros((1, 3)))
    G = E / (2 * (1 + NU))
    G_w = WALL["young"] / (2 * (1 + WALL["poisson"]))
    G_star = 1 / ((2 - NU) / G + (2 - WALL["poisson"]) / G_w)
    kt = 8 * G_star * math.sqrt(R * DELTA)
    assert F[0, 0] == pytest.approx(-kt * s, rel=1e-6)
    assert F[0, 2] == pytest.approx(0.0, abs=1e-9 * M * 9.81)
    # its torque about the centre, applied r − δ/2 below it: (−a ẑ) × (−k_t s x̂) = a k_t s ŷ
    assert T[0, 1] == pytest.approx((R - DELTA / 2) * kt * s, rel=1e-6)


def test_tangent_carries_the_load_coupling_of_the_mindlin_force():
    """A grain on the floor whose Mindlin spring ξ carries F_t = −k_t ξ, pressed down by
    1e-3 δ: k_t = 8G*√(rδ) grows by ½ 1e-3, so F_t by F_t/(2δ) × 1e-3 δ (by hand). The engine
    (`Simulation.displace`) and Newton's tangent (`tangent_stiffness`, −K Δq) both give it;
    the linear response's K⁰ alone has no coupling of a vertical move to a horizontal force."""
    pk = _floor_grains([R - DELTA])
    sim = Simulation.from_packing(pk)
    sim.whist[0, sim.walls.index(next(w for w in sim.walls if w["name"] == "bottom"))] = \
        (1e-2 * DELTA, 0.0, 0.0)
    F0, T0 = sim.static_forces()
    inner = sim.to_packing(original_order=False)
    K, lr = tangent_stiffness(inner)
    dz = -1e-3 * DELTA
    F1, _ = sim.displace(np.array([[0.0, 0.0, dz]]), np.zeros((1, 3)))
    by_hand = F0[0, 0] * 0.5e-3
    assert F1[0, 0] - F0[0, 0] == pytest.approx(by_hand, rel=2e-3)   # √(1 + ε) − 1 = ε/2 − ε²/8
    dq = np.zeros(6)
    dq[2] = dz
    predicted = -(K @ dq[lr.active])
    x_row = list(lr.active).index(0)
    assert predicted[x_row] == pytest.approx(by_hand, rel=1e-9)
    C = _load_coupling(inner).tocsr()[lr.active][:, lr.active]
    assert abs(-((K - C) @ dq[lr.active])[x_row]) < 1e-9 * abs(by_hand)


def test_stable_step_bounds_the_contact_frequencies():
    """A grain resting on the floor: normal ω² = k_n/m, k_n = 2E*√(rδ); tangential with
    rolling ω² = k_t (1/m + r²/I) = 3.5 k_t/m, k_t = 8G*√(rδ). The step is at most 1/ω_max
    and, the bound being twice the largest row sum, not below 0.5/ω_max."""
    pk = _floor_grains([R - DELTA])
    sim = Simulation.from_packing(pk)
    G = E / (2 * (1 + NU))
    G_w = WALL["young"] / (2 * (1 + WALL["poisson"]))
    G_star = 1 / ((2 - NU) / G + (2 - WALL["poisson"]) / G_w)
    a = math.sqrt(R * DELTA)
    w_max = math.sqrt(max(2 * E_W * a, 3.5 * 8 * G_star * a) / M)
    dt = sim.stable_step()
    assert 0.5 / w_max <= dt <= 1.0 / w_max


def test_scaled_load_keeps_the_grain_at_rest():
    """Hertz–Mindlin is homogeneous (`protocols._scale_load`): a grain at rest on the floor
    under g at E, its Mindlin spring carrying F_t, is at rest under 0.05 g at 10 E once its
    overlap and spring are both scaled by s = (0.05/10)^(2/3): F_n = 0.05 m g, F_t × 0.05."""
    pk = _floor_grains([R - DELTA])
    sim = Simulation.from_packing(pk)
    q = sim.walls.index(next(w for w in sim.walls if w["name"] == "bottom"))
    xi = 1e-2 * DELTA
    sim.whist[0, q] = (xi, 0.0, 0.0)
    F0, _ = sim.static_forces()
    _scale_load(sim, 0.05 * sim.gravity, 10.0)
    s = (0.05 / 10) ** (2 / 3)
    sim.x[0, 2] = R - s * DELTA
    F1, _ = sim.static_forces()
    fn0 = F0[0, 2] + M * 9.81                      # the floor's normal force before
    assert fn0 == pytest.approx(M * 9.81, rel=1e-9)
    assert F1[0, 2] + 0.05 * M * 9.81 == pytest.approx(0.05 * fn0, rel=1e-9)
    assert F1[0, 0] == pytest.approx(0.05 * F0[0, 0], rel=1e-9)
    assert abs(F0[0, 0]) > 1e-3 * M * 9.81


def test_density_scaling_keeps_the_statics_and_the_step():
    """Density scaling (`fire_relax`): grain k's row of the contact-rate bound is divided by
    its mass factor f_k, so f_k = rate_k / max rate leaves the bound (and the step) unchanged,
    while the static forces (weight m g with the true mass) do not depend on f at all."""
    pk = _floor_grains([R - DELTA, R - 0.25 * DELTA, R + 0.5 * R])  # loaded, light, airborne
    sim = Simulation.from_packing(pk)
    rate = sim.contact_rates()
    assert rate.max() == pytest.approx(sim.stable_step() ** -2, rel=1e-12)
    assert rate[2] == 0.0 and 0 < rate[1] < rate[0]
    F0, T0 = sim.static_forces()
    f = np.array([1.0, rate[1] / rate[0], 1.0])
    sim.scale_masses(f)
    np.testing.assert_allclose(sim.inv_m * sim.m, 1 / f, rtol=1e-12)
    F1, T1 = sim.static_forces()
    np.testing.assert_array_equal(F1, F0)
    np.testing.assert_array_equal(T1, T0)
    sim.scale_masses(None)
    np.testing.assert_allclose(sim.inv_m * sim.m, 1.0, rtol=1e-12)


def test_a_blown_up_scaled_chunk_is_redone_at_the_true_masses(monkeypatch):
    """A chunk of the density-scaled minimisation that blows up (`Simulation.run` raises
    FloatingPointError) is undone, positions and velocities as before it, and the
    minimisation goes on at the true masses (`fire_relax`)."""
    pk = _floor_grains([R - 3 * DELTA, R - 0.2 * DELTA, 1.3 * R])
    sim = Simulation.from_packing(pk)
    run = Simulation.run
    masses, before = [], []

    def flaky(self, nsteps, **kw):
        masses.append(self.inv_m * self.m)
        before.append(self.x.copy())
        if len(masses) == 2:
            self.x += 1.0                      # the blown-up chunk, half done
            raise FloatingPointError("blown up")
        return run(self, nsteps, **kw)

    monkeypatch.setattr(Simulation, "run", flaky)
    fire_relax(sim, tol=1e-5, max_steps=1500, chunk=500, method="local")
    assert len(masses) >= 3
    assert np.max(masses[1]) > 1.0              # scaled: the light grain × f < 1
    np.testing.assert_array_equal(before[2], before[1])     # the chunk undone
    np.testing.assert_allclose(masses[2], 1.0, rtol=1e-12)  # then the true masses
    assert np.all(sim.x[:, 2] < 2 * R)


def test_exact_stiffening_of_a_stack():
    """Two grains stacked on the floor at moduli × 1e-3, at their Hertz overlaps (floor: 2 m g
    at E*_wall; pair: m g at E*/… with R* = r/2), are stiffened by `stiffen_exact` to the
    Hertz overlaps at the true moduli, δ ∝ E^{-2/3}: both grains at rest again."""
    soft = 1e-3
    e_pair = 1 / (2 * (1 - NU**2) / E)

    def hertz(force, e_star, r_star):
        return (3 * force / (4 * e_star * math.sqrt(r_star))) ** (2 / 3)

    def heights(scale):
        d_floor = hertz(2 * M * 9.81, scale * E_W, R)
        d_pair = hertz(M * 9.81, scale * e_pair, R / 2)
        return R - d_floor, 3 * R - d_floor - d_pair

    x = np.array([[1.5e-3, 1.5e-3, h] for h in heights(soft)])
    sim = Simulation(x, R, MAT, WALL, box_walls(12e-3, 3e-3), sort=False, stiffness_scale=soft)
    F, _ = sim.static_forces()
    assert np.max(np.abs(F)) < 1e-9 * M * 9.81
    stiffen_exact(sim, 1.0)
    assert sim.stiffness_scale == 1.0
    np.testing.assert_allclose(sim.x[:, 2], heights(1.0), rtol=0, atol=1e-6 * DELTA)
    F, _ = sim.static_forces()
    assert np.max(np.abs(F)) < 1e-5 * M * 9.81


def test_a_rejected_step_does_not_reach_the_saved_state():
    # Newton's backtracking saves the engine's arrays, tries a step (the engine moves them in
    # place), restores, tries a smaller one, restores again: every restore must give back the
    # state saved, however many in-place moves came between (the bug: the second restore gave
    # the first rejected step back)
    sim = SimpleNamespace(**{k: np.arange(6.0).reshape(2, 3) for k in
                             ("x", "x0", "off", "nbr", "hist", "whist")})
    original = sim.x.copy()
    state = _save(sim)
    for step in (1.0, 0.5, 0.25):
        sim.x += step
        _restore(sim, state)
        np.testing.assert_array_equal(sim.x, original)


def _two_contact_grains(sim):
    """The packing in the simulation's order and its grains on two contacts, neither sliding."""
    pk = sim.to_packing(original_order=False)
    n = len(sim.r)
    pc, wc = pk.contacts, pk.wall_contacts
    z = np.bincount(pc.pairs.ravel(), minlength=n) + np.bincount(wc.particle, minlength=n)
    sliding = np.zeros(n, bool)
    sliding[pc.pairs[pc.sliding].ravel()] = True
    sliding[wc.particle[wc.sliding]] = True
    return pk, np.flatnonzero((z == 2) & ~sliding)


def _springs_of(pk, g):
    """Mindlin springs of grain g's contacts, keyed by the other body."""
    pc, wc = pk.contacts, pk.wall_contacts
    out = {("p", int(a if b == g else b)): pc.tangential_spring[k]
           for k, (a, b) in enumerate(pc.pairs) if g in (a, b)}
    out.update({("w", int(wc.wall[k])): wc.tangential_spring[k]
                for k in np.flatnonzero(wc.particle == g)})
    return out


def test_a_roll_about_the_line_through_two_contacts_moves_neither_contact_point():
    """u = φ ê × (x − c₁), θ = φ ê with ê along c₂ − c₁: both contact points of the grain stay
    where they are, so its Mindlin springs change only at second order in φ; a turn by the same
    angle about the perpendicular axis n₁ × ê slides them by ≈ a φ."""
    sim = Simulation.from_packing(committed_packing("cup500"), damping={"restitution": 0.5})
    pk, two = _two_contact_grains(sim)
    assert len(two) >= 3
    phi = 1e-6
    for g in two[:3]:
        arms = _lever_arms(pk, g)
        e = (arms[1] - arms[0]) / np.linalg.norm(arms[1] - arms[0])
        before = _springs_of(pk, g)
        state = _save(sim)
        _move_grain(sim, g, phi * np.cross(e, -arms[0]), phi * e)
        rolled = _springs_of(sim.to_packing(original_order=False), g)
        _restore(sim, state)
        axis = np.cross(arms[0], e) / np.linalg.norm(np.cross(arms[0], e))
        _move_grain(sim, g, np.zeros(3), phi * axis)
        turned = _springs_of(sim.to_packing(original_order=False), g)
        _restore(sim, state)
        sim.static_forces()
        d_roll = max(np.linalg.norm(rolled[k] - before[k]) for k in before)
        d_turn = max(np.linalg.norm(turned[k] - before[k]) for k in before)
        a = float(np.linalg.norm(arms[0]))
        assert d_turn == pytest.approx(a * phi, rel=0.5)
        assert d_roll < 1e-4 * d_turn


def test_balance_grains_moves_only_the_grains_off_balance():
    """Three two-contact grains of the static committed cup rolled off balance (their
    residual, and their neighbours', 2e-5–1.3e-4 of a weight): `balance_grains` brings each
    rolled grain below the 1e-5 asked (measured ≤ 1.1e-6), lowers the largest residual, and
    moves no grain that was in balance."""
    sim = Simulation.from_packing(committed_packing("cup500"), damping={"restitution": 0.5})
    for mat in (sim.material, sim.wall_material):
        mat["rolling_friction"] = 0.0
    pk, two = _two_contact_grains(sim)
    w = sim.m * 9.81

    def residual():
        F, T = sim.static_forces()
        return np.maximum(np.linalg.norm(F, axis=1) / w, np.linalg.norm(T, axis=1) / (w * sim.r))

    for g in two[:3]:
        arms = _lever_arms(pk, g)
        e = (arms[1] - arms[0]) / np.linalg.norm(arms[1] - arms[0])
        _move_grain(sim, g, 1e-4 * np.cross(e, -arms[0]), 1e-4 * e)
    off = residual()
    bad = np.flatnonzero(off > 1e-5)
    assert set(two[:3]) & set(bad)
    x0 = sim.x.copy()
    assert balance_grains(sim, 1e-5) >= 3
    after = residual()
    rolled = np.intersect1d(bad, two[:3])
    assert np.all(after[rolled] < 1e-5)
    assert after.max() < 0.7 * off.max()
    still = np.setdiff1d(np.arange(len(sim.r)), bad)
    np.testing.assert_array_equal(sim.x[still], x0[still])


def _perched_pair(tilt=0.05):
    """A grain on top of another resting on the floor, `tilt` rad off the vertical, at the
    Hertz overlap of its weight's normal part: (simulation, initial positions)."""
    e_gg = E / (2 * (1 - NU**2))
    d_gg = (3 * M * 9.81 * math.cos(tilt) / (4 * e_gg * math.sqrt(R / 2))) ** (2 / 3)
    up = (2 * R - d_gg) * np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    x = np.array([[5e-3, 1.5e-3, R - DELTA], [5e-3, 1.5e-3, R - DELTA] + up])
    sim = Simulation(x, R, MAT, WALL, box_walls(12e-3, 3e-3), sort=False,
                     damping={"restitution": 0.5})
    return sim, x


def test_a_grain_off_its_perch_falls_alone_to_the_floor():
    """A grain on top of another (which rests on the floor), 0.1 r off the vertical: an
    unstable perch, left only by gravity's lever. `_fall_alone` lets it fall with the lower
    grain held: it comes to rest on the floor at the Hertz overlap of its weight, δ (module
    docstring), and the packing it is put back into sees it balanced (its springs carried
    over), the held grain not moved."""
    sim, x = _perched_pair()
    w = M * 9.81
    F, _ = sim.static_forces()
    assert np.linalg.norm(F[1]) < 0.1 * w          # perched: nearly balanced, not stable
    assert _fall_alone(sim, 1, 1e-5)
    np.testing.assert_array_equal(sim.x[0], x[0])
    # at rest below 1e-5 of its weight: its overlap within (2/3) × 1e-5 of δ (Hertz, F ∝ δ^1.5)
    assert sim.x[1, 2] == pytest.approx(R - DELTA, abs=1e-5 * DELTA)
    assert abs(sim.x[1, 0] - x[0, 0]) > 1.9 * R     # beside the lower grain, not on it
    F, T = sim.static_forces()
    assert np.linalg.norm(F[1]) < 1e-5 * w and np.linalg.norm(T[1]) < 1e-5 * w * R


def _orbit_to_third_contact(pk, g):
    """Where grain g of `pk`, on two contacts, first touches a third grain when it turns about
    the line through its two contact points (neither contact point moves) in the sense its
    residual load drives it: (travel / r, that grain). Geometry alone, from the stored
    contacts and the net load (stored contact forces + weight)."""
    pc = pk.contacts
    mine = np.flatnonzero((pc.pairs == g).any(axis=1))
    assert len(mine) == 2 and not (pk.wall_contacts.particle == g).any()
    x, r = pk.positions[g], pk.radii[g]
    points = x + np.array(_lever_arms(pk, g))
    e = (points[1] - points[0]) / np.linalg.norm(points[1] - points[0])
    F, T = _net_loads(pk)
    v = x - points[0]
    drive = np.sign(F[g] @ np.cross(e, v) + T[g] @ e)   # virtual work of the turn
    others = np.setdiff1d(np.arange(len(pk)), np.concatenate([[g], pc.pairs[mine].ravel()]))
    for phi in np.linspace(0.0, 0.5, 20001)[1:]:
        c, s_ = math.cos(drive * phi), math.sin(drive * phi)
        xp = points[0] + v * c + np.cross(e, v) * s_ + e * (e @ v) * (1 - c)
        gap = np.linalg.norm(pk.positions[others] - xp, axis=1) - pk.radii[others] - r
        if gap.min() <= 0:
            return np.linalg.norm(xp - x) / r, int(others[np.argmin(gap)])
    raise AssertionError("no third grain within half a turn")


def test_a_pinched_grain_orbits_alone_to_a_third_contact():
    """A grain pinched between a neighbour above and one below (≈ 25 weights each), off
    balance by 6.8e-4 of m g r about the near-vertical line through its two contact points: a
    mechanism gravity does not restore (tests/data/make_pinched_grain.py, from a poured
    5 000-grain cup). Held neighbours give it nothing to lean on until it meets a third grain,
    which geometry alone finds 0.080 r along its orbit. `_fall_alone` takes it there and to
    rest (measured: 0.0836 r, residual 9e-8, on three contacts); with numba-8's cap of 40 k
    steps it moved 0.004 r and was left 6.7e-4 off balance."""
    pk = committed_packing("pinched_grain")
    travel, third = _orbit_to_third_contact(pk, 0)
    assert 0.05 < travel < 0.12
    sim = Simulation.from_packing(pk)
    sim.material["rolling_friction"] = sim.wall_material["rolling_friction"] = 0.0
    inv = np.argsort(sim.order)
    g = int(inv[0])
    x0 = sim.x[g].copy()
    w = sim.m[g] * 9.81

    def residual():
        F, T = sim.static_forces()
        return max(np.linalg.norm(F[g]) / w, np.linalg.norm(T[g]) / (w * sim.r[g]))

    assert residual() > 5e-4
    assert _fall_alone(sim, g, 5e-5)
    assert residual() < 5e-5
    assert np.linalg.norm(sim.x[g] - x0) / sim.r[g] == pytest.approx(travel, rel=0.1)
    pairs = sim.to_packing(original_order=False).contacts.pairs
    touching = set(pairs[(pairs == g).any(axis=1)].ravel()) - {g}
    assert len(touching) == 3 and int(inv[third]) in touching


def test_a_grain_that_would_fall_out_of_reach_is_left_where_it_was():
    """The perch above, but `reach` half a diameter: the grain comes to rest beside the lower
    one, 1.4 diameters from where it sat (passing 2 on its way), so `_fall_alone` stops once
    it is twice its reach away and refuses the move (it would put the grain among neighbours
    it did not simulate): False, and every grain where it was."""
    sim, x = _perched_pair()
    before = sim.x.copy()
    assert not _fall_alone(sim, 1, 1e-5, reach=0.5)
    np.testing.assert_array_equal(sim.x, before)
