"""Reports of run files: the summary that ``shaker-daq analyze`` prints, the result lines
printed after a run, and the plot of any run file."""

import json
from pathlib import Path

import h5py
import numpy as np

from analysis.bar_scan import analyse_bar
from shaker_daq import plots
from shaker_daq.prediction import format_table
from shaker_daq.storage import read_run

__all__ = ["analyze_file", "print_results", "print_summary", "plot_file", "is_prediction_file"]


def print_results(procedure, res, echo=print):
    """Print the results of a finished run (M_c, M̃ summary, resonances, ring-down, warnings)."""
    if "cup_mass" in res and procedure == "EmptyCupCalibration":
        echo(f"  M_c = {res['cup_mass'] * 1e3:.4f} g (std {res['cup_mass_std'] * 1e3:.2g} g)")
    if procedure == "CupSweep":
        echo(f"  M̃(ω→0) = {res['low_frequency_mass'] * 1e3:.3f} g at "
             f"{res['low_frequency_hz']:.0f} Hz; peak |M̃| = {res['peak_abs_mass'] * 1e3:.2f} g "
             f"at {res['peak_hz']:.0f} Hz; passive fraction {res['passive_fraction']:.3f}")
    hp = res.get("half_power")
    if hp:
        echo(f"  half power: f_R = {hp['f_hz']:.3f} Hz, Q = {hp['q']:.1f}")
    elif "half_power_error" in res:
        echo(f"  half power: not resolved ({res['half_power_error']})")
    if "resonances_error" in res:
        echo(f"  complex resonances: none found ({res['resonances_error']})")
    for r in res.get("resonances", []) or []:
        echo(f"  resonance: f_R = {r['f_hz']:.3f} Hz, Q = {r['q']:.2f}, "
             f"alpha = {r['alpha']:.3f} 1/s" + (f" ({r['kind']})" if r.get("kind") else ""))
    if "alpha_scan" in res:
        echo(f"  ring-down alpha = {res['alpha']:.3f} 1/s vs scan pi f/Q = "
             f"{res['alpha_scan']:.3f} 1/s (ratio {res['alpha_ratio']:.4f})")
    if "analysis_error" in res:
        echo(f"  analysis failed: {res['analysis_error']}")
    for text in res.get("warnings", []) or []:
        echo(f"  warning: {text}")


def analyze_file(path):
    """Summary of a run file (dict): status, points, resonances (f_hz, q, alpha), M̃ summary."""
    if Path(path).name == "prediction.h5" or is_prediction_file(path):
        return _analyze_prediction(path)
    data = read_run(path)
    out = {"file": str(path), "procedure": data.procedure, "status": data.status,
           "message": data.message, "points": data.n_points, "plan": data.plan}
    pts = data.points
    if data.n_points and data.procedure == "EmptyCupCalibration" and "mass_total" in pts:
        # F/a of the empty cup: M_c, frequency independent (no contents: no M̃ to summarise)
        f, m = pts["frequency"], np.asarray(pts["mass_total"])
        m_c = float(np.mean(m.real))
        out["cup_mass"] = m_c
        out["calibration"] = {
            "f_min_hz": float(f.min()), "f_max_hz": float(f.max()), "cup_mass": m_c,
            "cup_mass_std": float(np.std(m.real)),
            "max_relative_deviation": float(np.max(np.abs(m - m_c)) / m_c), "units": "kg"}
    elif data.n_points and "effective_mass" in pts:
        f = pts["frequency"]
        m = pts["effective_mass"]
        o = np.argsort(f)
        f, m = f[o], m[o]
        k = int(np.argmax(np.abs(m)))
        out["effective_mass"] = {
            "f_min_hz": float(f[0]), "f_max_hz": float(f[-1]),
            "low_frequency_M1": float(m[0].real), "peak_hz": float(f[k]),
            "peak_abs": float(abs(m[k])), "max_M2": float(m.imag.max()),
            "passive_fraction": float(np.mean(m.imag >= -1e-3 * np.abs(m))),
            "cup_mass": float(data.settings.get("extra", {}).get("cup_mass", 0.0)),
            "units": "kg"}
    if data.n_points >= 5 and "accel_ref" in pts:
        out.update(analyse_bar(pts["frequency"], pts["accel_ref"]))
    if data.procedure == "RingDown" and data.results:
        out["ringdown"] = {k: data.results[k] for k in
                           ("f_hz", "q", "alpha", "alpha_scan", "alpha_ratio")
                           if k in data.results}
        out["resonances"] = data.results.get("resonances", [])
    return out


def is_prediction_file(path):
    try:
        with h5py.File(path, "r") as h5:
            return "entry" in h5 and "predicted" in h5["entry"] and "points" not in h5["entry"]
    except OSError:
        return False


def _analyze_prediction(path):
    with h5py.File(path, "r") as h5:
        res = h5["entry"]["results"]
        pred = json.loads(res["prediction_json"].asstr()[()])
        table = json.loads(res["table_json"].asstr()[()])
    return {"file": str(path), "procedure": "Prediction", "status": "complete",
            "resonances": pred.get("predicted", []), "measured": pred.get("measured", []),
            "f0_hz": pred.get("f0_hz"), "q0": pred.get("q0"), "hinge": pred.get("hinge"),
            "i1": pred.get("i1"), "table": table}


def print_summary(summary, echo=print):
    """Print the summary of :func:`analyze_file` as text."""
    echo(f"{summary['file']}: {summary['procedure']} — {summary['status']}"
         + (f" ({summary['message']})" if summary.get("message") else "")
         + (f", {summary['points']} points" if "points" in summary else ""))
    if "effective_mass" in summary:
        em = summary["effective_mass"]
        echo(f"  M̃: {em['f_min_hz']:.0f}–{em['f_max_hz']:.0f} Hz, M1(low f) = "
             f"{em['low_frequency_M1'] * 1e3:.3f} g, peak |M̃| = {em['peak_abs'] * 1e3:.2f} "
             f"g at {em['peak_hz']:.0f} Hz, passive fraction "
             f"{em['passive_fraction']:.3f}")
    if "calibration" in summary:
        cal = summary["calibration"]
        echo(f"  M_c = {cal['cup_mass'] * 1e3:.4f} g (std {cal['cup_mass_std'] * 1e3:.2g} g"
             f", max deviation {cal['max_relative_deviation']:.2%} over "
             f"{cal['f_min_hz']:.0f}–{cal['f_max_hz']:.0f} Hz)")
    if summary.get("procedure") == "Prediction":
        echo(f"  empty bar f0 = {summary['f0_hz']:.2f} Hz, Q0 = {summary['q0']:.1f}; hinge "
             f"xi = {summary['hinge']:.6g}, I1 = {summary['i1']:.3f}; predicted modes:")
    print_results("", {k: v for k, v in summary.items()
                       if k in ("half_power", "half_power_error", "resonances",
                                "resonances_error", "warnings")}, echo)
    if "ringdown" in summary and "alpha_scan" in summary["ringdown"]:
        print_results("", summary["ringdown"], echo)
    if summary.get("table"):
        echo(format_table(summary["table"]))


def plot_file(path, png, echo=print):
    """Plot any run file (cup sweep, bar scan, ring-down, prediction) as a PNG."""
    if is_prediction_file(path):
        s = _analyze_prediction(path)
        plots.plot_modes(s["measured"], s["resonances"], png, f0_hz=s["f0_hz"])
        echo(f"wrote {png}")
        return
    data = read_run(path)
    if data.procedure == "RingDown":
        with h5py.File(path, "r") as h5:
            ring = h5["entry"].get("ringdown_plot")
            if ring is None:
                raise ValueError(f"{path} holds no ring-down record (status {data.status}).")
            t, x = ring["time"][()], ring["accel_bar"][()]
        plots.plot_ringdown(t, x, png, fit=data.results or None,
                            title=f"Ring-down at {data.plan['frequencies_hz'][0]:.1f} Hz")
    elif "effective_mass" in data.points:
        plots.plot_cup(data.points, png, cup_mass=data.settings.get("extra", {}).get("cup_mass"),
                       log_x=data.plan.get("kind") == "log")
    elif "accel_ref" in data.points:
        res = analyse_bar(data.points["frequency"], data.points["accel_ref"])
        plots.plot_bar([(Path(path).stem, data.points, res)], png,
                       log_x=data.plan.get("kind") == "log")
    echo(f"wrote {png}")


