"""Continuum and discrete models of the dynamic effective mass M̃(ω) (paper §`sec:contmod`).

All functions accept real or complex angular frequency ``omega`` (rad/s, scalar or array) and
return complex M̃ in kg with the e^(−iωt) convention: a passive medium has ωM₂ ≥ 0 on the real
axis, M̃ is analytic in the upper half plane and M̃(−ω*) = M̃*(ω) (Eq. `symmetry`).

- `model_one` — lossy fluid column, Eq. `fluid1`.
- `model_two` — very viscous, infinitely compressible fluid in a cylinder, Eq. `fluid2`.
- `chain_1d` — a row of 2N+1 point masses with nearest-neighbour dashpots, Eq. `onerow`.
- `navier_stokes_1d` — viscous slab between two walls, Eq. `NS1D`.
- `model_two_hf`, `navier_stokes_1d_hf`, `contact_damping_hf`, `spring_hf` — the
  high-frequency limits, Eqs. `hfluid`, `hfNS1D`, `hflim2`, `hflim3`.
- `relaxation_spring` — a spring with an internal relaxation, Eq. `relaxtime`.
- `granular_column` — the continuum granular stand-in of the virtual rig: a 1-D column whose
  modulus grows with depth as Hertz contacts predict, lossy, with side-wall shear drag.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import special

from analysis import paper
from analysis._validate import finite_array

__all__ = [
    "model_one", "model_two", "chain_1d", "chain_to_continuum", "navier_stokes_1d",
    "model_two_hf", "navier_stokes_1d_hf", "contact_damping_hf", "spring_hf",
    "relaxation_spring", "granular_column", "granular_column_poles", "granular_modulus",
    "humid_granular_column",
    "PAPER_CUP_RADIUS", "PAPER_CUP_HEIGHT", "TUNGSTEN_DENSITY", "PACKING_FRACTION",
    "PAPER_STATIC_MASS", "GRANULAR_DEFAULTS",
]

#: The paper's cavity (§`sec:expproc`) and tungsten (`analysis.paper`).
PAPER_CUP_RADIUS = paper.CAVITY_RADIUS
PAPER_CUP_HEIGHT = paper.CAVITY_DEPTH
TUNGSTEN_DENSITY = paper.TUNGSTEN_DENSITY
#: Assumed packing fraction of the fused tungsten granules (random close packing ≈ 0.6; the
#: paper gives no fill mass).
PACKING_FRACTION = 0.6
#: Static mass of the paper's cup filled with tungsten: 0.6 × 19 300 kg/m³ × π(1.27 cm)²×3.07 cm
#: = 0.6 × 19 300 × 1.5556e-5 m³ ≈ 0.180 kg (packing-fraction estimate, see PACKING_FRACTION).
PAPER_STATIC_MASS = PACKING_FRACTION * TUNGSTEN_DENSITY * math.pi * PAPER_CUP_RADIUS**2 \
    * PAPER_CUP_HEIGHT

#: Defaults of `granular_column`: main resonance f_g ≈ 2.5 kHz with Q_g ≈ 3 in the paper's cup
#: (see `granular_column` Notes for the measured figures).
GRANULAR_DEFAULTS = {
    "static_mass": PAPER_STATIC_MASS,
    "height": PAPER_CUP_HEIGHT,
    "radius": PAPER_CUP_RADIUS,
    "sound_speed": 340.0,
    "loss_tangent": 0.2,
    "wall_drag": 300.0,
    "exponent": 1.0 / 3.0,
}

_SMALL = 1e-4  # |x| below which the series of tan(x)/x and 2J1(x)/(xJ0(x)) are used


# ---------------------------------------------------------------------------------- helpers
def _omega(omega):
    w = finite_array("omega", omega)
    return np.asarray(w, dtype=complex)


def _pos(name, value, *, allow_zero=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a real number, got {value!r}.") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"`{name}` must be finite and {bound}, got {value!r}.")
    return v


def _tanc(x):
    """tan(x)/x for complex x, with its Taylor series near 0 (no 0/0)."""
    x = np.asarray(x, dtype=complex)
    out = np.empty_like(x)
    small = np.abs(x) < _SMALL
    xs = x[small]
    out[small] = 1 + xs**2 / 3 + 2 * xs**4 / 15
    xl = x[~small]
    out[~small] = np.tan(xl) / xl  # numpy's complex tan saturates to ±i, no overflow
    return out


def _sqrt_upper(z):
    """Square root with Im ≥ 0 (the decaying wave number for e^(−iωt))."""
    r = np.sqrt(np.asarray(z, dtype=complex))
    return np.where(r.imag < 0, -r, r)


# ---------------------------------------------------------------------------- Models I, II
def model_one(omega, static_mass, height, density, bulk_modulus, tau=0.0):
    """Model I: a lossy fluid column supported by the bottom, Eq. `fluid1`.

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (complex allowed).
    static_mass : float
        M₀ = πa²Lρ, kg.
    height : float
        Column height L, m.
    density : float
        ρ, kg/m³.
    bulk_modulus : float
        K₀, Pa; the sound speed is V = √(K₀/ρ).
    tau : float, optional
        Damping time τ ≥ 0 of the lossy modulus K = K₀(1 − iωτ), s.

    Returns
    -------
    ndarray of complex
        M̃(ω) = M₀ tan(qL)/(qL), q = ω√(ρ/K).

    Notes
    -----
    With e^(−iωt), K = K₀(1 − iωτ) has Im K < 0 for ω > 0, which gives ωM₂ ≥ 0 (passive).
    tan(qL)/(qL) is even in q, so the branch of the square root does not matter. Lossless
    peaks sit at qL = π/2, 3π/2, … (L = λ/4, 3λ/4, …).

    Examples
    --------
    >>> import numpy as np
    >>> m = model_one(2 * np.pi * 100.0, 0.015, 0.03, 1000.0, 2.2e9)
    >>> bool(abs(m - 0.015) < 1e-6)
    True
    """
    w = _omega(omega)
    m0 = _pos("static_mass", static_mass)
    L = _pos("height", height)
    rho = _pos("density", density)
    k0 = _pos("bulk_modulus", bulk_modulus)
    tau = _pos("tau", tau, allow_zero=True)
    K = k0 * (1 - 1j * w * tau)
    qL = w * np.sqrt(rho / K) * L
    return m0 * _tanc(qL)


def _bessel_ratio_j1j0(x):
    """2 J₁(x)/(x J₀(x)) with exponentially scaled Bessel functions and a series near 0."""
    x = np.asarray(x, dtype=complex)
    out = np.empty_like(x)
    small = np.abs(x) < _SMALL
    xs = x[small]
    out[small] = 1 + xs**2 / 8 + xs**4 / 48
    xl = x[~small]
    # jve(v, z) = jv(v, z) exp(-|Im z|): the common factor cancels in the ratio
    out[~small] = 2 * special.jve(1, xl) / (xl * special.jve(0, xl))
    return out


def model_two(omega, static_mass, radius, density, viscosity):
    """Model II: a very viscous, infinitely compressible fluid in a cylinder, Eq. `fluid2`.

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (complex allowed).
    static_mass : float
        M₀, kg.
    radius : float
        Cylinder radius a, m.
    density : float
        ρ, kg/m³.
    viscosity : float
        Shear viscosity η, Pa·s.

    Returns
    -------
    ndarray of complex
        M̃(ω) = 2M₀ J₁(κa)/[κa J₀(κa)], κ = √(iρω/η).

    Notes
    -----
    κ is taken with Im κ ≥ 0 (the wave decaying away from the wall); the ratio is even in κ,
    so this only fixes which Bessel evaluations are made. ``scipy.special.jve`` scales out
    e^(|Im κa|), so large |κa| (thin skin depth) neither overflows nor loses accuracy; the
    high-frequency limit is `model_two_hf` (Eq. `hfluid`).
    """
    w = _omega(omega)
    m0 = _pos("static_mass", static_mass)
    a = _pos("radius", radius)
    rho = _pos("density", density)
    eta = _pos("viscosity", viscosity)
    kappa = _sqrt_upper(1j * rho * w / eta)
    return m0 * _bessel_ratio_j1j0(kappa * a)


# ------------------------------------------------------------------------ discrete chain
def chain_1d(omega, mass, gamma, n):
    """A row of point masses with nearest-neighbour dashpots between two walls, Eq. `onerow`.

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (complex allowed).
    mass : float
        Mass m of each particle, kg.
    gamma : float
        Dashpot constant γ (force γ(v_j − v_i)), kg/s.
    n : int
        N ≥ 0: particles j = −N … N (2N + 1 of them), walls at j = ±(N + 1) moving with W
        (Eqs. `1Dvd`, `1Dvda`).

    Returns
    -------
    ndarray of complex
        M̃_1D(ω); → (2N + 1)m as ω → 0 and → 2iγ/ω (Eq. `hflim2`) as ω → ∞.

    Notes
    -----
    The roots y± of Eq. `y1` satisfy y₊y₋ = 1; with y = e^(−s), Re s ≥ 0, and
    sinh(s/2) = √(−imω/(4γ)), Eq. `onerow` is rewritten, without any growing power, as

        M̃ = (2iγ/ω) (1 − e^(−s)) (1 − e^(−(2N+1)s)) / (1 + e^(−2(N+1)s))

    using ``expm1`` (no cancellation at low ω). Only |r| = |y₋/y₊| = |e^(−2s)| ≤ 1 is ever
    raised to a power, so N in the thousands (or millions) stays finite and exact.
    """
    w = _omega(omega)
    m = _pos("mass", mass)
    g = _pos("gamma", gamma)
    if isinstance(n, bool) or not float(n).is_integer() or n < 0:
        raise ValueError(f"`n` must be an integer >= 0, got {n!r}.")
    n = int(n)
    shape = w.shape
    w = np.atleast_1d(w)
    out = np.empty(w.shape, dtype=complex)
    zero = w == 0
    out[zero] = (2 * n + 1) * m
    wz = w[~zero]
    s = 2 * np.arcsinh(np.sqrt(-1j * m * wz / (4 * g)))
    s = np.where(s.real < 0, -s, s)
    num = np.expm1(-s) * np.expm1(-(2 * n + 1) * s)
    den = 1 + np.exp(-2 * (n + 1) * s)
    out[~zero] = 2j * g / wz * num / den
    return out.reshape(shape)


def chain_to_continuum(mass, gamma, n, spacing, area):
    """Continuum parameters (ρ, η, T) of the chain of `chain_1d`, for Eq. `NS1D`.

    The chain is a discretised Navier–Stokes slab: ρ = m/(A b), η = γ b/A and wall separation
    T = 2(N + 1) b for spacing b and cross-section A (§`sec:contmod`).

    Returns
    -------
    dict
        ``density``, ``viscosity``, ``separation``.
    """
    m = _pos("mass", mass)
    g = _pos("gamma", gamma)
    b = _pos("spacing", spacing)
    A = _pos("area", area)
    if not float(n).is_integer() or n < 0:
        raise ValueError(f"`n` must be an integer >= 0, got {n!r}.")
    return {"density": m / (A * b), "viscosity": g * b / A, "separation": 2 * (int(n) + 1) * b}


def navier_stokes_1d(omega, density, viscosity, separation, area):
    """Viscous slab between two walls moving together, Eq. `NS1D`.

    Returns
    -------
    ndarray of complex
        M̃_NS(ω) = A (2ρ/κ) tan(κT/2) = ρAT tan(κT/2)/(κT/2), κ = √(iρω/η).
    """
    w = _omega(omega)
    rho = _pos("density", density)
    eta = _pos("viscosity", viscosity)
    T = _pos("separation", separation)
    A = _pos("area", area)
    kappa = _sqrt_upper(1j * rho * w / eta)
    return rho * A * T * _tanc(kappa * T / 2)


# ------------------------------------------------------------------- high-frequency limits
def _sqrt_i_over_omega(w):
    """√(i/ω), principal branch: analytic in the upper half plane, cut on −i·ℝ₊."""
    return np.sqrt(1j / w)


def model_two_hf(omega, radius, height, density, viscosity):
    """High-frequency limit of Model II, Eq. `hfluid`: M̃ → 2πaL √(iηρ/ω)."""
    w = _omega(omega)
    a = _pos("radius", radius)
    L = _pos("height", height)
    rho = _pos("density", density)
    eta = _pos("viscosity", viscosity)
    return 2 * np.pi * a * L * np.sqrt(eta * rho) * _sqrt_i_over_omega(w)


def navier_stokes_1d_hf(omega, density, viscosity, area):
    """High-frequency limit of Eq. `NS1D`, Eq. `hfNS1D`: M̃_NS → 2A √(iηρ/ω)."""
    w = _omega(omega)
    rho = _pos("density", density)
    eta = _pos("viscosity", viscosity)
    A = _pos("area", area)
    return 2 * A * np.sqrt(eta * rho) * _sqrt_i_over_omega(w)


def contact_damping_hf(omega, wall_damping):
    """High-frequency limit for dashpots to the walls, Eq. `hflim2`: M̃ → iΣB_iw/ω."""
    w = _omega(omega)
    b = _pos("wall_damping", wall_damping)
    return 1j * b / w


def spring_hf(omega, wall_stiffness):
    """High-frequency limit for springs to the walls, Eq. `hflim3`: M̃ → −ΣK_iw^∞/ω²."""
    w = _omega(omega)
    k = _pos("wall_stiffness", wall_stiffness)
    return -k / w**2


def relaxation_spring(omega, k0, k_inf, tau):
    """A spring with an internal relaxation time, Eq. `relaxtime`.

    K(ω) = K∞ + (K₀ − K∞)/(1 − iωτ): K₀ at ω → 0, K∞ at ω → ∞; passive (Im K ≤ 0 for ω > 0)
    when K∞ ≥ K₀.
    """
    w = _omega(omega)
    k0 = float(k0)
    k_inf = float(k_inf)
    if not (np.isfinite(k0) and np.isfinite(k_inf)):
        raise ValueError("`k0` and `k_inf` must be finite.")
    tau = _pos("tau", tau, allow_zero=True)
    return k_inf + (k0 - k_inf) / (1 - 1j * w * tau)


# ------------------------------------------------------------------------ granular column
@functools.lru_cache(maxsize=64)
def _first_zero(nu):
    """First positive zero of J_{−ν}, 0 ≤ ν < 1/2 (between π/2·… and j₀,₁)."""
    from scipy.optimize import brentq

    f = lambda x: special.jv(-nu, x)  # noqa: E731
    # J_{-ν} decreases from +∞ (ν > 0) or 1 (ν = 0); its first zero lies in (0.5, 2.5)
    return brentq(f, 0.5, 2.5, xtol=1e-15, rtol=1e-15)


@functools.lru_cache(maxsize=64)
def _collocation(n, p):
    """Chebyshev collocation of (2−p)² s w'' + (2−p) w' on s ∈ [0, 1], w(1) = 0.

    Returns the eigen-decomposition used for all frequencies at once: eigenvalues Λ_k of the
    operator, and the bottom-derivative and integral functionals projected on the modes.
    """
    # Chebyshev points x_j = cos(πj/(n−1)), j = 0 at s = 1 (bottom), j = n−1 at s = 0 (top)
    j = np.arange(n)
    x = np.cos(np.pi * j / (n - 1))
    c = np.ones(n)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** j
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1 / c) / (X + np.eye(n))
    D -= np.diag(D.sum(axis=1))
    s = (x + 1) / 2
    Ds = 2 * D
    Op = (2 - p) ** 2 * s[:, None] * (Ds @ Ds) + (2 - p) * Ds
    Opr = Op[1:, 1:]  # w(s=1) = 0 eliminated; the ODE itself holds at s = 0 (regular point)
    lam, V = np.linalg.eig(Opr)
    ones = np.linalg.solve(V, np.ones(n - 1))
    bottom = Ds[0, 1:] @ V  # w'(1) functional on the modes
    # ∫₀¹ w(s) s^(−α) ds with α = (1−p)/(2−p), by Gauss–Jacobi on the interpolant
    alpha = (1 - p) / (2 - p)
    xg, wg = special.roots_jacobi(n + 2, 0.0, -alpha)
    # barycentric interpolation matrix from the Chebyshev points to xg
    bw = (-1.0) ** j
    bw[0] *= 0.5
    bw[-1] *= 0.5
    diff = xg[:, None] - x[None, :]
    P = bw[None, :] / diff
    P /= P.sum(axis=1, keepdims=True)
    integral = 2.0 ** (alpha - 1) * (wg @ P)[1:] @ V
    return lam, ones, bottom, integral


def _loss_factor(w, loss_tangent, loss_model, omega_ref):
    """Frequency factor s(ω) of the complex modulus C(ω) = C s(ω)."""
    if loss_model == "kelvin-voigt":
        return 1 - 1j * w * (loss_tangent / omega_ref)
    if loss_model == "constant-q":
        g = 2 * np.arctan(loss_tangent) / np.pi
        with np.errstate(divide="ignore", invalid="ignore"):
            return (-1j * w / omega_ref) ** g
    raise ValueError(f"`loss_model` must be 'kelvin-voigt' or 'constant-q', got {loss_model!r}.")


def _column_calibration(static_mass, height, radius, sound_speed, exponent):
    """Density, area, ω_ref = 2πV/4L, ν = (1−p)/(2−p), the first zero j of J_{−ν} and
    μ_ref = ((2−p) j/2)²: the lossless, drag-free column resonates exactly at V/4L."""
    p = exponent
    rho = static_mass / (np.pi * radius**2 * height)
    nu = (1 - p) / (2 - p)
    j = _first_zero(nu)
    return (rho, np.pi * radius**2, 2 * np.pi * sound_speed / (4 * height), nu, j,
            ((2 - p) * j / 2) ** 2)


def granular_modulus(depth, *, height, density, sound_speed, exponent=1.0 / 3.0):
    """Lossless longitudinal modulus M(z) = C z^p of `granular_column`, Pa.

    C is set so that the lossless, drag-free column has its first resonance at
    f = V/(4L) (Eq. `res` with V = `sound_speed`).
    """
    L = _pos("height", height)
    rho = _pos("density", density)
    V = _pos("sound_speed", sound_speed)
    p = float(exponent)
    if not 0 <= p < 1:
        raise ValueError(f"`exponent` must lie in [0, 1), got {exponent!r}.")
    z = np.asarray(depth, dtype=float)
    if np.any(z < 0) or np.any(z > L * (1 + 1e-12)):
        raise ValueError("`depth` must lie in [0, height].")
    nu = (1 - p) / (2 - p)
    jz = _first_zero(nu)
    omega_ref = 2 * np.pi * V / (4 * L)
    C = rho * omega_ref**2 * 4 * L ** (2 - p) / (jz**2 * (2 - p) ** 2)
    return C * z**p


def granular_column(omega, *, static_mass=GRANULAR_DEFAULTS["static_mass"],
                    height=GRANULAR_DEFAULTS["height"], radius=GRANULAR_DEFAULTS["radius"],
                    sound_speed=GRANULAR_DEFAULTS["sound_speed"],
                    loss_tangent=GRANULAR_DEFAULTS["loss_tangent"],
                    wall_drag=GRANULAR_DEFAULTS["wall_drag"],
                    exponent=GRANULAR_DEFAULTS["exponent"], loss_model="kelvin-voigt",
                    split=False, n_nodes=40, method="collocation"):
    """Continuum granular medium in a cylindrical cup: the virtual rig's stand-in for grains.

    A 1-D column of height L and radius a, density ρ = M₀/(πa²L), free at the top and bonded
    to the cup bottom, with

    - a longitudinal modulus growing with depth z below the free surface as Hertz contacts
      predict, M(z) = C z^p (p = 1/3: contact stiffness ∝ F^(1/3) and pressure ∝ z), C set by
      the effective sound speed V so that the lossless, drag-free column resonates at
      f = V/(4L) (Eq. `res`); see `granular_modulus`;
    - loss: M(z, ω) = M(z) χ(ω) with χ = 1 − iω tanδ/ω_ref (``"kelvin-voigt"``, Eq. `fdep`;
      a macroscopic viscosity with ω_(e−v) = ω_ref/tanδ) or χ = (−iω/ω_ref)^(2 arctan(tanδ)/π)
      (``"constant-q"``, a causal constant loss tangent), ω_ref = 2πV/(4L);
    - side-wall shear drag: a viscous boundary layer of effective viscosity η_w = `wall_drag`
      on the wall, force per unit length −ω² m_w (W − u), m_w = 2πa √(iρη_w/ω) — the
      Model II wall law whose high-frequency limit is Eq. `hfluid`, giving M₂ ∝ ω^(−1/2).

    In terms of the displacement relative to the cup, w = u − W, the column obeys

        A (M χ w′)′ + ω²(ρA + m_w) w = −ω²ρA W,   M w′ = 0 at z = 0,  w = 0 at z = L,

    and M̃ = (bottom force + side force)/(−ω²W), bottom force A M χ w′(L), side force
    ω² m_w ∫w dz.

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s; complex allowed (analytic in the upper half plane).
    static_mass, height, radius : float
        M₀ (kg), L (m), a (m). Defaults: the paper's cup filled with tungsten, see
        `PAPER_STATIC_MASS`.
    sound_speed : float
        Effective sound speed V = 4 L f_g of the lossless drag-free column, m/s.
    loss_tangent : float
        tanδ of the modulus at ω_ref (≥ 0).
    wall_drag : float
        Effective wall viscosity η_w, Pa·s (0: no side drag, all of M̃ on the bottom).
    exponent : float
        p in M ∝ z^p, 0 ≤ p < 1 (0: uniform modulus, which is Model I).
    loss_model : {"kelvin-voigt", "constant-q"}
    split : bool
        Also return the bottom and side parts.
    n_nodes : int
        Chebyshev collocation points (``method="collocation"``).
    method : {"collocation", "bessel"}
        ``"collocation"`` solves the boundary-value problem numerically in the variable
        s = (z/L)^(2−p), in which the solution is analytic (spectral convergence);
        ``"bessel"`` is the closed form in Bessel functions of order −(1−p)/(2−p), exact for
        this profile (used to check the solver).

    Returns
    -------
    ndarray of complex, or dict
        M̃(ω), or with ``split=True`` a dict with ``"bottom"``, ``"side"``, ``"total"``.

    Notes
    -----
    Because the loss factor and the drag do not depend on depth, the problem for all ω reduces
    to one operator: (2−p)² s w″ + (2−p) w′ + μ(1 + ε) w = −μ (W = 1) in s = (z/L)^(2−p),
    with μ = ω²ρL²/(M(L)χ(ω)) and
    ε = m_w/(ρA). The collocation operator is diagonalised once (cached per n_nodes, p) and
    every ω costs O(n_nodes). Closed form: with X = 2√(μ(1+ε))/(2−p), ν = (1−p)/(2−p) and
    G = 2J_{1−ν}(X)/((2−p)X J_{−ν}(X)), M̃_bottom = M₀G, M̃_side = M₀ε(1−G)/(1+ε)
    (G = tan X/X for p = 0).

    With the defaults (V = 340 m/s, tanδ = 0.2, η_w = 300 Pa·s, p = 1/3, the paper's cup,
    M₀ = 0.180 kg) the main resonance — the pole of M̃ in the lower half plane — is at
    f_g = 2545 Hz with Q_g = 3.1, the next at 6988 Hz with Q = 1.5 (`granular_column_poles`);
    |M̃| peaks at 2.5 M₀ near 2.48 kHz (M₁ at 2.26 kHz, M₂ at 2.62 kHz). The tail of M₂ has
    a log–log slope ≈ −0.55 over 5–20 kHz, −0.65 over 10–40 kHz and −0.50 over
    0.1–1 MHz (the side part → Eq. `hfluid` with η = η_w; the bottom part → the viscous
    column of the Kelvin–Voigt modulus). Collocation error against the closed form:
    < 1e-10 up to 40 kHz for n_nodes ≥ 16, < 1e-9 up to 1 MHz for n_nodes ≥ 32
    (benchmarks/bench_models.py).
    """
    w = _omega(omega)
    m0 = _pos("static_mass", static_mass)
    L = _pos("height", height)
    a = _pos("radius", radius)
    V = _pos("sound_speed", sound_speed)
    tand = _pos("loss_tangent", loss_tangent, allow_zero=True)
    eta_w = _pos("wall_drag", wall_drag, allow_zero=True)
    p = float(exponent)
    if not 0 <= p < 1:
        raise ValueError(f"`exponent` must lie in [0, 1), got {exponent!r}.")
    if method not in ("collocation", "bessel"):
        raise ValueError(f"`method` must be 'collocation' or 'bessel', got {method!r}.")
    if isinstance(n_nodes, bool) or not float(n_nodes).is_integer() or n_nodes < 4:
        raise ValueError(f"`n_nodes` must be an integer >= 4, got {n_nodes!r}.")
    n_nodes = int(n_nodes)
    rho, area, omega_ref, nu, jz, mu_ref = _column_calibration(m0, L, a, V, p)

    shape = w.shape
    w = np.atleast_1d(w).ravel()
    zero = w == 0
    wz = np.where(zero, 1.0, w)
    s = _loss_factor(wz, tand, loss_model, omega_ref)
    mu = (wz / omega_ref) ** 2 * mu_ref / s
    if eta_w > 0:
        m_w = 2 * np.pi * a * np.sqrt(rho * eta_w) * _sqrt_i_over_omega(wz)
        eps = m_w / (rho * area)
    else:
        eps = np.zeros_like(wz)
    lam_T = mu * (1 + eps)

    if method == "bessel":
        X = 2 * _sqrt_upper(lam_T) / (2 - p)
        G = np.empty_like(X)
        small = np.abs(X) < 1e-6
        G[small] = 1 + lam_T[small] / (3 - p)  # series of the Bessel ratio
        Xl = X[~small]
        G[~small] = 2 * special.jve(1 - nu, Xl) / ((2 - p) * Xl * special.jve(-nu, Xl))
        bottom = m0 * G
        side = m0 * eps * (1 - G) / (1 + eps)
    else:
        lam, ones, dvec, qvec = _collocation(n_nodes, p)
        den = lam[None, :] + lam_T[:, None]
        # w = −μ Σ_k V_k ones_k/(Λ_k + μ(1+ε)); bottom: M₀ (2−p) w′(1)/(−μ)
        sb = (dvec * ones)[None, :] / den
        si = (qvec * ones)[None, :] / den
        bottom = m0 * (2 - p) * sb.sum(axis=1)
        # side: −m_w ∫w dz = −m_w (L/(2−p)) ∫ w s^(−α) ds = M₀ ε μ/(2−p) Σ …
        side = m0 * eps * mu / (2 - p) * si.sum(axis=1)
    bottom = np.where(zero, m0, bottom)
    side = np.where(zero, 0.0, side)
    total = bottom + side
    if split:
        return {"bottom": bottom.reshape(shape), "side": side.reshape(shape),
                "total": total.reshape(shape)}
    return total.reshape(shape)


def granular_column_poles(n_modes=1, *, tol=1e-12, maxiter=100, **params):
    """Complex resonance frequencies (poles of M̃ in the lower half plane) of `granular_column`.

    Solves μ(ω)(1 + ε(ω)) = ((2−p) j_k/2)² for the k-th zero j_k of J_{−ν} by Newton's method
    on the closed form, started from the lossless drag-free ω_k; returns ``n_modes`` complex
    ω (rad/s). ``f = Re ω/2π``, ``Q = Re ω/(2|Im ω|)``.
    """
    unknown = set(params) - set(GRANULAR_DEFAULTS) - {"loss_model"}
    if unknown:
        raise ValueError(f"unknown parameter(s) of granular_column: {sorted(unknown)}")
    if isinstance(n_modes, bool) or not float(n_modes).is_integer() or n_modes < 1:
        raise ValueError(f"`n_modes` must be an integer >= 1, got {n_modes!r}.")
    n_modes = int(n_modes)
    granular_column(1.0, **params)  # validates the parameters
    pr = dict(GRANULAR_DEFAULTS)
    pr.update({k: v for k, v in params.items() if k in GRANULAR_DEFAULTS})
    loss_model = params.get("loss_model", "kelvin-voigt")
    m0, L, a = pr["static_mass"], pr["height"], pr["radius"]
    V, tand, eta_w, p = pr["sound_speed"], pr["loss_tangent"], pr["wall_drag"], pr["exponent"]
    rho, area, omega_ref, nu, j1, mu_ref = _column_calibration(m0, L, a, V, p)
    # zeros of J_{−ν}: bracket successive sign changes
    from scipy.optimize import brentq

    zeros = [j1]
    x = j1 + 0.5
    while len(zeros) < n_modes:
        step = 0.25
        while special.jv(-nu, x) * special.jv(-nu, x + step) > 0:
            x += step
        zeros.append(brentq(lambda t: special.jv(-nu, t), x, x + step, xtol=1e-15))
        x = zeros[-1] + 0.5

    def h(wc):
        s = _loss_factor(np.asarray([wc]), tand, loss_model, omega_ref)[0]
        mu = (wc / omega_ref) ** 2 * mu_ref / s
        eps = 0.0
        if eta_w > 0:
            eps = 2 * np.pi * a * np.sqrt(rho * eta_w) * np.sqrt(1j / wc) / (rho * area)
        return mu * (1 + eps)

    poles = []
    for jk in zeros[:n_modes]:
        target = ((2 - p) * jk / 2) ** 2
        wc = complex(omega_ref * jk / j1)
        for _ in range(maxiter):
            f = h(wc) - target
            dw = 1e-7 * abs(wc)
            df = (h(wc + dw) - h(wc - dw)) / (2 * dw)
            step = f / df
            wc -= step
            if abs(step) < tol * abs(wc):
                break
        else:
            raise RuntimeError("granular_column_poles: Newton did not converge.")
        poles.append(wc)
    return np.asarray(poles)


def humid_granular_column(omega, contacts, *, dry_sound_speed, split=False, **params):
    """`granular_column` whose contacts are the humidity-mediated ones of `analysis.humidity`.

    The grains form two interpenetrating contact networks: the humid contacts (fraction
    1 − s of the grains) and the solid-on-solid ones (fraction s). In each, the modulus scales
    as the contact stiffness, so the sound speed is V = V₀ √(k/k₀), and the loss tangent is the
    contacts' (Kelvin–Voigt: the film is a viscous dashpot); M̃ is the fraction-weighted sum
    of the two columns, so M̃(0) = M₀ for any state.

    Parameters
    ----------
    omega : array_like
        Angular frequency (rad/s), complex allowed.
    contacts : dict
        :meth:`analysis.humidity.ContactLaw.properties` at one time (scalars).
    dry_sound_speed : float
        V₀, the sound speed of the first dry packing (m/s).
    split : bool
        Return ``{"humid", "solid", "total"}`` (and each column's bottom/side under
        ``"parts"``).
    **params
        Other keywords of `granular_column` (static_mass, height, radius, wall_drag,
        exponent, n_nodes).
    """
    bad = {"sound_speed", "loss_tangent", "loss_model", "split"} & set(params)
    if bad:
        raise ValueError(f"humid_granular_column sets {sorted(bad)} itself.")
    V0 = _pos("dry_sound_speed", dry_sound_speed)
    s = float(np.asarray(contacts["solid_fraction"]))
    if not 0 <= s <= 1:
        raise ValueError(f"`solid_fraction` must lie in [0, 1], got {s!r}.")
    humid = granular_column(omega, sound_speed=V0 * math.sqrt(float(contacts["stiffness"])),
                            loss_tangent=float(contacts["loss"]), **params)
    solid = granular_column(omega, sound_speed=V0 * math.sqrt(
        float(contacts["solid_stiffness"])), loss_tangent=float(contacts["solid_loss"]),
        **params)
    total = (1 - s) * humid + s * solid
    if split:
        return {"humid": (1 - s) * humid, "solid": s * solid, "total": total}
    return total
