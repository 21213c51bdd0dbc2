"""Bulirsch–Stoer vs AAA analytic continuation (paper Appendix B, Eq. `ztest`).

Test function F(z) = −{1/sin[z − (5 − i)] + 2/sin[z − (7 − 0.1i)]}, N equispaced samples with
relative complex noise σ, compared with F on the paper's line z = x − 0.095i across the window
(a pole at 7 − 0.1i + kπ sits 0.005 below it).

Table 1, the paper's window [3, 9] sampled ever more densely (N = 20, 200, 2000): the function
needs a fixed rational degree, so this is the practical question of a finer scan — does more
data help, and at what cost? Table 2, the window scaled with N, [3, 3 + 6N/20] (the paper's
density; two poles per π, so the degree needed grows like N): N = 20, 200.

AAA uses rtol = 5σ (eps^0.75 for σ = 0) and at most N/2 support points; Bulirsch–Stoer
interpolates every sample.

Run: python benchmarks/bench_continuation.py
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from analysis.rational import continuation  # noqa: E402


def F(z):
    return -(1 / np.sin(z - (5 - 1j)) + 2 / np.sin(z - (7 - 0.1j)))


def window(n, scaled):
    return (3.0, 3.0 + 6.0 * n / 20.0) if scaled else (3.0, 9.0)


def run(method, n, sigma, n_eval, scaled=False, seed=0):
    lo, hi = window(n, scaled)
    x = np.linspace(lo, hi, n)
    rng = np.random.default_rng(seed)
    eps = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / np.sqrt(2)
    y = F(x) * (1 + sigma * eps)
    kw = {}
    if method == "aaa" and sigma > 0:
        kw["rtol"] = 5 * sigma
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = continuation(x, y, method=method, **kw)
    t_build = time.perf_counter() - t0
    z = np.linspace(lo, hi, n_eval) - 0.095j
    t0 = time.perf_counter()
    with np.errstate(all="ignore"):
        v = r(z)
    t_eval = (time.perf_counter() - t0) / n_eval
    err = np.abs(v / F(z) - 1)
    err = np.nanmax(np.where(np.isfinite(err), err, np.inf))
    extra = f"{r.support_points.size:4d}" if method == "aaa" else "   -"
    return t_build, t_eval, err, extra


def table(title, sizes, scaled, n_eval):
    print(title)
    header = (f"{'method':>15} {'N':>5} {'noise':>7} {'build [ms]':>11} "
              f"{'per eval [us]':>14} {'max rel err':>12} {'m (AAA)':>8}")
    print(header)
    print("-" * len(header))
    per_eval = {}
    for method in ("bulirsch-stoer", "aaa"):
        for n in sizes:
            for sigma in (0.0, 1e-6, 1e-4, 1e-2):
                tb, te, err, extra = run(method, n, sigma, n_eval[n], scaled=scaled)
                per_eval.setdefault((method, n), []).append(te)
                print(f"{method:>15} {n:5d} {sigma:7.0e} {tb * 1e3:11.3f} "
                      f"{te * 1e6:14.2f} {err:12.2e} {extra:>8}")
    print()
    return per_eval


def main():
    t_start = time.perf_counter()
    print(__doc__.split("\n\n")[0])
    print()
    per_eval = table("Table 1: window [3, 9]", (20, 200, 2000), False,
                     {20: 600, 200: 600, 2000: 40})
    table("Table 2: window [3, 3 + 6N/20]", (20, 200), True, {20: 600, 200: 600})
    print("Bulirsch–Stoer cost per evaluation (Table 1, median over noise levels):")
    t = {n: np.median(per_eval[("bulirsch-stoer", n)]) for n in (20, 200, 2000)}
    for n in (20, 200, 2000):
        print(f"  N = {n:5d}: {t[n] * 1e6:10.1f} us   ({t[n] / t[20]:8.1f} x N=20;"
              f" N^2 ratio {(n / 20) ** 2:8.0f})")
    slope = np.polyfit(np.log([200, 2000]), np.log([t[200], t[2000]]), 1)[0]
    print(f"  log-log slope between N = 200 and 2000: {slope:.2f} (2 = O(N^2))")
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
