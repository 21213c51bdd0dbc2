"""Resonance extraction against the truth (paper §`sec:resbar`, Eq. `Q2`).

Cases: (a) the empty bar, one mode 3014 Hz, Q 1004, scanned 2999–3029 Hz in 0.5 Hz steps;
(b) the loaded bar, 2600 Hz Q 46 + 2900 Hz Q 20 on a constant background 0.2 + 0.1i, scanned
2000–3500 Hz in 10 Hz steps. Response a(ω) = Σ r/(ω − p) − r*/(ω + p*) + background with
p = 2πf(1 − i/2Q); relative complex noise σ = 1e-3 (E|ε|² = σ²), 20 seeds (medians of |error|).

Methods: half-power (peak and FWHM of |a|²/ω², each peak in its own sub-band); the paper's
continuation of g = 1/a + Muller (AAA and Bulirsch–Stoer); then the least-squares
pole–residue refinement. The Cramér–Rao bound of the weighted least-squares problem is printed
for case (b). Then scan size (the empty bar over 2.5–3.5 kHz with N = 201, 2001, 20001
points: time and error of continuation + Muller alone and with the refinement), Muller
iteration counts and ring-down fits.

Run: python benchmarks/bench_resonances.py
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

from analysis.rational import continuation  # noqa: E402
from analysis.resonances import find_resonances, half_power  # noqa: E402
from analysis.ringdown import ringdown_fit  # noqa: E402
from analysis.roots import muller  # noqa: E402

SIGMA = 1e-3
SEEDS = 20
BS_SEEDS_B = SEEDS  # (Bulirsch–Stoer on 151 noisy points: ~0.25 s per run)


def pole(f_hz, q):
    return 2 * np.pi * f_hz * (1 - 0.5j / q)


def response(f_hz, modes, background=0.0):
    w = 2 * np.pi * np.asarray(f_hz)
    a = np.full(w.shape, background, dtype=complex)
    for f, q, amp, phase in modes:
        p = pole(f, q)
        r = 1j * (-p.imag) * amp * np.exp(1j * phase)
        a += r / (w - p) - np.conj(r) / (w + np.conj(p))
    return a


def noisy(a, sigma, seed):
    rng = np.random.default_rng(seed)
    return a * (1 + sigma * (rng.standard_normal(a.size) + 1j * rng.standard_normal(a.size))
                / np.sqrt(2))


CASES = {
    "a": (np.arange(2999.0, 3029.01, 0.5), [(3014.0, 1004.0, 1.0, 0.0)], 0.0),
    "b": (np.arange(2000.0, 3500.01, 10.0),
          [(2600.0, 46.0, 1.0, 0.0), (2900.0, 20.0, 0.5, 0.6)], 0.2 + 0.1j),
}


def half_power_all(f, a):
    """Half-power on each peak of P, in the sub-band between the neighbouring minima."""
    P = np.abs(a) ** 2 / f**2
    peaks, _ = scipy.signal.find_peaks(P, prominence=0.02 * P.max())
    mins = [0] + [p0 + int(np.argmin(P[p0:p1])) for p0, p1 in zip(peaks[:-1], peaks[1:],
                                                                   strict=True)] + [f.size - 1]
    out = []
    for k in range(peaks.size):
        lo, hi = mins[k], mins[k + 1] + 1
        try:
            out.append(half_power(f[lo:hi], a[lo:hi]).resonance)
        except ValueError:
            pass
    return out


def method_fn(name):
    if name == "half-power":
        return half_power_all
    if name == "AAA + Muller":
        return lambda f, a: find_resonances(f, a, method="aaa", refine=False)
    if name == "BS + Muller":
        return lambda f, a: find_resonances(f, a, method="bulirsch-stoer", refine=False)
    if name == "AAA + Muller + LS":
        return lambda f, a: find_resonances(f, a, method="aaa", refine=True)
    if name == "BS + Muller + LS":
        return lambda f, a: find_resonances(f, a, method="bulirsch-stoer", refine=True)
    raise KeyError(name)


def evaluate(case, sigma, name, seeds):
    f, modes, bg = CASES[case]
    a0 = response(f, modes, bg)
    fn = method_fn(name)
    errs = {k: [] for k in range(len(modes))}
    counts = []
    t0 = time.perf_counter()
    for seed in range(seeds):
        a = noisy(a0, sigma, seed) if sigma else a0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            found = fn(f, a)
        counts.append(len(found))
        for k, (fk, qk, *_) in enumerate(modes):
            if not found:
                continue
            j = int(np.argmin([abs(r.f_hz - fk) for r in found]))
            if abs(found[j].f_hz - fk) < 0.5 * fk / qk:  # a match within the half-width
                errs[k].append((found[j].f_hz - fk, found[j].q / qk - 1))
    dt = (time.perf_counter() - t0) / seeds
    return errs, counts, dt


def crb_case_b(sigma):
    """sqrt(diag(σ²/2 (JᵀJ)⁻¹)) of the weighted LS problem, nuisance parameters projected."""
    f, modes, bg = CASES["b"]
    w = 2 * np.pi * f
    a0 = response(f, modes, bg)
    theta0 = np.array([m[i] for m in modes for i in (0, 1)])

    def model(theta):
        m = [(theta[2 * k], theta[2 * k + 1], *modes[k][2:]) for k in range(len(modes))]
        return response(f, m, bg)

    cols = []
    for fk, qk, *_ in modes:
        p = pole(fk, qk)
        cols += [1 / (w - p) - 1 / (w + np.conj(p)), 1j * (1 / (w - p) + 1 / (w + np.conj(p)))]
    cols += [np.ones_like(w), 1j * np.ones_like(w), w, 1j * w]
    N = np.column_stack(cols) / np.abs(a0)[:, None]
    Q, _ = np.linalg.qr(np.vstack([N.real, N.imag]))
    J = []
    for i in range(theta0.size):
        d = np.zeros(theta0.size)
        d[i] = 1e-4 * theta0[i]
        col = (model(theta0 + d) - model(theta0 - d)) / (2 * d[i]) / np.abs(a0)
        J.append(np.concatenate([col.real, col.imag]))
    J = np.array(J).T
    Jp = J - Q @ (Q.T @ J)
    return np.sqrt(np.diag(sigma**2 / 2 * np.linalg.inv(Jp.T @ Jp)))


def resonance_table():
    header = (f"{'case':>4} {'noise':>6} {'method':>18} {'mode':>8} {'|df| Hz':>10} "
              f"{'|dQ/Q| %':>10} {'found':>9} {'ms/run':>8}")
    print(header)
    print("-" * len(header))
    names = ["half-power", "AAA + Muller", "BS + Muller", "AAA + Muller + LS",
             "BS + Muller + LS"]
    for case in ("a", "b"):
        f, modes, _ = CASES[case]
        for sigma in (0.0, SIGMA):
            for name in names:
                seeds = 1 if sigma == 0 else SEEDS
                if sigma and case == "b" and name.startswith("BS"):
                    seeds = BS_SEEDS_B
                errs, counts, dt = evaluate(case, sigma, name, seeds)
                cnt = f"{min(counts)}-{max(counts)}" if seeds > 1 else f"{counts[0]}"
                for k, (fk, qk, *_) in enumerate(modes):
                    e = np.array(errs[k])
                    if e.size == 0:
                        df = dq = "   -"
                    else:
                        df = f"{np.median(np.abs(e[:, 0])):10.2e}"
                        dq = f"{100 * np.median(np.abs(e[:, 1])):10.2e}"
                    label = f"{fk:.0f}/{qk:.0f}"
                    print(f"{case:>4} {sigma:6.0e} {name:>18} {label:>8} {df:>10} {dq:>10} "
                          f"{cnt:>9} {dt * 1e3:8.1f}")
            print()
        if case == "b":
            crb = crb_case_b(SIGMA)
            print(f"   Cramér–Rao bound (b), σ = {SIGMA:g}: std f = {crb[0]:.3f} / {crb[2]:.3f} Hz,"
                  f" std Q/Q = {100 * crb[1] / 46:.3f} / {100 * crb[3] / 20:.3f} %")
            print("   (median |error| of a Gaussian estimate at the bound = 0.674 std)")
            print()
    # half-power bias in case (b), signed
    f, modes, bg = CASES["b"]
    hp = half_power_all(f, response(f, modes, bg))
    print("half-power bias, case (b), noise-free (signed):")
    for fk, qk, *_ in modes:
        if not hp:
            break
        j = int(np.argmin([abs(r.f_hz - fk) for r in hp]))
        print(f"   {fk:.0f} Hz Q {qk:.0f}: f {hp[j].f_hz - fk:+.2f} Hz, "
              f"Q {100 * (hp[j].q / qk - 1):+.2f} %")
    print()


def scan_size_table():
    """Time and error vs the number of scan points: one mode 3014 Hz, Q 1004 on 2.5–3.5 kHz."""
    print("Scan size: one mode 3014 Hz / Q 1004 (+ background 0.01), 2.5–3.5 kHz "
          "(and 2964–3064 Hz), 5 seeds (medians)")
    header = (f"{'N':>6} {'step Hz':>8} {'noise':>14} {'refine':>6} {'found':>6} "
              f"{'|df| Hz':>10} {'|dQ/Q| %':>10} {'s/run':>8}")
    print(header)
    print("-" * len(header))
    modes = [(3014.0, 1004.0, 1.0, 0.0)]
    for n, lo, hi in ((201, 2500.0, 3500.0), (201, 2964.0, 3064.0), (2001, 2500.0, 3500.0),
                      (20001, 2500.0, 3500.0)):
        f = np.linspace(lo, hi, n)
        a0 = response(f, modes, 0.01)
        for label, make in (("relative 1e-3", lambda e, a0=a0: a0 * (1 + 1e-3 * e)),
                            ("additive 1e-5", lambda e, a0=a0: a0 + 1e-5 * e)):
            for refine in (False, True):
                E, counts, times = [], [], []
                for seed in range(5):
                    rng = np.random.default_rng(seed)
                    eps = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / np.sqrt(2)
                    a = make(eps)
                    t0 = time.perf_counter()
                    found = find_resonances(f, a, refine=refine)
                    times.append(time.perf_counter() - t0)
                    counts.append(len(found))
                    if found:
                        j = int(np.argmin([abs(r.f_hz - 3014.0) for r in found]))
                        E.append((found[j].f_hz - 3014.0, found[j].q / 1004.0 - 1))
                cnt = f"{min(counts)}-{max(counts)}"
                if E:
                    E = np.abs(np.array(E))
                    df = f"{np.median(E[:, 0]):10.2e}"
                    dq = f"{100 * np.median(E[:, 1]):10.2e}"
                else:
                    df = dq = "         -"
                print(f"{n:6d} {f[1] - f[0]:8.3f} {label:>14} {refine!s:>6} {cnt:>6} {df} {dq} "
                      f"{np.median(times):8.3f}")
    print("   (201 points on 2.5–3.5 kHz: the 5 Hz step exceeds the 3 Hz half-power width, the")
    print("    mode falls between the samples and is rightly not reported)")
    print()


def muller_table():
    print("Muller's method (tol 1e-12, maxiter 100):")
    header = f"{'problem':>44} {'iterations':>10} {'converged':>9} {'flag':>10} {'|error|':>10}"
    print(header)
    print("-" * len(header))
    p2 = np.poly([1.0, 1.0, -2.0])
    p3 = np.poly([1.0, 1.0, 1.0, -2.0])
    f, modes, bg = CASES["a"]
    g_a = continuation(2 * np.pi * f, 1 / response(f, modes, bg))
    probs = [
        ("simple: cos z = 2, seed 0.1+1.2i", lambda z: np.cos(z) - 2, 0.1 + 1.2j,
         1j * np.arccosh(2.0), ()),
        ("simple: AAA continuation of 1/a, case (a)", g_a, 2 * np.pi * 3010.0,
         pole(3014, 1004), ()),
        ("double: (z−1)²(z+2), seed 1.3", lambda z: (z - 1) ** 2 * (z + 2), 1.3, 1.0, ()),
        ("double, expanded coefficients, seed 1.3", lambda z: np.polyval(p2, z), 1.3, 1.0, ()),
        ("triple, expanded coefficients, seed 1.3", lambda z: np.polyval(p3, z), 1.3, 1.0, ()),
        ("near-double: roots 1, 1+1e-7, seed 1.3", lambda z: (z - 1) * (z - 1 - 1e-7), 1.3,
         (1.0, 1.0 + 1e-7), ()),
        ("bad seed: sin z from 40+5i (→ some kπ)", np.sin, 40 + 5j, None, ()),
        ("bad seed: exp z has no root", np.exp, 1.0, None, ()),
        ("deflation: (z−1)(z−2)(z−3i), 2nd root", lambda z: (z - 1) * (z - 2) * (z - 3j),
         1.2, 2.0, (1.0,)),
        ("deflation: (z−1)(z−2)(z−3i), 3rd root", lambda z: (z - 1) * (z - 2) * (z - 3j),
         1.2, 3j, (1.0, 2.0)),
    ]
    for label, fn, seed, truth, defl in probs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = muller(fn, seed, deflate=defl)
        if truth is None:
            k = round(r.root.real / np.pi)
            err = abs(r.root - k * np.pi) if fn is np.sin else float("nan")
        else:
            err = np.min(np.abs(r.root - np.atleast_1d(truth)))
        print(f"{label:>44} {r.iterations:10d} {r.converged!s:>9} {r.flag:>10} {err:10.1e}")
    print()


def ringdown_table():
    print("Ring-down fits (fs = 20 kHz): matrix pencil, then + LS polish; 10 seeds")
    header = (f"{'record':>34} {'noise':>6} {'method':>7} {'mode':>10} {'|df| Hz':>10} "
              f"{'|dQ/Q| %':>10} {'ms/run':>8}")
    print(header)
    print("-" * len(header))
    fs = 20000.0
    recs = [("one mode 3014/1004, 0.3 s", [(3014.0, 1004.0, 1.0, 0.3)], 0.3),
            ("two modes 3000/1000+3003/800, 0.2 s",
             [(3000.0, 1000.0, 1.0, 0.0), (3003.0, 800.0, 0.7, 1.0)], 0.2),
            ("two modes 2600/46+2900/20, 0.05 s",
             [(2600.0, 46.0, 1.0, 0.0), (2900.0, 20.0, 0.5, 1.0)], 0.05)]
    for label, modes, dur in recs:
        t = np.arange(int(dur * fs)) / fs
        clean = sum(A * np.exp(-np.pi * f / q * t) * np.cos(2 * np.pi * f * t + ph)
                    for f, q, A, ph in modes)
        for sigma in (0.0, 1e-2):
            for polish in (False, True):
                E = []
                t0 = time.perf_counter()
                nseeds = 1 if sigma == 0 else 10
                for seed in range(nseeds):
                    x = clean + sigma * np.random.default_rng(seed).standard_normal(t.size)
                    found = ringdown_fit(t, x, n_modes=len(modes), polish=polish)
                    E.append([(r.f_hz - m[0], r.q / m[1] - 1)
                              for r, m in zip(found, modes, strict=True)])
                dt = (time.perf_counter() - t0) / nseeds
                E = np.abs(np.array(E))
                for k, m in enumerate(modes):
                    mode = f"{m[0]:.0f}/{m[1]:.0f}"
                    meth = "+LS" if polish else "pencil"
                    print(f"{label:>34} {sigma:6.0e} {meth:>7} {mode:>10} "
                          f"{np.median(E[:, k, 0]):10.2e} {100 * np.median(E[:, k, 1]):10.2e} "
                          f"{dt * 1e3:8.1f}")
    print()


def main():
    t0 = time.perf_counter()
    print(__doc__.split("\n\n")[0])
    print()
    resonance_table()
    scan_size_table()
    muller_table()
    ringdown_table()
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
