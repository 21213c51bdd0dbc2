"""Contact mechanics and capillarity used by the paper's discussion and by the DEM engine.

One copy of each formula (DESIGN §DEM; the DEM engine calls these at setup):

- mixing rules: 1/E* = Σ(1 − ν²)/E (`effective_young`), 1/G* = Σ 2(2 − ν)(1 + ν)/E
  (`effective_shear`), R* = R₁R₂/(R₁ + R₂), R for a plane wall (`effective_radius`);
- Hertz: F = (4/3)E*√(R*δ)δ (`hertz_force`), k_n = dF/dδ = 2E*√(R*δ)
  (`hertz_tangent_stiffness`), and the stiffness at a given load, k_n = (6FR*E*²)^(1/3)
  (`hertz_normal_stiffness`, paper Eq. `Hertz1`);
- Mindlin: k_t = 8G*√(R*δ) (`mindlin_stiffness`);
- Rayleigh time T_R = πr√(ρ/G)/(0.1631ν + 0.8766) (`rayleigh_time`);
- the Kelvin radius of capillary condensation, Eq. `Kelvin` (`kelvin_radius`).

Material constants used in the paper's example (Eq. `Hertz1`, §`sec:granmdehum`) are in
`GLASS` and `QUARTZ`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["kelvin_radius", "water_surface_tension", "water_density", "hertz_normal_stiffness",
           "effective_young", "effective_shear", "effective_radius", "hertz_force",
           "hertz_tangent_stiffness", "mindlin_stiffness", "rayleigh_time", "GLASS", "QUARTZ",
           "GAS_CONSTANT", "WATER_MOLAR_MASS", "STANDARD_GRAVITY"]

#: Molar gas constant, J/(mol K) (CODATA 2018, exact).
GAS_CONSTANT = 8.314462618
#: Molar mass of water, kg/mol.
WATER_MOLAR_MASS = 18.01528e-3
#: Standard gravity, m/s².
STANDARD_GRAVITY = 9.80665

#: Soda-lime glass (beads): E, ν, ρ — typical handbook values (E = 70 GPa, ν = 0.22,
#: ρ = 2500 kg/m³).
GLASS = {"young": 70e9, "poisson": 0.22, "density": 2500.0}
#: α-quartz, isotropic (Voigt–Reuss–Hill) average of the single-crystal elastic constants:
#: E ≈ 95.6 GPa, ν ≈ 0.077 (the substrate of the quartz-crystal experiment the paper quotes).
QUARTZ = {"young": 95.6e9, "poisson": 0.077, "density": 2650.0}


def _positive_array(name, value, *, allow_zero=False, allow_inf=False):
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        raise ValueError(f"`{name}` is empty.")
    if np.any(np.isnan(arr)) or (not allow_inf and np.any(np.isinf(arr))):
        raise ValueError(f"`{name}` must be finite.")
    if np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise ValueError(f"`{name}` must be {'>= 0' if allow_zero else '> 0'}.")
    return arr


def _poisson(name, value):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= -1) or np.any(arr >= 0.5):
        raise ValueError(f"`{name}` must lie in (−1, 0.5).")
    return arr


def _out(x):
    return float(x) if np.ndim(x) == 0 else x


# ------------------------------------------------------------------------------ water
def water_surface_tension(temperature_c):
    """Surface tension of water against its vapour, N/m (IAPWS 2014 release).

    γ = B τ^μ (1 + bτ), τ = 1 − T/T_c, B = 235.8 mN/m, b = −0.625, μ = 1.256,
    T_c = 647.096 K; valid from the triple point to T_c.
    """
    t = np.asarray(temperature_c, dtype=float)
    T = t + 273.15
    if not np.all(np.isfinite(T)) or np.any(T < 273.16) or np.any(T >= 647.096):
        raise ValueError("`temperature_c` must lie between 0.01 °C and 373.9 °C.")
    tau = 1 - T / 647.096
    return _out(235.8e-3 * tau**1.256 * (1 - 0.625 * tau))


def water_density(temperature_c):
    """Density of air-free water at 1 atm, kg/m³ (Kell 1975, valid 0–150 °C)."""
    t = np.asarray(temperature_c, dtype=float)
    if not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(t > 150):
        raise ValueError("`temperature_c` must lie in [0, 150] °C for the density of water.")
    num = (999.83952 + 16.945176 * t - 7.9870401e-3 * t**2 - 46.170461e-6 * t**3
           + 105.56302e-9 * t**4 - 280.54253e-12 * t**5)
    return _out(num / (1 + 16.879850e-3 * t))


def kelvin_radius(humidity, temperature_c=26.5):
    """Kelvin radius of capillary condensation of water, Eq. `Kelvin`.

    r_m = −2γV_L/(RT ln H), with γ(T) from `water_surface_tension`, V_L = M_w/ρ(T) from
    `water_density`, R the gas constant and H the relative humidity (0 < H < 1).

    Parameters
    ----------
    humidity : float or array_like
        Relative humidity H as a fraction in (0, 1).
    temperature_c : float
        Temperature, °C (0–150).

    Returns
    -------
    float or ndarray
        r_m in metres. At 26.5 °C, 2γV_L/(RT) = 1.041 nm (the paper's 1.04 nm), so
        r_m(H = 0.9) = 9.9 nm.

    Examples
    --------
    >>> round(kelvin_radius(0.9) * 1e9, 1)
    9.9
    """
    H = np.asarray(humidity, dtype=float)
    if H.size == 0:
        raise ValueError("`humidity` is empty.")
    if not np.all(np.isfinite(H)) or np.any(H <= 0) or np.any(H >= 1):
        raise ValueError("`humidity` must be a fraction strictly between 0 and 1.")
    t = float(temperature_c)
    if not (np.isfinite(t) and 0.01 <= t <= 150):
        raise ValueError("`temperature_c` must lie in [0.01, 150] °C.")
    gamma = water_surface_tension(t)
    v_l = WATER_MOLAR_MASS / water_density(t)
    return _out(-2 * gamma * v_l / (GAS_CONSTANT * (t + 273.15) * np.log(H)))


# ------------------------------------------------------------------------ mixing rules
def effective_young(E1, nu1, E2=None, nu2=None):
    """Contact modulus E*, 1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂ (same material by default).

    ``E2 = inf`` is a rigid wall.
    """
    E1 = _positive_array("E1", E1)
    nu1 = _poisson("nu1", nu1)
    E2 = E1 if E2 is None else _positive_array("E2", E2, allow_inf=True)
    nu2 = nu1 if nu2 is None else _poisson("nu2", nu2)
    return _out(1.0 / ((1 - nu1**2) / E1 + (1 - nu2**2) / E2))


def effective_shear(E1, nu1, E2=None, nu2=None):
    """Contact shear modulus G*, 1/G* = 2(2 − ν₁)(1 + ν₁)/E₁ + 2(2 − ν₂)(1 + ν₂)/E₂."""
    E1 = _positive_array("E1", E1)
    nu1 = _poisson("nu1", nu1)
    E2 = E1 if E2 is None else _positive_array("E2", E2, allow_inf=True)
    nu2 = nu1 if nu2 is None else _poisson("nu2", nu2)
    return _out(1.0 / (2 * (2 - nu1) * (1 + nu1) / E1 + 2 * (2 - nu2) * (1 + nu2) / E2))


def effective_radius(r1, r2=None):
    """R* = R₁R₂/(R₁ + R₂); R₁ against a plane wall (``r2`` None or inf)."""
    r1 = _positive_array("r1", r1)
    if r2 is None:
        return _out(r1)
    r2 = _positive_array("r2", r2, allow_inf=True)
    with np.errstate(invalid="ignore"):
        out = np.where(np.isinf(r2), r1, r1 * r2 / (r1 + np.where(np.isinf(r2), 1.0, r2)))
    return _out(out)


# ----------------------------------------------------------------------------- Hertz
def _contact_args(overlap, modulus_name, modulus, r_star):
    """Validated (δ clipped at 0, modulus, R*) of the contact-law formulas below."""
    d = np.asarray(overlap, dtype=float)
    if np.any(np.isnan(d)):
        raise ValueError("`overlap` must not be NaN.")
    e = _positive_array(modulus_name, modulus)
    r = _positive_array("r_star", r_star)
    return np.maximum(d, 0.0), e, r


def hertz_force(overlap, e_star, r_star):
    """Hertz normal force (4/3)E*√(R*δ)δ; zero for δ ≤ 0 (no contact)."""
    d, e, r = _contact_args(overlap, "e_star", e_star, r_star)
    return _out(4.0 / 3.0 * e * np.sqrt(r * d) * d)


def hertz_energy(overlap, e_star, r_star):
    """Hertz elastic energy (8/15)E*√(R*δ)δ², whose δ-derivative is `hertz_force`; 0 for δ ≤ 0."""
    d, e, r = _contact_args(overlap, "e_star", e_star, r_star)
    return _out(8.0 / 15.0 * e * np.sqrt(r * d) * d * d)


def hertz_tangent_stiffness(overlap, e_star, r_star):
    """Normal contact stiffness dF/dδ = 2E*√(R*δ); zero for δ ≤ 0."""
    d, e, r = _contact_args(overlap, "e_star", e_star, r_star)
    return _out(2.0 * e * np.sqrt(r * d))


def mindlin_stiffness(overlap, g_star, r_star):
    """Mindlin tangential stiffness k_t = 8G*√(R*δ); zero for δ ≤ 0."""
    d, g, r = _contact_args(overlap, "g_star", g_star, r_star)
    return _out(8.0 * g * np.sqrt(r * d))


def hertz_normal_stiffness(force, radius, young1, poisson1, young2=None, poisson2=None):
    """Normal stiffness of a sphere pressed with `force` on a flat, Hertz theory.

    The sphere (radius R, material 1) on a flat of material 2 (default: the same): R* = R,
    δ = (9F²/(16E*²R))^(1/3), contact radius a = (3FR/(4E*))^(1/3) and
    k = dF/dδ = 2E*a = (6FRE*²)^(1/3).

    Examples
    --------
    The paper's Eq. `Hertz1`: a 100 µm glass bead under its own weight on quartz,
    κ ≈ 4.6 × 10³ N/m (here ≈ 4.75 × 10³ N/m with `GLASS` and `QUARTZ`).

    >>> import math
    >>> w = GLASS["density"] * 4 / 3 * math.pi * 100e-6**3 * STANDARD_GRAVITY
    >>> k = hertz_normal_stiffness(w, 100e-6, GLASS["young"], GLASS["poisson"],
    ...                            QUARTZ["young"], QUARTZ["poisson"])
    >>> round(k, -1)
    4750.0
    """
    F = _positive_array("force", force, allow_zero=True)
    R = _positive_array("radius", radius)
    e = effective_young(young1, poisson1, young2, poisson2)
    return _out((6 * F * R * np.asarray(e) ** 2) ** (1 / 3))


def rayleigh_time(radius, density, shear_modulus, poisson):
    """Rayleigh wave transit time T_R = πr√(ρ/G)/(0.1631ν + 0.8766), the DEM time scale."""
    r = _positive_array("radius", radius)
    rho = _positive_array("density", density)
    G = _positive_array("shear_modulus", shear_modulus)
    nu = _poisson("poisson", poisson)
    return _out(math.pi * r * np.sqrt(rho / G) / (0.1631 * nu + 0.8766))
