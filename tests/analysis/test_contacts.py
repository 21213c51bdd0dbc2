"""Tests of analysis.contacts against handbook values and the paper's numbers."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from analysis import contacts as C


def test_water_properties():
    # IAPWS 2014 table: 71.97 mN/m at 25 °C; Kell: maximum density 999.97 kg/m³ near 4 °C
    assert C.water_surface_tension(25.0) == pytest.approx(71.97e-3, rel=1e-3)
    assert C.water_density(4.0) == pytest.approx(999.97, abs=0.01)
    assert C.water_density(25.0) == pytest.approx(997.05, abs=0.02)


def test_kelvin_radius_paper_numbers():
    # Eq. Kelvin: 2γV_L/(RT) = 1.04 nm at 26.5 °C
    prefactor = -C.kelvin_radius(math.exp(-1.0)) * math.log(math.exp(-1.0))
    assert prefactor == pytest.approx(1.04e-9, rel=5e-3)
    assert C.kelvin_radius(0.9) == pytest.approx(-1.04e-9 / math.log(0.9), rel=5e-3)
    assert C.kelvin_radius(0.9) == pytest.approx(10e-9, rel=0.02)  # "approximately 10 nm"
    r = C.kelvin_radius(np.array([0.3, 0.6, 0.9]))
    assert np.all(np.diff(r) > 0)
    # warmer water: lower surface tension and a larger RT: smaller radius
    assert C.kelvin_radius(0.9, 60.0) < C.kelvin_radius(0.9, 10.0)


def test_hertz_stiffness_paper_eq_hertz1():
    # a 100 µm glass bead under its own weight on quartz: κ = 4.6e3 N/m (Eq. Hertz1)
    R = 100e-6
    weight = C.GLASS["density"] * 4 / 3 * math.pi * R**3 * C.STANDARD_GRAVITY
    k = C.hertz_normal_stiffness(weight, R, C.GLASS["young"], C.GLASS["poisson"],
                                 C.QUARTZ["young"], C.QUARTZ["poisson"])
    assert k == pytest.approx(4.6e3, rel=0.05)


def test_hertz_stiffness_at_depth_order_of_magnitude():
    # Eq. Hertz2: ≈ 2e4 N/m for glass beads 2.54 cm deep (pressure φρgz shared by Z = 6
    # contacts per bead of cross-section 4πR²/φ: an order-of-magnitude estimate)
    R, phi, z = 100e-6, 0.6, 0.0254
    p = phi * C.GLASS["density"] * C.STANDARD_GRAVITY * z
    force = 4 * math.pi * R**2 * p / (phi * 6)
    k = C.hertz_normal_stiffness(force, R / 2, C.GLASS["young"], C.GLASS["poisson"],
                                 C.GLASS["young"], C.GLASS["poisson"])  # two beads: R* = R/2
    assert 1e4 < k < 4e4
    # against Johnson's route (Contact Mechanics, §4.2): the contact radius
    # a = (3FR*/4E*)^(1/3) and the tangent stiffness dF/dδ = 2aE*
    e_star = C.effective_young(C.GLASS["young"], C.GLASS["poisson"])
    a = (3 * force * (R / 2) / (4 * e_star)) ** (1 / 3)
    assert k == pytest.approx(2 * a * e_star, rel=1e-12)


def test_hertz_law_consistency():
    e, r = 3e10, 5e-5
    d = np.array([1e-9, 1e-8, 1e-7])
    F = C.hertz_force(d, e, r)
    np.testing.assert_allclose(F, 4 / 3 * e * np.sqrt(r) * d**1.5, rtol=1e-14)
    h = d * 1e-6
    num = (C.hertz_force(d + h, e, r) - C.hertz_force(d - h, e, r)) / (2 * h)
    np.testing.assert_allclose(C.hertz_tangent_stiffness(d, e, r), num, rtol=1e-8)
    # stiffness at load F equals 2E*√(R*δ) at the overlap that carries F
    young, nu = 2 * e * (1 - 0.25**2), 0.25  # same-material pair → E* = e
    k = C.hertz_normal_stiffness(F, r, young, nu)
    np.testing.assert_allclose(k, C.hertz_tangent_stiffness(d, e, r), rtol=1e-13)
    # the energy's derivative is the force (the static_state Newton solve minimises it)
    numE = (C.hertz_energy(d + h, e, r) - C.hertz_energy(d - h, e, r)) / (2 * h)
    np.testing.assert_allclose(numE, F, rtol=1e-8)
    assert C.hertz_energy(-1e-9, e, r) == 0.0
    assert C.hertz_force(-1e-9, e, r) == 0.0
    assert C.hertz_tangent_stiffness(-1e-9, e, r) == 0.0
    assert C.mindlin_stiffness(1e-8, 1e10, r) == pytest.approx(8e10 * math.sqrt(r * 1e-8))


def test_mixing_rules():
    E, nu = 70e9, 0.22
    assert C.effective_young(E, nu) == pytest.approx(E / (2 * (1 - nu**2)))
    assert C.effective_young(E, nu, math.inf, 0.3) == pytest.approx(E / (1 - nu**2))
    assert C.effective_shear(E, nu) == pytest.approx(E / (4 * (2 - nu) * (1 + nu)))
    assert C.effective_radius(2.0, 2.0) == pytest.approx(1.0)
    assert C.effective_radius(2.0) == 2.0
    assert C.effective_radius(2.0, math.inf) == 2.0
    np.testing.assert_allclose(C.effective_radius([1.0, 2.0], [1.0, 6.0]), [0.5, 1.5])


def _rayleigh_speed_ratio(nu):
    """c_R/c_S: the root of Rayleigh's secular equation (2 − ξ²)² = 4√(1 − ξ²c_S²/c_P²)√(1 − ξ²).
    """
    s2 = (1 - 2 * nu) / (2 * (1 - nu))  # (c_S/c_P)²

    def secular(x):
        return (2 - x**2) ** 2 - 4 * math.sqrt(1 - x**2 * s2) * math.sqrt(1 - x**2)

    return brentq(secular, 0.5, 1 - 1e-9, xtol=1e-14)


def test_rayleigh_time_is_the_rayleigh_wave_transit():
    # the exact Rayleigh speed: c_R/c_S = 0.9194 at ν = 1/4 (Rayleigh 1885; e.g. Achenbach,
    # Wave Propagation in Elastic Solids, §5.11), 0.8740 at ν = 0
    assert _rayleigh_speed_ratio(0.25) == pytest.approx(0.91940, abs=5e-5)
    assert _rayleigh_speed_ratio(0.0) == pytest.approx(0.87403, abs=5e-5)
    # T_R = πr/c_R: the linear fit 0.1631ν + 0.8766 of c_R/c_S is within 0.3 % of it over
    # 0 ≤ ν < 1/2 (measured: 2.9e-3 at ν = 0, 2.2e-3 at 0.28)
    r, rho, G = 82e-6, 19300.0, 161e9  # a tungsten grain
    for nu in (0.0, 0.1, 0.2, 0.28, 0.4, 0.49):
        exact = math.pi * r / (_rayleigh_speed_ratio(nu) * math.sqrt(G / rho))
        assert C.rayleigh_time(r, rho, G, nu) == pytest.approx(exact, rel=4e-3), nu


@pytest.mark.parametrize("call, match", [
    (lambda: C.kelvin_radius(0.0), "humidity"),
    (lambda: C.kelvin_radius(1.0), "humidity"),
    (lambda: C.kelvin_radius(float("nan")), "humidity"),
    (lambda: C.kelvin_radius([]), "empty"),
    (lambda: C.kelvin_radius(0.5, temperature_c=-20.0), "temperature_c"),
    (lambda: C.hertz_normal_stiffness(-1.0, 1e-4, 70e9, 0.2), "force"),
    (lambda: C.hertz_normal_stiffness(1.0, 0.0, 70e9, 0.2), "radius"),
    (lambda: C.effective_young(70e9, 0.6), "nu1"),
    (lambda: C.effective_young(-1.0, 0.2), "E1"),
    (lambda: C.effective_shear(70e9, 0.2, 0.0, 0.2), "E2"),
    (lambda: C.effective_radius(-1.0), "r1"),
    (lambda: C.hertz_force(float("nan"), 1.0, 1.0), "overlap"),
    (lambda: C.rayleigh_time(1e-4, 2500.0, 0.0, 0.2), "shear_modulus"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
