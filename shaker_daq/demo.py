"""The main job on the virtual rig (``shaker-daq demo``): the paper's measurement chain end to end.

1. empty-cup calibration → M_c, and 2. cup sweep of the granular medium → M̃(ω) (Fig.
   `F_a_m`), both in one file (``cup_granular.h5``: ``/calibration`` and ``/entry``);
3. empty-bar scan (adaptive plan) → f₀, Q₀; ring-down → α₀ against π f₀/Q₀;
4. loaded-bar scan (10 Hz steps, as in the paper) → every complex resonance (Fig.
   `resonant_bar`); ring-down of the main mode;
5. prediction (§`sec:timo`): M̃ continued to complex ω, the Timoshenko cavity bar calibrated
   on f₀, its complex modes beside the measured ones, each bar-like or grain-like.

Writes one HDF5 file per run, ``prediction.h5`` and PNG plots into the output folder and
returns a summary dict.
"""

import json
import time
from pathlib import Path

import numpy as np

from shaker_daq import plots
from shaker_daq.bar import BarScan, RingDown
from shaker_daq.cup import CupSweep
from shaker_daq.plans import AdaptivePlan, LinearPlan
from shaker_daq.prediction import Prediction, format_table
from shaker_daq.settings import Settings
from shaker_daq.station import Station
from shaker_daq.storage import write_modes_file

__all__ = ["run_demo", "DEMO_PLANS"]

#: Plans of the demo (Hz): cup band, empty-bar band, loaded-bar band and step.
DEMO_PLANS = {
    "cup": (100.0, 10000.0, 400),
    "cup_empty": (100.0, 10000.0, 100),
    "bar_empty": (2500.0, 3500.0),
    "bar_loaded": (1500.0, 4500.0, 10.0),
}


def _dominant(resonances):
    for r in resonances:
        if r.get("kind") == "bar-like":
            return r
    return resonances[0] if resonances else None


def run_demo(out, *, seed=0, scene="granular", progress=True, echo=print):
    """Run the whole chain on the virtual rig; write files into `out`; return a summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    timings = {}
    summary = {"out": str(out), "seed": seed, "scene": scene}

    def step(name, proc, prelude_name=None):
        t = time.perf_counter()
        res = proc.run()
        timings[name] = time.perf_counter() - t
        pre = res.extra.get("prelude")
        if pre is not None:
            pre.raise_for_status()
            timings[prelude_name] = pre.wall_time_s
            timings[name] -= pre.wall_time_s
            echo(f"  {prelude_name:<26} {pre.n_points:5d} points  {pre.wall_time_s:6.1f} s  "
                 f"-> {pre.path} (/calibration)")
        res.raise_for_status()
        if "analysis_error" in res.results:
            raise RuntimeError(f"{name}: analysis failed: {res.results['analysis_error']}")
        echo(f"  {name:<26} {res.n_points:5d} points  {timings[name]:6.1f} s  -> {res.path}")
        return res

    echo(f"shaker-daq demo on the virtual rig (scene {scene!r}, seed {seed}) -> {out}/")
    with Station.virtual(scene, seed) as st:
        lo, hi, n = DEMO_PLANS["cup"]
        cup = step("cup sweep (granular)", CupSweep(
            st, LinearPlan(lo, hi, n), calibration=LinearPlan(*DEMO_PLANS["cup_empty"]),
            out=out / "cup_granular.h5", progress=progress), "empty-cup calibration")
        cal = cup.extra["prelude"]
        m_c = cal.results["cup_mass"]
        lo, hi = DEMO_PLANS["bar_empty"]
        bar0 = step("empty-bar scan (adaptive)", BarScan(
            st, AdaptivePlan(lo, hi), contents="empty", settings=Settings(q_hint=1000.0),
            out=out / "bar_empty.h5", progress=progress))
        mode0 = _dominant(bar0.results["resonances"])
        if mode0 is None:
            raise RuntimeError("the empty-bar scan found no resonance")
        f0, q0 = mode0["f_hz"], mode0["q"]
        rd0 = step("empty-bar ring-down", RingDown(
            st, f0, q_scan=q0, contents="empty", out=out / "ringdown_empty.h5",
            progress=False))
        lo, hi, df = DEMO_PLANS["bar_loaded"]
        bar1 = step("loaded-bar scan (10 Hz)", BarScan(
            st, LinearPlan.from_step(lo, hi, df), contents="fill", out=out / "bar_loaded.h5",
            progress=progress))
        measured = bar1.results["resonances"]
        main = _dominant(measured)
        rd1 = None
        if main is not None:
            rd1 = step("loaded-bar ring-down", RingDown(
                st, main["f_hz"], q_scan=main["q"], contents="fill",
                out=out / "ringdown_loaded.h5", progress=False))

    t = time.perf_counter()
    pred = Prediction(cup.points["frequency"], cup.points["effective_mass"], f0, q0=q0,
                      measured=measured, band_hz=(lo, hi))
    presult = pred.run()
    timings["prediction"] = time.perf_counter() - t
    write_modes_file(out / "prediction.h5", presult)
    echo(f"  {'prediction':<26} {len(presult['predicted']):5d} modes   "
         f"{timings['prediction']:6.1f} s  -> {out / 'prediction.h5'}")

    pngs = [
        plots.plot_cup(cup.points, out / "cup_F_a_m.png", empty=cal.points, cup_mass=m_c),
        plots.plot_bar([("empty bar", bar0.points, bar0.results),
                        ("loaded bar", bar1.points, bar1.results)], out / "bar_resonances.png"),
        plots.plot_modes(measured, presult["predicted"], out / "modes_complex_plane.png",
                         f0_hz=f0),
        plots.plot_ringdown(*rd0.extra["ring"], out / "ringdown_empty.png",
                            fit=rd0.results, title="Ring-down, empty bar"),
    ]
    if rd1 is not None:
        pngs.append(plots.plot_ringdown(*rd1.extra["ring"], out / "ringdown_loaded.png",
                                        fit=rd1.results, title="Ring-down, loaded bar"))
    wall = time.perf_counter() - t_start

    echo("")
    echo(f"M_c = {m_c * 1e3:.3f} g;  M̃(ω→0) = {cup.results['low_frequency_mass'] * 1e3:.2f} g;"
         f"  main peak of |M̃| at {cup.results['peak_hz']:.0f} Hz")
    echo(f"empty bar: f0 = {f0:.2f} Hz, Q0 = {q0:.1f} ({bar0.n_points} adaptive points; a "
         f"uniform 0.5 Hz scan of {DEMO_PLANS['bar_empty'][0]:.0f}–"
         f"{DEMO_PLANS['bar_empty'][1]:.0f} Hz takes "
         f"{int(round((DEMO_PLANS['bar_empty'][1] - DEMO_PLANS['bar_empty'][0]) / 0.5)) + 1})")
    echo(f"ring-down: alpha0 = {rd0.results.get('alpha', np.nan):.3f} 1/s vs pi f0/Q0 = "
         f"{rd0.results.get('alpha_scan', np.nan):.3f} 1/s")
    if rd1 is not None:
        echo(f"loaded ring-down: alpha = {rd1.results.get('alpha', np.nan):.2f} 1/s vs "
             f"pi f/Q = {rd1.results.get('alpha_scan', np.nan):.2f} 1/s")
    echo(f"hinge xi calibrated on f0: {presult['hinge']:.6g};  I1 = {presult['i1']:.3f}")
    echo("")
    echo("Loaded bar: measured vs predicted complex resonances")
    echo(format_table(presult["table"]))
    echo("")
    echo(f"wrote {len(pngs)} PNG plots; total wall time {wall:.1f} s")

    summary.update(
        cup_mass=m_c, f0_hz=f0, q0=q0, bar_empty_points=bar0.n_points,
        uniform_points=int(round((DEMO_PLANS["bar_empty"][1] - DEMO_PLANS["bar_empty"][0]) / 0.5)) + 1,
        ringdown_empty=rd0.results, ringdown_loaded=rd1.results if rd1 else None,
        measured=measured, predicted=presult["predicted"], table=presult["table"],
        timings=timings, wall_time_s=wall, pngs=[str(p) for p in pngs],
        files=sorted(str(p) for p in out.glob("*.h5")))
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary
