"""Contact-state integration of the glove-box campaign: time against error versus the step.

`analysis.humidity.contact_history` steps the contact state with an exponential integrator
(exact for H constant over a step, H at the step's midpoint). Reference: the same paper
schedule (cup cavity) on a 5 s grid. Printed: the step, CPU time for the 130 h history, and
the largest error of the solid fraction s, the wetted fraction w and the stiffness k/k₀ over
the campaign's epochs. The virtual rig uses 60 s.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_humidity.py
"""

import time

import numpy as np

from analysis.humidity import PAPER_CONTACTS, contact_history
from simulators.glovebox import HOUR, paper_glovebox


def history(step_s, box, t_end):
    t = np.arange(0.0, t_end + step_s / 2, step_s)
    c0 = time.process_time()
    st = contact_history(PAPER_CONTACTS, t, box.cavity_humidity("cup", t))
    return st, time.process_time() - c0


def main():
    box = paper_glovebox()
    t_end = 130 * HOUR
    ref, t_ref = history(5.0, box, t_end)
    probe = np.linspace(1 * HOUR, 129 * HOUR, 257)
    r = ref.at(probe)
    kr = PAPER_CONTACTS.properties(r)["stiffness"]
    print(f"reference: 5 s step, {t_ref:.2f} s CPU")
    print(f"{'step (s)':>9} {'CPU (s)':>8} {'max |Δs|':>10} {'max |Δw|':>10} {'max |Δk|/k':>11}")
    for step in (600.0, 300.0, 120.0, 60.0, 30.0):
        st, cpu = history(step, box, t_end)
        x = st.at(probe)
        k = PAPER_CONTACTS.properties(x)["stiffness"]
        print(f"{step:9.0f} {cpu:8.3f} {np.max(np.abs(x.solid - r.solid)):10.2e} "
              f"{np.max(np.abs(x.wetted - r.wetted)):10.2e} {np.max(np.abs(k / kr - 1)):11.2e}")


if __name__ == "__main__":
    main()
