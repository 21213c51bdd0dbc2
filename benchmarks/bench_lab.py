"""The lab model behind the virtual rig: record cost, sweep cost, ring-down accuracy.

Three tables, in one run:

1. ``Lab.acquire`` cost per record (5 channels) against record length, with and without noise.
2. A 400-point log sweep of the cup (20 Hz–20 kHz) at the lab level for each scene, and the
   effective mass it recovers (F/ā − M_c through ``analysis.phasors.demodulate``) against the
   medium's M̃ — the error is the noise/quantisation floor.
3. The exact ring-down (contour-shifted FFT, ``simulators.bar.ringdown_response``) against the
   closed-form free decay of a damped oscillator (Q = 1004 and 50) and, for the real bar,
   against a tighter-contour reference, for several periods P/T and shifts c(P−T): time vs error.

Run: ``python benchmarks/bench_lab.py``.
"""

import time

import numpy as np

import simulators.bar as sbar
from analysis.phasors import demodulate
from simulators.scenes import make_lab

NAMES = ["force", "accel_a", "accel_b", "accel_bar", "drive"]


def table_acquire():
    print("1. Lab.acquire, 5 channels at 51.2 kHz (mean of 100 records; budget 20 ms per "
          "8192-sample record)")
    print(f"{'n_samples':>10} {'noise':>6} {'ms/record':>10} {'CPU ms':>7}")
    for noise in (True, False):
        lab = make_lab("granular", seed=0, noise=noise)
        for ch in (1, 2):
            g = lab.generator[ch]
            g.frequency_hz, g.amplitude_vpp, g.output = 1000.0 * ch, 1.0, True
        for n in (1024, 8192, 65536):
            lab.acquire(NAMES, 51200.0, n, 10.0)
            t, cpu = time.perf_counter(), time.process_time()
            for _ in range(100):
                lab.acquire(NAMES, 51200.0, n, 10.0)
            print(f"{n:>10} {noise!s:>6} {(time.perf_counter() - t) * 10:>10.3f} "
                  f"{(time.process_time() - cpu) * 10:>7.3f}")


def table_sweep():
    print("\n2. 400-point cup sweep 20 Hz–20 kHz, 8192 samples, lab level")
    print(f"{'scene':>9} {'s total':>8} {'ms/pt':>7} {'max |ΔM̃|/M_tot':>16}")
    fr = np.geomspace(20, 20000, 400)
    fs, n = 51200.0, 8192
    for scene in ("empty", "liquid", "viscous", "granular"):
        lab = make_lab(scene, seed=0)
        g = lab.generator[1]
        g.amplitude_vpp, g.output = 1.0, True
        err = 0.0
        t = time.perf_counter()
        for f in fr:
            g.frequency_hz = f
            t0 = lab.clock.time()
            v, _ = lab.acquire(["force", "accel_a", "accel_b"], fs, n, 10.0)
            tt = t0 + np.arange(n) / fs
            F = demodulate(tt, v["force"] / 11.24e-3, f)
            a = demodulate(tt, (v["accel_a"] + v["accel_b"]) / 2 / 10.2e-3, f)
            m_true = lab.medium.effective_mass(2 * np.pi * f)
            err = max(err, abs(F / a - lab.cup.mass - m_true) / abs(lab.cup.mass + m_true))
        dt = time.perf_counter() - t
        print(f"{scene:>9} {dt:>8.2f} {dt / 400 * 1e3:>7.2f} {err:>16.2e}")


def _oscillator(q, f0=3014.0):
    w0 = 2 * np.pi * f0
    g = w0 / q

    def H(w):
        return -(w**2) / (w0**2 - w**2 - 1j * w * g)

    def exact(wd, D, tau):
        Hd = 1 / (w0**2 - wd**2 - 1j * wd * g)
        x0, v0 = (D * Hd).real, (-1j * wd * D * Hd).real
        a = g / 2
        w1 = np.sqrt(w0**2 - a**2)
        A, B = x0, (v0 + a * x0) / w1
        e, c, s = np.exp(-a * tau), np.cos(w1 * tau), np.sin(w1 * tau)
        u = e * (A * c + B * s)
        ud = e * (-a * (A * c + B * s) + w1 * (-A * s + B * c))
        return -(w0**2) * u - g * ud

    return H, exact


def table_ringdown():
    print("\n3. Ring-down by the shifted-contour FFT: time vs error")
    print("   err: max |x − ref| / max |ref| after the first 5 ms (before: the Nyquist band"
          " limit's Gibbs ripple);\n   err end: the same over the last 5 % of the record,"
          " relative to the local |ref| (the round-off floor amplified by e^(cτ)) —\n"
          "   for Q = 50 the signal there is ~1e-50 of its start, so only err counts;"
          " grid: T(ω) evaluations")
    print(f"{'case':>22} {'P/T':>4} {'c(P−T)':>7} {'grid':>7} {'s':>6} {'err':>9} {'err end':>9}")
    fs, n = 25600.0, 16384
    tau = np.arange(n) / fs
    skip = int(0.005 * fs)
    end = slice(int(0.95 * n), n)
    saved = sbar._RINGDOWN_PERIOD, sbar._RINGDOWN_SHIFT
    try:
        for q in (1004.0, 50.0):
            H, exact = _oscillator(q)
            wd, D = 2 * np.pi * 3010.0, 0.5j
            ref = exact(wd, D, tau)
            label = f"oscillator Q={q:g}"
            for m, s in ((3, 18), (5, 10), (5, 18), (8, 24)):
                sbar._RINGDOWN_PERIOD, sbar._RINGDOWN_SHIFT = m, s
                t = time.perf_counter()
                x = sbar.ringdown_response(H, wd, D, fs, n)
                dt = time.perf_counter() - t
                e = np.abs(x - ref)
                print(f"{label:>22} {m:>4} {s:>7} {m * n // 2:>7} {dt:>6.3f} "
                      f"{e[skip:].max() / np.abs(ref).max():>9.1e} "
                      f"{e[end].max() / np.abs(ref[end]).max():>9.1e}")
        lab = make_lab("empty", seed=0)
        bar = lab.bar
        wd, D = 2 * np.pi * 3014.0, 0.5j
        sbar._RINGDOWN_PERIOD, sbar._RINGDOWN_SHIFT = 10, 30
        ref = sbar.ringdown_response(bar.transfer, wd, D, fs, n)
        for m, s in ((3, 18), (5, 10), (5, 18)):
            sbar._RINGDOWN_PERIOD, sbar._RINGDOWN_SHIFT = m, s
            t = time.perf_counter()
            x = sbar.ringdown_response(bar.transfer, wd, D, fs, n)
            dt = time.perf_counter() - t
            e = np.abs(x - ref)
            print(f"{'paper bar (ref 10/30)':>22} {m:>4} {s:>7} {m * n // 2:>7} {dt:>6.3f} "
                  f"{e[skip:].max() / np.abs(ref).max():>9.1e} "
                  f"{e[end].max() / np.abs(ref[end]).max():>9.1e}")
    finally:
        sbar._RINGDOWN_PERIOD, sbar._RINGDOWN_SHIFT = saved
    print(f"   (defaults: P/T = {saved[0]}, c(P−T) = {saved[1]:g})")


if __name__ == "__main__":
    table_acquire()
    table_sweep()
    table_ringdown()
