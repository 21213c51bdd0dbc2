"""LAMMPS: the data reader (hand-made file, the bench), the engine's input (this engine's
contact law written for LAMMPS), a committed LAMMPS run read back with its contact network,
and LAMMPS itself on the law and end to end when ``lmp`` is installed."""

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from simulators.dem import box_scene, cup_scene, prepare, read_lammps_data
from simulators.dem import contact_law as law
from simulators.dem.config import bench_dir
from simulators.dem.lammps import (
    LammpsEngine,
    contact_summary,
    crossing_time,
    initial_data,
    lammps_input,
    lammps_restitution,
    read_lammps_atoms,
    read_lammps_dump,
    relax_read_back,
)
from simulators.dem.protocols import _scene_sim
from simulators.dem.response import linear_response

ROOT = Path(__file__).resolve().parents[2]
BENCH = bench_dir()
needs_bench = pytest.mark.skipif(
    not (BENCH / "settled_n5k.data").is_file(),
    reason=f"LAMMPS bench packings not found in {BENCH} (set SHAKER_DAQ_BENCH)")
LMP = shutil.which("lmp")
needs_lmp = pytest.mark.skipif(LMP is None, reason="LAMMPS (lmp) is not installed")
# a LAMMPS 2021 run of lammps_input(cup_scene(300), **FIXTURE_SCHEDULE) on one rank
# (tests/data/lammps_cup300/in.prepare): the input and the dumps read back
FIXTURE_SCHEDULE = dict(soft=1e-4, stiffen=(1e-3, 1e-2, 0.1, 1.0), ramp_crossings=20, settle_crossings=100)
FIXTURE = ROOT / "tests" / "data" / "lammps_cup300"
# LAMMPS stiffening by dynamics (`lammps_input`'s ``stiffen``; by default it pours only)
STIFFEN = (1e-2, 1e-1, 1.0)
# a LAMMPS 2021 run of lammps_input(cup_scene(300)) on one rank, the default: poured and
# settled at moduli × 1e-3, this engine's relax to follow (`LammpsEngine(1).run`, 2 s)
POUR = ROOT / "tests" / "data" / "lammps_cup300_pour"

DATA = """LAMMPS data file (hand made)

3 atoms
1 atom types

0 0.01 xlo xhi
0 0.01 ylo yhi
0 0.01 zlo zhi

Atoms # sphere

2 1 0.002 8000 0.00399 0.005 0.0009 0 0 0
1 1 0.002 8000 0.002 0.005 0.0009 0 0 0
3 1 0.002 8000 0.0095 0.005 0.005 0 0 0

Velocities

1 0.1 0 0 0 0 1
2 0 0 0 0 0 0
3 0 0 0 0 0 0
"""


@pytest.fixture
def small(tmp_path):
    p = tmp_path / "three.data"
    p.write_text(DATA)
    return p


def test_small_file_contacts_and_forces(small):
    E, nu = 2e11, 0.3
    pk = read_lammps_data(small, material={"young": E, "poisson": nu, "friction": 0.4})
    assert len(pk) == 3
    # sorted by id: grain 0 at x = 2 mm, grain 1 at 3.99 mm: overlap 2 mm − 1.99 mm = 10 µm
    assert len(pk.contacts) == 1
    assert tuple(pk.contacts.pairs[0]) == (0, 1)
    np.testing.assert_allclose(pk.contacts.normals[0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pk.contacts.overlaps[0], 1e-5, rtol=1e-9)
    Es = 1 / (2 * (1 - nu**2) / E)
    Rs = 0.5e-3
    np.testing.assert_allclose(pk.contacts.normal_force[0], 4 / 3 * Es * math.sqrt(Rs * 1e-5) * 1e-5,
                               rtol=1e-12)
    # walls: grains 0 and 1 touch the floor (z = 0.9 mm, r = 1 mm: 0.1 mm overlap);
    # grain 2 touches x_hi (x = 9.5 mm, 0.5 mm overlap)
    wc = pk.wall_contacts
    names = [pk.wall_names[w] for w in wc.wall]
    got = sorted(zip(wc.particle.tolist(), names, strict=True))
    assert got == [(0, "bottom"), (1, "bottom"), (2, "x_hi")]
    k = names.index("x_hi")
    np.testing.assert_allclose(wc.normals[k], [-1, 0, 0])
    np.testing.assert_allclose(wc.overlaps[k], 5e-4, rtol=1e-9)
    Esw = 1 / (2 * (1 - nu**2) / E)  # wall material defaults to the grains'
    np.testing.assert_allclose(wc.normal_force[k], 4 / 3 * Esw * math.sqrt(1e-3 * 5e-4) * 5e-4,
                               rtol=1e-12)
    assert pk.wall_kinds["bottom"] == "bottom" and pk.wall_kinds["x_hi"] == "side"
    # force on the floor points down, on x_hi along +x
    wf = pk.wall_forces(by="wall")
    assert wf["bottom"][2] < 0 and wf["x_hi"][0] > 0
    np.testing.assert_allclose(pk.masses, 8000 * 4 / 3 * math.pi * 1e-9, rtol=1e-12)
    np.testing.assert_allclose(pk.inertia, 0.4 * pk.masses * 1e-6, rtol=1e-12)
    atoms = read_lammps_atoms(small)
    np.testing.assert_allclose(atoms["v"][0], [0.1, 0, 0])
    np.testing.assert_allclose(atoms["omega"][0], [0, 0, 1])


def test_save_load_roundtrip(small, tmp_path):
    pk = read_lammps_data(small)
    pk.save(tmp_path / "p.h5")
    back = type(pk).load(tmp_path / "p.h5")
    np.testing.assert_array_equal(back.positions, pk.positions)
    np.testing.assert_array_equal(back.contacts.normal_force, pk.contacts.normal_force)
    assert back.wall_names == pk.wall_names


def test_bad_input(tmp_path):
    with pytest.raises(ValueError, match="path"):
        read_lammps_data(tmp_path / "missing.data")
    bad = tmp_path / "bad.data"
    bad.write_text("nothing here\n")
    with pytest.raises(ValueError):
        read_lammps_data(bad)


@needs_bench
def test_bench_packing():
    pk = read_lammps_data(BENCH / "settled_n5k.data")
    assert len(pk) == 5000
    np.testing.assert_allclose(pk.total_mass, 5000 * 19300 * 4 / 3 * math.pi * 1.5e-4**3, rtol=1e-12)
    # a settled pack: a few contacts per grain, overlaps tiny against the diameter
    z = 2 * len(pk.contacts) / len(pk)
    assert 2 < z < 7
    assert pk.contacts.overlaps.max() < 1e-3 * 3e-4
    assert set(pk.wall_kinds.values()) == {"bottom", "side"}
    # the floor is pushed down; no wall pulls
    assert pk.wall_forces()["bottom"][2] < 0
    assert np.all(pk.wall_contacts.normal_force > 0)


# ------------------------------------------------------------------ the engine's LAMMPS input
def _after(line, word, k=1):
    """The k numbers following `word` in a LAMMPS command line."""
    w = line.split()
    i = w.index(word)
    return [float(v) for v in w[i + 1:i + 1 + k]]


def _tsuji_ratio(e):
    """LAMMPS' damping tsuji: α(e) (pair_granular.cpp), as a ratio β of η = β√(m* k_n)."""
    a = (1.2728 - 4.2783 * e + 11.087 * e**2 - 22.348 * e**3 + 27.467 * e**4 - 18.022 * e**5
         + 4.8218 * e**6)
    return a * math.sqrt(2 / 3)


def test_input_writes_this_engines_contact_law(tmp_path):
    sc = cup_scene(2000, seed=3)
    # by default LAMMPS pours and settles at the soft moduli, and this engine's relax follows
    plain = lammps_input(sc).splitlines()
    stages = re.findall(r'^print "STAGE (\S+) (\d+)"', "\n".join(plain), re.M)
    assert [s for s, _ in stages] == ["fall", "settle"]
    assert all(_after(ln, "hertz")[0] == pytest.approx(4 / 3 * 411e9 / (2 * (1 - 0.28**2)) * 1e-3,
                                                       rel=1e-9)
               for ln in plain if ln.startswith("pair_coeff"))
    assert plain[-1] == "run 0" and "write_data final.data" in plain
    # with `stiffen`, LAMMPS also stiffens by dynamics
    lines = lammps_input(sc, stiffen=STIFFEN).splitlines()
    E, nu, Ew, nuw = 411e9, 0.28, 70e9, 0.33  # tungsten grains, aluminium cup
    Es = E / (2 * (1 - nu**2))
    Gs = E / (4 * (2 - nu) * (1 + nu))
    Esw = 1 / ((1 - nu**2) / E + (1 - nuw**2) / Ew)
    Gsw = 1 / (2 * (2 - nu) * (1 + nu) / E + 2 * (2 - nuw) * (1 + nuw) / Ew)
    pair = [ln for ln in lines if ln.startswith("pair_coeff")]
    # the pour at Young's moduli × 1e-3, the last stage at the true ones: F = kn √(R*δ) δ
    assert _after(pair[0], "hertz")[0] == pytest.approx(4 / 3 * Es * 1e-3, rel=1e-9)
    kn, e_l = _after(pair[-1], "hertz", 2)
    assert kn == pytest.approx(4 / 3 * Es, rel=1e-9)
    assert _after(pair[-1], "mindlin", 3) == pytest.approx([8 * Gs, 1.0, 0.5], rel=1e-9)
    # LAMMPS' restitution chosen so that its damping is this engine's for e = 0.5 (LAMMPS
    # would give 0.62 for 0.5 asked); the pour's for 0.3
    assert _tsuji_ratio(e_l) == pytest.approx(law.damping_from_restitution(0.5), rel=1e-8)
    assert _tsuji_ratio(_after(pair[0], "hertz", 2)[1]) == pytest.approx(
        law.damping_from_restitution(0.3), rel=1e-8)
    floor = [ln for ln in lines if ln.startswith("fix w0 ")]
    side = [ln for ln in lines if ln.startswith("fix w1 ")]
    assert all(ln.endswith("zplane 0 NULL contacts") for ln in floor)
    assert all(ln.endswith("zcylinder 0.012699999999999999 contacts") for ln in side)
    # walls: this engine's tungsten–aluminium E*, G* (not hertz/material's E/(2(1 − ν)));
    # the cylinder's × √(1 − r/2R) for LAMMPS' R* = 2Rr/(2R − r)
    assert _after(floor[-1], "hertz")[0] == pytest.approx(4 / 3 * Esw, rel=1e-9)
    assert _after(floor[-1], "mindlin", 3) == pytest.approx([8 * Gsw, 1.0, 0.5], rel=1e-9)
    f = math.sqrt(1 - sc.radii[0] / (2 * 0.0127))
    assert _after(side[-1], "hertz")[0] == pytest.approx(4 / 3 * Esw * f, rel=1e-9)
    # wall rolling resistance μ_r = 0.2 μ; while stiffening the walls are frictionless
    assert _after(side[-1], "sds", 3)[2] == pytest.approx(0.1)
    mu_floor = [_after(ln, "mindlin", 3)[2] for ln in floor]
    assert [m for k, m in enumerate(mu_floor) if k == 0 or m != mu_floor[k - 1]] == [0.5, 0, 0.5]
    # timestep 0.15 T_R at the true stiffness, T_R = π r √(ρ/G)/(0.1631 ν + 0.8766), the
    # pour's 0.3 T_R at the soft one (`protocols.pour`'s step)
    G = E / (2 * (1 + nu))
    TR = math.pi * sc.radii[0] * math.sqrt(19300 / G) / (0.1631 * nu + 0.8766)
    dts = [float(ln.split()[1]) for ln in lines if ln.startswith("timestep")]
    assert dts[-1] == pytest.approx(0.15 * TR, rel=1e-9)
    assert dts[0] == pytest.approx(0.3 * TR / math.sqrt(1e-3), rel=1e-9)  # one for both stages
    stages = re.findall(r'^print "STAGE (\S+) (\d+)"', "\n".join(lines), re.M)
    assert [s for s, _ in stages] == ["fall", "settle", "stiffen_0.01", "stiffen_0.1",
                                      "stiffen_1", "ramp", "final", "free"]
    # every stage's drag is this engine's, spins and translations at one rate γ: Langevin's
    # m v/damp and (10/3) I ω/damp (`test_langevin_drags_spins_ten_thirds_faster`), its
    # translational part brought to γ m v by the added force m v k; the last stage drags the
    # spins only. The pour's two stages: one Langevin each on a group that the stage variable
    # fills, the added force's k from that variable
    damps = [float(ln.split()[6]) for ln in lines if "langevin" in ln]
    undrag = next(ln for ln in lines if ln.startswith("variable undrag equal"))
    ks = [float(k) for k in re.findall(r"\(v_stage==\d\)\*\((\S+?)\)", undrag)]
    ks += [float(ln.split("*")[-1]) for ln in lines
           if ln.startswith("variable undragz") and "v_undrag" not in ln]
    rates = [(1 / d - k, 10 / 3 / d) for d, k in zip(damps, ks, strict=True)]
    assert len(rates) == 8
    tc0 = crossing_time(sc, 1e-3)
    assert [s for _, s in rates[:2]] == pytest.approx([0.01 / tc0, 0.5 / tc0], rel=1e-9)
    assert [t for t, _ in rates[:-1]] == pytest.approx([s for _, s in rates[:-1]], rel=1e-9)
    assert abs(rates[-1][0]) < 1e-9 * rates[-1][1]
    # the fall lasts √(2h/g) for the highest grain of the start: the fall-and-landing run 4
    # of its steps at most, the landing checked after it, every tenth of it (`pour`)
    (tmp_path / "start.data").write_text(initial_data(sc))
    h = read_lammps_atoms(tmp_path / "start.data")["x"][:, 2].max()
    nfall = math.ceil(math.sqrt(2 * h / 9.81) / dts[0])
    assert int(stages[0][1]) == 4 * nfall
    assert f"variable landed equal (step>={nfall})*" in "\n".join(lines)
    assert f"fix halt all halt {nfall // 10} v_stop > 0.5 error continue" in lines
    assert "variable grav equal ramp(0.4905,9.81)" in lines
    assert lines[-1] == "run 0" and "write_data final.data" in lines


def test_input_box_planes():
    sc = box_scene(500, friction=0.3)
    lines = lammps_input(sc, stiffen=STIFFEN).splitlines()
    lx = sc.geometry["lx"]
    walls = [ln for ln in lines if ln.startswith("fix w") and "wall/gran" in ln][-5:]
    shapes = [" ".join(ln.split()[-4:-1]) for ln in walls]
    assert shapes == ["zplane 0 NULL", "xplane 0 NULL", f"xplane NULL {lx:.17g}",
                      "yplane 0 NULL", f"yplane NULL {lx:.17g}"]
    # walls of the grains' own material: E* = E/(2(1 − ν²)), not LAMMPS 2021's E/(2(1 − ν))
    E, nu = 411e9, 0.28
    assert _after(walls[0], "hertz")[0] == pytest.approx(4 / 3 * E / (2 * (1 - nu**2)), rel=1e-9)
    assert _after(walls[0], "mindlin", 3)[2] == pytest.approx(0.3)


def test_initial_data_is_the_numba_pour_start(tmp_path):
    sc = cup_scene(200, seed=4)
    p = tmp_path / "start.data"
    p.write_text(initial_data(sc))
    atoms = read_lammps_atoms(p)
    sim = _scene_sim(sc, 1e-3, 0.3, 0.0)
    back = np.argsort(sim.order)  # the engine's sorted grains in the scene's order
    np.testing.assert_array_equal(atoms["id"], np.arange(1, 201))
    np.testing.assert_allclose(atoms["x"], sim.x[back], rtol=1e-15, atol=0)
    np.testing.assert_allclose(atoms["v"], sim.v[back], rtol=1e-15, atol=0)
    np.testing.assert_allclose(atoms["radius"], sc.radii, rtol=1e-15)
    assert np.all(atoms["density"] == 19300.0)
    # the box holds the cup and the whole rain of grains
    assert atoms["box"][0, 0] < -0.0127 and atoms["box"][2, 1] > atoms["x"][:, 2].max()


def test_bad_engine_input():
    sc = cup_scene(200)
    with pytest.raises(ValueError, match="pour"):
        lammps_input(sc, "tap")
    with pytest.raises(ValueError, match="stiffen"):
        lammps_input(sc, stiffen=(0.1,))
    for ranks in (0, 1.5):
        with pytest.raises(ValueError, match="mpi_ranks"):
            LammpsEngine(ranks)
    with pytest.raises(ValueError, match="pour"):  # before anything runs
        prepare(sc, "tap", engine="lammps", mpi_ranks=2, cache=False)
    with pytest.raises(ValueError, match="mpi_ranks"):
        prepare(sc, mpi_ranks=2, cache=False)
    with pytest.raises(ValueError, match="engine"):
        prepare(sc, engine="liggghts", cache=False)
    with pytest.raises(ValueError, match="taps"):
        prepare(sc, engine="lammps", cache=False, taps=3)
    with pytest.raises(ValueError, match="restitution"):
        lammps_restitution(0.01)


# ------------------------------------------------------------------ a LAMMPS run read back
@pytest.fixture(scope="module")
def run300():
    sc = cup_scene(300)
    pk = read_lammps_dump(FIXTURE / "atoms.dump", FIXTURE / "contacts.dump", sc)
    return sc, pk


def test_fixture_input_is_regenerated_exactly():
    """The committed run's input is what `lammps_input` writes for its scene and schedule."""
    text = lammps_input(cup_scene(300), **FIXTURE_SCHEDULE)
    assert text == (FIXTURE / "in.prepare").read_text()


def _dump(name, fixture=FIXTURE):
    lines = (fixture / name).read_text().splitlines()
    head = next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")
                or ln.startswith("ITEM: ENTRIES"))
    return lines[head].split()[2:], np.loadtxt(lines[head + 1:], ndmin=2)


def test_read_back_carries_the_contact_network(run300):
    sc, pk = run300
    cols, a = _dump("atoms.dump")
    _, c = _dump("contacts.dump")
    r = sc.radii
    # every pair LAMMPS has in contact (distance < r_i + r_j), and only those
    i, j = c[:, 0].astype(int) - 1, c[:, 1].astype(int) - 1
    touching = c[:, 2] < r[i] + r[j]
    assert {(min(p, q), max(p, q)) for p, q in zip(i[touching], j[touching], strict=True)} == set(
        map(tuple, pk.contacts.pairs.tolist()))
    # every grain LAMMPS' wall fixes flag as touching (distance ≤ r) is a wall contact
    for q in range(2):
        flagged = np.nonzero(a[:, cols.index(f"f_w{q}[1]")] > 0)[0]
        np.testing.assert_array_equal(np.sort(pk.wall_contacts.particle[pk.wall_contacts.wall == q]),
                                      flagged)
    # a Mindlin spring on every contact, stuck ones below Coulomb, springs k_t ξ = −F_t
    pc = pk.contacts
    ft = np.linalg.norm(pc.tangential_force, axis=1)
    assert np.all(ft > 0)
    assert np.all(ft <= 0.5 * pc.normal_force * (1 + 1e-12))
    assert np.all(np.abs(np.sum(pc.tangential_force * pc.normals, axis=1)) < 1e-12 * pc.normal_force)
    s = contact_summary(pk)
    assert s["pair_contacts"] == len(pc) and s["tangential_nonzero"] == 1.0
    assert s["contacts_per_grain"] == pytest.approx((2 * len(pc) + len(pk.wall_contacts)) / 300)
    np.testing.assert_allclose(pk.velocities, a[:, [cols.index(k) for k in ("vx", "vy", "vz")]])


def _pair_normal_forces(pk, c, Es, restitution):
    """Per pair contact of `pk`: LAMMPS' normal force (from the ``contacts.dump`` rows `c`, on
    its first grain, signed as the repulsion along i → j), and this engine's Hertz force and
    Tsuji damping at the dumped velocities for the effective modulus `Es`."""
    m, r, v = pk.masses, pk.radii, pk.velocities
    pc = pk.contacts
    i, j = pc.pairs.T
    Rs, ms = r[i] * r[j] / (r[i] + r[j]), m[i] * m[j] / (m[i] + m[j])
    hertz = 4 / 3 * Es * np.sqrt(Rs * pc.overlaps) * pc.overlaps
    vn = np.sum((v[j] - v[i]) * pc.normals, axis=1)
    damp = (-law.damping_from_restitution(restitution)
            * np.sqrt(ms * 2 * Es * np.sqrt(Rs * pc.overlaps)) * vn)
    lam = {(min(p, q), max(p, q)): (f, p < q) for p, q, f in
           zip(c[:, 0].astype(int) - 1, c[:, 1].astype(int) - 1, c[:, 3:6], strict=True)}
    fl = np.array([(-1 if lam[(p, q)][1] else 1) * lam[(p, q)][0] @ n
                   for (p, q), n in zip(pc.pairs, pc.normals, strict=True)])
    return fl, hertz, damp


def test_read_back_forces_are_lammps_forces(run300):
    """LAMMPS' own forces against the packing's: its pair normal force is this engine's Hertz
    force plus the Tsuji damping at the dumped velocities (the same law, to round-off); its
    wall forces are this engine's (E*, and the cylinder's R* compensated); the net force on
    each grain off the walls is the packing's plus that damping (tangential signs right)."""
    sc, pk = run300
    cols, a = _dump("atoms.dump")
    _, c = _dump("contacts.dump")
    m, r, v = pk.masses, pk.radii, pk.velocities
    w = m * 9.81
    E, nu = 411e9, 0.28
    beta = law.damping_from_restitution(0.5)
    pc = pk.contacts
    i, j = pc.pairs.T
    fl, hertz, damp = _pair_normal_forces(pk, c, E / (2 * (1 - nu**2)), 0.5)
    # measured 1e-10 (3e-9 of the mean force on the least loaded contacts)
    np.testing.assert_allclose(fl, hertz + damp, rtol=1e-9, atol=1e-8 * hertz.mean())
    np.testing.assert_allclose(pc.normal_force, hertz, rtol=1e-12)
    wc = pk.wall_contacts
    p = wc.particle
    Esw = 1 / ((1 - nu**2) / E + (1 - 0.33**2) / 70e9)
    slow = (np.abs(beta * np.sqrt(m[p] * 2 * Esw * np.sqrt(r[p] * wc.overlaps))
                   * np.sum(v[p] * wc.normals, axis=1)) < 1e-9 * wc.normal_force)
    ratio = {}
    for q in range(2):
        k = cols.index(f"f_w{q}[2]")
        sel = wc.wall == q
        ratio[q] = np.sum(a[p[sel], k:k + 3] * wc.normals[sel], axis=1) / wc.normal_force[sel]
    # the floor's grains at rest (damping below 1e-9 of the force) feel this engine's Hertz
    # force (measured 3e-10); elsewhere the damping makes the difference: LAMMPS' wall
    # damping at the dumped velocities is 1.045 × this engine's (measured; its restitution
    # is the one asked, `test_lammps_meets_the_restitution_asked`); at the side wall, median
    # 1.0 (1.04 without the R* compensation; 1.28 with hertz/material)
    assert (slow & (wc.wall == 0)).sum() >= 2
    np.testing.assert_allclose(ratio[0][slow[wc.wall == 0]], 1.0, atol=1e-8)
    assert np.median(ratio[1]) == pytest.approx(1.0, abs=5e-3)
    # net force: contacts + weight (+ pair damping) = LAMMPS' fx, fy, fz
    f = a[:, [cols.index(k) for k in ("fx", "fy", "fz")]]
    net = m[:, None] * np.array([0, 0, -9.81])
    on_j = (pc.normal_force + damp)[:, None] * pc.normals + pc.tangential_force
    np.add.at(net, j, on_j)
    np.add.at(net, i, -on_j)
    # on the grains off the walls with no contact at Coulomb's limit (there LAMMPS caps at
    # μ(F_n + η v_n), the packing at μ F_n): to round-off (measured 3e-10 of the weight)
    exact = np.ones(len(pk), bool)
    exact[wc.particle] = False
    exact[pc.pairs[pc.sliding].ravel()] = False
    assert exact.sum() > 100
    err = np.linalg.norm(net - f, axis=1) / w
    assert err[exact].max() < 1e-8


def test_poured_run_read_back_at_the_soft_moduli_and_relaxed():
    """The committed default run (LAMMPS pours, this engine relaxes): its input is what
    `lammps_input` writes; read back at moduli × 1e-3, LAMMPS' pair normal forces are this
    engine's Hertz force there plus the Tsuji damping of the pour's restitution 0.3 (measured
    to round-off); `relax_read_back` (≈ 1.9 s) makes it static at the true moduli with the
    grain mass at 1 Hz (measured 2.4e-7; the bound 10×) and the contacts per grain of this
    engine's pour of the same scene (4.34 against 4.33)."""
    sc = cup_scene(300)
    assert lammps_input(sc) == (POUR / "in.prepare").read_text()
    pk = read_lammps_dump(POUR / "atoms.dump", POUR / "contacts.dump", sc, stiffness=1e-3)
    assert pk.provenance["stiffness"] == 1e-3 and pk.material["young"] == pytest.approx(411e6)
    _, c = _dump("contacts.dump", POUR)
    fl, hertz, damp = _pair_normal_forces(pk, c, 411e6 / (2 * (1 - 0.28**2)), 0.3)
    np.testing.assert_allclose(fl, hertz + damp, rtol=1e-9, atol=1e-8 * hertz.mean())
    rest = relax_read_back(pk, sc)
    st = rest.provenance["static"]
    assert st["static"] and st["force"] <= st["thresholds"]["force"]
    assert rest.material["young"] == 411e9 and "stiffness" not in rest.provenance
    m1 = linear_response(rest).direct([2 * np.pi * 1.0])["total"][0]
    assert abs(m1 / rest.total_mass - 1) < 2e-6
    ours = prepare(sc, cache=False).provenance["static"]["coordination"]
    assert abs(st["coordination"] - ours) < 0.1


# ------------------------------------------------------------------ LAMMPS itself (needs lmp)
def _lammps(tmp_path, body):
    """Run a small LAMMPS input; return the numbers it prints as ``name value`` lines."""
    head = ["units si", "atom_style sphere", "atom_modify map array", "boundary f f f",
            "comm_modify vel yes", "region box block -0.02 0.02 -0.02 0.02 -0.001 0.03 units box",
            "create_box 1 box"]
    (tmp_path / "in.test").write_text("\n".join(head + body) + "\n")
    out = subprocess.run([LMP, "-in", "in.test", "-log", "none", "-echo", "none", "-nocite"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:]
    return {m[0]: float(m[1]) for m in re.findall(r"^RESULT (\S+) (\S+)$", out.stdout, re.M)}


def _law_lines(sc):
    """The engine's last contact law (true stiffness, the scene's restitution) as written when
    LAMMPS stiffens."""
    lines = lammps_input(sc, stiffen=STIFFEN).splitlines()
    return ["pair_style granular", *(next(ln for ln in reversed(lines) if ln.startswith(key))
                                     for key in ("timestep", "pair_coeff", "fix w0 ", "fix w1 "))]


@needs_lmp
def test_lammps_meets_the_restitution_asked(tmp_path):
    """Collisions in LAMMPS with the engine's law: restitution 0.5 on the floor, against the
    cup's wall and between two grains (LAMMPS' tsuji gives 0.62 for 0.5 asked)."""
    sc = cup_scene(300)
    r, R = float(sc.radii[0]), 0.0127
    law_lines = _law_lines(sc)
    body = [f"create_atoms 1 single 0 0 {r + 1e-6!r} units box",          # falls on the floor
            f"create_atoms 1 single {R - r - 1e-6!r} 0 0.01 units box",    # hits the side wall
            "create_atoms 1 single -0.006 0 0.02 units box",              # a head-on pair
            f"create_atoms 1 single {-0.006 + 2 * r + 2e-6!r} 0 0.02 units box",
            f"set type 1 diameter {2 * r!r}", "set type 1 density 19300", *law_lines,
            "fix integ all nve/sphere",
            "velocity all set 0 0 0", "set atom 1 vz -0.1", "set atom 2 vx 0.1",
            "set atom 3 vx 0.05", "set atom 4 vx -0.05", "run 4000",
            'print "RESULT floor $(vz[1]:%.12g)"', 'print "RESULT side $(vx[2]:%.12g)"',
            'print "RESULT pair $(vx[4]-vx[3]:%.12g)"']
    res = _lammps(tmp_path, body)
    # measured 0.4983 (floor, side) and 0.4968 (pair): the time step's error at 0.15 T_R
    assert res["floor"] / 0.1 == pytest.approx(0.5, abs=0.01)
    assert -res["side"] / 0.1 == pytest.approx(0.5, abs=0.01)
    assert res["pair"] / 0.1 == pytest.approx(0.5, abs=0.01)


@needs_lmp
def test_langevin_drags_spins_ten_thirds_faster(tmp_path):
    """LAMMPS' zero-temperature ``fix langevin ... omega yes`` on a free grain: v decays at
    1/damp, ω at (10/3)/damp — the factor `_Script.law` corrects to give this engine's drag."""
    damp, t = 0.01, 1e-3
    body = ["create_atoms 1 single 0 0 0.01 units box", "set type 1 diameter 0.002",
            "set type 1 density 19300", "pair_style granular",
            "pair_coeff * * hertz 1e8 0.5 tangential mindlin 1e8 1.0 0.5 damping tsuji",
            "fix integ all nve/sphere", f"fix drag all langevin 0.0 0.0 {damp} 1 omega yes",
            "velocity all set 1.0 0 0", "set atom 1 omega 0 0 1.0", "timestep 1e-6",
            "compute om all property/atom omegaz", "compute w all reduce sum c_om",
            "thermo_style custom step c_w", f"run {round(t / 1e-6)}",
            'print "RESULT v $(vx[1]:%.15g)"', 'print "RESULT w $(c_w:%.15g)"']
    res = _lammps(tmp_path, body)
    assert -math.log(res["v"]) * damp / t == pytest.approx(1.0, rel=1e-3)
    assert -math.log(res["w"]) * damp / t == pytest.approx(10 / 3, rel=1e-3)


@needs_lmp
def test_wall_fix_damping_changes_at_every_run(tmp_path):
    """LAMMPS 2021's ``fix wall/gran ... damping tsuji`` bounces one grain with restitution
    0.4983, 0.5995, 0.4911 in three runs of one fix (asked 0.5, `lammps_restitution`; 0.62,
    0.47, 0.63 when given 0.5 itself): why `lammps_input` re-makes the walls before every
    run."""
    sc = cup_scene(300)
    r = float(sc.radii[0])
    body = [f"create_atoms 1 single 0 0 {r + 1e-6!r} units box", f"set type 1 diameter {2 * r!r}",
            "set type 1 density 19300", *_law_lines(sc), "fix integ all nve/sphere"]
    for k in range(3):
        body += ["velocity all set 0 0 -0.1", f"set atom 1 z {r + 1e-6!r}", "run 4000",
                 f'print "RESULT e{k} $(vz[1]:%.12g)"']
    e = [v / 0.1 for v in _lammps(tmp_path, body).values()]
    assert e[0] == pytest.approx(0.5, abs=0.01)        # the restitution asked (0.4983)
    assert abs(e[1] - e[0]) > 0.05                       # the second run's is not (0.5995)


@needs_lmp
def test_wall_fix_damping_is_kept_by_runs_without_setup(tmp_path):
    """The change of `test_wall_fix_damping_changes_at_every_run` comes from the run's setup:
    with ``run N pre no`` (no setup) the same fix bounces the grain alike in every run."""
    sc = cup_scene(300)
    r = float(sc.radii[0])
    body = [f"create_atoms 1 single 0 0 {r + 1e-6!r} units box", f"set type 1 diameter {2 * r!r}",
            "set type 1 density 19300", *_law_lines(sc), "fix integ all nve/sphere"]
    for k in range(3):
        body += ["velocity all set 0 0 -0.1", f"set atom 1 z {r + 1e-6!r}",
                 "run 4000" + (" pre no" if k else ""), f'print "RESULT e{k} $(vz[1]:%.12g)"']
    e = [v / 0.1 for v in _lammps(tmp_path, body).values()]
    assert e[0] == pytest.approx(0.5, abs=0.01)
    assert e[1] == pytest.approx(e[0], rel=1e-9) and e[2] == pytest.approx(e[0], rel=1e-9)


def test_no_wall_fix_runs_a_second_setup():
    """Every `run` with a setup starts with wall fixes no earlier run has used
    (`test_wall_fix_damping_changes_at_every_run`); the pour's settle runs without one
    (``pre no``: its walls keep their springs and damping, as this engine's do), after no
    command that a setup would have to take in. With `stiffen`, every later stage as well."""
    for kw in ({}, {"stiffen": STIFFEN}):
        lines = lammps_input(cup_scene(300), **kw).splitlines()
        runs = [k for k, ln in enumerate(lines) if ln.startswith("run ") and ln != "run 0"]
        assert lines[runs[1]].endswith(" pre no")
        assert all(ln.startswith(("variable stage ", "print ")) for ln in lines[runs[0] + 1:runs[1]])
        prev = -1
        for k in runs:
            if not lines[k].endswith(" pre no"):
                fixes = [ln for ln in lines[prev + 1:k] if ln.startswith(("fix w0 ", "fix w1 "))]
                assert len(fixes) == 2, lines[prev + 1:k]
            prev = k
        assert sum(ln.endswith(" pre no") for ln in lines) == 1
    plain = lammps_input(cup_scene(300)).splitlines()
    assert len({ln for ln in plain if ln.startswith("fix w0 ")}) == 1  # one law throughout


@needs_lmp
def test_lammps_static_wall_forces_are_hertz(tmp_path):
    """A grain at this engine's Hertz overlap under its weight on the floor is balanced in
    LAMMPS, and one pressed into the cup's wall feels this engine's Hertz force."""
    sc = cup_scene(300)
    r, R, m = float(sc.radii[0]), 0.0127, float(sc.grain_mass[0])
    Esw = float(law.effective_young(411e9, 0.28, 70e9, 0.33))
    d_floor = (3 * m * 9.81 / (4 * Esw * math.sqrt(r))) ** (2 / 3)
    d_side = 1e-6
    body = [f"create_atoms 1 single 0 0 {r - d_floor!r} units box",
            f"create_atoms 1 single {R - r + d_side!r} 0 0.01 units box",
            f"set type 1 diameter {2 * r!r}", "set type 1 density 19300", *_law_lines(sc),
            "fix grav all gravity 9.81 vector 0 0 -1", "fix integ all nve/sphere", "run 0",
            'print "RESULT fz $(fz[1]:%.15g)"', 'print "RESULT fx $(fx[2]:%.15g)"']
    res = _lammps(tmp_path, body)
    assert abs(res["fz"]) < 1e-9 * m * 9.81
    hertz = 4 / 3 * Esw * math.sqrt(r * d_side) * d_side
    assert -res["fx"] == pytest.approx(hertz, rel=1e-6)  # R* = r as here, not LAMMPS' 2Rr/(2R − r)


@needs_lmp
def test_end_to_end_run_read_back(tmp_path):
    """A small box poured in LAMMPS and read back: every grain in contact, the floor carrying
    the weight less what the side walls hold."""
    sc = box_scene(40, seed=1)
    eng = LammpsEngine(1, workdir=tmp_path)
    info = eng.run(sc, tmp_path, soft=1e-3, land=4, stiffen=(1e-2, 0.1, 1.0), settle_crossings=20,
                   stage_crossings=5, ramp_crossings=5)
    assert info["version"].startswith(("29 Sep 2021", "2")) and info["stages"][-1]["stage"] == "free"
    pk = read_lammps_dump(tmp_path / "atoms.dump", tmp_path / "contacts.dump", sc)
    s = contact_summary(pk)
    assert len(pk) == 40 and s["grains_without_contact"] == 0
    wf = pk.wall_forces()
    weight = pk.total_mass * 9.81
    assert -(wf["bottom"][2] + wf["side"][2]) == pytest.approx(weight, rel=0.02)  # 0.998 measured


def test_read_back_run_made_static_has_the_grain_mass(run300):
    """The fast version of the slow 5 000-grain LAMMPS check (M̃ → M₀): the committed LAMMPS
    run (stiffened by LAMMPS), read back with its contacts and, as `LammpsEngine.prepare`
    does, softened (to moduli × 1e-3, its default) and relaxed (`relax_read_back`, ≈ 2 s),
    meets the static criterion and M̃(2π·1 Hz) is its grain mass (measured 2.2e-7; the
    bound is 10×). It keeps the soft network (4.31 contacts per grain), as this engine's
    pour does (4.3–4.4). (`make_static`, at the true moduli, leaves this run 1.9e-4 of a
    weight off balance: it is not in the engine's path.)"""
    sc, pk = run300
    rest = relax_read_back(pk, sc)
    st = rest.provenance["static"]
    assert st["static"] and st["force"] <= st["thresholds"]["force"]
    assert 4.3 < st["coordination"] < 4.6
    m1 = linear_response(rest).direct([2 * np.pi * 1.0])["total"][0]
    assert abs(m1 / rest.total_mass - 1) < 2e-6


@needs_lmp
def test_a_failed_static_step_keeps_the_lammps_run(tmp_path, monkeypatch):
    """When the static step after a LAMMPS run fails, the run's directory is kept and the
    error names it (LAMMPS' 20 000-grain pour takes minutes, its stiffening an hour); on
    success it is removed."""
    import tempfile

    import simulators.dem.lammps as lammps
    import simulators.dem.static as static

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    sched = dict(soft=1e-3, land=4, stiffen=(1e-2, 0.1, 1.0), settle_crossings=20,
                 stage_crossings=5, ramp_crossings=5, final_crossings=20)

    def fail(pk, scene, **kw):
        raise static.NotStaticError("force = 1 (limit 0.0001)")

    monkeypatch.setattr(lammps, "relax_read_back", fail)
    with pytest.raises(static.NotStaticError) as err:
        LammpsEngine(1).prepare(box_scene(40, seed=1), **sched)
    kept = [Path(n.split(": ", 1)[1].split(" ")[0]) for n in err.value.__notes__]
    assert len(kept) == 1 and (kept[0] / "atoms.dump").is_file()
    read_lammps_dump(kept[0] / "atoms.dump", kept[0] / "contacts.dump", box_scene(40, seed=1))
    monkeypatch.undo()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "ok"))
    (tmp_path / "ok").mkdir()
    LammpsEngine(1).prepare(box_scene(40, seed=1), **sched)
    assert list((tmp_path / "ok").iterdir()) == []
