"""Cost of the linear response and of preparation against the grain count N, with fitted exponents.

Usage::

    nice -n 5 python benchmarks/bench_scaling.py [--sizes 1000 2000 5000 10000 20000]
        [--cut similar|height] [--rom-max 5000] [--prep 500 1000] [--quick]

Response part: sub-packings of N grains cut from the LAMMPS reference packing
``settled_n20k.data`` (20 000 grains of radius 0.15 mm in a 14 × 14 mm box, ≈ 10 grains deep).
``--cut similar`` (default): the N grains inside a box of the whole packing's shape scaled to
hold them (floor and walls x, y = 0 kept, free faces at the cut), so that every N is the same
body at another size. ``--cut height``: the N lowest grains, a column of the whole box; as this
packing is a slab, N = 1 000 is then half of the bottom layer (a few hundred contacts) and the
exponents measure the slab growing from 2-D to 3-D rather than the size. The packing is not
static (cost only). For each N:

- contacts: reading the grains and detecting the contacts (`read_lammps_data`);
- assembly: K, B, M on the active DOFs (`linear_response`) and the METIS ordering;
- factor: one SuperLU factorisation of A(ω) at 2 kHz (complex): time, and memory as the
  fill nnz(L) + nnz(U) × 16 bytes; peak RSS of the process (``ru_maxrss``, the peak so far:
  the sizes run in increasing order) as a cross-check;
- direct: time per frequency of a direct solve (factorisation + solve, `LinearResponse.direct`);
- rom: the reduced model at rom_tol 1e-6 over 100 Hz–10 kHz, 1 000 log-spaced frequencies
  (`ReducedModel.build`, its bisection and check solves included; only N ≤ `--rom-max`), and
  its cost per frequency (`evaluate` over the 1 000).

Preparation part: `prepare(cup_scene(n, seed=0), cache=False)` with this engine for each
`--prep` n (CPU time; after a tiny warm-up cup that compiles the kernels).

Every cost y(N) is fitted as y = a N^p by least squares in log–log over the sizes measured;
the fit prints p, a and the number of points. Wall and CPU (process time) are printed: the
machine is shared.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from simulators.dem import cup_scene, prepare, read_lammps_data  # noqa: E402
from simulators.dem.config import bench_dir  # noqa: E402
from simulators.dem.detect import box_walls  # noqa: E402
from simulators.dem.reduced_model import ReducedModel  # noqa: E402
from simulators.dem.response import linear_response  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BENCH = bench_dir()
SOURCE = "settled_n20k.data"
F_FACTOR = 2000.0           # Hz, the frequency of the timed factorisation
BYTES_PER_ENTRY = 16        # complex128 factor entries


def power_law_fit(n, y):
    """Least-squares fit of y = a n^p in log–log: returns (p, a)."""
    n, y = np.asarray(n, float), np.asarray(y, float)
    if len(n) < 2 or np.any(n <= 0) or np.any(y <= 0):
        raise ValueError("need ≥ 2 points with positive n and y")
    p, lna = np.polyfit(np.log(n), np.log(y), 1)
    return float(p), float(np.exp(lna))


def _clock():
    return time.perf_counter(), time.process_time()


def _since(t):
    w, c = _clock()
    return w - t[0], c - t[1]


def _rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux


def sub_packing_file(src, n, out, cut="height"):
    """Write `n` grains of the LAMMPS data file `src` to `out` (Atoms section only, same box)
    and return (the cut's scale, the walls of the sub-packing).

    `cut` "height": the `n` lowest grains (by centre height), a column of the whole box with
    its five walls; the scale is the cut height (m). "similar": the `n` grains of smallest
    max(x/Lx, y/Ly, z/H) (H the packing's height), a box of the same shape as the whole
    packing, scaled by that factor (the scale), with the floor and the walls x = 0, y = 0 and
    free faces at the cut."""
    lines = Path(src).read_text().splitlines()
    k = next(i for i, s in enumerate(lines) if s.strip().startswith("Atoms"))
    j = k + 1
    while not lines[j].strip():
        j += 1
    e = j
    while e < len(lines) and lines[e].strip():
        e += 1
    rows = lines[j:e]
    if n > len(rows):
        raise ValueError(f"{src} has {len(rows)} grains, asked {n}")
    x = np.array([[float(v) for v in s.split()[4:7]] for s in rows])
    r = np.array([float(s.split()[2]) / 2 for s in rows])     # atom_style sphere: diameter
    box = np.array([[float(v) for v in s.split()[:2]] for s in lines[:k]
                    if s.strip().endswith(("xlo xhi", "ylo yhi", "zlo zhi"))])
    if cut == "height":
        t = x[:, 2]
        walls = box_walls(box[0, 1] - box[0, 0], box[1, 1] - box[1, 0], box[0, 0], box[1, 0],
                          box[2, 0])
    elif cut == "similar":
        size = np.array([box[0, 1] - box[0, 0], box[1, 1] - box[1, 0],
                         float(np.max(x[:, 2] + r)) - box[2, 0]])
        t = np.max((x - box[:, 0]) / size, axis=1)
        walls = [w for w in box_walls(size[0], size[1], box[0, 0], box[1, 0], box[2, 0])
                 if w["name"] in ("bottom", "x_lo", "y_lo")]
    else:
        raise ValueError(f"`cut` must be 'height' or 'similar', got {cut!r}")
    order = np.argsort(t, kind="stable")
    keep = np.sort(order[:n])
    head = [f"{n} atoms" if s.strip().endswith("atoms") else s for s in lines[:k]]
    Path(out).write_text("\n".join(head + [lines[k], ""] + [rows[i] for i in keep]) + "\n")
    return float(t[order[n - 1]]), walls


def response_costs(n, src, rom_max, cut="height", n_freq=1000, f_lo=100.0, f_hi=1e4, tol=1e-6):
    """The response costs of the `n`-grain cut of `src` (dict; see the module docstring)."""
    out = {"N": n}
    with tempfile.TemporaryDirectory(prefix="scale-") as tmp:
        path = Path(tmp) / f"sub{n}.data"
        out["scale"], walls = sub_packing_file(src, n, path, cut)
        t = _clock()
        pk = read_lammps_data(path, walls=walls)
        out["contacts_w"], out["contacts_c"] = _since(t)
    t = _clock()
    sysm = linear_response(pk, damping="local")
    sysm._ordering()
    out["assembly_w"], out["assembly_c"] = _since(t)
    out["dof"], out["nnzK"] = sysm.n_dof, sysm.K0.nnz
    out["pairs"], out["walls"] = len(pk.contacts), len(pk.wall_contacts)
    out["rattlers"] = len(sysm.rattlers)
    t = _clock()
    lu = sysm.factor(2 * np.pi * F_FACTOR)
    out["factor_w"], out["factor_c"] = _since(t)
    out["fill"] = lu.nnz
    out["lu_mb"] = lu.nnz * BYTES_PER_ENTRY / 2**20
    del lu
    out["rss_mb"] = _rss_mb()
    om = 2 * np.pi * np.geomspace(f_lo, f_hi, n_freq)
    probe = om[[n_freq // 3, 2 * n_freq // 3]]
    t = _clock()
    sysm.direct(probe)
    w, c = _since(t)
    out["direct_w"], out["direct_c"] = w / len(probe), c / len(probe)
    if n <= rom_max:
        t = _clock()
        rom = ReducedModel.build(sysm, om, tol=tol)
        out["rom_w"], out["rom_c"] = _since(t)
        out["shifts"], out["basis"], out["estimate"] = len(rom.shifts), rom.size, rom.estimate
        t = _clock()
        rom.evaluate(om)
        w, c = _since(t)
        out["eval_w"], out["eval_c"] = w / n_freq, c / n_freq
        out["rss_mb"] = _rss_mb()
    return out


def prep_cost(n):
    """CPU and wall time of preparing `cup_scene(n, seed=0)` by pour with this engine."""
    t = _clock()
    try:
        pk = prepare(cup_scene(n, seed=0), cache=False)
        ok = bool((pk.provenance.get("static") or {}).get("static", True))
    except Exception as exc:  # noqa: BLE001 - a preparation that fails is reported, not fatal
        w, c = _since(t)
        return {"n": n, "wall": w, "cpu": c, "note": f"failed: {type(exc).__name__}"}
    w, c = _since(t)
    return {"n": n, "wall": w, "cpu": c, "steps": _steps(pk.provenance),
            "note": "static" if ok else "not static"}


def _steps(prov):
    """Integration steps of a preparation (the engine's total in its provenance; 0 if absent)."""
    return int(prov.get("steps") or 0)


def _wc(r, k):
    return f"{r[k + '_w']:.3g}/{r[k + '_c']:.3g}"


def _cut_str(cut, scale):
    return f"{scale * 1e3:.2f}mm" if cut == "height" else f"{scale:.3f}"


def _fit_line(label, n, y, unit):
    n, y = np.asarray(n, float), np.asarray(y, float)
    ok = np.isfinite(y) & (y > 0)
    if ok.sum() < 2:
        print(f"  {label:28s} fewer than 2 points: no fit")
        return None
    p, a = power_law_fit(n[ok], y[ok])
    print(f"  {label:28s} p = {p:5.2f}   a = {a:9.3e} {unit}   ({ok.sum()} points, "
          f"N {n[ok].min():.0f}–{n[ok].max():.0f})")
    return p, a


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 2000, 5000, 10000, 20000],
                    help="grain counts of the response part (none: skip it)")
    ap.add_argument("--rom-max", type=int, default=5000,
                    help="largest N for the reduced-model build (its cost grows fastest)")
    ap.add_argument("--prep", type=int, nargs="*", default=[500, 1000],
                    help="cup_scene sizes to prepare with this engine (none: skip)")
    ap.add_argument("--cut", choices=("height", "similar"), default="similar",
                    help="height: the N lowest grains (a column of the box); similar: a box of "
                         "the packing's shape scaled to hold N grains")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: sizes 1000 2000, rom at both, no preparation")
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes, a.rom_max, a.prep = [1000, 2000], 2000, []
    t_all = _clock()
    src = BENCH / SOURCE
    commit = os.popen(f"git -C {ROOT} rev-parse --short HEAD 2>/dev/null").read().strip()
    print(f"# bench_scaling {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, commit "
          f"{commit or '?'}, load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, "
          f"python {sys.version.split()[0]}")
    rows = []
    if not a.sizes:
        pass
    elif not src.is_file():
        print(f"# response part skipped: no LAMMPS fixture {src} (set SHAKER_DAQ_BENCH)")
    else:
        what = ("N lowest grains (cut: height of the last centre)" if a.cut == "height" else
                "box of the packing's shape scaled to N grains (cut: the scale)")
        print(f"# response: {what} of {src.name} (box 14 × 14 mm, not static: cost "
              f"only), damping local, factor at {F_FACTOR:g} Hz, rom_tol 1e-6 over "
              f"100 Hz–10 kHz, 1 000 frequencies; times wall/cpu in s")
        head = (f"{'N':>6s} {'cut':>8s} {'DOF':>6s} {'pairs':>6s} {'contacts':>13s} "
                f"{'assembly':>13s} {'factor':>13s} {'fill':>9s} {'LU MB':>7s} {'RSS MB':>7s} "
                f"{'direct/f':>13s} {'rom build':>13s} {'shifts':>6s} {'basis':>5s} "
                f"{'rom/f ms':>8s}")
        print(head)
        response_costs(300, src, 300, a.cut, n_freq=20)    # warm-up (METIS, numba), not timed
        for n in sorted(a.sizes):
            r = response_costs(n, src, a.rom_max, a.cut)
            rows.append(r)
            rom = (f"{_wc(r, 'rom'):>13s} {r['shifts']:6d} {r['basis']:5d} "
                   f"{r['eval_c'] * 1e3:8.3f}" if "rom_w" in r else f"{'-':>13s} {'-':>6s} "
                                                                    f"{'-':>5s} {'-':>8s}")
            print(f"{n:6d} {_cut_str(a.cut, r['scale']):>8s} {r['dof']:6d} {r['pairs']:6d} "
                  f"{_wc(r, 'contacts'):>13s} "
                  f"{_wc(r, 'assembly'):>13s} "
                  f"{_wc(r, 'factor'):>13s} {r['fill']:9.3e} "
                  f"{r['lu_mb']:7.0f} {r['rss_mb']:7.0f} "
                  f"{_wc(r, 'direct'):>13s} {rom}", flush=True)
    prep = []
    if a.prep:
        print("# preparation: prepare(cup_scene(n, seed=0), cache=False), this engine, one "
              "thread; after an 80-grain warm-up")
        prepare(cup_scene(80, seed=0), cache=False)
        print(f"{'n':>6s} {'wall s':>8s} {'cpu s':>8s} {'steps':>9s} {'p-steps/cpu s':>13s}  state")
        for n in sorted(a.prep):
            r = prep_cost(n)
            prep.append(r)
            st = r.get("steps", 0)
            rate = f"{st * n / r['cpu']:13.3g}" if st else f"{'-':>13s}"
            print(f"{n:6d} {r['wall']:8.1f} {r['cpu']:8.1f} {st:9d} {rate}  {r['note']}",
                  flush=True)
    print("# fits y = a N^p (least squares in log–log; CPU times)")
    if rows:
        N = [r["N"] for r in rows]
        g = lambda k: [r.get(k, np.nan) for r in rows]  # noqa: E731
        _fit_line("contacts", N, g("contacts_c"), "s")
        _fit_line("assembly + ordering", N, g("assembly_c"), "s")
        _fit_line("factorisation time", N, g("factor_c"), "s")
        _fit_line("factor fill nnz(L+U)", N, g("fill"), "entries")
        _fit_line("direct solve per frequency", N, g("direct_c"), "s")
        _fit_line("rom build (tol 1e-6)", N, g("rom_c"), "s")
        _fit_line("rom per frequency", N, g("eval_c"), "s")
    if prep:
        ok = [r for r in prep if not r["note"].startswith("failed")]
        _fit_line("preparation (pour)", [r["n"] for r in ok], [r["cpu"] for r in ok], "s")
    w, c = _since(t_all)
    print(f"# total {w:.0f} s wall, {c:.0f} s cpu, load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
