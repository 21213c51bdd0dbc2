"""Noise-aware pole–residue continuation of M̃(ω) with the physics imposed (Appendix B).

The model, for real ω > 0 and continued to complex ω,

    M̃(ω) = m∞ + Σ_k [ r_k/(ω − p_k) − r_k*/(ω + p_k*) ],      Im p_k < 0,

holds the symmetry M̃(−ω*) = M̃*(ω) term by term (each pole comes with its mirror −p_k*), is
finite and real at ω = 0 (the static limit, a real mass), and its poles lie in the lower half
plane (a causal, stable medium under e^(−iωt)). Passivity, ωM₂ ≥ 0 (Im M̃ ≥ 0 for ω > 0),
is imposed on the fitted window as a one-sided penalty.

:func:`fit` builds it from samples in a window in three steps:

1. AAA (:func:`analysis.rational.continuation`) with rtol = 3 × the noise gives the initial
   poles (upper-half-plane ones reflected, far ones left to m∞ and the mirrors);
2. pruning (before and after step 3, then step 3 again): a pole is removed while the χ² it saves (residues refitted by linear least
   squares) is below the BIC price of its four parameters (4 ln 2n, χ² in units of
   max(1, reduced χ²)): Froissart doublets and poles that only fit noise go;
3. a full least-squares refinement (poles, residues, m∞) with the passivity penalty; its
   Jacobian gives the parameter covariance σ̂²(JᵀJ)⁻¹, σ̂² = max(1, χ²/ν).

:func:`fit_windowed` chooses the window automatically around a band of interest (the band
with a margin, widened until it holds :data:`MIN_WINDOW_SAMPLES`), and also fits two other
windows (narrower, wider) whose spread measures the model error.
"""

import numpy as np
import scipy.optimize

from analysis import rational
from analysis.resonances import estimate_noise

#: Window = band widened by this factor about its centre (the chosen one), and the others.
WINDOW_FACTOR = 1.5
ALT_WINDOW_FACTORS = (1.2, 2.0)
#: Fewest samples a window may hold (it is widened until it does).
MIN_WINDOW_SAMPLES = 12
#: Smallest relative noise used (the fit's floor: round-off of the samples).
NOISE_FLOOR = 1e-7
#: AAA rtol in units of the noise.
AAA_NOISE_FACTOR = 3.0
#: Most poles kept from AAA (the nearest to the window's centre).
MAX_POLES = 20
#: Rounds of pruning again after the full refinement (poles at their optimum).
PRUNE_ROUNDS = 3
#: Rounds of re-estimating the noise from the fit's residual (when it is < half the estimate).
NOISE_ROUNDS = 2
#: Initial poles farther than this × the window's half-width from its centre are dropped.
FAR_POLE = 3.0


def estimate_relative_noise(m):
    """Relative noise of samples M̃ (:func:`analysis.resonances.estimate_noise`), floored."""
    return max(float(estimate_noise(m)), NOISE_FLOOR)


def _basis(w, p):
    """Complex basis (n, 2K+1) of the real coefficients (Re r_k, Im r_k, m∞) at ω `w`."""
    a = 1.0 / np.subtract.outer(w, p)
    b = 1.0 / np.add.outer(w, np.conj(p))
    return np.concatenate([a - b, 1j * (a + b), np.ones((w.size, 1))], axis=1)


def _solve_linear(w, y, wt, p):
    """Residues and m∞ (real vector c) minimising Σ|wt (y − B c)|² for poles p."""
    B = _basis(w, p) * wt[:, None]
    A = np.concatenate([B.real, B.imag])
    rhs = np.concatenate([(y * wt).real, (y * wt).imag])
    c, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    res = rhs - A @ c
    return c, float(res @ res)


class PoleResidueModel:
    """M̃(ω) = m∞ + Σ_k [r_k/(ω − p_k) − r_k*/(ω + p_k*)] (module docstring); call at complex ω.

    Attributes
    ----------
    pole_values, residue_values : complex ndarrays (rad/s, kg·rad/s)
    m_inf : float
    covariance : (4K+1, 4K+1) covariance of θ = (Re p, Im p, Re r, Im r, m∞)
    chi2, dof : fit statistics (χ² in units of the noise)
    window : (lo, hi) rad/s of the fitted samples
    noise : relative noise used
    alternatives : models of the other windows (:func:`fit_windowed`)
    """

    def __init__(self, poles, residues, m_inf, covariance=None, chi2=np.nan, dof=0,
                 window=(np.nan, np.nan), noise=np.nan, n_samples=0):
        self.pole_values = np.asarray(poles, complex)
        self.residue_values = np.asarray(residues, complex)
        self.m_inf = float(m_inf)
        k = self.pole_values.size
        self.covariance = np.zeros((4 * k + 1,) * 2) if covariance is None else covariance
        self.chi2, self.dof = float(chi2), int(dof)
        self.window = np.asarray(window, float)
        self.noise = float(noise)
        self.n_samples = int(n_samples)
        self.alternatives = []
        self.widened = False

    def __call__(self, omega):
        z = np.asarray(omega, complex)
        p, r = self.pole_values, self.residue_values
        out = self.m_inf + (r / np.subtract.outer(z, p)
                            - np.conj(r) / np.add.outer(z, np.conj(p))).sum(axis=-1)
        return out if z.ndim else complex(out)

    def poles(self):
        """Poles in the lower half plane and their mirrors −p* (rad/s)."""
        return np.concatenate([self.pole_values, -np.conj(self.pole_values)])

    def parameter_gradient(self, omega):
        """dM̃/dθ at a complex ω (θ as :attr:`covariance`), complex vector."""
        z = complex(omega)
        p, r = self.pole_values, self.residue_values
        a, b = 1.0 / (z - p), 1.0 / (z + np.conj(p))
        d_re_p = r * a**2 + np.conj(r) * b**2
        d_im_p = 1j * r * a**2 - 1j * np.conj(r) * b**2
        return np.concatenate([d_re_p, d_im_p, a - b, 1j * (a + b), [1.0]])

    def __repr__(self):
        f = ", ".join(f"{complex(q) / (2 * np.pi):.5g}" for q in self.pole_values)
        return f"<PoleResidueModel poles_hz=[{f}] m_inf={self.m_inf:.5g}>"


def _initial_poles(w, y, noise, centre, half):
    aaa = rational.continuation(w, y, method="aaa", rtol=max(AAA_NOISE_FACTOR * noise, 1e-12))
    p = np.atleast_1d(aaa.poles())
    p = np.where(p.imag > 0, np.conj(p), p)
    p = np.where(p.real < 0, -np.conj(p), p)
    p = p[np.abs(p - centre) < FAR_POLE * half]
    k_max = min(max((2 * w.size - 1) // 4 - 1, 0), MAX_POLES)
    order = np.argsort(np.abs(p - centre))
    return p[order][:k_max]


def _prune(w, y, wt, p):
    """Drop poles whose χ² gain (residues refitted) is below the BIC price 4 ln(2n)."""
    price = 4 * np.log(2 * w.size)
    chi2 = _solve_linear(w, y, wt, p)[1]
    while p.size:
        dof = max(2 * w.size - (4 * p.size + 1), 1)
        s2 = max(chi2 / dof, 1.0)
        trial = [_solve_linear(w, y, wt, np.delete(p, k))[1] for k in range(p.size)]
        k = int(np.argmin(trial))
        if (trial[k] - chi2) / s2 >= price:
            break
        p, chi2 = np.delete(p, k), trial[k]
    return p


def _model_and_jac(theta, z):
    """M̃ and dM̃/dθ at real or complex `z` for θ = (Re p, Im p, Re r, Im r, m∞)."""
    k = (theta.size - 1) // 4
    pp = theta[:k] + 1j * theta[k:2 * k]
    r = theta[2 * k:3 * k] + 1j * theta[3 * k:4 * k]
    a, b = 1.0 / np.subtract.outer(z, pp), 1.0 / np.add.outer(z, np.conj(pp))
    m = theta[-1] + (r * a - np.conj(r) * b).sum(axis=1)
    J = np.concatenate([r * a**2 + np.conj(r) * b**2, 1j * r * a**2 - 1j * np.conj(r) * b**2,
                        a - b, 1j * (a + b), np.ones((z.size, 1))], axis=1)
    return m, J


def _refine(w, y, wt, p, c, n_grid=200):
    """Full least squares on θ with the passivity penalty (Levenberg–Marquardt, Im p = −eᵗ
    so the poles stay in the lower half plane); returns θ, its covariance, χ², dof."""
    k = p.size
    grid = np.linspace(w[0], w[-1], n_grid)
    gscale = np.median(1.0 / wt) * np.sqrt(w.size / n_grid)

    def theta_of(x):
        t = x.copy()
        t[k:2 * k] = -np.exp(np.minimum(x[k:2 * k], 700.0))
        return t

    def fun(x):
        th = theta_of(x)
        d = (y - _model_and_jac(th, w)[0]) * wt
        pen = np.minimum(_model_and_jac(th, grid)[0].imag, 0.0) / gscale
        return np.concatenate([d.real, d.imag, pen])

    def jac(x):
        th = theta_of(x)
        _, J = _model_and_jac(th, w)
        Jw = -J * wt[:, None]
        mg, Jg = _model_and_jac(th, grid)
        Jp = np.where((mg.imag < 0)[:, None], Jg.imag / gscale, 0.0)
        out = np.concatenate([Jw.real, Jw.imag, Jp])
        out[:, k:2 * k] *= th[k:2 * k]          # d Im p / dt = Im p
        return out

    x0 = np.concatenate([p.real, np.log(np.maximum(-p.imag, 1e-9 * np.abs(p))), c[:k],
                         c[k:2 * k], [c[-1]]])
    sol = scipy.optimize.least_squares(fun, x0, jac=jac, method="lm", x_scale="jac",
                                       xtol=1e-9, ftol=1e-9, max_nfev=20 * (x0.size + 1))
    theta = theta_of(sol.x)
    r_data = sol.fun[:2 * w.size]
    chi2 = float(r_data @ r_data)
    dof = max(2 * w.size - theta.size, 1)
    _, J = _model_and_jac(theta, w)
    J = J * wt[:, None]
    J = np.concatenate([J.real, J.imag])
    cov = max(chi2 / dof, 1.0) * np.linalg.pinv(J.T @ J, rcond=1e-13)
    return theta, cov, chi2, dof


def _fit_poles(w, y, wt, p):
    """Prune, refine, prune again (steps 2–3 of the module docstring); returns θ, cov, χ², ν."""
    price = 4 * np.log(2 * w.size)
    p = _prune(w, y, wt, p)
    fit_ = _refine(w, y, wt, p, _solve_linear(w, y, wt, p)[0])
    for _ in range(PRUNE_ROUNDS):
        theta, _, chi2, dof = fit_
        k = (theta.size - 1) // 4
        if k == 0:
            break
        p = theta[:k] + 1j * theta[k:2 * k]
        kept = _prune(w, y, wt, p)
        if kept.size == k:
            # the weakest pole, the others re-optimised without it
            gains = [_solve_linear(w, y, wt, np.delete(p, j))[1] for j in range(k)]
            kept = np.delete(p, int(np.argmin(gains)))
        trial = _refine(w, y, wt, kept, _solve_linear(w, y, wt, kept)[0])
        if (trial[2] - chi2) / max(chi2 / dof, 1.0) >= price:
            break
        fit_ = trial
    return fit_


def fit(omega, effective_mass, *, noise=None):
    """Pole–residue model of samples M̃(ω) (rad/s, kg) in their own window (module docstring).

    `noise` : relative noise of the samples (default: :func:`estimate_relative_noise`);
    the absolute noise of sample i is noise × |M̃_i|. When the fit's residual shows the
    noise to be less than half of that (the estimate is biased high by unresolved
    structure), the fit is repeated with the residual's level (:data:`NOISE_ROUNDS`).
    """
    w = np.asarray(omega, float)
    y = np.asarray(effective_mass, complex)
    if w.ndim != 1 or w.shape != y.shape or w.size < 4:
        raise ValueError("`omega` and `effective_mass` must be 1-D of the same size ≥ 4")
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(y)) and np.all(w > 0)):
        raise ValueError("`omega` must be positive and finite, `effective_mass` finite")
    o = np.argsort(w)
    w, y = w[o], y[o]
    noise = estimate_relative_noise(y) if noise is None else max(float(noise), NOISE_FLOOR)
    centre, half = 0.5 * (w[0] + w[-1]), 0.5 * (w[-1] - w[0])
    for _ in range(NOISE_ROUNDS):
        # complex noise with E|ε|² = σ²: σ/√2 on each of the real and imaginary parts
        wt = np.sqrt(2.0) / (noise * np.maximum(np.abs(y), 1e-300))
        theta, cov, chi2, dof = _fit_poles(w, y, wt, _initial_poles(w, y, noise, centre, half))
        fitted = max(noise * np.sqrt(chi2 / dof), NOISE_FLOOR)
        if fitted > 0.5 * noise:
            break
        noise = fitted
    k = (theta.size - 1) // 4
    return PoleResidueModel(theta[:k] + 1j * theta[k:2 * k],
                            theta[2 * k:3 * k] + 1j * theta[3 * k:4 * k], theta[-1], cov,
                            chi2, dof, (w[0], w[-1]), noise, w.size)


def window(omega, band, factor=WINDOW_FACTOR, min_samples=MIN_WINDOW_SAMPLES):
    """Mask of the samples in `band` (rad/s) widened by `factor` about its centre, widened
    further until it holds `min_samples` samples (or all of them); and whether it was."""
    w = np.asarray(omega, float)
    centre, half = 0.5 * (band[0] + band[1]), 0.5 * (band[1] - band[0])
    widened = False
    while True:
        mask = np.abs(w - centre) <= factor * half
        if mask.sum() >= min(min_samples, w.size):
            return mask, widened
        factor *= 1.25
        widened = True


def fit_windowed(omega, effective_mass, band, *, noise=None):
    """:func:`fit` on the automatic window about `band` (rad/s), with the models of the
    alternative windows (:data:`ALT_WINDOW_FACTORS`) in ``.alternatives``; ``.widened`` is
    True when the band held too few samples and the window had to be widened."""
    w = np.asarray(omega, float)
    y = np.asarray(effective_mass, complex)
    if noise is None:
        noise = estimate_relative_noise(y)
    (mask0, widened), *alts = [window(w, band, f)
                               for f in (WINDOW_FACTOR, *ALT_WINDOW_FACTORS)]
    masks = [mask0] + [m for m, _ in alts]
    models = []
    for mask in masks:
        if models and any(np.array_equal(mask, m) for m in masks[:len(models)]):
            models.append(models[0])
            continue
        models.append(fit(w[mask], y[mask], noise=noise))
    best = models[0]
    best.alternatives = [m for m in models[1:] if m is not best]
    best.widened = widened
    return best
