"""Flexural resonances of a free–free bar, with and without a loaded cavity (Appendix A).

The bar is a Timoshenko beam (Eq. `tim`) written in its two-field form: transverse
displacement w(x) and cross-section rotation ψ(x), with bending moment M = EIψ′ and shear
force Q = kGA(w′ − ψ),

    −ρAω² w = Q′,        −ρIω² ψ = M′ + Q,

which eliminates to Eq. `tim` for w. Time dependence is e^(−iωt); a loss factor η makes every
stiffness (E, μ and the hinge) complex, ``E(1 − iη)``, so resonances lie in the lower half plane
with Q ≈ 1/η.

The cavity bar (Appendix A) is solved on the half bar 0 < x < L/2 for symmetric modes: at the
centre a point mass M̃(ω) − M_h (Eqs. `density2`, `accbc`) and a hinge whose bending angle is
proportional to the bending moment (Eq. `bm`); force- and moment-free ends (Eqs. `fend`,
`Tend`). Complex normal modes are zeros of det H(ω), found by Muller's method; Eqs.
`pertheory`/`Ione` give the first-order shift.

Numerics: lengths are scaled by ℓ = L/2 and frequencies by Ω = ωℓ√(ρ/E). For each of the two
wavenumbers s (s² roots of the dispersion relation) the two solutions are represented either by
the entire functions cosh(sx), sinh(sx)/s (when |Re s|·ℓ ≤ 1) or by exponentials decaying away
from each end of the segment (otherwise), so no term grows and nothing overflows at high modes
or far from the real axis. The determinant returned to Muller is the analytic one of the
cosh/sinh basis divided by Ω⁴ (the rigid-body root at ω = 0), carried as a well-scaled
mantissa times exp(p(ω) − p(ω_seed)).

Modelling choices (the paper leaves them open): the hinge angle of Eq. `bm` is the jump of the
section rotation ψ (not of w′); the hinge compliance carries the same loss factor as the
steel. With these, the paper's bar calibrates to ξ ≈ 1.470 × 10⁻⁶ rad/(N·m) and I₁ = 2.28 for
the density without the cavity's steel (the value consistent with the full theory to first
order); the uniform density over the same mode gives 2.11, the paper's "≈ 2.1".

References
----------
Valenza et al., *Dynamic effective mass of granular media and the attenuation of
structure-borne sound*, Appendix A and §`sec:perth`.

Examples
--------
>>> from analysis import paper                  # the paper's numbers (bar, cavity, f₀, Q₀)
>>> bar = Bar(**paper.BAR, loss_factor=loss_factor_for_q(paper.BAR_Q0))
>>> cbar = CavityBar(bar, **paper.CAVITY).calibrate_hinge(paper.BAR_F0_HZ)
>>> mode = cbar.modes(0.1)[0]          # 100 g, frequency independent
>>> round(mode.f_hz, 1), round(mode.q)
(2846.9, 1004)
>>> round(cbar.i1(), 2), round(cbar.i1(include_cavity=False), 2)
(2.28, 2.11)
"""

import warnings

import numpy as np
from scipy.optimize import brentq

from analysis import paper

#: βL of the fundamental free–free Euler–Bernoulli mode (root of cos βL cosh βL = 1).
BETA_L_FREE_FREE = 4.730040744862704
#: Above this |Re s|·(segment length) a wavenumber uses the end-decaying exponential basis.
_EXP_SWITCH = 1.0
#: Relative distance below which two Muller roots are the same mode.
_DEDUP_RTOL = 1e-7
#: Gauss–Legendre order for the modal integrals of Eq. `Ione`.
_GAUSS_ORDER = 96


def loss_factor_for_q(q):
    """The structural loss factor η that gives a bar mode the quality factor `q` (Eq. `Q2`).

    :class:`Bar` applies η to every stiffness (E, μ and the hinge), so each mode is
    ω = ω_lossless √(1 − iη), and Q = Re ω / (2|Im ω|) = 1/(2 tan(θ/2)) with tan θ = η:
    hence η = tan(2 arctan(1/(2Q))) = 1/Q + O(1/Q³).

    >>> round(1 / loss_factor_for_q(1004.0), 6)
    1003.999751
    """
    q = float(q)
    if not (np.isfinite(q) and q > 0.5):
        raise ValueError(f"`q` must be a finite quality factor above 1/2, got {q!r}.")
    return float(np.tan(2 * np.arctan(1 / (2 * q))))


# ----------------------------------------------------------------------------- validation

def _positive(name, value, *, allow_zero=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a real number, got {value!r}.") from None
    if not np.isfinite(v):
        raise ValueError(f"`{name}` must be finite, got {value!r}.")
    if v < 0 or (v == 0 and not allow_zero):
        what = "non-negative" if allow_zero else "positive"
        raise ValueError(f"`{name}` must be {what}, got {value!r}.")
    return v


def _omega_array(omega):
    w = np.asarray(omega, dtype=complex)
    if w.size == 0:
        raise ValueError("`omega` is empty.")
    if not np.all(np.isfinite(w)):
        raise ValueError("`omega` must be finite (it contains NaN or inf).")
    if np.any(w == 0):
        raise ValueError("`omega` must be non-zero (a free bar has a rigid-body mode at ω = 0).")
    return w


def _mass_function(effective_mass):
    """Return M̃ as a callable of complex ω (arrays allowed), validating a constant."""
    if callable(effective_mass):
        def call(omega):
            try:
                value = np.asarray(effective_mass(omega), dtype=complex)
                value = np.broadcast_to(value, np.shape(omega))
            except (TypeError, ValueError):
                # A scalar-only callable: evaluate point by point.
                value = np.array([complex(effective_mass(complex(z)))
                                  for z in np.ravel(omega)]).reshape(np.shape(omega))
            if not np.all(np.isfinite(value)):
                raise ValueError("`effective_mass` returned non-finite values (NaN or inf) "
                                 "at some omega.")
            return value
        return call
    try:
        m = complex(effective_mass)
    except (TypeError, ValueError):
        raise ValueError("`effective_mass` must be a number or a callable of omega, "
                         f"got {effective_mass!r}.") from None
    if not np.isfinite(m):
        raise ValueError(f"`effective_mass` must be finite, got {effective_mass!r}.")
    return lambda omega: np.full(np.shape(omega), m, dtype=complex)


# ----------------------------------------------------------------------------- the kernel

def _sinhc(s, y):
    """sinh(s·y)/s, entire in s², accurate for small |s·y| (y a scalar)."""
    if y == 0:
        return np.zeros_like(s)
    z = s * y
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.sinh(z) / s
    small = np.flatnonzero(np.abs(z) < 0.1)
    if small.size:
        z2 = z[small] ** 2
        out[small] = y * (1 + z2 / 6 * (1 + z2 / 20 * (1 + z2 / 42 * (1 + z2 / 72
                                                                      * (1 + z2 / 110)))))
    return out


def _wavenumbers(W2, gamma, kappa):
    """The two roots s² of s⁴ + Ω²(1 + 1/κ)s² + (Ω²/κ)(Ω² − γ) = 0 (Eq. `tim`, scaled)."""
    b = W2 * (1 + 1 / kappa)
    c = (W2 / kappa) * (W2 - gamma)
    sq = np.sqrt(b * b - 4 * c)
    t_plus, t_minus = -(b + sq) / 2, -(b - sq) / 2
    t = np.where(np.abs(t_plus) >= np.abs(t_minus), t_plus, t_minus)
    with np.errstate(invalid="ignore", divide="ignore"):
        other = np.where(t != 0, c / np.where(t != 0, t, 1), 0)
    return t, other


def _waves(W2, gamma, kappa):
    """Per-wavenumber data (s², s, g, h) for both roots, and Q̂ of the w-even solution."""
    q_shear = -gamma * W2 / kappa
    out = []
    for s2 in _wavenumbers(W2, gamma, kappa):
        s = np.sqrt(s2)                               # Re s ≥ 0
        out.append((s2, s, s2 + W2 / kappa, -(s2 - gamma + W2) / gamma))
    return out, q_shear


def _columns(W2, gamma, kappa, xs, a, b, waves=None):
    """State vectors (ŵ, ψ, Q̂, M̂) of four independent solutions on the segment [a, b].

    Parameters
    ----------
    W2 : complex ndarray, shape (n,)
        Ω² = ρω²ℓ²/E_c (E_c the complex Young modulus).
    xs : float or sequence of float
        Evaluation points (scaled by ℓ), a ≤ x ≤ b.

    Returns
    -------
    cols : ndarray (n, 4, 4), or a list of them if `xs` is a sequence
        ``cols[k, i, j]``: component i of solution j at x. ŵ = w/ℓ, Q̂ = Qℓ²/(E_cI),
        M̂ = Mℓ/(E_cI).
    logc : ndarray, shape (n,)
        det of the cosh/sinh basis = det of this basis × exp(logc) (for any 4 rows).

    Notes
    -----
    For a wavenumber with |Re s|·(b − a) ≤ 1 the pair is cosh(s(x−a)), sinh(s(x−a))/s
    (w-even: ŵ = C, ψ = gS; ψ-even: ψ = C, ŵ = hS with g = s² + Ω²/κ, h = −(s² − γ + Ω²)/γ),
    entire in s². Otherwise it is e^{s(x−b)}(s, g, Q̂, sg)/n and e^{−s(x−a)}(−s, g, Q̂, −sg)/n,
    each bounded by 1 on the segment; the change of basis has determinant
    exp(s(b−a))·n²/(2sg), accumulated in `logc`.
    """
    single = np.isscalar(xs)
    xs = [float(xs)] if single else [float(x) for x in xs]
    if waves is None:
        waves = _waves(W2, gamma, kappa)
    roots, q_shear = waves
    n = W2.shape[0]
    # Built as (column, component, n) so every write is contiguous; transposed at the end.
    cols = [np.empty((4, 4, n), dtype=complex) for _ in xs]
    logc = np.zeros(n, dtype=complex)
    span = b - a
    for j, (s2, s, g, h) in enumerate(roots):
        use_exp = np.abs(s.real) * span > _EXP_SWITCH
        any_exp, all_exp = bool(use_exp.any()), bool(use_exp.all())
        if any_exp:
            se = np.where(use_exp, s, 1.0) if not all_exp else s
            ge = np.where(use_exp, g, 1.0) if not all_exp else g
            norm = np.sqrt(np.abs(se) ** 2 + np.abs(ge) ** 2 + np.abs(q_shear) ** 2
                           + np.abs(se * ge) ** 2)
            corr = se * span + 2 * np.log(norm) - np.log(2 * se * ge)
            logc += np.where(use_exp, corr, 0) if not all_exp else corr
        so = np.where(use_exp, 0, s) if any_exp else s
        k1, k2 = 2 * j, 2 * j + 1
        for c, x in zip(cols, xs, strict=True):
            if not all_exp:
                y = x - a
                C = np.cosh(so * y) if y else np.ones_like(so)
                S = _sinhc(so, y)
                c[k1] = (C, g * S, q_shear * S, g * C)
                c[k2] = (h * S, C, gamma * (h - 1) * C, s2 * S)
            if any_exp:
                ep = np.exp(se * (x - b)) / norm
                em = np.exp(-se * (x - a)) / norm
                e1 = (se * ep, ge * ep, q_shear * ep, se * ge * ep)
                e2 = (-se * em, ge * em, q_shear * em, -se * ge * em)
                if all_exp:
                    c[k1], c[k2] = e1, e2
                else:
                    c[k1] = np.where(use_exp, e1, c[k1])
                    c[k2] = np.where(use_exp, e2, c[k2])
    cols = [c.transpose(2, 1, 0) for c in cols]
    return (cols[0] if single else cols), logc


# ----------------------------------------------------------------------------- the bar

class _Frozen:
    """Public attributes are fixed after construction (derived results are cached)."""

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False) and not name.startswith("_"):
            raise AttributeError(f"{type(self).__name__} is immutable; build a new one "
                                 f"instead of setting `{name}`.")
        object.__setattr__(self, name, value)


class Bar(_Frozen):
    """A rectangular steel-like bar, free at both ends, flexing across `thickness`.

    Parameters
    ----------
    length, width, thickness : float
        Dimensions (m); `thickness` is along the flexing direction, so I = width·thickness³/12.
    density : float
        ρ (kg/m³).
    vc, vs : float
        Compressional (bulk longitudinal) and shear wave speeds (m/s); μ = ρV_s² and
        E = μ(3V_c² − 4V_s²)/(V_c² − V_s²). Needs V_c² > 4V_s²/3.
    shear_coefficient : float
        Timoshenko's k (8/9 for a rectangle, Appendix A).
    loss_factor : float
        η ≥ 0: E and μ become E(1 − iη), μ(1 − iη) (e^(−iωt)), so each mode has Q ≈ 1/η.

    Examples
    --------
    Table I, the no-cavity bar flexing across 3.81 cm (simple theory 4741 Hz, full 4260 Hz):

    >>> from analysis import paper
    >>> bar = Bar(**paper.BAR_NO_CAVITY)
    >>> round(bar.euler_bernoulli_frequency())
    4741
    """

    def __init__(self, length, width, thickness, density, vc, vs,
                 shear_coefficient=paper.TIMOSHENKO_K,
                 loss_factor=0.0):
        self.length = _positive("length", length)
        self.width = _positive("width", width)
        self.thickness = _positive("thickness", thickness)
        self.density = _positive("density", density)
        self.vc = _positive("vc", vc)
        self.vs = _positive("vs", vs)
        self.shear_coefficient = _positive("shear_coefficient", shear_coefficient)
        self.loss_factor = _positive("loss_factor", loss_factor, allow_zero=True)
        if 3 * self.vc**2 <= 4 * self.vs**2:
            raise ValueError(f"`vc` must exceed 2/√3·`vs` (positive bulk modulus), got "
                             f"vc={vc!r}, vs={vs!r}.")
        if self.loss_factor >= 1:
            raise ValueError(f"`loss_factor` must be below 1, got {loss_factor!r}.")
        self._frozen = True

    def __repr__(self):
        return (f"Bar(length={self.length!r}, width={self.width!r}, "
                f"thickness={self.thickness!r}, density={self.density!r}, vc={self.vc!r}, "
                f"vs={self.vs!r}, shear_coefficient={self.shear_coefficient!r}, "
                f"loss_factor={self.loss_factor!r})")

    # ---- derived constants
    @property
    def shear_modulus(self):
        """μ = ρV_s² (Pa, real part)."""
        return self.density * self.vs**2

    @property
    def young_modulus(self):
        """E = μ(3V_c² − 4V_s²)/(V_c² − V_s²) (Pa, real part)."""
        vc2, vs2 = self.vc**2, self.vs**2
        return self.shear_modulus * (3 * vc2 - 4 * vs2) / (vc2 - vs2)

    @property
    def poisson_ratio(self):
        vc2, vs2 = self.vc**2, self.vs**2
        return (vc2 - 2 * vs2) / (2 * (vc2 - vs2))

    @property
    def area(self):
        return self.width * self.thickness

    @property
    def second_moment(self):
        """I = width·thickness³/12 (m⁴); ρI is the rotary inertia per length."""
        return self.width * self.thickness**3 / 12

    @property
    def mass(self):
        return self.density * self.area * self.length

    @property
    def _half(self):
        return self.length / 2

    @property
    def _kappa(self):
        return self.shear_coefficient * self.shear_modulus / self.young_modulus

    @property
    def _gamma(self):
        """kGAℓ²/(EI), the shear stiffness in the scaled equations."""
        return self._kappa * self.area * self._half**2 / self.second_moment

    def _omega_scale(self, lossless=False):
        """ω = Ω · scale, with Ω² = ρω²ℓ²/E_c."""
        e = self.young_modulus * (1 if lossless else (1 - 1j * self.loss_factor))
        return np.sqrt(e / self.density + 0j) / self._half

    # ---- simple theory
    def euler_bernoulli_frequency(self):
        """Fundamental free–free frequency of the simple theory (Hz, lossless).

        f = (βL)²/(2πL²)·√(EI/(ρA)) with βL = 4.7300 (the first two terms of Eq. `tim`).
        """
        return float(BETA_L_FREE_FREE**2 / (2 * np.pi * self.length**2)
                * np.sqrt(self.young_modulus * self.second_moment / (self.density * self.area)))

    # ---- Timoshenko
    def modes(self, f_min_hz, f_max_hz):
        """Free–free Timoshenko flexural modes (Eq. `tim`) with f_min ≤ Re f ≤ f_max.

        Symmetric and antisymmetric modes of the half bar, found as sign changes of the real
        lossless determinant and refined by bracketing; with loss, every stiffness carries
        (1 − iη), so ω = ω_lossless·√(1 − iη) exactly.

        Returns
        -------
        list of analysis.resonances.Resonance, sorted by frequency.
        """
        f_min = _positive("f_min_hz", f_min_hz)
        f_max = _positive("f_max_hz", f_max_hz)
        if f_max <= f_min:
            raise ValueError(f"`f_max_hz` must exceed `f_min_hz`, got {f_min_hz!r}, "
                             f"{f_max_hz!r}.")
        from analysis.resonances import Resonance

        lossy = np.sqrt(1 - 1j * self.loss_factor)
        f_lo, f_hi = f_min / lossy.real, f_max / lossy.real
        roots = []
        for kind in ("symmetric", "antisymmetric"):
            roots += _real_roots(self, kind, 0.0, 0.0, f_lo, f_hi)
        return [Resonance(2 * np.pi * f * lossy) for f in sorted(roots)]


def _boundary_rows(cols0, cols1, kind, mu_hat, xi_hat, W2, gamma, kappa):
    """H (n, 4, 4) for the half bar: two conditions at the centre, free end (Eqs. fend, Tend).

    kind "symmetric": hinge ψ = ξ̂M̂ (Eq. `bm`) and Q̂ = −(μ̂Ω²γ/2κ)ŵ (Eq. `accbc`);
    kind "antisymmetric": ŵ = 0 and M̂ = 0.
    """
    H = np.empty_like(cols0)
    if kind == "symmetric":
        H[:, 0] = cols0[:, 1] - np.asarray(xi_hat)[..., None] * cols0[:, 3]
        beta = (mu_hat * W2 * gamma / (2 * kappa))[:, None]
        H[:, 1] = cols0[:, 2] + beta * cols0[:, 0]
    else:
        H[:, 0] = cols0[:, 0]
        H[:, 1] = cols0[:, 3]
    H[:, 2] = cols1[:, 2]
    H[:, 3] = cols1[:, 3]
    return H


def _det(bar, W2, kind, mu_hat, xi_hat):
    """(mantissa, log factor) of the cosh/sinh-basis determinant / Ω⁴ at scaled Ω² (arrays)."""
    gamma, kappa = bar._gamma, bar._kappa
    (c0, c1), l0 = _columns(W2, gamma, kappa, (0.0, 1.0), 0.0, 1.0)
    H = _boundary_rows(c0, c1, kind, mu_hat, xi_hat, W2, gamma, kappa)
    # det ∝ Ω⁴ at Ω → 0 (rigid-body translation/rotation): divide the trivial root out, so
    # that Muller is not drawn to ω = 0.
    return np.linalg.det(H) / (W2 * W2), l0


def _real_det(bar, omega_ll, kind, mu_hat, xi_hat):
    """Real lossless determinant divided by a positive factor (sign-faithful), real ω."""
    W2 = (np.asarray(omega_ll, dtype=float) / bar._omega_scale(lossless=True).real) ** 2 + 0j
    mant, logc = _det(bar, np.atleast_1d(W2), kind, np.atleast_1d(mu_hat), xi_hat)
    return (mant * np.exp(1j * logc.imag)).real


def _real_roots(bar, kind, mu_hat, xi_hat, f_lo, f_hi, first_only=False):
    """Real lossless mode frequencies (Hz) in [f_lo, f_hi] for a real constant point mass."""
    scale = bar._omega_scale(lossless=True).real
    # Grid fine enough for the oscillating wavenumbers: ~100 points per π of phase.
    w_hi = 2 * np.pi * f_hi
    s_hi = np.sqrt(np.concatenate(_wavenumbers(np.array([(w_hi / scale) ** 2 + 0j]),
                                               bar._gamma, bar._kappa)))
    phase = float(np.sum(np.abs(s_hi.imag)) + np.sum(np.abs(s_hi.real)))
    n = int(min(max(1000, 100 * phase / np.pi * (1 - f_lo / f_hi)), 400_000))
    f = np.linspace(f_lo, f_hi, n)
    d = _real_det(bar, 2 * np.pi * f, kind, np.full(n, mu_hat), xi_hat)
    roots = list(f[np.flatnonzero(d == 0)])
    if first_only and roots:
        return roots[:1]
    sign_change = np.flatnonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)
    for i in sign_change:
        def fn(x):
            return _real_det(bar, 2 * np.pi * np.array([x]), kind, np.array([mu_hat]),
                             xi_hat)[0]
        roots.append(brentq(fn, f[i], f[i + 1], xtol=1e-13 * f[i + 1], rtol=1e-15,
                            maxiter=200))
        if first_only:
            break
    return sorted(roots)


# ----------------------------------------------------------------------------- cavity bar

class CavityBar(_Frozen):
    """The bar of Appendix A: a cavity at the centre holding a point mass M̃(ω).

    Parameters
    ----------
    bar : Bar
    cavity_radius : float
        a (m); the cavity is a cylinder of diameter 2a drilled along the flexing direction.
    cavity_depth : float
        Depth (m) of the cavity (< bar thickness); M_h = ρπa²·depth (Eq. `density2`).
    hinge : float
        ξ ≥ 0 (rad per N·m): the half-bars' cross-sections rotate at the centre by
        ψ(0⁺) = ξ·M(0⁺) (Eq. `bm`, the bending angle taken as the section rotation of the
        Timoshenko beam). The hinge shares the bar's loss factor: its compliance is
        ξ/(1 − iη). ξ = 0: no extra compliance.

    Notes
    -----
    Symmetric modes on 0 < x < L/2, with the centre conditions ψ(0⁺) = ξM(0⁺) and
    −[M̃(ω) − M_h]ω² w(0) = 2Q(0⁺) (Eq. `accbc`; Q odd in x), and Q = M = 0 at x = L/2
    (Eqs. `fend`, `Tend`).
    """

    def __init__(self, bar, cavity_radius, cavity_depth, hinge=0.0):
        if not isinstance(bar, Bar):
            raise ValueError(f"`bar` must be a Bar, got {type(bar).__name__}.")
        self.bar = bar
        self.cavity_radius = _positive("cavity_radius", cavity_radius, allow_zero=True)
        self.cavity_depth = _positive("cavity_depth", cavity_depth, allow_zero=True)
        self.hinge = _positive("hinge", hinge, allow_zero=True)
        if 2 * self.cavity_radius >= min(bar.width, bar.length):
            raise ValueError(f"`cavity_radius` ({cavity_radius!r} m) must be less than half "
                             f"the bar width ({bar.width!r} m).")
        if self.cavity_depth >= bar.thickness:
            raise ValueError(f"`cavity_depth` ({cavity_depth!r} m) must be less than the bar "
                             f"thickness ({bar.thickness!r} m).")
        self._fundamental_ll = None
        self._modal_mass = None
        self._frozen = True

    def __repr__(self):
        return (f"CavityBar({self.bar!r}, cavity_radius={self.cavity_radius!r}, "
                f"cavity_depth={self.cavity_depth!r}, hinge={self.hinge!r})")

    # ---- constants
    @property
    def missing_mass(self):
        """M_h = ρπa²·depth, the steel removed by the cavity (kg, Eq. `density2`)."""
        return self.bar.density * np.pi * self.cavity_radius**2 * self.cavity_depth

    @property
    def mass(self):
        """M₀: the bar's mass with the cavity empty (kg, Eq. `Ione`)."""
        return self.bar.mass - self.missing_mass

    @property
    def _xi_hat(self):
        b = self.bar
        return self.hinge * b.young_modulus * b.second_moment / b._half

    def _mu_hat(self, m_tilde):
        b = self.bar
        return (np.asarray(m_tilde) - self.missing_mass) / (b.density * b.area * b._half)

    def _with_hinge_hat(self, xi_hat):
        b = self.bar
        return CavityBar(b, self.cavity_radius, self.cavity_depth,
                         hinge=xi_hat * b._half / (b.young_modulus * b.second_moment))

    # ---- the determinant
    def determinant(self, omega, effective_mass=0.0, omega_ref=None):
        """det H(ω) of Appendix A (analytic in ω), scaled by a constant.

        Parameters
        ----------
        omega : complex or array
            Angular frequency (rad/s).
        effective_mass : number or callable
            M̃(ω) of the contents (kg).
        omega_ref : complex, optional
            The result is det_H(ω)·exp(−p(ω_ref)), with exp(p) the size of det_H; near
            ω_ref it is O(1). Default: each ω is its own reference (|result| is then not
            analytic, but its zeros are the modes).
        """
        w = _omega_array(omega)
        shape = w.shape
        w = w.ravel()
        m = _mass_function(effective_mass)(w)
        b = self.bar
        W2 = (w / b._omega_scale()) ** 2
        mant, logc = _det(b, W2, "symmetric", self._mu_hat(m), self._xi_hat)
        if omega_ref is None:
            ref = logc.real
        else:
            wr = np.array([complex(omega_ref)])
            ref = _columns((wr / b._omega_scale()) ** 2, b._gamma, b._kappa, 0.0, 0.0, 1.0)[1]
        return (mant * np.exp(logc - ref)).reshape(shape)

    # ---- real lossless modes with a constant real mass (the scan behind seeds/calibration)
    def _lossless_modes(self, mass, f_lo, f_hi, first_only=False):
        return _real_roots(self.bar, "symmetric", float(self._mu_hat(mass)), self._xi_hat,
                           f_lo, f_hi, first_only=first_only)

    def _lossless_fundamental(self, mass=0.0):
        """Lowest symmetric lossless mode (Hz) with a constant real mass."""
        f_eb = self.bar.euler_bernoulli_frequency()
        lo, hi = 1e-3 * f_eb, 1.5 * f_eb
        for _ in range(6):
            r = self._lossless_modes(mass, lo, hi, first_only=True)
            if r:
                return r[0]
            lo, hi = hi, 3 * hi
        raise RuntimeError("no symmetric mode found below "
                           f"{hi:.4g} Hz (mass {mass!r} kg).")

    def fundamental(self):
        """The empty-cavity (M̃ = 0) fundamental as a Resonance (exact for uniform loss)."""
        from analysis.resonances import Resonance
        if self._fundamental_ll is None:
            self._fundamental_ll = self._lossless_fundamental(0.0)
        return Resonance(2 * np.pi * self._fundamental_ll * np.sqrt(1 - 1j * self.bar.loss_factor))

    # ---- calibration
    def calibrate_hinge(self, f0_hz):
        """Return a CavityBar whose empty-cavity fundamental has Re f = `f0_hz` (Appendix A).

        ξ is real and found by bracketing (brentq): the fundamental falls monotonically from
        its ξ = 0 value (stiffest) towards 0 (a free hinge folds the halves); a ValueError if
        f0 is above the ξ = 0 fundamental.
        """
        f0 = _positive("f0_hz", f0_hz)
        lossy = np.sqrt(1 - 1j * self.bar.loss_factor).real
        f_target = f0 / lossy

        def fund(xi_hat):
            return self._with_hinge_hat(xi_hat)._lossless_fundamental(0.0) - f_target

        f_stiff = fund(0.0) + f_target
        if f_target > f_stiff:
            raise ValueError(f"`f0_hz` = {f0_hz!r} is above the fundamental without a hinge "
                             f"({f_stiff * lossy:.6g} Hz); a hinge only lowers it.")
        if f_target == f_stiff:
            return self._with_hinge_hat(0.0)
        lo, hi = 0.0, 1e-6
        while fund(hi) > 0:
            lo, hi = hi, 10 * hi
            if hi > 1e12:
                raise ValueError(f"`f0_hz` = {f0_hz!r} is too low for any hinge.")
        if lo == 0.0:
            xi_hat = brentq(fund, lo, hi, xtol=1e-16, rtol=1e-15, maxiter=200)
        else:
            xi_hat = 10 ** brentq(lambda t: fund(10**t), np.log10(lo), np.log10(hi),
                                  xtol=1e-15, rtol=1e-15, maxiter=200)
        return self._with_hinge_hat(xi_hat)

    # ---- complex modes
    def find_mode(self, effective_mass, seed_hz, *, tol=1e-12, maxiter=100):
        """One complex normal mode by Muller on det H(ω), seeds [0.95, 1, 1.05]·2π·seed_hz.

        Returns
        -------
        analysis.roots.MullerResult (root in rad/s).
        """
        from analysis.roots import muller
        seed = complex(seed_hz)
        if not np.isfinite(seed) or seed.real <= 0:
            raise ValueError(f"`seed_hz` must be finite with a positive real part, got "
                             f"{seed_hz!r}.")
        mfun = _mass_function(effective_mass)
        w_seed = 2 * np.pi * seed

        def f(z):
            return self.determinant(np.array([z]), lambda w: mfun(w), omega_ref=w_seed)[0]

        return muller(f, w_seed, tol=tol, maxiter=maxiter)

    def modes(self, effective_mass, seeds_hz=None, *, f_max_hz=None, tol=1e-12, maxiter=100):
        """Complex normal modes of the loaded bar by Muller on det H(ω) (Appendix A).

        Parameters
        ----------
        effective_mass : number or callable
            M̃(ω) of the contents (kg), a constant or a callable of complex ω.
        seeds_hz : sequence of (complex) float, optional
            Seed frequencies f_S (Hz); Muller starts at [0.95, 1, 1.05]·2πf_S. Default: the
            lossless modes of the bar with the constant mass Re M̃(ω₀) (ω₀ the empty
            fundamental), up to `f_max_hz` (default 5 × the empty fundamental).

        Returns
        -------
        list of Resonance, de-duplicated, sorted by frequency. Seeds that do not converge
        are dropped with a warning.
        """
        from analysis.resonances import Resonance
        mfun = _mass_function(effective_mass)
        if seeds_hz is None:
            f_empty = self.fundamental().f_hz
            f_max = 5 * f_empty if f_max_hz is None else _positive("f_max_hz", f_max_hz)
            m0 = complex(mfun(np.array([self.fundamental().omega]))[0]).real
            seeds_hz = self._lossless_modes(m0, 1e-3 * f_empty, f_max)
            if not seeds_hz:
                seeds_hz = [self._lossless_fundamental(m0)]
            # Offset slightly: with a constant mass these seeds are (nearly) exact roots, and a
            # Muller triple centred on an exact root makes a degenerate first parabola.
            seeds_hz = [f * (1 + 1e-4) * np.sqrt(1 - 1j * self.bar.loss_factor)
                        for f in seeds_hz]
        seeds = np.atleast_1d(np.asarray(seeds_hz, dtype=complex))
        if seeds.size == 0:
            raise ValueError("`seeds_hz` is empty.")
        found = []
        for seed in seeds:
            res = self.find_mode(mfun, seed, tol=tol, maxiter=maxiter)
            if not res.converged:
                continue
            root = res.root
            if root.real <= 1e-9 * abs(root) or abs(root) < 1e-6 * abs(2 * np.pi * seed):
                warnings.warn(f"seed {seed!r} Hz converged to ω = {root!r}, not a "
                              "positive-frequency mode; dropped.", RuntimeWarning,
                              stacklevel=2)
                continue
            if all(abs(root - r) > _DEDUP_RTOL * abs(r) for r in found):
                found.append(root)
        return [Resonance(r) for r in sorted(found, key=lambda z: z.real)]

    # ---- perturbation theory
    def mode_shape(self, x, omega=None):
        """Real lossless symmetric mode shape (w, ψ) at positions x (m, |x| ≤ L/2).

        Normalised to w(0) = 1; `omega` (rad/s, real, lossless) defaults to the empty
        fundamental. ψ is odd in x, w even.
        """
        b = self.bar
        x = np.asarray(x, dtype=float)
        if np.any(np.abs(x) > b._half * (1 + 1e-12)) or not np.all(np.isfinite(x)):
            raise ValueError("`x` must be finite and within ±L/2.")
        if omega is None:
            self.fundamental()
            omega = 2 * np.pi * self._fundamental_ll
        scale = b._omega_scale(lossless=True).real
        W2 = np.array([(float(omega) / scale) ** 2 + 0j])
        (c0, c1), _ = _columns(W2, b._gamma, b._kappa, (0.0, 1.0), 0.0, 1.0)
        H = _boundary_rows(c0, c1, "symmetric", np.atleast_1d(self._mu_hat(0.0)),
                           self._xi_hat, W2, b._gamma, b._kappa)[0]
        _, sv, vh = np.linalg.svd(H)
        coef = vh[-1].conj()
        xs = np.abs(x).ravel() / b._half
        st = np.array([c[0] @ coef
                       for c in _columns(W2, b._gamma, b._kappa, list(xs), 0.0, 1.0)[0]])
        w0 = c0[0] @ coef
        w = (st[:, 0] / w0[0]).real.reshape(x.shape)
        psi = (st[:, 1] / w0[0]).real.reshape(x.shape) / b._half   # dw/dx scale: ŵ = w/ℓ
        psi = np.sign(x) * psi
        return w, psi

    def modal_mass(self):
        """∫ρ|u|²dV / |u(0)|² for the empty fundamental (kg): ρA w² + ρI ψ², minus M_h."""
        if self._modal_mass is None:
            self._modal_mass = float(self._compute_modal_mass())
        return self._modal_mass

    def _compute_modal_mass(self):
        b = self.bar
        nodes, weights = np.polynomial.legendre.leggauss(_GAUSS_ORDER)
        x = (nodes + 1) / 2 * b._half
        w, psi = self.mode_shape(x)
        half = np.sum(weights * (b.density * b.area * w**2
                                 + b.density * b.second_moment * psi**2)) * b._half / 2
        return 2 * half - self.missing_mass

    def i1(self, include_cavity=True):
        """I₁ = M₀|u(x₁)|² / ∫ρ₀|u|²dV for the empty fundamental (Eq. `Ione`).

        With ``include_cavity=True`` (default) ρ₀ lacks the steel of the cavity (M₀ = ρAL − M_h
        and −M_h|u(0)|² in the integral), the value consistent with :meth:`modes` to first
        order. ``False`` integrates the uniform bar density over the same mode shape
        (M₀ = ρAL), the convention that reproduces the paper's I₁ ≈ 2.1.
        """
        if include_cavity:
            return self.mass / self.modal_mass()
        return self.bar.mass / (self.modal_mass() + self.missing_mass)

    def perturbation_shift(self, effective_mass):
        """Δω = −(ω₀I₁/2M₀)·M̃(ω₀) (Eq. `pertheory`), complex rad/s.

        ω₀ is the empty-cavity fundamental (complex if the bar is lossy; M̃ is evaluated there).
        """
        w0 = self.fundamental().omega
        m = complex(_mass_function(effective_mass)(np.array([w0]))[0])
        return -w0 * self.i1() / (2 * self.mass) * m

    # ---- driven response (virtual bar)
    def drive_response(self, omega, effective_mass, drive_position, moment=1.0):
        """Centre displacement u(0) (m) for symmetric bending couples at x = ±drive_position.

        The couple `moment` (N·m) at x = +d makes the bending moment jump,
        M(d⁺) − M(d⁻) = −moment (its mirror at −d keeps the response symmetric). Solved
        exactly: two Timoshenko segments [0, d], [d, L/2] with the centre conditions of
        Appendix A, continuity of w, ψ, Q at d, free end; one batched 8×8 solve per ω.

        Parameters
        ----------
        omega : complex or array
            rad/s, non-zero.
        effective_mass : number or callable
            M̃(ω) of the contents (kg); a callable is called once with the whole array.
        drive_position : float
            d (m), 0 < d ≤ L/2 (at L/2 the couple is an end moment).
        moment : float or complex
            Couple amplitude (N·m).
        """
        b = self.bar
        w = _omega_array(omega)
        d = _positive("drive_position", drive_position)
        if d > b._half:
            raise ValueError(f"`drive_position` must be at most L/2 = {b._half!r} m, "
                             f"got {drive_position!r}.")
        mom = complex(moment)
        if not np.isfinite(mom):
            raise ValueError(f"`moment` must be finite, got {moment!r}.")
        shape = w.shape
        w = w.ravel()
        mu = self._mu_hat(_mass_function(effective_mass)(w))
        e_c = b.young_modulus * (1 - 1j * b.loss_factor)
        W2 = (w / b._omega_scale()) ** 2
        gamma, kappa = b._gamma, b._kappa
        dh = d / b._half
        c_hat = mom * b._half / (e_c * b.second_moment)
        if dh == 1.0:
            # Couple at the free end: the end condition becomes M̂(1) = Ĉ (M jumps to 0).
            (a0, a1), _ = _columns(W2, gamma, kappa, (0.0, 1.0), 0.0, 1.0)
            H = _boundary_rows(a0, a1, "symmetric", mu, self._xi_hat, W2, gamma, kappa)
            rhs = np.zeros((w.size, 4, 1), dtype=complex)
            rhs[:, 3, 0] = c_hat
            coef = np.linalg.solve(H, rhs)[..., 0]
            return (b._half * np.einsum("kj,kj->k", a0[:, 0, :], coef)).reshape(shape)
        waves = _waves(W2, gamma, kappa)
        (a0, a1), _ = _columns(W2, gamma, kappa, (0.0, dh), 0.0, dh, waves)
        (b0, b1), _ = _columns(W2, gamma, kappa, (dh, 1.0), dh, 1.0, waves)
        n = w.size
        H = np.zeros((n, 8, 8), dtype=complex)
        top = _boundary_rows(a0, b1, "symmetric", mu, self._xi_hat, W2, gamma, kappa)
        H[:, 0:2, 0:4] = top[:, 0:2]
        H[:, 2:6, 0:4] = a1
        H[:, 2:6, 4:8] = -b0
        H[:, 6:8, 4:8] = top[:, 2:4]
        rhs = np.zeros((n, 8), dtype=complex)
        # (M̂ of segment 2) − (M̂ of segment 1) = −Ĉ, written as row M̂₁ − M̂₂ = Ĉ.
        rhs[:, 5] = c_hat
        coef = np.linalg.solve(H, rhs[..., None])[..., 0]
        w_hat0 = np.einsum("kj,kj->k", a0[:, 0, :], coef[:, 0:4])
        return (b._half * w_hat0).reshape(shape)


# ----------------------------------------------------------------------------- simple theory

def euler_bernoulli_fundamental(bar, point_mass=0.0, hinge=0.0):
    """Fundamental (Hz, lossless) of a free–free Euler–Bernoulli bar with a centre point mass.

    The simple theory (first two terms of Eq. `tim`) on the half bar: w′(0⁺) = ξ·EIw″(0⁺),
    EIw‴(0⁺) = (mω²/2)·w(0), w″ = w‴ = 0 at L/2. `point_mass` m may be negative
    (e.g. M̃ − M_h).

    Parameters
    ----------
    bar : Bar
    point_mass : float
        m (kg) at the centre.
    hinge : float
        ξ ≥ 0 (rad per N·m).
    """
    if not isinstance(bar, Bar):
        raise ValueError(f"`bar` must be a Bar, got {type(bar).__name__}.")
    try:
        m = float(point_mass)
    except (TypeError, ValueError):
        raise ValueError(f"`point_mass` must be a real number, got {point_mass!r}.") from None
    if not np.isfinite(m):
        raise ValueError(f"`point_mass` must be finite, got {point_mass!r}.")
    xi = _positive("hinge", hinge, allow_zero=True)
    ell = bar._half
    mu = m / (bar.density * bar.area * ell)
    xi_hat = xi * bar.young_modulus * bar.second_moment / ell
    # β̂ = βℓ; f = β̂²/(2πℓ²)·√(EI/ρA).
    c = np.sqrt(bar.young_modulus * bar.second_moment / (bar.density * bar.area)) / ell**2

    def det(bh):
        bh = np.asarray(bh, dtype=float)
        # Unknowns multiply cos, sin, cosh, sinh (βx̂); derivatives in x̂.
        o = np.ones_like(bh)
        cb, sb, chb, shb = np.cos(bh), np.sin(bh), np.cosh(bh), np.sinh(bh)
        b2, b3, b4 = bh**2, bh**3, bh**4
        # Row 1: ŵ′(0) − ξ̂ŵ″(0) = 0;  Row 2: ŵ‴(0) − (μ̂/2)β̂⁴ŵ(0) = 0.
        r1 = np.stack([xi_hat * b2, bh * o, -xi_hat * b2, bh * o], -1)
        r2 = np.stack([-(mu / 2) * b4, -b3, -(mu / 2) * b4, b3], -1)
        # Rows 3, 4: ŵ″(1) = 0, ŵ‴(1) = 0 (divided by β̂², β̂³).
        r3 = np.stack([-cb, -sb, chb, shb], -1)
        r4 = np.stack([sb, -cb, shb, chb], -1)
        M = np.stack([r1, r2, r3, r4], -2)
        return np.linalg.det(M) / np.cosh(bh) / np.maximum(b3, 1e-300)

    grid = np.linspace(0.05, 6.0, 2400)
    dv = det(grid)
    idx = np.flatnonzero(np.sign(dv[:-1]) * np.sign(dv[1:]) < 0)
    if idx.size == 0:
        raise RuntimeError("no Euler–Bernoulli mode found.")
    i = idx[0]
    bh = brentq(lambda t: det(np.array([t]))[0], grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
    return float(bh**2 * c / (2 * np.pi))
