"""Time-domain engine vs linear response: M̃(ω) of one static packing measured both ways.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_time_domain.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_time_domain.py --n 200 --young 4.11e8 \
        --duration 0.08 --dt-fraction 0.075

The packing is `prepare(box_scene(n, friction=0, young=E))` taken to its static state
(`simulators.dem.time_domain.static_state`: damped engine run, then Newton on the engine's force
law). The engine shakes it with a smooth step of the cup (`time_domain_effective_mass`, with an
undriven reference run for the drift); the linear response is
``linear_response(static, damping="local", beta=β, geometric=True, air=False).direct(ω)``.
Prints the times (static state, engine runs, linear solves) and, per frequency, both M̃/M₀ and
the relative error; then the largest error over 0.5–10 kHz and the linearity checks (largest
relative overlap change, opened/closed contacts, drift of the undriven run, ringing left at the
end of the record). ``--amplitudes`` repeats the engine run at other drive amplitudes (a
nonlinearity check: the error must not grow with the amplitude while it stays small).

Default E = 41.1 GPa (tungsten's modulus / 10): at the true 411 GPa the frictionless box keeps
compacting for ≳ 0.2 s of simulated time (≈ 10⁷ steps, ≈ 15 min here) before it is static; the
main resonance then sits near 10 kHz instead of ≈ 4.5 kHz (f ∝ E^(1/3)). ``--young 4.11e11``
runs it.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

FREQ = np.array([500.0, 700, 1000, 1500, 2000, 3000, 4000, 5000, 6000, 7000, 8500, 10000])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="grains in the box")
    ap.add_argument("--young", type=float, default=41.1e9, help="grains' Young's modulus (Pa)")
    ap.add_argument("--duration", type=float, default=0.12, help="record length (s)")
    ap.add_argument("--dt-fraction", type=float, default=None,
                    help="engine timestep / Rayleigh time (default the engine's 0.15)")
    ap.add_argument("--drive", default="step", choices=("step", "pulse"))
    ap.add_argument("--amplitudes", type=float, nargs="*", default=(),
                    help="further peak accelerations (fractions of g) to repeat the run at")
    a = ap.parse_args(argv)

    from simulators.dem import box_scene, prepare
    from simulators.dem.response import linear_response
    from simulators.dem.time_domain import static_state, time_domain_effective_mass

    t = time.perf_counter()
    pk = prepare(box_scene(a.n, friction=0.0, young=a.young))
    t_prep = time.perf_counter() - t
    t = time.perf_counter()
    st, sinfo = static_state(pk)
    t_static = time.perf_counter() - t
    M0 = st.total_mass
    print(f"box of {a.n} grains, mu = 0, E = {a.young:.3g} Pa: prepare {t_prep:.1f} s; static "
          f"state {t_static:.1f} s (settle {sinfo['settle']['time'] * 1e3:.0f} ms of engine "
          f"time, settled {sinfo['settle']['settled']}; Newton {sinfo['iterations']} its, "
          f"residual {sinfo['residual']:.1e} x weight, {len(sinfo['removed'])} rattlers removed,"
          f" lowest eigenvalue {sinfo['min_eigenvalue']:.1e} rad^2/s^2)")
    print(f"static packing: {st.n_particles} grains, {len(st.contacts)} pair and "
          f"{len(st.wall_contacts)} wall contacts, M0 = {M0:.4e} kg")

    runs = [None] + [float(x) for x in a.amplitudes]
    for k, frac in enumerate(runs):
        kw = {} if frac is None else {"accel_fraction": frac, "overlap_fraction": 1.0}
        t = time.perf_counter()
        m_td, info = time_domain_effective_mass(st, FREQ, relax=False, reference=(k == 0),
                                                duration=a.duration, drive=a.drive,
                                                dt_fraction=a.dt_fraction, **kw)
        t_td = time.perf_counter() - t
        t = time.perf_counter()
        sysm = linear_response(st, damping="local", beta=info["beta"], geometric=True, air=False)
        ref = sysm.direct(info["omega"])["total"]
        t_lin = time.perf_counter() - t
        err = np.abs(m_td - ref) / np.abs(ref)
        print()
        print(f"drive {a.drive}: A = {info['amplitude']:.3e} m (peak {info['peak_accel']:.2e} "
              f"m/s^2 = {info['peak_accel'] / 9.81:.1e} g), {info['steps']} steps of "
              f"{info['dt']:.3e} s = {info['duration'] * 1e3:.0f} ms; engine "
              f"{info['time_engine']:.1f} s ({'2 runs' if k == 0 else '1 run'}); linear "
              f"(assembly + {FREQ.size} direct solves) {t_lin:.2f} s; total {t_td:.1f} s")
        print(f"linearity: max |d delta|/delta {info['max_overlap_change']:.2e}, contact opened "
              f"{info['opened']}, new contact {info['closed']}; ringing left at the end "
              f"{info['tail'] / info['signal']:.1e} x M0 a_peak"
              + (f"; undriven drift {info['drift']:.1e} N = "
                 f"{info['drift'] / info['signal']:.1e} x M0 a_peak" if k == 0 else ""))
        print(f"{'f (Hz)':>8s} {'M/M0 time domain':>22s} {'M/M0 linear':>22s} {'rel err':>9s}")
        for fi, x, y, e in zip(FREQ, m_td / M0, ref / M0, err, strict=True):
            print(f"{fi:8.0f} {x.real:10.4f}{x.imag:+10.4f}i {y.real:10.4f}{y.imag:+10.4f}i "
                  f"{e:9.2e}")
        band = (FREQ >= 500) & (FREQ <= 10000)
        print(f"max relative error 0.5-10 kHz: {err[band].max():.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
