"""Make tests/data/dem_cup300_prediction.npz: a 300-grain DEM cup's M̃ and its exact modes.

The packing: ``simulators.dem.cup_scene(300, friction=0.5, seed=5, fill_height=0.02)``
poured (``prepare(..., "pour")``; ≈ 45 s), M₀ = 0.117 kg, main grain resonance ≈ 4.5 kHz.
Stored: M̃ (contents only, kg; direct sparse solves of the linear response, default
damping) on N = 20, 100, 400 points linear over 100 Hz–10 kHz (``m20``, ``m100``, ``m400``),
and the loaded bar's modes with the exact M̃ at complex ω (``omega`` rad/s, ``weight``,
``kind``) for the paper's bar with f₀ = 3014 Hz, Q₀ = 1004
(``benchmarks/bench_prediction.py``'s `reference`, i.e. `analysis.loaded_bar.exact_modes`).

    SHAKER_DAQ_CACHE=/tmp/cache python tests/data/make_prediction_fixture.py
"""

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_prediction as bench  # noqa: E402

from simulators import dem  # noqa: E402
from simulators.dem.response import linear_response  # noqa: E402


def main():
    pk = dem.prepare(dem.cup_scene(300, friction=0.5, seed=5, fill_height=0.02), "pour")
    response = linear_response(pk)

    def mass(w):
        w = np.asarray(w, complex)
        return response.direct(w.ravel())["total"].reshape(w.shape)

    exact, samples, seconds = bench.reference("dem-300-fixture", mass, pk.key(),
                                              bench.cavity_bar())
    out = Path(__file__).with_name("dem_cup300_prediction.npz")
    np.savez_compressed(out, omega=np.array([e.omega for e in exact]),
                        weight=np.array([e.weight for e in exact]),
                        kind=np.array([e.kind for e in exact]), static_mass=pk.total_mass,
                        f0_hz=bench.F0_HZ, q0=bench.Q0, sweep_hz=np.array(bench.SWEEP_HZ),
                        **{f"m{n}": v for n, v in samples.items()})
    print(out, [(e.f_hz, e.q, e.weight) for e in exact], f"{seconds:.0f} s")


if __name__ == "__main__":
    main()
