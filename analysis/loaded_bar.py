"""The loaded bar's complex modes from a medium's M̃(ω) (Appendix A), exact or predicted.

Two routes to the same modes, so that one checks the other:

:func:`exact_modes`
    M̃ is a callable that accepts complex ω (a DEM packing's linear response, a continuum
    model): Muller on det H(ω) (Eqs. `tim`, `accbc`, `bm`) with the true M̃ at every iterate,
    seeded on a grid of the band in the complex plane. No real lab has this reference.
:func:`predict_modes`
    M̃ is known only as noisy samples on the real axis: continued to complex ω (Appendix B),
    then the same Muller, seeded from the continuation's poles. The default ("ensemble"):
    the nominal AAA continuation (rtol from the noise), each mode followed into the other
    continuations of :func:`ensemble` (other tolerances, windows, the interleaved
    half-grids) and into refits on fresh noise (:func:`bootstrap_models`); the largest
    change, in quadrature with twice the bootstrap's spread, is the mode's uncertainty, and a mode known
    less well than the tolerance asked is reported unresolved instead of being returned.
    Also: the least-squares pole–residue model (:mod:`analysis.pole_residue`), AAA and
    Bulirsch–Stoer (:mod:`analysis.rational`) alone.

A mode's *weight* is its peak in the bar's drive response, |Res u|/α, relative to the
largest in the band (the bar-like mode, weight 1): modes of the packing that barely couple to
the bar (weight < :data:`MIN_WEIGHT`) would not show in a bar scan and are not reported.
"""

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from analysis import pole_residue, rational
from analysis.resonances import Resonance

#: Modes whose drive-response peak is below this fraction of the largest are not reported.
MIN_WEIGHT = 0.1
#: Modes with weight above this count as real when judging predicted ones (hysteresis).
MATCH_WEIGHT = 0.03
#: Modes with Q below this are not resonances (overdamped).
MIN_Q = 0.5
#: Expansion factor of the reported uncertainty (k = 2: ≈ 95 % for Gaussian errors).
COVERAGE_K = 2.0
#: A mode is unresolved if its uncertainty exceeds these (relative f_R, relative Q): the
#: default `tolerance` of :func:`predict_modes` (the accuracy asked of a prediction, issue 15).
MAX_REL_ERR_F = 0.005
MAX_REL_ERR_Q = 0.10
#: The ensemble's members (method "ensemble"): AAA tolerances in units of the noise (the
#: nominal fit first), windows (band widened by these factors) and the interleaved half-grids.
ENSEMBLE_RTOL = (3.0, 1.0, 10.0)
#: Largest AAA tolerance of the ensemble (relative).
RTOL_MAX = 0.5
ENSEMBLE_WINDOWS = (1.5, 2.0, 3.0)
#: Parametric bootstrap of method "ensemble": refits of the nominal continuation on its own
#: values plus fresh noise of the estimated level; a mode lost in more than
#: :data:`BOOTSTRAP_MAX_LOST` of them is unresolved.
BOOTSTRAP = 12
BOOTSTRAP_MAX_LOST = 0.2
#: ... or if a pole of the model that shapes M̃ at the mode (a share ≥ :data:`POLE_SHARE`
#: of |M̃ − m∞| there) is narrower (half-width |Im p|) than the sample spacing × this.
MAX_SPACING_PER_WIDTH = 1.0
POLE_SHARE = 0.1
#: Where a mode is drawn from by default: the drive at 0.9 × L/2 (as the rig's shaker).
DRIVE_FRACTION = 0.9
#: Seed grid of the exact reference: points per band (real part) and Q values.
EXACT_SEEDS_PER_BAND = 24
#: ... doubled until a doubling adds no mode, up to this many.
EXACT_MAX_SEEDS_PER_BAND = 400
EXACT_SEED_Q = (3.0, 10.0, 40.0)
_DEDUP = 1e-6


@dataclass
class Mode:
    """A complex mode ω = 2πf_R − iα (Eq. `Q2`) with its drive-response weight.

    `err` holds expanded (k = :data:`COVERAGE_K`) uncertainties ``f_hz``, ``q``, ``alpha``
    for predicted modes (empty for exact ones).
    """

    omega: complex
    weight: float = 1.0
    kind: str = "bar-like"
    err: dict = field(default_factory=dict)

    @property
    def f_hz(self):
        return Resonance(self.omega).f_hz

    @property
    def alpha(self):
        return Resonance(self.omega).alpha

    @property
    def q(self):
        return Resonance(self.omega).q

    def as_dict(self):
        """The application's mode dict: f_hz, q, alpha, kind, weight, omega_real/imag and
        f_hz_err, q_err, alpha_err when predicted."""
        out = {"f_hz": self.f_hz, "q": self.q, "alpha": self.alpha, "kind": self.kind,
               "weight": self.weight, "omega_real": self.omega.real,
               "omega_imag": self.omega.imag}
        out.update({f"{k}_err": v for k, v in self.err.items()})
        return out


def _residue(fn, z, radius):
    """Residue of `fn` at `z` by the trapezoid rule on a circle (8 points)."""
    t = np.exp(2j * np.pi * np.arange(8) / 8)
    return np.mean(fn(z + radius * t) * radius * t)


def _roots(cavity_bar, mass, seeds_hz, band_hz, found=()):
    """Distinct modes (rad/s) Muller finds from `seeds_hz` with f_R in `band_hz`, Im ω < 0 and
    Q ≥ :data:`MIN_Q`, added to `found`."""
    lo, hi = band_hz
    found = list(found)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for s in seeds_hz:
            try:
                res = cavity_bar.find_mode(mass, s, tol=1e-11, maxiter=60)
            except (ValueError, FloatingPointError, np.linalg.LinAlgError):
                continue
            z = complex(res.root)
            if not res.converged or not np.isfinite(z) or not lo <= z.real / (2 * np.pi) <= hi:
                continue
            if z.imag >= 0 or Resonance(z).q < MIN_Q:
                continue
            if all(abs(z - u) > _DEDUP * abs(u) for u in found):
                found.append(z)
    return found


def weigh(cavity_bar, mass, roots, *, drive_position=None, min_weight=MIN_WEIGHT):
    """`roots` (rad/s) as Modes weighed by their drive-response peak |Res u|/α relative to the
    largest, those with weight ≥ `min_weight`, sorted by f_R; the largest is bar-like."""
    if not roots:
        return []
    d = DRIVE_FRACTION * cavity_bar.bar.length / 2 if drive_position is None else drive_position

    def u(w):
        return cavity_bar.drive_response(w, mass, d)

    peaks = []
    for z in roots:
        radius = 1e-3 * min(abs(z.imag), min([abs(z - v) for v in roots if v != z] or [1e9]))
        peaks.append(abs(_residue(u, z, radius)) / abs(z.imag))
    peaks = np.array(peaks) / max(peaks)
    top = int(np.argmax(peaks))
    modes = [Mode(z, float(p), "bar-like" if j == top else "grain-like")
             for j, (z, p) in enumerate(zip(roots, peaks, strict=True)) if p >= min_weight]
    return sorted(modes, key=lambda m: m.f_hz)


def bar_modes(cavity_bar, mass, seeds_hz, band_hz, *, drive_position=None,
              min_weight=MIN_WEIGHT):
    """Modes of `cavity_bar` loaded by `mass` (callable of complex ω) from the given seeds.

    Keeps modes with f_R in `band_hz` and Q ≥ :data:`MIN_Q`, weighs each by its drive-
    response peak |Res u|/α and returns those with weight ≥ `min_weight`, sorted by f_R,
    the largest marked bar-like, the others grain-like (:func:`weigh`).
    """
    return weigh(cavity_bar, mass, _roots(cavity_bar, mass, seeds_hz, band_hz),
                 drive_position=drive_position, min_weight=min_weight)


def exact_seeds(band_hz, n=EXACT_SEEDS_PER_BAND, qs=EXACT_SEED_Q):
    """Seed grid (complex Hz) covering `band_hz` at several Q."""
    f = np.linspace(band_hz[0], band_hz[1], n)
    return [fi * (1 - 0.5j / q) for q in qs for fi in f]


def _same(a, b):
    return len(a) == len(b) and all(abs(x.omega - y.omega) <= 1e-6 * abs(y.omega)
                                    for x, y in zip(a, b, strict=True))


def exact_modes(cavity_bar, mass, band_hz, *, seeds_hz=None, drive_position=None,
                min_weight=MATCH_WEIGHT, n_seeds=EXACT_SEEDS_PER_BAND, search=None,
                max_seeds=EXACT_MAX_SEEDS_PER_BAND):
    """The reference: modes of the loaded bar with the exact M̃ (a callable of complex ω).

    Seeds: a grid of the band (:func:`exact_seeds`, `n_seeds` per Q of
    :data:`EXACT_SEED_Q`) plus any given (seeds only start Muller; every iterate uses the
    exact M̃). The grid is doubled until a doubling adds no mode of weight ≥ `min_weight`
    (Muller's basins are small among a packing's poles: a grid too coarse misses modes
    without a sign), up to `max_seeds` per band. With `search` (a cheap callable close to
    `mass`, e.g. a reduced model) every seed runs on it and its modes are polished on `mass`.
    Returns every mode with weight ≥ `min_weight` (default :data:`MATCH_WEIGHT`, so that
    the reference also holds the weak modes a prediction may legitimately find).
    """
    fn = mass if search is None else search
    roots = _roots(cavity_bar, fn, list(seeds_hz or []), band_hz)
    n, modes = max(int(n_seeds), 0), None
    while n:
        grid = exact_seeds(band_hz, n=n)
        # after the first grid only its new points: the odd ones of each Q's row
        new = grid if modes is None else [s for k, s in enumerate(grid) if k % n % 2]
        count = len(roots)
        roots = _roots(cavity_bar, fn, new, band_hz, roots)
        if modes is not None and len(roots) == count:
            break                         # no new root: the weights are those already made
        now = weigh(cavity_bar, fn, roots, drive_position=drive_position,
                    min_weight=min_weight)
        done = modes is not None and _same(now, modes)
        modes = now
        if done or 2 * n > max_seeds:
            break
        n = 2 * n - 1                     # the doubled grid holds the previous one
    if modes is None:
        modes = weigh(cavity_bar, fn, roots, drive_position=drive_position,
                      min_weight=min_weight)
    if search is not None:
        roots = _roots(cavity_bar, mass, [m.omega / (2 * np.pi) for m in modes], band_hz)
        modes = weigh(cavity_bar, mass, roots, drive_position=drive_position,
                      min_weight=min_weight)
    return modes


@dataclass
class BarPrediction:
    """Result of :func:`predict_modes`.

    Attributes
    ----------
    modes : list of Mode (resolved ones, with `err`)
    unresolved : list of dict (:meth:`Mode.as_dict` and ``reason``): modes found, not resolved
    model : the continuation used (callable of complex ω)
    window_hz : (lo, hi) of the samples fitted
    noise : relative noise level used
    seconds : wall time
    """

    modes: list
    unresolved: list
    model: object
    window_hz: tuple
    noise: float
    seconds: float = 0.0


def default_band(f0_hz):
    """Band searched for the loaded bar's modes: 0.5–1.5 × the empty fundamental."""
    return (0.5 * f0_hz, 1.5 * f0_hz)


def continuation_seeds(model, band_hz, f0_hz):
    """Muller seeds: the empty fundamental, the model's poles in the band, a coarse grid."""
    seeds = [f0_hz * (1 - 0.5j / 10)]
    for p in np.atleast_1d(model.poles()):
        f = complex(p) / (2 * np.pi)
        if band_hz[0] <= f.real <= band_hz[1] and f.imag < 0:
            seeds.append(f)
    seeds += exact_seeds(band_hz, n=7, qs=(5.0, 20.0))
    return seeds


def _unresolved_pole(model, freq_hz, z):
    """The frequency (Hz) of a pole shaping M̃ at z that the samples do not resolve, or None.

    A pole p counts if its term is ≥ :data:`POLE_SHARE` of |M̃(z) − m∞|; it is unresolved
    if its half-width |Im p|/2π is below the largest sample gap within ±|Im p| of Re p
    (× :data:`MAX_SPACING_PER_WIDTH`).
    """
    p, r = model.pole_values, model.residue_values
    terms = np.abs(r / (z - p))
    total = abs(complex(model(z)) - model.m_inf) or 1.0
    for pk, share in zip(p, terms / total, strict=True):
        if share < POLE_SHARE:
            continue
        f, hw = pk.real / (2 * np.pi), abs(pk.imag) / (2 * np.pi)
        i0, i1 = np.searchsorted(freq_hz, [f - 2 * hw, f + 2 * hw])
        near = freq_hz[max(i0 - 1, 0):min(i1 + 1, freq_hz.size)]
        gap = float(np.max(np.diff(near))) if near.size > 1 else np.inf
        if gap > MAX_SPACING_PER_WIDTH * hw:
            return f
    return None


def _mode_sensitivity(cavity_bar, model, z, h=1e-6):
    """dω/dθ for each parameter θ of `model` at mode z (implicit function theorem).

    D(ω, M(ω; θ)) = 0 ⇒ dω/dθ = −(∂D/∂M)(∂M/∂θ) / (dD/dω).
    """
    def D(w, m):
        return cavity_bar.determinant(np.array([w]), m, omega_ref=z)[0]

    m0 = complex(model(z))
    dm = h * max(abs(m0), 1e-12)
    dD_dm = (D(z, m0 + dm) - D(z, m0 - dm)) / (2 * dm)
    dw = h * abs(z)
    dD_dw = (D(z + dw, model) - D(z - dw, model)) / (2 * dw)
    return -dD_dm * model.parameter_gradient(z) / dD_dw


def _uncertainty(cavity_bar, model, z):
    """Standard deviations of (f_R, Q, α) of mode z from the model's parameter covariance."""
    g = _mode_sensitivity(cavity_bar, model, z)
    G = np.vstack([g.real, g.imag])
    C = G @ model.covariance @ G.T                     # cov(Re ω, Im ω)
    wr, a = z.real, -z.imag
    jf = np.array([1 / (2 * np.pi), 0.0])
    ja = np.array([0.0, -1.0])
    jq = np.array([1 / (2 * a), -wr / (2 * a**2)])     # Q = Re ω/(2α), α = −Im ω
    return {k: float(np.sqrt(max(j @ C @ j, 0.0))) for k, j in
            (("f_hz", jf), ("q", jq), ("alpha", ja))}


def _window_spread(cavity_bar, model, z):
    """Largest change of (f_R, Q, α) of mode z over the alternative windows' models."""
    out = {"f_hz": 0.0, "q": 0.0, "alpha": 0.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for alt in model.alternatives:
            res = cavity_bar.find_mode(alt, z / (2 * np.pi), tol=1e-11, maxiter=60)
            if not res.converged or abs(res.root - z) > 0.05 * abs(z) or res.root.imag >= 0:
                return {k: np.inf for k in out}
            a, b = Mode(z), Mode(complex(res.root))
            for k in out:
                out[k] = max(out[k], abs(getattr(a, k) - getattr(b, k)))
    return out


def _aaa(w, m, noise, factor=ENSEMBLE_RTOL[0]):
    """AAA continuation with rtol = `factor` × the relative noise (within [1e-6, 0.5]: a
    noise estimate of several per cent, as from 20 samples of a structured M̃, must not make
    the tolerance meaningless)."""
    return rational.continuation(w, m, method="aaa",
                                 rtol=min(max(1e-6, factor * noise), RTOL_MAX))


def ensemble(w, m, band_w, noise):
    """The continuations of method "ensemble" (name, model): AAA on all samples with the
    tolerances :data:`ENSEMBLE_RTOL` (the first is the nominal one), on windows about the band
    (:data:`ENSEMBLE_WINDOWS`) and on the even and odd samples (twice the spacing)."""
    out = [(f"rtol {k:g} noise", _aaa(w, m, noise, k)) for k in ENSEMBLE_RTOL]
    for factor in ENSEMBLE_WINDOWS:
        mask, _ = pole_residue.window(w, band_w, factor)
        if mask.sum() >= 4 and not mask.all():
            out.append((f"window {factor:g} band", _aaa(w[mask], m[mask], noise)))
    for name, sl in (("even samples", slice(0, None, 2)), ("odd samples", slice(1, None, 2))):
        if w[sl].size >= 4:
            out.append((name, _aaa(w[sl], m[sl], noise)))
    return out


def _follow(cavity_bar, model, z):
    """Muller on `model` from mode z: the root if it converges near z (5 % of |z|), else None."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            res = cavity_bar.find_mode(model, z / (2 * np.pi), tol=1e-11, maxiter=60)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            return None
    root = complex(res.root)
    if not res.converged or not np.isfinite(root) or abs(root - z) > 0.05 * abs(z):
        return None
    return root if root.imag < 0 else None


def _ensemble_spread(cavity_bar, members, mode):
    """Largest change of (f_R, Q, α) of `mode` over the other members (inf if one loses it)."""
    out = {"f_hz": 0.0, "q": 0.0, "alpha": 0.0}
    for _, model in members:
        z = _follow(cavity_bar, model, mode.omega)
        if z is None:
            return {k: np.inf for k in out}
        for k in out:
            out[k] = max(out[k], abs(getattr(Mode(z), k) - getattr(mode, k)))
    return out


def bootstrap_models(w, m, model, noise, n=BOOTSTRAP, seed=0):
    """Nominal continuations refitted on `model`'s values at `w` plus complex Gaussian noise
    of relative rms `noise` (a parametric bootstrap of the measurement noise)."""
    rng = np.random.default_rng(seed)
    y = model(w)
    scale = noise * np.abs(m) / np.sqrt(2)
    return [_aaa(w, y + scale * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size)),
                 noise) for _ in range(n)]


def _bootstrap_sd(cavity_bar, models, mode):
    """Standard deviations of (f_R, Q, α) of `mode` over the bootstrap `models` (inf if more
    than :data:`BOOTSTRAP_MAX_LOST` of them lose it)."""
    found = [Mode(z) for z in (_follow(cavity_bar, g, mode.omega) for g in models)
             if z is not None]
    if len(found) < 2 or len(found) < (1 - BOOTSTRAP_MAX_LOST) * len(models):
        return {k: np.inf for k in ("f_hz", "q", "alpha")}
    return {k: float(np.std([getattr(x, k) for x in found], ddof=1))
            for k in ("f_hz", "q", "alpha")}


METHODS = ("ensemble", "pole-residue", "aaa", "bulirsch-stoer")


def predict_modes(cavity_bar, freq_hz, effective_mass, *, band_hz=None, f0_hz=None,
                  method="ensemble", noise=None, drive_position=None,
                  tolerance=(MAX_REL_ERR_F, MAX_REL_ERR_Q), min_weight=MIN_WEIGHT):
    """The loaded bar's modes predicted from M̃ sampled on the real axis (Appendices A, B).

    Parameters
    ----------
    cavity_bar : analysis.beams.CavityBar (hinge calibrated on the empty bar)
    freq_hz, effective_mass : the cup sweep (Hz, kg), any order
    band_hz : modes searched in this band (default :func:`default_band` of the empty
        fundamental `f0_hz`, by default the cavity bar's)
    method : ``"ensemble"`` (default): the modes of the nominal AAA continuation (all
        samples, rtol = 3 × the noise) with, as uncertainty, their largest change over the
        other continuations of :func:`ensemble`; ``"pole-residue"``
        (:func:`analysis.pole_residue.fit_windowed`, least-squares covariance and window
        spread, k = 2); ``"aaa"`` or ``"bulirsch-stoer"`` (:func:`analysis.rational.continuation`
        on all samples, no uncertainty)
    noise : relative noise of the samples (default: estimated from them)
    tolerance : (relative f_R, relative Q): a mode whose uncertainty exceeds either is
        reported unresolved, not returned
    min_weight : modes whose drive-response weight is below this are left out

    Returns
    -------
    BarPrediction. With ``"ensemble"`` and ``"pole-residue"`` each mode carries its
    uncertainty `err`, and a mode is moved to `unresolved` (with its `err` and a reason) when
    its uncertainty exceeds `tolerance`, a continuation of the ensemble or more than
    :data:`BOOTSTRAP_MAX_LOST` of the bootstrap refits lose it ("ensemble"), or the band
    (× :data:`analysis.pole_residue.WINDOW_FACTOR`) holds fewer than
    :data:`analysis.pole_residue.MIN_WINDOW_SAMPLES` samples ("pole-residue").
    """
    t0 = time.perf_counter()
    f = np.asarray(freq_hz, float)
    m = np.asarray(effective_mass, complex)
    if f.ndim != 1 or f.shape != m.shape or f.size < 4:
        raise ValueError("`freq_hz` and `effective_mass` must be 1-D of the same size ≥ 4")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(m)) and np.all(f > 0)):
        raise ValueError("`freq_hz` must be positive and finite, `effective_mass` finite")
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {method!r}")
    tol_f, tol_q = (float(t) for t in tolerance)
    if not (tol_f > 0 and tol_q > 0):
        raise ValueError(f"`tolerance` must be two positive numbers, got {tolerance!r}")
    o = np.argsort(f)
    f, m = f[o], m[o]
    f0 = cavity_bar.fundamental().f_hz if f0_hz is None else float(f0_hz)
    band = default_band(f0) if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
    if not 0 < band[0] < band[1]:
        raise ValueError(f"`band_hz` must be increasing and positive, got {band_hz!r}")
    if noise is None:
        noise = pole_residue.estimate_relative_noise(m)
    w = 2 * np.pi * f
    band_w = 2 * np.pi * np.array(band)
    members = []
    if method == "pole-residue":
        model = pole_residue.fit_windowed(w, m, band_w, noise=noise)
        window = tuple(model.window / (2 * np.pi))
        widened = model.widened
    elif method == "ensemble":
        members = ensemble(w, m, band_w, noise)
        model = members[0][1]
        boot = bootstrap_models(w, m, model, noise)
        window = (f[0], f[-1])
        widened = False          # the ensemble itself tells whether the samples suffice
    else:
        rtol = max(1e-6, 3 * noise) if method == "aaa" else None
        model = rational.continuation(w, m, method=method, rtol=rtol)
        window = (f[0], f[-1])
        widened = False
    modes = bar_modes(cavity_bar, model, continuation_seeds(model, band, f0), band,
                      drive_position=drive_position, min_weight=min_weight)
    unresolved = []
    if method in ("pole-residue", "ensemble"):
        kept = []
        for md in modes:
            reason = None
            if method == "pole-residue":
                u = _uncertainty(cavity_bar, model, md.omega)
                spread = _window_spread(cavity_bar, model, md.omega)
                md.err = {k: COVERAGE_K * float(np.hypot(u[k], spread[k])) for k in u}
                pole = _unresolved_pole(model, f, md.omega)
                if pole is not None:
                    reason = f"M̃'s resonance near {pole:.0f} Hz is narrower than the sampling"
            else:
                spread = _ensemble_spread(cavity_bar, members[1:], md)
                sd = _bootstrap_sd(cavity_bar, boot, md)
                md.err = {k: float(np.hypot(spread[k], COVERAGE_K * sd[k])) for k in sd}
                if not np.isfinite(spread["f_hz"]):
                    reason = "not found by every continuation of the ensemble"
                elif not np.isfinite(sd["f_hz"]):
                    reason = "lost in the noise (bootstrap)"
            if widened:
                reason = (f"fewer than {pole_residue.MIN_WINDOW_SAMPLES} samples of M̃ within "
                          f"{pole_residue.WINDOW_FACTOR:g} × the band")
            elif reason is None and not (md.err["f_hz"] <= tol_f * md.f_hz
                                         and md.err["q"] <= tol_q * md.q):
                reason = (f"uncertainty above the tolerance ({tol_f:.2%} in f_R, "
                          f"{tol_q:.0%} in Q)")
            if reason:
                unresolved.append({**md.as_dict(), "reason": reason})
            else:
                kept.append(md)
        modes = kept
    return BarPrediction(modes, unresolved, model, window, float(noise),
                         time.perf_counter() - t0)


def compare(predicted, exact, *, f_tol=0.005, q_tol=0.10):
    """Match predicted modes to exact ones (nearest in ω): errors, misses and spurious modes.

    Required exact modes: weight ≥ :data:`MIN_WEIGHT`. A predicted mode is spurious if no
    exact mode (weight ≥ :data:`MATCH_WEIGHT`) lies within 5 % of |ω|.

    Returns dict: ``pairs`` [(exact Mode, predicted Mode or None)], ``spurious`` [Mode],
    ``ok`` (every required mode within `f_tol`, `q_tol` and no spurious one).
    """
    pairs, used = [], set()
    for e in sorted(exact, key=lambda e: -e.weight):
        best = None
        for j, p in enumerate(predicted):
            if j in used:
                continue
            d = abs(p.omega - e.omega)
            if d < 0.05 * abs(e.omega) and (best is None or d < best[0]):
                best = (d, j)
        if best is not None:
            used.add(best[1])
            pairs.append((e, predicted[best[1]]))
        elif e.weight >= MIN_WEIGHT:
            pairs.append((e, None))
    spurious = [p for j, p in enumerate(predicted) if j not in used]
    ok = not spurious and all(
        p is not None and abs(p.f_hz / e.f_hz - 1) <= f_tol and abs(p.q / e.q - 1) <= q_tol
        for e, p in pairs if e.weight >= MIN_WEIGHT)
    return {"pairs": pairs, "spurious": spurious, "ok": ok}
