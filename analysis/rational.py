"""Analytic continuation of samples on the real axis by rational functions (paper, Appendix B).

Two methods:

``"bulirsch-stoer"``
    The paper's: the Stoer–Bulirsch recurrence for the diagonal rational interpolant through
    every sample (Numerical Recipes ``ratint``). Exact interpolation, so noise propagates;
    cost O(N²) per evaluation point (vectorised over the points).
``"aaa"``
    The AAA algorithm (Nakatsukasa, Sète & Trefethen; the greedy iteration of
    ``scipy.interpolate.AAA``) with a tolerance tied to the noise level, at most
    min(N/2, :data:`MAX_TERMS`) support points, and removal of Froissart doublets
    (spurious pole–zero pairs) followed by a least-squares refit of the weights.

Both rescale the abscissa internally, s = (x − c)/h, for conditioning.

The tall least-squares problems of AAA (N × m Loewner matrices) are reduced by a blocked,
batched QR (:func:`tall_r`: many ≤ 256-row factorizations in one call, then one small SVD),
so the cost is O(N m²) per step with only small LAPACK calls: the speed does not depend on
(and does not suffer from) multi-threaded BLAS.
"""


import numpy as np
import scipy.linalg
import scipy.stats

from analysis._validate import finite_array, frequency_axis, matching

METHODS = ("aaa", "bulirsch-stoer")
#: Relative tolerance of AAA on exact data (scipy's default, eps^0.75).
AAA_EXACT_RTOL = np.finfo(float).eps ** 0.75
#: Most support points AAA uses by default (the pencil eigenproblems stay small).
MAX_TERMS = 100
#: Rows per block in :func:`tall_r`.
QR_BLOCK = 256
#: Rounds of Froissart-doublet removal and refit.
CLEANUP_ROUNDS = 5
#: Evaluation points per block in the Bulirsch–Stoer recurrence (bounds memory at large N).
BS_BLOCK = 512
_TINY = 1e-25


def tall_r(A):
    """Upper-triangular R (n × n, n = columns) with RᴴR = AᴴA for a tall matrix A.

    Blocked ("TSQR"): the rows are cut into blocks of :data:`QR_BLOCK`, all blocks are
    factorized in one batched call, their R factors stacked and reduced again. Backward
    stable like a Householder QR of A, but every LAPACK call is small (single-threaded in
    practice), so the time does not depend on the BLAS thread count.
    """
    A = np.asarray(A)
    n = A.shape[1]
    while A.shape[0] > max(QR_BLOCK, 2 * n):
        rows = max(QR_BLOCK, 2 * n)
        nb = -(-A.shape[0] // rows)
        pad = nb * rows - A.shape[0]
        if pad:
            A = np.concatenate([A, np.zeros((pad, n), A.dtype)])
        R = np.linalg.qr(A.reshape(nb, rows, n), mode="r")
        A = R[:, :n, :].reshape(nb * n, n)
    R = np.linalg.qr(A, mode="r")
    if R.shape[0] < n:
        R = np.concatenate([R, np.zeros((n - R.shape[0], n), R.dtype)])
    return R


def min_right_singular(A):
    """(s, V) of A (singular values, right singular vectors as rows), via :func:`tall_r`."""
    R = tall_r(A) if A.shape[0] > A.shape[1] else A
    _, s, V = scipy.linalg.svd(R, full_matrices=False, check_finite=False)
    return s, V


class Continuation:
    """A rational function continuing samples y(x) off the real axis.

    Call it at complex points (any shape). Built by :func:`continuation`.

    Attributes
    ----------
    method : str
        ``"aaa"`` or ``"bulirsch-stoer"``.
    x, y : ndarray
        The samples.
    """

    method = None

    def __init__(self, x, y):
        self.x = x
        self.y = y
        self._c = 0.5 * (x[0] + x[-1])
        self._h = 0.5 * (x[-1] - x[0])
        self._yscale = float(np.max(np.abs(y))) or 1.0

    def _to_s(self, z):
        return (np.asarray(z) - self._c) / self._h

    def __call__(self, z):
        z = np.asarray(z)
        s = self._to_s(z).astype(complex).ravel()
        out = self._eval_scaled(s) * self._yscale
        return out.reshape(z.shape) if z.ndim else out[0]

    def _eval_scaled(self, s):
        raise NotImplementedError

    def _bary(self):
        """Barycentric (support points, values, weights) in the scaled variable."""
        raise NotImplementedError

    def poles(self):
        """Poles of the rational function (in the units of `x`).

        For Bulirsch–Stoer they come from the equivalent barycentric form (weights in the
        null space of the degree conditions, Chebyshev basis): reliable up to N ≈ 50 samples;
        beyond, locate poles by Muller on 1/r or use AAA.
        """
        zj, _, wj = self._bary()
        return _bary_poles(zj, wj) * self._h + self._c

    def zeros(self):
        """Zeros of the rational function (in the units of `x`)."""
        zj, fj, wj = self._bary()
        return _bary_poles(zj, wj * fj) * self._h + self._c

    def residues(self):
        """Residues at :meth:`poles` (same order), in units of y·x."""
        zj, fj, wj = self._bary()
        p = _bary_poles(zj, wj)
        return _bary_residues(zj, fj, wj, p) * self._h * self._yscale

    def __repr__(self):
        return f"<Continuation method={self.method!r} n={self.x.size}>"


def _bary_poles(zj, wj):
    """Finite eigenvalues of the barycentric arrow pencil (zeros of Σ w_j/(z − z_j))."""
    m = wj.size
    B = np.eye(m + 1, dtype=complex)
    B[0, 0] = 0
    E = np.zeros((m + 1, m + 1), dtype=complex)
    E[0, 1:] = wj
    E[1:, 0] = 1
    np.fill_diagonal(E[1:, 1:], zj)
    ev = scipy.linalg.eigvals(E, B)
    return ev[np.isfinite(ev)]


def _bary_residues(zj, fj, wj, p):
    with np.errstate(divide="ignore", invalid="ignore"):
        C = 1.0 / np.subtract.outer(p, zj)
        return (C @ (wj * fj)) / (-(C**2) @ wj)


def _bary_eval(zj, fj, wj, s):
    with np.errstate(divide="ignore", invalid="ignore"):
        C = 1.0 / np.subtract.outer(s, zj)
        r = (C @ (wj * fj)) / (C @ wj)
    hit = np.nonzero(~np.isfinite(r))[0]
    for k in hit:
        j = np.nonzero(s[k] == zj)[0]
        if j.size:
            r[k] = fj[j[0]]
    return r


class _BulirschStoer(Continuation):
    method = "bulirsch-stoer"

    def __init__(self, x, y):
        super().__init__(x, y)
        self._s = self._to_s(x).real.astype(float)
        self._ys = (y / self._yscale).astype(complex)
        self._bary_cache = None

    def _eval_scaled(self, s):
        out = np.empty(s.size, dtype=complex)
        for k in range(0, s.size, BS_BLOCK):
            out[k:k + BS_BLOCK] = _ratint(self._s, self._ys, s[k:k + BS_BLOCK])
        return out

    def _bary(self):
        # The same diagonal interpolant in barycentric form: weights in the null space of
        # the degree conditions (numerator ≤ mu, denominator ≤ nu; mu = nu for odd N,
        # nu = mu + 1 for even N, as the Stoer–Bulirsch recurrence produces).
        if self._bary_cache is None:
            s, f = self._s, self._ys
            n = s.size
            nu = n // 2
            mu = n - 1 - nu
            V = np.polynomial.chebyshev.chebvander(s, n)
            rows = [V[:, : n - 1 - nu].T, (V[:, : n - 1 - mu] * f[:, None]).T]
            A = np.vstack([r for r in rows if r.size])
            if A.size == 0:
                w = np.ones(n, dtype=complex)
            else:
                w = scipy.linalg.null_space(A.astype(complex), rcond=1e-15)
                w = w[:, -1] if w.ndim == 2 and w.shape[1] else np.linalg.svd(A)[2][-1].conj()
            self._bary_cache = (s.astype(complex), f, w)
        return self._bary_cache


def _ratint(xa, ya, s):
    """Stoer–Bulirsch diagonal rational interpolation (NR ``ratint``), vectorised over `s`."""
    n = xa.size
    m_pts = s.size
    cols = np.arange(m_pts)
    dist = np.abs(s[None, :] - xa[:, None])
    ns = np.argmin(dist, axis=0)
    exact = dist[ns, cols] == 0
    c = np.repeat(ya[:, None], m_pts, axis=1)
    d = c + _TINY
    y = ya[ns].copy()
    ns = ns - 1
    dx = xa[:, None] - s[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        for m in range(1, n):
            k = n - m
            w = c[1:k + 1] - d[:k]
            h = dx[m:n]
            t = dx[:k] * d[:k] / h
            dd = t - c[1:k + 1]
            dd = w / dd
            d[:k] = c[1:k + 1] * dd
            c[:k] = t * dd
            up = 2 * (ns + 1) < k
            dy = np.where(up, c[np.minimum(ns + 1, k - 1), cols], d[np.maximum(ns, 0), cols])
            ns = np.where(up, ns, ns - 1)
            y = y + dy
    y[exact] = ya[np.argmin(dist, axis=0)[exact]]
    return y


class _AAA(Continuation):
    method = "aaa"

    def __init__(self, x, y, rtol, max_terms, relative=False, weights=None):
        super().__init__(x, y)
        s = self._to_s(x).real.astype(float)
        f = (y / self._yscale).astype(complex)
        self.rtol = AAA_EXACT_RTOL if rtol is None else float(rtol)
        zj, fj, wj = _aaa(s, f, self.rtol, max_terms)
        self.doublets_removed = 0
        cleanup_tol = max(self.rtol, 1e-13)
        for _ in range(CLEANUP_ROUNDS):
            bad = _spurious_poles(zj, fj, wj, s, f, cleanup_tol)
            if bad.size == 0 or zj.size <= 1:
                break
            self.doublets_removed += bad.size
            zj, fj, wj = _remove_and_refit(zj, fj, bad, s, f)
        if weights is not None and zj.size > 1:
            wj = _refit(zj, fj, s, f, weights)
        elif relative and zj.size > 1:
            wj = _refit(zj, fj, s, f, 1.0 / np.abs(f))
        self._support = (zj, fj, wj)

    @property
    def support_points(self):
        """Support points of the barycentric form (units of `x`)."""
        return self._support[0].real * self._h + self._c

    def _eval_scaled(self, s):
        zj, fj, wj = self._support
        return _bary_eval(zj, fj, wj, s)

    def _bary(self):
        return self._support


def _aaa(z, f, rtol, max_terms):
    """The AAA greedy iteration (as ``scipy.interpolate.AAA``, without its clean-up).

    Support point = the sample of largest error; weights = the right singular vector of the
    smallest singular value of the Loewner matrix over the other samples (reduced first by
    :func:`tall_r`); stop when max |f − r| ≤ rtol · max |f| or at `max_terms` points.

    Returns
    -------
    zj, fj, wj : complex ndarrays (support points, values, weights; zero weights dropped).
    """
    M = z.size
    eps = np.finfo(float).eps
    atol = rtol * np.max(np.abs(f))
    mask = np.ones(M, dtype=bool)
    z = z.astype(complex)
    C = np.empty((M, max_terms), dtype=complex)
    A = np.empty((M, max_terms), dtype=complex)
    zj = np.empty(max_terms, dtype=complex)
    fj = np.empty(max_terms, dtype=complex)
    R = np.full(M, np.mean(f))
    ill = False
    wj = np.ones(1, dtype=complex)
    for m in range(max_terms):
        err = np.abs(f - R)
        err[~mask] = -1.0
        j = int(np.argmax(err))
        zj[m], fj[m] = z[j], f[j]
        with np.errstate(divide="ignore", invalid="ignore"):
            C[:, m] = 1.0 / (z - z[j])
            A[:, m] = (f - fj[m]) * C[:, m]
        mask[j] = False
        rows = int(mask.sum())
        L = A[mask, :m + 1]
        if rows >= m + 1:
            if not ill:
                sv, V = min_right_singular(L)
                with np.errstate(divide="ignore", invalid="ignore"):
                    ill = bool(sv[0] / sv[-1] > 1 / (3 * eps))
            if ill:
                col = np.linalg.norm(L, axis=0)
                col[col == 0] = 1.0
                sv, V = min_right_singular(L / col)
            mm = sv == np.min(sv)
            wj = V.conj()[mm, :].sum(axis=0) / np.sqrt(mm.sum())
            if ill:
                wj = wj / col
        else:
            V = scipy.linalg.null_space(L, check_finite=False)
            wj = V.sum(axis=-1) / np.sqrt(V.shape[-1])
        nz = wj != 0
        with np.errstate(divide="ignore", invalid="ignore"):
            Cm = C[:, :m + 1][:, nz]
            N = Cm @ (wj[nz] * fj[:m + 1][nz])
            D = Cm @ wj[nz]
        bad = ~np.isfinite(D)
        D[bad] = 1.0
        N[bad] = f[bad]
        R = N / D
        if np.max(np.abs(f - R)) <= atol:
            break
    nz = wj != 0
    return zj[:m + 1][nz], fj[:m + 1][nz], wj[nz]


def _spurious_poles(zj, fj, wj, s, f, tol):
    """Poles whose effect on the samples is below `tol` (Froissart doublets).

    A pole p with residue r changes the data by ~|r|/dist(p, samples); it is spurious if that
    is below tol × the geometric mean of |f| (scipy's AAA criterion), or if a zero lies closer
    to it than tol × its distance to the samples.
    """
    p = _bary_poles(zj, wj)
    if p.size == 0:
        return p
    r = _bary_residues(zj, fj, wj, p)
    dist = np.min(np.abs(np.subtract.outer(p, s)), axis=1)
    scale = scipy.stats.gmean(np.abs(f[f != 0])) if np.any(f != 0) else 1.0
    small = np.abs(r) / dist < tol * scale
    zeros = _bary_poles(zj, wj * fj)
    if zeros.size:
        gap = np.min(np.abs(np.subtract.outer(p, zeros)), axis=1)
        small |= gap < tol * dist
    small |= ~np.isfinite(r)
    return p[small]


def _refit(zj, fj, s, f, row_weight=None):
    """Barycentric weights minimising the (weighted) linearised residual (Loewner LS)."""
    mask = np.all(np.not_equal.outer(s, zj.real), axis=1)
    C = 1.0 / np.subtract.outer(s[mask], zj)
    A = f[mask, None] * C - C * fj[None, :]
    if row_weight is not None:
        A = A * row_weight[mask, None]
    if A.shape[0] < zj.size:
        return scipy.linalg.null_space(A)[:, 0]
    _, Vh = min_right_singular(A)
    return Vh[-1].conj()


def _remove_and_refit(zj, fj, bad, s, f):
    """Drop the support point nearest each spurious pole, refit weights by least squares."""
    drop = np.unique(np.argmin(np.abs(np.subtract.outer(zj, bad)), axis=0))
    keep = np.setdiff1d(np.arange(zj.size), drop)
    zj, fj = zj[keep], fj[keep]
    return zj, fj, _refit(zj, fj, s, f)


def continuation(x, y, method="aaa", rtol=None, max_terms=None, relative=False,
                 weights=None):
    """Rational continuation of samples ``y(x)`` on the real axis to complex points.

    Parameters
    ----------
    x : array_like, shape (N,)
        Real, strictly increasing sample positions (e.g. angular frequency), N ≥ 3.
    y : array_like, shape (N,)
        Complex samples.
    method : {"aaa", "bulirsch-stoer"}
        ``"bulirsch-stoer"``: the paper's diagonal rational interpolant through every sample
        (Appendix B; NR ``ratint``). ``"aaa"``: AAA rational approximation
        (``scipy.interpolate.AAA``) with Froissart-doublet removal.
    rtol : float, optional
        AAA only: relative tolerance (max error / max |y|). On noisy data set it to a few
        (3–5) times the relative noise level of `y`: below that AAA fits the noise and leaves
        spurious poles near the axis. Default: eps^0.75 (exact data).
    max_terms : int, optional
        AAA only: maximum number of support points; default min(N // 2, MAX_TERMS) (so that
        the fit is a least-squares one and no spurious pole survives on exact data).
    relative : bool
        AAA only: refit the barycentric weights minimising the *relative* linearised
        residual Σ|(y_i − r(x_i))/y_i|² (noise proportional to |y|).
    weights : array_like, shape (N,), optional
        AAA only: instead, refit minimising Σ|weights_i (y_i − r(x_i))|² (e.g. weights =
        1/noise std of each sample, for noise that is not proportional to |y|).

    Returns
    -------
    Continuation
        Callable at complex points, with ``.poles()``, ``.residues()``, ``.zeros()``,
        ``.method``.

    Notes
    -----
    Appendix B (Eq. `ztest`): for F(z) = −{1/sin[z − (5 − i)] + 2/sin[z − (7 − 0.1i)]} on 20
    equispaced points of [3, 9], both methods reproduce F along z = x − 0.095i to ~1e-6.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(3, 9, 20)
    >>> F = lambda z: -(1 / np.sin(z - (5 - 1j)) + 2 / np.sin(z - (7 - 0.1j)))
    >>> r = continuation(x, F(x), method="bulirsch-stoer")
    >>> bool(abs(r(6.0 - 0.095j) / F(6.0 - 0.095j) - 1) < 1e-4)
    True
    """
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {method!r}.")
    x = frequency_axis("x", x, min_size=3)
    y = finite_array("y", y, ndim=1)
    matching("x", x, "y", y)
    if method == "bulirsch-stoer":
        if rtol is not None or max_terms is not None or relative or weights is not None:
            raise ValueError("`rtol`, `max_terms`, `relative` and `weights` apply to "
                             "method='aaa' only.")
        return _BulirschStoer(x, y)
    if rtol is not None and not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ValueError(f"`rtol` must be in (0, 1), got {rtol!r}.")
    if max_terms is None:
        max_terms = max(1, min(x.size // 2, MAX_TERMS))
    elif int(max_terms) < 1:
        raise ValueError(f"`max_terms` must be at least 1, got {max_terms!r}.")
    if weights is not None:
        weights = finite_array("weights", weights, ndim=1).astype(float)
        matching("x", x, "weights", weights)
        if np.any(weights <= 0):
            raise ValueError("`weights` must be positive.")
        weights = weights / np.max(weights)
    return _AAA(x, y, rtol, int(max_terms), relative=bool(relative), weights=weights)
