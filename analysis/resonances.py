"""Complex resonances of a swept response (paper §`sec:resbar`, Eq. `Q2`).

:func:`power` is P ∝ |a|²/ω², the power dissipated in the vibrating bar; :func:`peaks`
describes each of its peaks (f_R, half-power band, samples inside it) — the one description
used by adaptive scans, the settle estimate and :func:`half_power`.

Three estimators of increasing power:

- :func:`half_power`: peak and full width at half maximum of P (Kinsler & Frey).
- :func:`find_resonances` with ``refine=False``: the paper's method — continue g = 1/a to
  complex ω by a rational function and find its zeros with Muller's method.
- :func:`find_resonances` with ``refine=True`` (default): then a least-squares pole–residue
  fit against all samples (vector-fitting style), which brings noisy estimates close to the
  noise limit.

Long, dense scans (thousands to tens of thousands of points) cost little: the continuation
sees the scan reduced to bins (every sample near the peaks, means of many samples far from
them), and the refinement is a Levenberg–Marquardt fit with an analytic Jacobian whose tall
least-squares problems are reduced by a blocked QR (``analysis.rational.tall_r``). Every
LAPACK call is small, so the time does not depend on the BLAS thread count.

Convention e^(−iωt): a resonance ω = 2πf_R(1 − i/2Q) = 2πf_R − iα lies in the lower half
plane.
"""

import functools
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.signal

from analysis._validate import finite_array, frequency_axis, matching
from analysis.rational import AAA_EXACT_RTOL, continuation, tall_r
from analysis.roots import muller

#: Two roots closer than this (relative to |ω|) are the same resonance.
DEDUP_RTOL = 1e-6
#: Lowest Q kept by find_resonances (overdamped roots are not resonances).
MIN_Q = 0.5
#: A found pole must raise |a| on the nearest sample by this many noise levels.
SIGNIFICANCE = 10.0
#: A zero of the AAA continuation of g with a pole closer than this × |Im| is a doublet.
DOUBLET_RATIO = 0.2
#: In the refinement, a pole whose removal raises χ² by less than this is dropped.
DCHI2_MIN = 25.0
#: A resonance's half-power width 2α must span at least this many local sample steps
#: (a narrower one falls between the samples: it cannot be measured by the scan).
MIN_WIDTH_STEPS = 1.0
#: :func:`half_power` needs at least this many samples above half maximum on the peak.
MIN_HALF_POWER_SAMPLES = 2
#: The AAA tolerance is this many times the largest absolute noise level of g = 1/a.
AAA_NOISE_FACTOR = 10.0
#: Largest AAA tolerance (relative to max |g|) on very noisy data.
AAA_MAX_RTOL = 0.5
#: The noise is modelled as relative + absolute (σ_i² |a_i|² = s_r²|a_i|² + s_a²) only if
#: that spreads the relative levels σ_i by more than this factor; else σ is one number.
NOISE_SPREAD_MIN = 2.0
#: ... and if it raises the log-likelihood by at least this much (a likelihood-ratio test).
NOISE_LIKELIHOOD_GAIN = 10.0
#: A resonance is in the band if Re ω is, or if it lies outside by at most this many
#: half-power half-widths |Im ω| (its peak is at the edge of the scan).
EDGE_WIDTHS = 1.0
EDGE_BAND_FRACTION = 0.02
#: Scans longer than this are reduced to bins for the continuation (see ``_bins``).
REDUCE_MIN_SAMPLES = 1000
#: Smallest and largest bin width / distance-to-pole ratio (see ``_bins``).
REDUCE_BETA_SAMPLE, REDUCE_BETA_MAX = 0.05, 0.3
#: Samples mirrored at each band edge to detect a peak there.
REDUCE_EDGE = 50
#: Bulirsch–Stoer continuations of more samples are not searched for zeros (the barycentric
#: form costs an N × N SVD and is unreliable beyond N ≈ 50): Muller from the peaks only.
BS_ZEROS_MAX = 400
#: Levenberg–Marquardt iterations per refinement fit.
LM_MAXITER = 100


@functools.total_ordering
@dataclass(frozen=True)
class Resonance:
    """A complex resonance ω = 2πf_R − iα (paper Eq. `Q2`).

    Parameters
    ----------
    omega : complex
        Complex angular frequency (rad/s); Im ω < 0 for a decaying mode under e^(−iωt).

    Attributes
    ----------
    f_hz : float
        Re ω / 2π.
    q : float
        Re ω / (2|Im ω|) (paper Eq. `Q2`); inf for Im ω = 0.
    alpha : float
        −Im ω, the amplitude decay rate (neper/s).

    Ordering is by f_hz, then alpha.
    """

    omega: complex

    def __post_init__(self):
        w = complex(self.omega)
        if not (np.isfinite(w.real) and np.isfinite(w.imag)):
            raise ValueError(f"`omega` must be finite, got {self.omega!r}.")
        object.__setattr__(self, "omega", w)

    @classmethod
    def from_f_q(cls, f_hz, q):
        """Resonance from f_R (Hz) and Q: ω = 2πf_R(1 − i/2Q) (paper Eq. `Q2`)."""
        if not (np.isfinite(f_hz) and np.isfinite(q) and q > 0):
            raise ValueError(f"`f_hz` must be finite and `q` positive, got {f_hz!r}, {q!r}.")
        return cls(2 * np.pi * f_hz * (1 - 0.5j / q))

    @property
    def f_hz(self):
        return self.omega.real / (2 * np.pi)

    @property
    def alpha(self):
        return -self.omega.imag

    @property
    def q(self):
        if self.omega.imag == 0:
            return np.inf
        return self.omega.real / (2 * abs(self.omega.imag))

    def __lt__(self, other):
        if not isinstance(other, Resonance):
            return NotImplemented
        return (self.f_hz, self.alpha) < (other.f_hz, other.alpha)

    def __repr__(self):
        return f"Resonance(f_hz={self.f_hz:.6g}, q={self.q:.6g}, omega={self.omega:.9g})"


@dataclass(frozen=True)
class HalfPower:
    """Result of :func:`half_power`.

    Attributes
    ----------
    resonance : Resonance
        From f_R (the peak) and Q = f_R / (f₊ − f₋).
    f_peak_hz, f_low_hz, f_high_hz : float
        Peak and half-power frequencies (Hz).
    p_peak : float
        Peak of |a|²/ω² (interpolated).
    """

    resonance: Resonance
    f_peak_hz: float
    f_low_hz: float
    f_high_hz: float
    p_peak: float

    @property
    def f_hz(self):
        return self.resonance.f_hz

    @property
    def q(self):
        return self.resonance.q


def power(freq_hz, response):
    """P ∝ |a|²/ω² = |v|², the power dissipated in the vibrating bar (§`sec:resbar`; Eq.
    `power` with v = ia/ω), in arbitrary units."""
    f = np.asarray(freq_hz, dtype=float)
    return np.abs(np.asarray(response)) ** 2 / (2 * np.pi * f) ** 2


@dataclass(frozen=True)
class Peak:
    """One peak of P = :func:`power` (see :func:`describe_peak`).

    Attributes
    ----------
    f_hz : float
        Peak frequency (vertex of the parabola in 1/P through the three samples about the
        maximum; exact for a Lorentzian line).
    f_low_hz, f_high_hz : float
        Half-power frequencies.
    p_peak : float
        Interpolated peak of P.
    inside : int
        Samples inside [f_low_hz, f_high_hz].
    measured : bool
        True when both half-power crossings are interpolated between measured samples, with
        at least ``MIN_HALF_POWER_SAMPLES`` samples above half maximum; False when the width
        is estimated from the three samples about the maximum (a coarsely sampled peak).
    """

    f_hz: float
    f_low_hz: float
    f_high_hz: float
    p_peak: float
    inside: int
    measured: bool

    @property
    def width_hz(self):
        return self.f_high_hz - self.f_low_hz


def describe_peak(f, P, i):
    """The :class:`Peak` of P (sampled at increasing `f`) about its local maximum index `i`.

    The crossings of half maximum are interpolated quadratically in 1/P between the samples
    that bracket them. When fewer than ``MIN_HALF_POWER_SAMPLES`` samples lie above half
    maximum, or a side has no crossing, the width comes from the parabola in 1/P through the
    three samples about the maximum (1/P doubles at the half-power points); failing that,
    from the smallest neighbouring step. Returns None for a peak at either end of `f`.
    """
    n = f.size
    if i <= 0 or i >= n - 1:
        return None
    fp, inv = _vertex(f[i - 1:i + 2], 1.0 / P[i - 1:i + 2])
    p_peak = max(1.0 / inv, P[i]) if inv > 0 else P[i]
    if not (f[i - 1] <= fp <= f[i + 1]):
        fp = f[i]
    half = 0.5 * p_peak
    lo = i
    while lo > 0 and P[lo] > half:
        lo -= 1
    hi = i
    while hi < n - 1 and P[hi] > half:
        hi += 1
    fl = fh = None
    if P[lo] <= half and P[hi] <= half and hi - lo - 1 >= MIN_HALF_POWER_SAMPLES:
        fl, fh = _crossing(f, P, lo, half), _crossing(f, P, hi - 1, half)
        if not (np.isfinite(fl) and np.isfinite(fh) and fl < fp < fh):
            fl = fh = None
    measured = fl is not None
    if not measured:
        x = f[i - 1:i + 2] - f[i]
        c2, c1, c0 = np.polyfit(x, 1.0 / P[i - 1:i + 2], 2)
        ymin = c0 - c1**2 / (4 * c2) if c2 > 0 else -1.0
        if c2 > 0 and ymin > 0 and x[0] < -c1 / (2 * c2) < x[2]:
            width = 2.0 * np.sqrt(ymin / c2)
        else:
            width = float(np.min(np.diff(f[i - 1:i + 2])))
        fl, fh = fp - width / 2, fp + width / 2
    inside = int(np.count_nonzero((f >= fl) & (f <= fh)))
    return Peak(float(fp), float(fl), float(fh), float(p_peak), inside, measured)


def peaks(freq_hz, response, prominence=0.02):
    """Every peak of P = :func:`power` whose prominence exceeds `prominence` × max P.

    Peaks whose half-power bands overlap are merged (the higher is kept). Returns a list of
    :class:`Peak` in increasing frequency; the samples may come in any order.
    """
    f = np.asarray(freq_hz, dtype=float)
    r = np.asarray(response)
    order = np.argsort(f, kind="stable")
    f, r = f[order], r[order]
    P = power(f, r)
    if f.size < 3 or not np.all(np.isfinite(P)) or P.max() <= 0:
        return []
    idx, _ = scipy.signal.find_peaks(P, prominence=prominence * P.max())
    found = [d for d in (describe_peak(f, P, int(i)) for i in idx) if d is not None]
    found.sort(key=lambda d: -d.p_peak)
    kept = []
    for d in found:
        if all(abs(d.f_hz - k.f_hz) > 0.5 * (d.width_hz + k.width_hz) for k in kept):
            kept.append(d)
    return sorted(kept, key=lambda d: d.f_hz)


def _check_response(freq_hz, response):
    f = frequency_axis("freq_hz", freq_hz, min_size=3, positive=True)
    a = finite_array("response", response, ndim=1)
    matching("freq_hz", f, "response", a)
    return f, a.astype(complex)


def _vertex(x, y):
    """Abscissa and value of the parabola's vertex through three points."""
    c = np.polyfit(x - x[1], y, 2)
    if c[0] == 0:
        return x[1], y[1]
    xv = -c[1] / (2 * c[0])
    return xv + x[1], np.polyval(c, xv)


def half_power(freq_hz, response):
    """f_R and Q from the peak and full width at half maximum of P ∝ |a|²/ω².

    Parameters
    ----------
    freq_hz : array_like, shape (n,)
        Increasing positive frequencies (Hz), n ≥ 3.
    response : array_like, shape (n,)
        Complex (or real) response a(ω), e.g. acceleration.

    Returns
    -------
    HalfPower
        With ``.resonance`` (a :class:`Resonance`), the peak and the two half-power
        frequencies.

    Notes
    -----
    Paper §`sec:resbar`. The peak and the half-power crossings are interpolated by parabolas
    in 1/P through the three nearest samples (exact for a Lorentzian, where 1/P is quadratic
    in ω). For a single damped oscillator the half-power width equals the damping rate γ
    exactly, so Q = f_R/Δf = ω₀/γ; Eq. `Q2` differs from it by O(1/8Q²). Overlapping modes
    and background bias it.

    Raises ValueError ("half-power width not resolved") when fewer than
    MIN_HALF_POWER_SAMPLES samples lie above half maximum, or when the interpolated crossings
    do not satisfy f₋ < f_R < f₊: the scan is too coarse for the peak. A returned result
    always has f₋ < f_R < f₊.
    """
    f, a = _check_response(freq_hz, response)
    P = power(f, a)
    if not np.any(P > 0):
        raise ValueError("`response` is zero everywhere.")
    i = int(np.argmax(P))
    if i == 0 or i == f.size - 1:
        raise ValueError("the peak of |a|²/ω² is at the edge of `freq_hz`: "
                         "the scan does not bracket the resonance.")
    peak = describe_peak(f, P, i)
    half = 0.5 * peak.p_peak
    if np.all(P[:i] > half) or np.all(P[i + 1:] > half):
        raise ValueError("`freq_hz` does not reach the half-power points on both sides "
                         "of the peak.")
    if not peak.measured:
        above = P > half
        lo, hi = i, i
        while lo > 0 and above[lo - 1]:
            lo -= 1
        while hi < f.size - 1 and above[hi + 1]:
            hi += 1
        raise _unresolved(f, i, peak.f_hz, int(np.count_nonzero(above[lo:hi + 1])))
    q = peak.f_hz / peak.width_hz
    return HalfPower(Resonance.from_f_q(peak.f_hz, q), peak.f_hz, peak.f_low_hz,
                     peak.f_high_hz, peak.p_peak)


def _unresolved(f, i, fp, n_above, detail=""):
    """The ValueError of :func:`half_power` for a peak the samples do not resolve."""
    step = 0.5 * (f[i + 1] - f[i - 1])
    return ValueError(
        f"half-power width not resolved: the peak spans {n_above} sample(s) above half "
        f"maximum{detail}; use finer steps near f ≈ {fp:.6g} Hz (local step {step:.3g} Hz; "
        f"at least {MIN_HALF_POWER_SAMPLES} samples within the half-power width are needed).")


def _crossing(f, P, j, level):
    """Frequency between samples j and j+1 where P = level (quadratic in 1/P)."""
    k = j if j + 2 < f.size else j - 1
    k = max(k, 0)
    xs, ys = f[k:k + 3], 1.0 / P[k:k + 3] - 1.0 / level
    c = np.polyfit(xs - f[j], ys, 2)
    roots = np.roots(c) if c[0] != 0 else np.roots(c[1:])
    h = f[j + 1] - f[j]
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots >= -1e-9 * h) & (roots <= h * (1 + 1e-9))]
    if roots.size:
        return f[j] + roots[0]
    # Fall back to linear interpolation in P.
    t = (level - P[j]) / (P[j + 1] - P[j])
    return f[j] + t * h


def estimate_noise(response):
    """Relative noise level of a smoothly varying sampled response.

    Median of |Δ⁴a|/|a| scaled for complex Gaussian noise (E|ε|² = σ²); biased high when
    the sampling does not resolve the signal's fourth difference.
    """
    a = np.asarray(response, dtype=complex)
    if a.size < 6:
        return 0.0
    d4 = a[4:] - 4 * a[3:-1] + 6 * a[2:-2] - 4 * a[1:-3] + a[:-4]
    rel = np.abs(d4) / np.abs(a[2:-2])
    return float(np.median(rel) / np.sqrt(70.0 * np.log(2.0)))


def _noise_levels(a):
    """Relative noise level σ_i of each sample: (scalar estimate, per-sample array).

    Sensor noise is additive and drive noise multiplicative, so the absolute noise variance
    is modelled as v_i = s_r²|a_i|² + s_a². It is fitted by a trimmed maximum likelihood to
    |Δ⁴a_i|²/70 (exponentially distributed with mean v_i where a is smooth; samples with
    signal curvature above the noise are the trimmed outliers), profiling over
    c = s_a²/s_r². Unless it beats the purely relative model (c = 0) by
    NOISE_LIKELIHOOD_GAIN in log-likelihood and spreads σ_i by more than NOISE_SPREAD_MIN,
    the scalar :func:`estimate_noise` is used for every sample.
    """
    a = np.asarray(a, dtype=complex)
    sigma = estimate_noise(a)
    flat = np.full(a.size, sigma)
    if a.size < 12 or sigma == 0:
        return sigma, flat
    d2 = np.abs(a[4:] - 4 * a[3:-1] + 6 * a[2:-2] - 4 * a[1:-3] + a[:-4]) ** 2 / 70.0
    m2 = np.abs(a[2:-2]) ** 2
    if not np.all(np.isfinite(d2)) or np.all(d2 == 0):
        return sigma, flat
    best, nll0 = None, np.inf
    scale = np.median(m2)
    for c in np.concatenate([[0.0], scale * np.logspace(-6, 6, 49)]):
        u = d2 / (m2 + c)
        s2 = np.median(u) / np.log(2.0)
        if not s2 > 0:
            continue
        for _ in range(3):  # trimmed MLE: drop |Δ⁴a|² beyond 12 × the model
            keep = u < 12.0 * s2
            s2 = float(np.mean(u[keep]))
        nll = np.sum(np.log(s2 * (m2[keep] + c)) + u[keep] / s2)
        nll += np.sum(np.log(12.0 * s2 * (m2[~keep] + c)) + 12.0)
        if c == 0:
            nll0 = nll
        if best is None or nll < best[0]:
            best = (nll, c, s2)
    if best is None or best[1] == 0 or nll0 - best[0] < NOISE_LIKELIHOOD_GAIN:
        return sigma, flat
    _, c, s2 = best
    rel = np.sqrt(s2 * (1.0 + c / np.maximum(np.abs(a) ** 2, 1e-300)))
    if not np.all(np.isfinite(rel)) or rel.max() < NOISE_SPREAD_MIN * rel.min():
        return sigma, flat
    return sigma, rel


def find_resonances(freq_hz, response, method="aaa", refine=True, rtol=None,
                    background=2, return_details=False, *, warn_unresolved=True):
    """Every resonance in the band, from a swept complex response a(ω).

    Parameters
    ----------
    freq_hz : array_like, shape (n,)
        Increasing positive frequencies (Hz), n ≥ 3.
    response : array_like, shape (n,)
        Complex response a(ω) (e.g. acceleration per drive volt), nowhere zero.
    method : {"aaa", "bulirsch-stoer"}
        Continuation method for g = 1/a.
    refine : bool
        Follow with the least-squares pole–residue refinement against all samples.
    rtol : float, optional
        Relative noise level σ of `response` (a_i(1 + ε_i), E|ε|² = σ²); estimated from the
        data (:func:`estimate_noise`) if not given. The AAA tolerance is 10σ; σ also sets
        the significance threshold for keeping a resonance.
    background : int
        Number of polynomial background terms in the refinement (2: d + eω; 0: none).
    return_details : bool
        Also return a dict: "continuation", "unrefined" (list of Resonance), "noise",
        "noise_levels" (relative noise σ_i of each sample), "refined" (bool),
        "unresolved" (list of (f_hz, width_hz, step_hz) of the candidates dropped as
        narrower than the sample step), "unresolved_message" (the text of the warning, or
        "") and, after refinement, "residues" r_k (same order as the result).
    warn_unresolved : bool
        Emit a UserWarning (once per call) naming the candidates dropped because their
        half-power width 2α is below MIN_WIDTH_STEPS sample steps.

    Returns
    -------
    list of Resonance
        Sorted by frequency; Im ω < 0, Re ω inside the band (or within one half-power
        half-width |Im ω| of an edge), Q ≥ 0.5, half-power width 2α at least
        MIN_WIDTH_STEPS local sample steps.

    Warns
    -----
    UserWarning
        If candidates otherwise plausible were dropped as narrower than the sample step
        (the scan is too coarse for them), unless `warn_unresolved` is false.

    Notes
    -----
    Paper §`sec:resbar`: g = 1/a is continued (Appendix B) and its zeros g(ω_R) = 0 are found
    by Muller's method, seeded at each local peak of P ∝ |a|²/ω² and at the zeros of the
    continuation inside the band; duplicates are merged. Scans of more than
    REDUCE_MIN_SAMPLES points are continued from bins no wider than β × the distance to the
    nearest peak's pole (β = √(1.2σ): bias of a bin mean ≤ 0.1σ), which also keeps AAA from
    interpolating noise between close samples. The refinement minimises
    Σ |(a_i − â(ω_i))/(σ_i a_i)|² over all samples (σ_i = σ for noise proportional to |a|),
    with â(ω) = Σ_k [r_k/(ω − p_k) − r_k*/(ω + p_k*)] + d + eω
    (the partner poles −p_k* make it a real-time response): residues and background start
    from linear least squares at the continuation's poles, then poles, residues and
    background move together (Levenberg–Marquardt, analytic Jacobian) to the same minimum
    as a variable-projection fit.
    """
    if method not in ("aaa", "bulirsch-stoer"):
        raise ValueError(f"`method` must be 'aaa' or 'bulirsch-stoer', got {method!r}.")
    f, a = _check_response(freq_hz, response)
    if np.any(a == 0):
        raise ValueError(f"`response` is zero at {int(np.sum(a == 0))} point(s): "
                         "g = 1/a is undefined.")
    if int(background) not in (0, 1, 2):
        raise ValueError(f"`background` must be 0, 1 or 2, got {background!r}.")
    w = 2 * np.pi * f
    if rtol is not None and not (np.isfinite(rtol) and 0 <= rtol < 1):
        raise ValueError(f"`rtol` must be in [0, 1), got {rtol!r}.")
    if rtol is None:
        noise, levels = _noise_levels(a)
    else:
        noise = float(rtol)
        levels = np.full(a.size, noise)
    # The continuation sees the scan reduced to bins (all samples where the response varies
    # fast, means of many samples far from the peaks) when that shrinks it enough.
    wc, gc, lc = _reduce_for_continuation(w, a, levels)
    if method == "aaa":
        # Tolerance: AAA_NOISE_FACTOR × the largest absolute noise on g (= 10σ max|g| for
        # noise proportional to |a|); weights of the refit: 1/(absolute noise on g).
        gabs = np.abs(gc)
        aaa_rtol = max(AAA_EXACT_RTOL, AAA_NOISE_FACTOR * np.max(lc * gabs) / gabs.max())
        aaa_rtol = min(aaa_rtol, AAA_MAX_RTOL)
        if np.all(lc == lc[0]):
            cont = continuation(wc, gc, method="aaa", rtol=aaa_rtol, relative=True)
        else:
            cont = continuation(wc, gc, method="aaa", rtol=aaa_rtol,
                                weights=1.0 / (lc * gabs))
    else:
        cont = continuation(wc, gc, method="bulirsch-stoer")

    roots = _muller_roots(w, a, cont, levels)
    narrow = []
    found = _plausible(roots, w, a, cont, levels, narrow=narrow)
    details = {"continuation": cont, "unrefined": sorted(Resonance(p) for p in found),
               "noise": noise, "noise_levels": levels}
    result = details["unrefined"]
    if refine and found:
        # the unresolved modes stay in the model (their samples would bias the others) and
        # are dropped from the result
        seeds = found + [z for z in narrow if _in_band(np.array([z]), w)[0]]
        poles, residues, ok = _refine(w, a, seeds, int(background), levels, narrow=narrow)
        if ok:
            order = np.lexsort((-poles.imag, poles.real))
            result = [Resonance(p) for p in poles[order]]
            details["residues"] = residues[order]
    details["refined"] = bool(refine and found and result is not details["unrefined"])
    unresolved = _unresolved_modes(narrow, w, result)
    details["unresolved"] = unresolved
    details["unresolved_message"] = _unresolved_message(unresolved)
    if unresolved and warn_unresolved:
        warnings.warn(details["unresolved_message"], UserWarning, stacklevel=2)
    return (result, details) if return_details else result


def _unresolved_modes(narrow, w, result):
    """(f_hz, width_hz, step_hz) of the dropped narrow poles, merged, none in `result`."""
    steps = np.gradient(w)
    out = []
    kept = [r.omega for r in result]
    for p in sorted(narrow, key=lambda z: z.real):
        if any(abs(p - u) <= max(2 * abs(p.imag), DEDUP_RTOL * abs(p)) for u in kept):
            continue
        if out and abs(p.real / (2 * np.pi) - out[-1][0]) <= max(out[-1][2], 1e-9):
            continue  # the same candidate dropped by the continuation and the refinement
        step = steps[min(int(np.searchsorted(w, p.real)), w.size - 1)]
        out.append((float(p.real / (2 * np.pi)), float(2 * abs(p.imag) / (2 * np.pi)),
                    float(step / (2 * np.pi))))
    return out


def _unresolved_message(unresolved):
    if not unresolved:
        return ""
    items = "; ".join(f"f ≈ {fr:.6g} Hz (half-power width {bw:.3g} Hz, step {st:.3g} Hz)"
                      for fr, bw, st in unresolved)
    return (f"find_resonances: {len(unresolved)} candidate resonance(s) dropped, half-power "
            f"width not resolved (narrower than {MIN_WIDTH_STEPS:g} sample step): {items}; "
            "use finer steps near them.")


def _significant_peaks(w, a, noise, widths=False):
    """Indices of the local peaks of P = |a|²/ω² that stand out of the noise.

    The ends are mirrored, so that P rising to a band edge makes a peak there. With
    `widths`, also the peaks' full widths at half height (in samples).
    """
    n = w.size
    P = power(w / (2 * np.pi), a)
    e = min(REDUCE_EDGE, n)
    Pm = np.concatenate([P[1:e][::-1], P, P[n - e:-1][::-1]])
    nm = np.concatenate([noise[1:e][::-1], noise, noise[n - e:-1][::-1]])
    peaks, props = scipy.signal.find_peaks(Pm, prominence=0)
    # relative noise σ in a is 2σ in P
    keep = props["prominences"] >= 2 * SIGNIFICANCE * nm[peaks] * Pm[peaks]
    peaks = peaks[keep]
    idx = peaks - (e - 1)
    inside = (idx >= 0) & (idx < n)
    if not widths:
        return idx[inside]
    fwhm = scipy.signal.peak_widths(Pm, peaks, rel_height=0.5)[0] if peaks.size else peaks
    return idx[inside], fwhm[inside]


def _bins(w, a, noise):
    """Bins for the continuation: (start, stop) index ranges of the samples averaged.

    Bins are at most β_s × the distance D to the nearest peak's pole, √((ω − ω_k)² + α_k²)
    (α_k from the peak's half-power width, also at a band edge where P rises to it); each
    averages its samples within β_a D of its centre. A mean over a width b at distance D is
    biased by ≈ b²/12D² relative (curvature of r/(ω − p)): β_a = √(1.2σ) keeps the bias at
    0.1σ. The Loewner matrix of AAA amplifies the noise of close samples by D/b: β_s ≥ 10σ
    keeps them apart, and β_s ≥ REDUCE_BETA_SAMPLE bounds the number of bins.
    """
    n = w.size
    sigma = float(np.median(noise))
    beta_a = min(max(np.sqrt(1.2 * sigma), 10.0 * sigma), REDUCE_BETA_MAX)
    beta_s = min(max(beta_a, REDUCE_BETA_SAMPLE), REDUCE_BETA_MAX)
    idx, widths = _significant_peaks(w, a, noise, widths=True)
    dist = np.full(n, 0.5 * (w[-1] - w[0]))
    if idx.size:
        step = np.gradient(w)[idx]
        alpha = np.maximum(0.5 * widths * step, step)
        for wk, ak in zip(w[idx], alpha, strict=True):
            dist = np.minimum(dist, np.sqrt((w - wk) ** 2 + ak**2))
    t = np.concatenate([[0.0], np.cumsum(np.diff(w) / (beta_s * dist[:-1]))])
    label = np.floor(t).astype(np.int64)
    edges = np.concatenate([[0], np.nonzero(np.diff(label))[0] + 1, [n]])
    c = (edges[:-1] + edges[1:] - 1) // 2
    half = 0.5 * beta_a * dist[c]
    lo = np.maximum(np.searchsorted(w, w[c] - half, side="left"), edges[:-1])
    hi = np.minimum(np.searchsorted(w, w[c] + half, side="right"), edges[1:])
    hi = np.maximum(hi, c + 1)
    lo = np.minimum(lo, c)
    return lo, hi


def _reduce_for_continuation(w, a, noise):
    """(ω, g = 1/a, relative noise) on the bins of :func:`_bins`, or all samples."""
    if w.size <= REDUCE_MIN_SAMPLES:
        return w, 1.0 / a, noise
    lo, hi = _bins(w, a, noise)
    if lo.size > w.size / 2:
        return w, 1.0 / a, noise

    def means(x):
        S = np.concatenate([[0], np.cumsum(x)])
        return (S[hi] - S[lo]) / (hi - lo)

    wb = means(w)
    ab = means(a)
    var = means((noise * np.abs(a)) ** 2) / (hi - lo)
    lb = np.sqrt(var) / np.abs(ab)
    if np.all(noise == noise[0]):
        # keep one relative level (weights 1/|g|) as for the unreduced scan
        lb = np.full(wb.size, float(np.median(lb)))
    return wb, 1.0 / ab, lb


def _muller_roots(w, a, cont, noise):
    n = w.size
    noise = np.broadcast_to(np.asarray(noise, float), w.shape)
    peaks = _significant_peaks(w, a, noise)
    seeds = []
    for i in peaks:
        j = min(max(i, 1), n - 2)
        seeds.append((w[j - 1], w[j], w[j + 1]))
    z = np.array([], dtype=complex)
    if cont.method == "aaa" or cont.x.size <= BS_ZEROS_MAX:
        try:
            z = cont.zeros()
        except (np.linalg.LinAlgError, ValueError):
            pass
    # Zeros of the continuation are candidates already; polish the plausible ones that the
    # continuation itself confirms (the barycentric zeros of a Bulirsch–Stoer interpolant
    # are ill-conditioned at large N).
    z = z[(z.imag < 0) & _in_band(z, w)]
    if z.size:
        z = z[np.abs(cont(z)) < 1e-6 * np.median(np.abs(1.0 / a))]
    for p in _plausible(z, w, a, cont, noise):
        dz = 1e-3 * abs(p.imag)
        seeds.append((p - dz, p, p + dz))
    roots = []
    for s in seeds:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = muller(cont, *s, tol=1e-12, maxiter=100)
        if r.converged and np.isfinite(r.root):
            if all(abs(r.root - u) > DEDUP_RTOL * abs(r.root) for u in roots):
                roots.append(r.root)
    return roots


def _in_band(z, w):
    """Re z within the band, or outside by at most EDGE_WIDTHS half-power half-widths (and
    EDGE_BAND_FRACTION of the band)."""
    tol = np.minimum(EDGE_WIDTHS * np.abs(z.imag), EDGE_BAND_FRACTION * (w[-1] - w[0]))
    return (z.real >= w[0] - tol) & (z.real <= w[-1] + tol)


def _plausible(roots, w, a, cont, noise, narrow=None):
    """Keep decaying, under-damped roots in the band whose effect rises above the noise.

    Also drops resonances narrower than the sampling (2α < MIN_WIDTH_STEPS × step) and, for
    AAA, zeros of g with a pole of g closer than DOUBLET_RATIO × α (Froissart doublets).

    A pole p of a = 1/g with residue r = 1/g'(p) changes the nearest sample by about
    |r|/min|p − ω_i|; it must exceed SIGNIFICANCE × noise × |a| there.

    If `narrow` is a list, the roots dropped only for being narrower than the sampling (they
    pass every other test) are appended to it.
    """
    roots = np.asarray(roots, dtype=complex).ravel()
    if roots.size == 0:
        return []
    ok = (roots.imag < 0) & _in_band(roots, w)
    ok &= roots.real >= MIN_Q * 2 * np.abs(roots.imag)
    step = np.gradient(w)[np.clip(np.searchsorted(w, roots.real), 0, w.size - 1)]
    wide = 2 * np.abs(roots.imag) >= MIN_WIDTH_STEPS * step
    if narrow is None:
        ok &= wide
    if cont.method == "aaa" and np.any(ok):
        # a zero of g with a pole of g right beside it is a Froissart doublet (noise)
        try:
            gp = cont.poles()
        except (np.linalg.LinAlgError, ValueError):
            gp = np.array([], dtype=complex)
        if gp.size:
            gap = np.min(np.abs(np.subtract.outer(roots, gp)), axis=1)
            ok &= gap >= DOUBLET_RATIO * np.abs(roots.imag)
    roots, wide = roots[ok], wide[ok]
    if roots.size == 0:
        return []
    h = 1e-4 * np.abs(roots.imag)
    dg = (cont(roots + h) - cont(roots - h)) / (2 * h)
    i = np.clip(np.searchsorted(w, roots.real), 1, w.size - 1)
    i = np.where(np.abs(roots - w[i - 1]) < np.abs(roots - w[i]), i - 1, i)
    with np.errstate(divide="ignore", invalid="ignore"):
        effect = 1.0 / np.abs(dg) / np.abs(roots - w[i])
    noise = np.broadcast_to(np.asarray(noise, float), w.shape)
    keep = np.isfinite(effect)
    keep &= effect >= SIGNIFICANCE * np.maximum(noise[i], 1e-12) * np.abs(a[i])
    if narrow is not None:
        narrow.extend(roots[keep & ~wide])
        keep &= wide
    return list(roots[keep])


def _basis(w, p):
    """Columns for the real and imaginary parts of each residue (with partner poles −p*)."""
    cols = []
    for pk in p:
        u = 1.0 / (w - pk)
        v = 1.0 / (w + np.conj(pk))
        # r = x + iy: r/(w−p) − r*/(w+p*) = x[u − v] + iy[u + v]
        cols.append(u - v)
        cols.append(1j * (u + v))
    return np.column_stack(cols) if cols else np.zeros((w.size, 0), complex)


def _stack(z):
    """Real least-squares rows [Re z; Im z] of complex rows z."""
    return np.concatenate([z.real, z.imag])


def _small_lstsq(R, rhs):
    """Least squares with the (small) triangular factor of a tall problem."""
    coef, *_ = np.linalg.lstsq(R, rhs, rcond=None)
    return coef


class _PoleResidueModel:
    """Weighted pole–residue model â(ω) of :func:`find_resonances` (all samples).

    Parameters θ = (Re q_k, Im q_k) of the scaled poles q_k = (p_k − c)/h, then the real and
    imaginary parts of the residues r_k, then of the background coefficients (1, s), with
    s = (ω − c)/h. Residuals e_i = (â(ω_i) − a_i)/(σ_i|a_i|), as real rows [Re e; Im e].
    The Jacobian is analytic: ∂â/∂p_k = r_k/(ω − p_k)², ∂â/∂p_k* = r_k*/(ω + p_k*)².
    """

    def __init__(self, w, a, nbg, levels):
        self.w, self.a = w, a
        self.c = 0.5 * (w[0] + w[-1])
        self.h = 0.5 * (w[-1] - w[0])
        s = (w - self.c) / self.h
        wt = 1.0 / (np.asarray(levels, float) * np.abs(a))
        self.weight = wt / np.max(wt)
        self.bg = [np.ones_like(s), s][:nbg]
        self.nbg = nbg
        self.rhs = _stack(a * self.weight)

    def to_poles(self, q):
        return (q[0::2] + 1j * q[1::2]) * self.h + self.c

    def _linear_columns(self, p):
        cols = [_basis(self.w, p)] + [np.column_stack([b, 1j * b]) for b in self.bg]
        return np.column_stack(cols) * self.weight[:, None]

    def linear(self, p):
        """Residues and background at fixed poles p: (coefficients, weighted residual²)."""
        A = _stack(self._linear_columns(p))
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        n = A.shape[1]
        R = tall_r(np.column_stack([A / scale, self.rhs]))
        coef = _small_lstsq(R[:n, :n], R[:n, n]) / scale
        e = A @ coef - self.rhs
        return coef, float(e @ e)

    def split(self, theta, k):
        q, lin = theta[:2 * k], theta[2 * k:]
        p = self.to_poles(q)
        return p, lin[0:2 * k:2] + 1j * lin[1:2 * k:2], lin

    def residual(self, theta, k):
        p, _, lin = self.split(theta, k)
        return _stack(self._linear_columns(p)) @ lin - self.rhs

    def jacobian(self, theta, k):
        p, r, lin = self.split(theta, k)
        u = 1.0 / (self.w[:, None] - p[None, :])
        v = 1.0 / (self.w[:, None] + np.conj(p)[None, :])
        du = r[None, :] * u**2
        dv = np.conj(r)[None, :] * v**2
        dq = np.empty((self.w.size, 2 * k), complex)
        dq[:, 0::2] = (du + dv) * self.h
        dq[:, 1::2] = 1j * (du - dv) * self.h
        J = np.column_stack([dq * self.weight[:, None], self._linear_columns(p)])
        return _stack(J)

    def fit(self, poles):
        """Levenberg–Marquardt on poles, residues and background from poles (+ linear LS).

        Returns (poles, residues, Σe²).
        """
        p0 = np.asarray(poles, complex)
        k = p0.size
        q0 = (p0 - self.c) / self.h
        coef, cost = self.linear(p0)
        theta = np.concatenate([np.column_stack([q0.real, q0.imag]).ravel(), coef])
        lam = 1e-3
        for _ in range(LM_MAXITER):
            e = self.residual(theta, k)
            cost = float(e @ e)
            J = self.jacobian(theta, k)
            d = np.linalg.norm(J, axis=0)
            d[d == 0] = 1.0
            n = J.shape[1]
            R = tall_r(np.column_stack([J / d, e]))
            Rj, qe = R[:n, :n], R[:n, n]
            accepted = False
            while lam < 1e12:
                A = np.vstack([Rj, np.sqrt(lam) * np.eye(n)])
                step = _small_lstsq(A, np.concatenate([-qe, np.zeros(n)])) / d
                trial = theta + step
                e_new = self.residual(trial, k)
                c_new = float(e_new @ e_new) if np.all(np.isfinite(e_new)) else np.inf
                if c_new <= cost:
                    accepted = True
                    theta = trial
                    lam = max(lam / 10.0, 1e-12)
                    break
                lam *= 10.0
            if not accepted or cost - c_new <= 1e-12 * cost:
                if accepted:
                    cost = c_new
                break
            cost = c_new
        p, r, _ = self.split(theta, k)
        return p, r, cost


def _refine(w, a, p0, nbg, levels=None, narrow=None):
    """Least squares on poles, residues and background (the pole–residue model).

    Poles that leave the band or the lower half plane, that become narrower than the
    sampling or overdamped, or whose removal (and refit of the others) raises χ² by less than
    DCHI2_MIN, are dropped and the rest refitted. If `narrow` is a list, poles narrower than
    the sampling stay in the fit (their samples would bias the others) and are moved from
    the result to `narrow` at the end.
    """
    if levels is None:
        levels = np.ones(w.size)
    model = _PoleResidueModel(w, a, nbg, levels)
    poles = np.asarray(p0, dtype=complex)
    lo, hi = w[0] - 0.1 * model.h, w[-1] + 0.1 * model.h
    steps = np.gradient(w)

    for _ in range(poles.size + 1):
        if poles.size == 0:
            return poles, None, False
        try:
            p, residues, cost = model.fit(poles)
        except (ValueError, np.linalg.LinAlgError):
            return np.asarray(p0), None, False
        bad = ~np.isfinite(p) | (p.imag >= 0) | (p.real < lo) | (p.real > hi)
        ok = ~bad
        bad[ok] |= p.real[ok] < MIN_Q * 2 * np.abs(p.imag[ok])
        step = steps[np.clip(np.searchsorted(w, p.real[ok]), 0, w.size - 1)]
        too_narrow = np.zeros_like(bad)
        too_narrow[ok] = 2 * np.abs(p.imag[ok]) < MIN_WIDTH_STEPS * step
        if narrow is None:
            bad |= too_narrow
        if np.any(bad):
            poles = poles[~bad]
            continue
        # Significance of each pole against the fitted noise level (others refitted).
        dof = max(2 * w.size - 2 * p.size - 2 * (p.size + 2 * nbg), 1)
        sigma2 = cost / dof
        if p.size > 1 and sigma2 > 0:
            dchi2 = []
            for k in range(p.size):
                try:
                    cost_k = model.fit(np.delete(p, k))[2]
                except (ValueError, np.linalg.LinAlgError):
                    cost_k = np.inf
                dchi2.append((cost_k - cost) / sigma2)
            k = int(np.argmin(dchi2))
            if dchi2[k] < DCHI2_MIN:
                poles = np.delete(p, k)
                continue
        if narrow is not None and np.any(too_narrow):
            narrow.extend(p[too_narrow])
            p, residues = p[~too_narrow], residues[~too_narrow]
            if p.size == 0:
                return p, None, False
        return p, residues, True
    return np.asarray(p0), None, False
