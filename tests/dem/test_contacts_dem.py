"""Contact law: the engine's inline Hertz–Mindlin forces against the formulas, to 1e-10."""

import math

import numpy as np
import pytest

from simulators.dem import config as C
from simulators.dem import contact_law as law
from simulators.dem.detect import plane
from simulators.dem.engine import Simulation

E, NU, RHO = 411e9, 0.28, 19300.0
MAT = {"young": E, "poisson": NU, "density": RHO, "friction": 10.0}


def test_mixing_rules_closed_form():
    # 1/E* = 2(1 − ν²)/E for equal materials; 1/G* = 4(2 − ν)(1 + ν)/E
    assert law.effective_young(E, NU, E, NU) == pytest.approx(E / (2 * (1 - NU**2)), rel=1e-14)
    assert law.effective_shear(E, NU, E, NU) == pytest.approx(E / (4 * (2 - NU) * (1 + NU)), rel=1e-14)
    assert law.effective_young(E, NU, np.inf, 0.3) == pytest.approx(E / (1 - NU**2), rel=1e-14)
    assert float(law.effective_radius(1.0, 3.0)) == pytest.approx(0.75, rel=1e-15)
    T = law.rayleigh_time(1e-3, RHO, E, NU)
    assert T == pytest.approx(math.pi * 1e-3 * math.sqrt(RHO * 2 * (1 + NU) / E) / (0.1631 * NU + 0.8766))


@pytest.mark.timeout(900)  # ~1 min alone on 2 cores; 3-5 min measured under load 20
@pytest.mark.parametrize("r1,r2", [(1e-3, 1e-3), (1e-3, 0.6e-3)])
def test_hertz_and_mindlin_in_the_kernel(r1, r2):
    delta = 2e-6
    u = 1e-3  # tangential speed of grain 1 along y
    x = [[0, 0, 0], [r1 + r2 - delta, 0, 0]]
    Es = law.effective_young(E, NU, E, NU)
    Gs = law.effective_shear(E, NU, E, NU)
    Rs = r1 * r2 / (r1 + r2)
    m = RHO * 4 / 3 * math.pi * np.array([r1, r2]) ** 3
    kt = 8 * Gs * math.sqrt(Rs * delta)
    dt = 0.3 * math.sqrt(m.min() / kt)  # the kick is a sizable part of u: no cancellation
    sim = Simulation(x, [r1, r2], MAT, C.ALUMINIUM, [], gravity=(0, 0, 0),
                     damping={"ratio": 0.0}, velocities=[[0, 0, 0], [0, u, 0]], dt=dt, sort=False)
    sim.run(1)
    # first step: v(½) = v(0) + ½ dt F/m
    F1 = 2 * m[1] * (sim.v[1] - [0, u, 0]) / dt
    F0 = 2 * m[0] * sim.v[0] / dt
    fn = 4 / 3 * Es * math.sqrt(Rs * delta) * delta
    ft = -kt * u * dt  # ξ = v_t dt after one step
    assert fn == pytest.approx(float(law.hertz_force(Es, Rs, delta)), rel=1e-14)
    assert kt == pytest.approx(float(law.mindlin_stiffness(Gs, Rs, delta)), rel=1e-14)
    np.testing.assert_allclose(F1, [fn, ft, 0], rtol=1e-10, atol=1e-10 * fn)
    np.testing.assert_allclose(F0, -F1, rtol=1e-10, atol=1e-10 * fn)
    # torques −a n × F_t with a = r − δ/2: about −z for both grains
    I = 0.4 * m * np.array([r1, r2]) ** 2
    T = 2 * I[:, None] * sim.w / dt
    np.testing.assert_allclose(T[0], [0, 0, -(r1 - delta / 2) * ft], rtol=1e-10, atol=1e-10 * fn * r1)
    np.testing.assert_allclose(T[1], [0, 0, -(r2 - delta / 2) * ft], rtol=1e-10, atol=1e-10 * fn * r1)
    assert sim.diag[2] == pytest.approx(fn, rel=1e-12)


def test_wall_hertz_in_the_kernel():
    r, delta = 1e-3, 3e-6
    wall = {"young": 70e9, "poisson": 0.33, "friction": 0.5}
    Es = law.effective_young(E, NU, 70e9, 0.33)
    m = RHO * 4 / 3 * math.pi * r**3
    dt = 1e-7
    sim = Simulation([[0, 0, r - delta]], [r], MAT, wall, [plane("bottom", "bottom", (0, 0, 0), (0, 0, 1))],
                     gravity=(0, 0, 0), damping={"ratio": 0.0}, dt=dt, sort=False)
    sim.run(1)
    fz = 2 * m * sim.v[0, 2] / dt
    expect = 4 / 3 * Es * math.sqrt(r * delta) * delta
    assert fz == pytest.approx(expect, rel=1e-10)
    assert sim.wall_force()["bottom"][2] == pytest.approx(-expect, rel=1e-12)


def test_coulomb_cap_and_spring_rescale():
    r, delta, u = 1e-3, 2e-6, 1.0  # k_t u dt ≈ 10 N > μ F_n ≈ 5.6 N: slides
    mat = dict(MAT, friction=0.3)
    Es = law.effective_young(E, NU, E, NU)
    fn = float(law.hertz_force(Es, r / 2, delta))
    dt = 1e-6
    sim = Simulation([[0, 0, 0], [2 * r - delta, 0, 0]], [r, r], mat, C.ALUMINIUM, [],
                     gravity=(0, 0, 0), damping={"ratio": 0.0}, velocities=[[0, 0, 0], [0, u, 0]],
                     dt=dt, sort=False)
    sim.run(1)
    m = RHO * 4 / 3 * math.pi * r**3
    F1 = 2 * m * (sim.v[1] - [0, u, 0]) / dt
    assert F1[1] == pytest.approx(-0.3 * fn, rel=1e-10)  # sliding: |F_t| = μ F_n
    kt = float(law.mindlin_stiffness(law.effective_shear(E, NU, E, NU), r / 2, delta))
    assert sim.hist[0, 1] == pytest.approx(0.3 * fn / kt, rel=1e-10)  # ξ = −F_t/k_t


@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_damping_mapping_solves_the_collision_ode(e):
    from scipy.integrate import solve_ivp

    beta = law.damping_from_restitution(e)
    alpha = beta / math.sqrt(2 / 3)

    # independent check: integrate the dimensional Hertz–Tsuji ODE at some speed
    Es, Rs, ms, v0 = 2e11, 5e-4, 4e-5, 0.37
    K = 4 / 3 * Es * math.sqrt(Rs)

    def rhs(t, y):
        d = max(y[0], 0.0)
        kn = 2 * Es * math.sqrt(Rs * d)
        return [y[1], (-K * d**1.5 - beta * math.sqrt(ms * kn) * y[1]) / ms]

    ev = lambda t, y: y[0] if t > 0 else 1.0  # noqa: E731
    ev.terminal, ev.direction = True, -1
    sol = solve_ivp(rhs, (0, 1e-3), [0.0, v0], events=ev, rtol=1e-11, atol=1e-18, method="DOP853")
    assert -sol.y_events[0][0][1] / v0 == pytest.approx(e, rel=1e-6)
    assert alpha > 0
    with pytest.raises(ValueError, match="restitution"):
        law.damping_from_restitution(1.5)
