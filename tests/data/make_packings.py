"""Prepare the small packings committed here (run from the project root; minutes).

``python tests/data/make_packings.py [names...]`` writes ``tests/data/<name>.h5`` with
`simulators.dem.prepare` (no cache) and prints each one's static numbers
(`simulators.dem.static.static_report`) and M̃(2π·1 Hz)/M₀. What each is for:

- ``box300_mu05``: box, μ = 0.5 — the acoustic Janssen split (side walls 30–70 % of M₁), the
  static limit, the global-damping tail;
- ``box300_mu0``: frictionless box — Janssen at μ = 0 (bottom ≈ 100 %), the static limit;
- ``cup500``: the cup, μ = 0.5 — the static limit, the tails;
- ``box20_mu0_soft``: 20 frictionless grains, E = 411 MPa — the time-domain check.
"""

import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from simulators.dem import box_scene, cup_scene, prepare  # noqa: E402
from simulators.dem.response import linear_response  # noqa: E402

SCENES = {
    "box300_mu05": lambda: box_scene(300, friction=0.5, seed=0),
    "box300_mu0": lambda: box_scene(300, friction=0.0, seed=1),
    "cup500": lambda: cup_scene(500, friction=0.5, seed=0),
    "box20_mu0_soft": lambda: box_scene(20, friction=0.0, young=4.11e8),
}


def main(names):
    for name in names or SCENES:
        t0, c0 = time.perf_counter(), time.process_time()
        pk = prepare(SCENES[name](), cache=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        pk.save(HERE / f"{name}.h5")
        st = pk.provenance["static"]
        m1 = linear_response(pk).direct([2 * np.pi])["total"][0].real / pk.total_mass
        print(f"{name}: {pk.n_particles} grains, {wall:.0f} s wall / {cpu:.0f} s CPU; force "
              f"{st['force']:.2e}, torque {st['torque']:.2e}, kinetic {st['kinetic']:.1e}, "
              f"lonely {st['lonely_fraction']:.1e}, static {st['static']}; "
              f"M(1 Hz)/M0 - 1 = {m1 - 1:+.2e}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
