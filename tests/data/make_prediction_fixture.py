"""Make tests/data/<medium>_prediction.npz: a medium's M̃ on three grids and its exact modes.

Each file holds M̃ (contents only, kg) on N = 20, 100, 400 points linear over 100 Hz–10 kHz
(``m20``, ``m100``, ``m400``) and the loaded bar's modes solved with the exact M̃ at complex ω
(``omega`` rad/s, ``weight``, ``kind``; `analysis.loaded_bar.exact_modes` through
``benchmarks/bench_prediction.py``'s `reference`) for the paper's bar, f₀ = 3014 Hz,
Q₀ = 1004; ``static_mass`` (kg), ``f0_hz``, ``q0``, ``sweep_hz``. Media:

- ``continuum_compacted``, ``continuum_tapped``: `simulators.media.GranularContinuum` (≈ 30 s);
- ``dem_cup500``: the committed (static) packing tests/data/cup500.h5, direct sparse solves of its
  linear response, default damping (≈ 3 min);
- ``dem_cup300``, ``dem_cup600``: ``cup_scene(300, seed=5, fill_height=0.02)`` and
  ``cup_scene(600, seed=1)`` poured by ``prepare(..., "pour")`` as of commit 3d0a068 (the
  preparation has changed since: the same arguments now pour other packings, whose references
  this script makes under the same names; ≈ 7 and 25 min);
- ``dem_cup5000_s0``, ``_s1``, ``_s2``: the static 5 000-grain cups ``cup_scene(5000, seed=s)``,
  ``prepare(..., "pour")`` with the numba engine as of commit e0063cd (≈ 5 min each, 30 k DOF;
  loaded from ``$SHAKER_DAQ_PACKINGS/cup5000_s<s>.h5`` when there). At 30 k DOF a direct
  solve takes 3–5 s, so the 520 real-axis samples come from the reduced model
  (`LinearResponse.rom`, error bound 1e-9 relative, far below the rig's noise 3e-5) and only
  the modes from direct solves: Muller on the reduced model from every seed (a grid of the
  band doubled until a doubling adds no mode, `analysis.loaded_bar.exact_modes`), then on
  the exact M̃ (direct solves) from its roots. (Before the doubling, with a fixed grid of 24
  seeds per Q, the s0 reference missed a required mode: 1 871.2 Hz, Q 34.5, weight 0.17.) Stored beside the samples: ``rom_estimate`` (the
  bound), ``rom_size``, ``rom_check_hz`` / ``rom_check_err`` (the reduced model's relative
  error against direct solves at the build's three largest estimates and at five samples in
  1.5–4.5 kHz) and ``mode_check_err`` (|Δω|/|ω| between each exact mode and the reduced
  model's). Measured: bound 4e-11–1e-10 (basis 549–588), true error ≤ 3e-12 at the eight
  checks; the reduced model's modes within 4e-8 (bar-like) to 4e-4 (weak, deeper ones) of the
  exact; 170–180 direct solves for the modes; ≈ 25 min each on a loaded 2-core machine.

    SHAKER_DAQ_CACHE=/tmp/cache [SHAKER_DAQ_PACKINGS=dir] \
        python tests/data/make_prediction_fixture.py [names...]
"""

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

import bench_prediction as bench  # noqa: E402

NAMES = ("continuum_compacted", "continuum_tapped", "dem_cup500", "dem_cup300", "dem_cup600",
         "dem_cup5000_s0", "dem_cup5000_s1", "dem_cup5000_s2")


def main(names):
    cb = bench.cavity_bar()
    wanted = [n.replace("_", "-") for n in (names or NAMES)]
    for medium in bench.media(wanted):
        exact, samples, seconds, solves = bench.reference(medium, cb)
        out = Path(__file__).with_name(f"{medium.name.replace('-', '_')}_prediction.npz")
        m0 = complex(medium.mass(np.array([2 * np.pi * 1e-3]))[0]).real
        np.savez_compressed(out, omega=np.array([e.omega for e in exact]),
                            weight=np.array([e.weight for e in exact]),
                            kind=np.array([e.kind for e in exact]), static_mass=m0,
                            f0_hz=bench.F0_HZ, q0=bench.Q0, sweep_hz=np.array(bench.SWEEP_HZ),
                            **medium.checks, **{f"m{n}": v for n, v in samples.items()})
        print(out, [(round(e.f_hz, 1), round(e.q, 2), round(e.weight, 2)) for e in exact],
              f"{seconds:.0f} s, {solves} direct solves for the modes",
              {k: v for k, v in medium.checks.items()}, flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
