"""Application benchmark on the virtual rig: wall time and error of sweeps and bar scans.

Run: ``python benchmarks/bench_app.py``. Prints

1. a 400-point cup sweep: wall time, points/s, max |M̃ − M̃_true|/|M̃_true| against the rig's
   medium (the exact reference);
2. the empty bar (paper: f₀ = 3014 Hz, Q₀ = 1004) scanned over 2.5–3.5 kHz uniformly in 0.5 Hz
   steps (the paper's) and with the adaptive plan: points, wall time, f_R and Q errors from
   half-power and from continuation + Muller (`find_resonances`);
3. the loaded bar (10 Hz steps vs adaptive) against the rig's exact complex modes.
"""

import os
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from shaker_daq import BarScan, CupSweep, Station  # noqa: E402
from shaker_daq.plans import AdaptivePlan, LinearPlan  # noqa: E402


def _row(cells, widths):
    return "  ".join(f"{c:>{w}}" for c, w in zip(cells, widths, strict=True))


def main():
    with Station.virtual("granular", seed=0) as st:
        lab = st.rig.lab
        t, cpu = time.perf_counter(), time.process_time()
        cup = CupSweep(st, LinearPlan(100.0, 10000.0, 400), cup_mass=lab.cup.mass).run()
        wall, cpu = time.perf_counter() - t, time.process_time() - cpu
        f = cup.points["frequency"]
        true = lab.medium.effective_mass(2 * np.pi * f)
        err = np.max(np.abs(cup.points["effective_mass"] - true) / np.abs(true))
        print("1. cup sweep, 100 Hz – 10 kHz (budget: 10 s; was a test, now measured here)")
        w = (8, 10, 9, 10, 22, 8)
        print(_row(("points", "wall (s)", "CPU (s)", "points/s", "max rel. error of M̃",
                    "budget"), w))
        print(_row((cup.n_points, f"{wall:.2f}", f"{cpu:.2f}", f"{cup.n_points / wall:.0f}",
                    f"{err:.2e}", "met" if wall < 10.0 else "MISSED"), w))

        print("\n2. empty bar, 2.5–3.5 kHz (truth f0 = 3014 Hz, Q0 = 1004)")
        w = (22, 7, 9, 13, 10, 13, 10)
        print(_row(("plan", "points", "wall (s)", "hp f_R err", "hp Q err", "cont f_R err",
                    "cont Q err"), w))
        for label, plan in (("uniform 0.5 Hz", LinearPlan.from_step(2500.0, 3500.0, 0.5)),
                            ("adaptive", AdaptivePlan(2500.0, 3500.0)),
                            ("adaptive, 51 coarse", AdaptivePlan(2500.0, 3500.0,
                                                                  coarse_points=51))):
            t = time.perf_counter()
            r = BarScan(st, plan, contents="empty").run()
            wall = time.perf_counter() - t
            hp = r.results["half_power"]
            (m,) = [x for x in r.results["resonances"] if x["kind"] == "bar-like"]
            print(_row((label, r.n_points, f"{wall:.2f}", f"{hp['f_hz'] - 3014:+.3f} Hz",
                        f"{hp['q'] / 1004 - 1:+.2%}", f"{m['f_hz'] - 3014:+.3f} Hz",
                        f"{m['q'] / 1004 - 1:+.2%}"), w))

        st.act("fill")
        exact = lab.bar.cavity_bar.modes(lab.medium.effective_mass,
                                         seeds_hz=[2000.0, 2600.0, 3000.0, 3500.0, 4000.0])
        exact = [x for x in exact if 1500 <= x.f_hz <= 4500]
        print("\n3. loaded bar, 1.5–4.5 kHz; exact modes: "
              + ", ".join(f"{x.f_hz:.1f} Hz Q {x.q:.2f}" for x in exact))
        w = (16, 7, 9, 40)
        print(_row(("plan", "points", "wall (s)", "Δf_R (Hz) / ΔQ per exact mode"), w))
        for label, plan in (("uniform 10 Hz", LinearPlan.from_step(1500.0, 4500.0, 10.0)),
                            ("adaptive", AdaptivePlan(1500.0, 4500.0, coarse_points=61))):
            t = time.perf_counter()
            r = BarScan(st, plan, contents=None).run()
            wall = time.perf_counter() - t
            cells = []
            for x in exact:
                near = min(r.results["resonances"], key=lambda m: abs(m["f_hz"] - x.f_hz))
                cells.append(f"{near['f_hz'] - x.f_hz:+.2f}/{near['q'] / x.q - 1:+.1%}")
            print(_row((label, r.n_points, f"{wall:.2f}", "  ".join(cells)), w))


if __name__ == "__main__":
    main()
