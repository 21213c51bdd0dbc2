"""Linear response of a large packing: reduced-order model vs per-frequency sparse solves.

Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_response.py [--packing cup:10000]
        [--n-freq 1000] [--f-lo 100] [--f-hi 10000] [--n-ref 12] [--moments 40]
        [--damping local] [--tol 1e-7]

`--packing` is ``cup:N`` (our engine's cup of N grains, seed 0, poured once and cached: about
25 min for 10 000 grains) or a LAMMPS data file (e.g. ``shared/bench/lammps/settled_n20k.data``;
contacts from the geometry). Builds the linearised equations (Eqs. `EoM2`, `EoM3`), then

- ROM: the greedy rational Krylov model over `n-freq` log-spaced frequencies (build time,
  number of shifts = sparse factorisations, basis size, evaluation time of all frequencies);
- direct: sparse LU + solve at `n-ref` of those frequencies (the reference), timed; the time
  for all `n-freq` is the mean per frequency × `n-freq` (extrapolated, stated as such);
- the maximum relative error of the ROM against the direct solves, for the total M̃ and its
  bottom/side split, and the ROM's own estimate.

CPU time (process time, all threads) is printed beside wall time: the machine is shared.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from simulators.dem import read_lammps_data
from simulators.dem.response import linear_response


def _clock():
    return time.perf_counter(), time.process_time()


def _since(t):
    w, c = _clock()
    return w - t[0], c - t[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packing", default="cup:10000",
                    help="cup:N (engine-prepared cup) or a LAMMPS data file")
    ap.add_argument("--n-freq", type=int, default=1000)
    ap.add_argument("--f-lo", type=float, default=100.0)
    ap.add_argument("--f-hi", type=float, default=10000.0)
    ap.add_argument("--n-ref", type=int, default=12)
    ap.add_argument("--damping", default="local")
    ap.add_argument("--tol", type=float, default=1e-7)
    ap.add_argument("--moments", type=int, default=40, help="Arnoldi steps per shift")
    a = ap.parse_args(argv)
    _rom_vs_direct(a)
    return 0


def _rom_vs_direct(a):

    t = _clock()
    if a.packing.startswith("cup:"):
        from simulators.dem import cup_scene, prepare

        pk = prepare(cup_scene(int(a.packing[4:]), seed=0))
        name = f"engine cup, {pk.provenance.get('protocol')}"
    else:
        pk = read_lammps_data(a.packing)
        name = Path(a.packing).name
    sysm = linear_response(pk, damping=a.damping)
    sysm._ordering()
    tw, tc = _since(t)
    print(f"packing {name}: {pk.n_particles} grains, {len(pk.contacts)} pair and "
          f"{len(pk.wall_contacts)} wall contacts, {len(sysm.rattlers)} rattlers; "
          f"{sysm.n_dof} DOF, nnz(K) {sysm.K0.nnz}; assembly {tw:.1f} s (cpu {tc:.1f} s)")
    f = np.geomspace(a.f_lo, a.f_hi, a.n_freq)
    om = 2 * np.pi * f

    t = _clock()
    rom = sysm.rom(om, tol=a.tol, moments=a.moments, verbose=True)
    bw, bc = _since(t)
    t = _clock()
    res = rom.evaluate(om)
    ew, ec = _since(t)
    rom_w, rom_c = bw + ew, bc + ec

    # reference: direct solves at n_ref frequencies, spread over the band
    idx = np.unique(np.linspace(0, a.n_freq - 1, a.n_ref).round().astype(int))
    t = _clock()
    ref = sysm.direct(om[idx])
    dw, dc = _since(t)
    per_w, per_c = dw / len(idx), dc / len(idx)
    errs = {}
    for g in ("total", "bottom", "side"):
        errs[g] = float(np.max(np.abs(res[g][idx] - ref[g]) / np.abs(ref["total"])))
    resid = max(rom.residual_at(om[i]) for i in idx[:: max(1, len(idx) // 3)])

    print()
    print(f"{a.n_freq} frequencies {a.f_lo:g}–{a.f_hi:g} Hz, damping {a.damping!r}")
    print(f"{'method':34s} {'wall s':>10s} {'cpu s':>10s} {'max rel err':>12s}")
    print(f"{'ROM build (' + str(len(rom.shifts)) + ' shifts, basis ' + str(rom.size) + ')':34s} "
          f"{bw:10.1f} {bc:10.1f}")
    print(f"{'ROM evaluate ' + str(a.n_freq) + ' freq':34s} {ew:10.3f} {ec:10.3f}")
    print(f"{'ROM total':34s} {rom_w:10.1f} {rom_c:10.1f} {errs['total']:12.2e}")
    print(f"{'direct, per frequency (measured)':34s} {per_w:10.1f} {per_c:10.1f} {'(ref)':>12s}")
    print(f"{'direct x ' + str(a.n_freq) + ' (extrapolated)':34s} {per_w * a.n_freq:10.0f} "
          f"{per_c * a.n_freq:10.0f}")
    print()
    print(f"speed-up (wall) {per_w * a.n_freq / rom_w:.0f}x, (cpu) {per_c * a.n_freq / rom_c:.0f}x")
    print(f"max relative error vs direct at {len(idx)} frequencies: total {errs['total']:.2e}, "
          f"bottom {errs['bottom']:.2e}, side {errs['side']:.2e}; ROM estimate "
          f"{rom.estimate:.2e}; relative residual ≤ {resid:.2e}")
    M0 = pk.total_mass
    k = int(np.argmax(res["total"].imag))
    print(f"static mass {M0 * 1e3:.4f} g; main resonance (max M2) near {f[k]:.0f} Hz, "
          f"M1/M0 at {f[0]:.0f} Hz = {res['total'][0].real / M0:.4f}; side share of M1 at "
          f"{f[0]:.0f} Hz = {res['side'][0].real / res['total'][0].real:.3f}")


if __name__ == "__main__":
    raise SystemExit(main())
