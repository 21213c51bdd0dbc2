"""Linear response of a packing: reduced-order model vs per-frequency sparse solves.

Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_response.py [--packing cup:10000]
        [--n-freq 1000] [--f-lo 100] [--f-hi 10000] [--n-ref 40] [--moments 40]
        [--damping local] [--tol 1e-4 1e-6 1e-8]

`--packing` is ``cup:N`` (our engine's static cup of N grains, seed 0, prepared once and cached:
893 s of CPU for 10 000 grains with numba-4), a packing file read by `Packing.load` (``*.h5``, e.g. the committed
``tests/data/cup500.h5``) or a LAMMPS data file (e.g. ``shared/bench/lammps/settled_n20k.data``;
contacts from the geometry). Builds the linearised equations (Eqs. `EoM2`, `EoM3`), then (the
models first, so that their figures come before the long reference)

- direct: sparse LU + solve at `n-ref` of the `n-freq` log-spaced frequencies, spread over the
  band (the reference; ``--n-ref 0``: all of them), timed; the time for all `n-freq` is the
  mean per frequency × `n-freq` (scaled from the subset when `n-ref` < `n-freq`, stated so);
- for each `--tol`: the reduced model over the `n-freq` frequencies (build time, shifts =
  sparse factorisations, basis size, evaluation time), its error bound (`ReducedModel.build`)
  and its true error against the direct solves, relative to |M̃(ω)| at each frequency: time
  against error in one table, then estimate/true per half decade of the band, and a last line
  on the target of issue 14 (≥ 50× at ≤ 1e-6 with the estimate ≥ the true error at every
  checked frequency) for each tolerance ≤ 1e-6.

CPU time (process time, all threads) is printed beside wall time: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from simulators.dem import read_lammps_data
from simulators.dem.packing import Packing
from simulators.dem.reduced_model import EXTRA, ReducedModel
from simulators.dem.response import linear_response


def _clock():
    return time.perf_counter(), time.process_time()


def _since(t):
    w, c = _clock()
    return w - t[0], c - t[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packing", default="cup:10000",
                    help="cup:N (engine-prepared cup), a Packing .h5 file or a LAMMPS data file")
    ap.add_argument("--n-freq", type=int, default=1000)
    ap.add_argument("--f-lo", type=float, default=100.0)
    ap.add_argument("--f-hi", type=float, default=10000.0)
    ap.add_argument("--n-ref", type=int, default=40, help="direct solves (0: every frequency)")
    ap.add_argument("--damping", default="local")
    ap.add_argument("--tol", type=float, nargs="+", default=[1e-6])
    ap.add_argument("--moments", type=int, default=40,
                    help="Arnoldi steps per shift (the library's default is 24; 40 takes fewer "
                         "shifts where the LU costs ≥ 50 solves: 6 instead of 8 on the 5 000-grain cup)")
    ap.add_argument("--extra", type=int, default=EXTRA,
                    help="further steps per shift, left out of the estimate's nested model")
    a = ap.parse_args(argv)
    _rom_vs_direct(a)
    return 0


def _load(spec):
    if spec.startswith("cup:"):
        from simulators.dem import cup_scene, prepare

        pk = prepare(cup_scene(int(spec[4:]), seed=0))
        return pk, f"engine cup, {pk.provenance.get('protocol')}"
    if spec.endswith(".h5"):
        return Packing.load(spec), Path(spec).name
    return read_lammps_data(spec), Path(spec).name


def _rom_vs_direct(a):
    t = _clock()
    pk, name = _load(a.packing)
    sysm = linear_response(pk, damping=a.damping)
    sysm._ordering()
    tw, tc = _since(t)
    print(f"packing {name}: {pk.n_particles} grains, {len(pk.contacts)} pair and "
          f"{len(pk.wall_contacts)} wall contacts, {len(sysm.rattlers)} rattlers; "
          f"{sysm.n_dof} DOF, nnz(K) {sysm.K0.nnz}; assembly {tw:.1f} s (cpu {tc:.1f} s); "
          f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    f = np.geomspace(a.f_lo, a.f_hi, a.n_freq)
    om = 2 * np.pi * f

    # the reduced models first (their numbers are printed as soon as they are built)
    models = []
    for tol in a.tol:
        t = _clock()
        rom = ReducedModel.build(sysm, om, tol=tol, moments=a.moments, extra=a.extra)
        bw, bc = _since(t)
        t = _clock()
        res = rom.evaluate(om)
        ew, ec = _since(t)
        print(f"reduced model, tol {tol:.0e}: {len(rom.shifts)} shifts, basis {rom.size}, build "
              f"{bw:.1f} s (cpu {bc:.1f} s), evaluation at {a.n_freq} frequencies {ew:.2f} s "
              f"(cpu {ec:.2f} s), estimate {rom.estimate:.2e}; load {os.getloadavg()[0]:.1f}",
              flush=True)
        models.append((tol, rom, res, bw, bc, ew, ec))

    # reference: direct solves at n_ref frequencies spread over the band (or all)
    n_ref = a.n_freq if a.n_ref <= 0 else min(a.n_ref, a.n_freq)
    idx = np.unique(np.linspace(0, a.n_freq - 1, n_ref).round().astype(int))
    t = _clock()
    ref = {"total": np.zeros(len(idx), complex)}
    every = max(10, len(idx) // 4)
    for k, i in enumerate(idx):
        ref["total"][k] = sysm.direct(om[i : i + 1])["total"][0]
        if (k + 1) % every == 0 and k + 1 < len(idx):
            w, c = _since(t)
            print(f"  direct: {k + 1}/{len(idx)} in {w:.0f} s (cpu {c:.0f} s)", flush=True)
    dw, dc = _since(t)
    per_w, per_c = dw / len(idx), dc / len(idx)
    how = "measured" if len(idx) == a.n_freq else f"scaled from {len(idx)} frequencies"
    print(f"direct: {len(idx)} frequencies in {dw:.1f} s (cpu {dc:.1f} s): {per_w:.2f} s "
          f"(cpu {per_c:.2f} s) per frequency; all {a.n_freq}: {per_w * a.n_freq:.0f} s (cpu "
          f"{per_c * a.n_freq:.0f} s), {how}; load {os.getloadavg()[0]:.1f}")
    print(f"{a.n_freq} frequencies {a.f_lo:g}–{a.f_hi:g} Hz, damping {a.damping!r}, "
          f"{a.moments} + {a.extra} Arnoldi steps per shift; errors relative to |M̃(ω)|, "
          f"true = direct at {len(idx)} frequencies; speed-up = direct time for all "
          f"{a.n_freq} / (build + evaluation)")
    print()
    head = (f"{'tol':>7s} {'shifts':>6s} {'basis':>5s} {'build s':>8s} {'cpu s':>7s} "
            f"{'eval s':>6s} {'estimate':>9s} {'true':>9s} {'est/true':>17s} {'checks':>8s} "
            f"{'speed-up':>9s}")
    print(head)
    print(f"{'':42s} {'max':>9s} {'max':>9s} {'min':>8s} {'median':>8s} {'ok':>8s} "
          f"{'wall':>4s} {'cpu':>4s}")
    bands = []
    for tol, rom, res, bw, bc, ew, ec in models:
        est = rom.estimates[np.searchsorted(rom.candidates.real, om[idx])]
        true = np.abs(res["total"][idx] - ref["total"]) / np.abs(ref["total"])
        ratio = est / np.maximum(true, 1e-300)
        n_ok = sum(err <= e for _, e, err in rom.checks)
        sw, sc = per_w * a.n_freq / (bw + ew), per_c * a.n_freq / (bc + ec)
        print(f"{tol:7.0e} {len(rom.shifts):6d} {rom.size:5d} {bw:8.1f} {bc:7.1f} {ew:6.2f} "
              f"{rom.estimate:9.2e} {true.max():9.2e} {ratio.min():8.2g} {np.median(ratio):8.2g} "
              f"{n_ok:>4d}/{len(rom.checks):<3d} {sw:4.1f}x {sc:4.1f}x", flush=True)
        bands.append((tol, est, true, sw, sc))
    print()
    edges = np.geomspace(a.f_lo, a.f_hi, int(round(np.log10(a.f_hi / a.f_lo) * 2)) + 1)
    print("estimate/true by band (min, median) and the largest true error in it")
    print(f"{'tol':>7s} " + " ".join(f"{lo:>6.0f}-{hi:<6.0f}Hz{'':6s}"
                                      for lo, hi in zip(edges[:-1], edges[1:], strict=True)))
    for tol, est, true, _, _ in bands:
        cells = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            sel = (f[idx] >= lo) & (f[idx] <= hi)
            if not sel.any():
                cells.append(f"{'-':>21s}")
                continue
            r = est[sel] / np.maximum(true[sel], 1e-300)
            cells.append(f"{r.min():6.1f} {np.median(r):6.0f} {true[sel].max():7.1e}")
        print(f"{tol:7.0e} " + " ".join(cells))
    print()
    for tol, est, true, sw, sc in bands:
        if tol <= 1e-6:
            ok = sw >= 50 and sc >= 50 and true.max() <= 1e-6 and np.all(est >= true)
            print(f"target (≥ 50× at ≤ 1e-6, estimate ≥ true at all {len(idx)} checked), tol "
                  f"{tol:.0e}: speed-up {sw:.1f}x wall, {sc:.1f}x cpu; true max {true.max():.2e}; "
                  f"estimate ≥ true at {int(np.sum(est >= true))}/{len(idx)}: "
                  f"{'met' if ok else 'not met'}")
    M0 = pk.total_mass
    k = int(np.argmax(res["total"].imag))
    print()
    print(f"static mass {M0 * 1e3:.4f} g; main resonance (max M2) near {f[k]:.0f} Hz, "
          f"M1/M0 at {f[0]:.0f} Hz = {res['total'][0].real / M0:.4f}; side share of M1 at "
          f"{f[0]:.0f} Hz = {res['side'][0].real / res['total'][0].real:.3f}")


if __name__ == "__main__":
    raise SystemExit(main())
