"""Reports of a glove-box campaign file: the per-epoch table ``shaker-daq analyze`` prints and
the paper's three figures, `glove_box`, `Mvstime` and `decay_rate` (PNG, matplotlib Agg)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis import paper  # noqa: E402
from shaker_daq.campaign import read_campaign  # noqa: E402

__all__ = ["format_campaign", "plot_glove_box", "plot_mvstime", "plot_decay_rate",
           "plot_campaign"]

_KIND = {"bar-like": "B", "grain-like": "G"}


def _modes(modes, unresolved=()):
    """Modes as text (B bar-like, G grain-like); an unresolved prediction ends in "?"."""
    tagged = [(r, "") for r in modes] + [(r, "?") for r in unresolved]
    return "; ".join(f"{r['f_hz']:.0f} Hz Q {r['q']:.1f} α {r['alpha']:.0f} "
                     f"{_KIND.get(r.get('kind'), '?')}{tag}"
                     for r, tag in sorted(tagged, key=lambda x: x[0]["f_hz"])) or "—"


def format_campaign(data):
    """The campaign as text: per epoch time, humidity, f_g ± width, measured and predicted
    bar modes (f_R, Q, α, kind: B bar-like, G grain-like; "?" a predicted mode the sweep
    did not resolve within the prediction's tolerance)."""
    cal = data["calibration"] or {}
    lines = [f"glove-box campaign ({data['plan']['name']}): status {data['status']}"
             + (f" ({data['message']})" if data["message"] else ""),
             f"calibration: M_c = {cal.get('cup_mass', math.nan) * 1e3:.3f} g, "
             f"f0 = {cal.get('f0_hz', math.nan):.2f} Hz, Q0 = {cal.get('q0', math.nan):.0f}",
             f"{'t (h)':>6} {'H (%)':>6} {'T (°C)':>6} {'f_g (Hz)':>9} {'±':>6}  "
             "measured bar modes  |  predicted bar modes"]
    for rec, s in zip(data["epochs"], data["summary"], strict=True):
        lines.append(f"{s['hour']:6.1f} {100 * s['humidity']:6.1f} {s['temperature_c']:6.1f} "
                     f"{s['f_g']:9.0f} {s['width_g']:6.0f}  {_modes(rec['measured'])}  |  "
                     f"{_modes(rec['predicted'], rec.get('unresolved', ()))}")
    return "\n".join(lines)


def _series(data):
    s = data["summary"]
    return {k: np.array([x[k] for x in s], float) for k in s[0] if k != "source"}


def _modes_scatter(ax, data, key, marker, color, label):
    for kind, filled in (("bar-like", True), ("grain-like", False)):
        t, f, a = [], [], []
        for rec in data["epochs"]:
            for r in rec[key]:
                if r.get("kind") == kind:
                    t.append(rec["hour"])
                    f.append(r["f_hz"])
                    a.append(r["alpha"] / (2 * np.pi))  # Im f_R
        if t:
            ax.errorbar(t, f, yerr=a, fmt=marker, color=color, ms=6, capsize=2, lw=0.8,
                        mfc=color if filled else "white",
                        label=f"{label}, {kind}")


def plot_glove_box(data, path):
    """Fig. `glove_box`: measured and predicted Re f_R ± Im f_R against time (filled:
    bar-like), f₀ dashed, the f_g band, humidity on a second axis."""
    s = _series(data)
    fig, ax = plt.subplots(figsize=(8.5, 5.2))
    ax.fill_between(s["hour"], s["f_g"] - s["width_g"], s["f_g"] + s["width_g"], color="gold",
                    alpha=0.3, lw=0, label="$f_g$ ± width ($\\tilde M$)")
    ax.plot(s["hour"], s["f_g"], "--", color="goldenrod", lw=1.2)
    f0 = (data["calibration"] or {}).get("f0_hz", paper.BAR_F0_HZ)
    ax.axhline(f0, ls="--", color="k", lw=1, label=f"$f_0$ = {f0:.0f} Hz (empty bar)")
    _modes_scatter(ax, data, "measured", "o", "tab:blue", "measured")
    _modes_scatter(ax, data, "predicted", "s", "tab:red", "predicted")
    ax.set_xlabel("elapsed time (h)")
    ax.set_ylabel("Re $f_R$ ± Im $f_R$ (Hz)")
    ax.set_ylim(1000, 6000)
    ax2 = ax.twinx()
    log = data.get("humidity_log")
    t_h, h = (log["hour"], log["humidity"]) if log is not None and len(log["hour"]) \
        else (s["hour"], s["humidity"])
    ax2.plot(t_h, 100 * np.asarray(h), "-", color="tab:green", lw=1.5,
             label="relative humidity")
    ax2.set_ylabel("relative humidity (%)", color="tab:green")
    ax2.set_ylim(0, 100)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper left", ncol=2)
    ax.set_title("bar resonances and $f_g$ in the glove box (Fig. glove_box)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)


def _select(data, n=6):
    """Epochs for Fig. `Mvstime`: the last of each stage, and the first at 90 %."""
    recs = data["epochs"]
    picks = []
    for i, rec in enumerate(recs):
        last = i + 1 == len(recs) or recs[i + 1]["source"] != rec["source"]
        first = i == 0 or recs[i - 1]["source"] != rec["source"]
        if last or (first and rec["source"] != recs[0]["source"]):
            picks.append(rec)
    return picks[:n + 2]


def plot_mvstime(data, path):
    """Fig. `Mvstime`: M₁ and M₂ at selected epochs (the end of each stage and the start of
    the humid ones)."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 7), sharex=True)
    picks = _select(data)
    colors = plt.cm.viridis(np.linspace(0, 0.95, len(picks)))
    for rec, c in zip(picks, colors, strict=True):
        f, m = rec["cup"]["frequency"], rec["cup"]["effective_mass"]
        label = f"t = {rec['hour']:.0f} h, H = {100 * rec['humidity']:.0f} %"
        a1.plot(f, 1e3 * m.real, "-", color=c, lw=1.3, label=label)
        a2.plot(f, 1e3 * m.imag, "-", color=c, lw=1.3)
    a1.set_ylabel("$M_1$ (g)")
    a2.set_ylabel("$M_2$ (g)")
    a2.set_xlabel("frequency (Hz)")
    a1.legend(fontsize=7)
    a1.set_title("effective mass as the humidity changes (Fig. Mvstime)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)


def plot_decay_rate(data, path):
    """Fig. `decay_rate`: α = −Im ω_R of the bar's modes (filled: bar-like) and of f_g."""
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for key, marker, color in (("measured", "o", "tab:blue"), ("predicted", "s", "tab:red")):
        for kind, filled in (("bar-like", True), ("grain-like", False)):
            pts = [(rec["hour"], r["alpha"]) for rec in data["epochs"] for r in rec[key]
                   if r.get("kind") == kind]
            if pts:
                t, a = np.array(pts).T
                ax.plot(t, a, marker, color=color, mfc=color if filled else "white", ms=6,
                        ls="-" if filled else "none", lw=0.8, label=f"{key}, {kind}")
    s = _series(data)
    ax.plot(s["hour"], s["alpha_g"], "-", color="goldenrod", lw=2,
            label="main resonance of $\\tilde M$ ($f_g$)")
    ax.axhline(math.pi * paper.BAR_F0_HZ / paper.BAR_Q0, ls=":", color="k", lw=1,
               label="empty bar (9.4 1/s)")
    ax.set_yscale("log")
    ax.set_xlabel("elapsed time (h)")
    ax.set_ylabel("decay rate α = −Im ω (1/s)")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("decay rates of the bar modes and of $f_g$ (Fig. decay_rate)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)


def plot_campaign(path, out_dir):
    """Write glove_box.png, Mvstime.png and decay_rate.png of campaign file `path`."""
    data = read_campaign(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [plot_glove_box(data, out / "glove_box.png"),
            plot_mvstime(data, out / "Mvstime.png"),
            plot_decay_rate(data, out / "decay_rate.png")]
