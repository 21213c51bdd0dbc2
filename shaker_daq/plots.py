"""PNG figures (matplotlib, Agg): the paper's Figs. `F_a_m` and `resonant_bar`, modes in the
complex plane, a ring-down.

Every function takes plain arrays/dicts (e.g. ``Result.points`` or ``read_run(path).points``)
and a path, and returns the path written.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import LogFormatter  # noqa: E402
from scipy.signal import hilbert  # noqa: E402

from analysis.resonances import power  # noqa: E402
from shaker_daq.acquire import DRIVE_MONITORS  # noqa: E402

__all__ = ["plot_cup", "plot_bar", "plot_modes", "plot_ringdown"]


def _sorted(points, *keys):
    """Frequencies and the `keys` columns sorted by frequency; a drive monitor that was not
    cabled reads 1 (the stored phasors are already referred to the drive's phase)."""
    f = np.asarray(points["frequency"], float)
    o = np.argsort(f)
    return [f[o]] + [np.asarray(points[k])[o] if k in points or k not in DRIVE_MONITORS
                     else np.ones(f.size) for k in keys]


def _phase(z, ref):
    return np.degrees(np.unwrap(np.angle(z / np.where(np.abs(ref) > 0, ref, 1.0))))


def plot_cup(filled, path, *, empty=None, cup_mass=None, log_x=False, title=None):
    """Fig. `F_a_m`: |F| and phase, |a| and phase (relative to the drive), M₁ and M₂.

    Parameters
    ----------
    filled : dict
        Points of a :class:`~shaker_daq.cup.CupSweep` (``frequency``, ``force``,
        ``accel``, ``drive``, ``mass_total``, ...).
    empty : dict, optional
        Points of the empty-cup calibration (dashed).
    cup_mass : float, optional
        M_c, drawn as a reference line.
    """
    fig, ax = plt.subplots(3, 2, figsize=(10, 9), sharex=True)
    runs = [(filled, "-", "k", "filled cup")]
    if empty is not None:
        runs.insert(0, (empty, "--", "0.45", "empty cup"))
    for pts, ls, color, label in runs:
        f, F, a, d, mt = _sorted(pts, "force", "accel", "drive", "mass_total")
        ax[0, 0].plot(f, np.abs(F), ls, color=color, label=label)
        ax[0, 1].plot(f, _phase(F, d), ls, color=color)
        ax[1, 0].plot(f, np.abs(a), ls, color=color)
        ax[1, 1].plot(f, _phase(a, d), ls, color=color)
        ax[2, 0].plot(f, mt.real * 1e3, ls, color=color)
        ax[2, 1].plot(f, mt.imag * 1e3, ls, color=color)
        if "accel_a" in pts and pts is filled:
            fa, aa, ab = _sorted(pts, "accel_a", "accel_b")
            ax[1, 0].plot(fa, np.abs(aa), ":", color="tab:blue", lw=0.8, label="accel A")
            ax[1, 0].plot(fa, np.abs(ab), ":", color="tab:red", lw=0.8, label="accel B")
    if cup_mass is not None:
        for k in (0,):
            ax[2, k].axhline(cup_mass * 1e3, color="tab:green", lw=0.8, ls="-.",
                             label=f"M_c = {cup_mass * 1e3:.2f} g")
    ax[0, 0].set_ylabel("|F| (N)")
    ax[0, 1].set_ylabel("phase of F re drive (deg)")
    ax[1, 0].set_ylabel("|a| (m/s²)")
    ax[1, 1].set_ylabel("phase of a re drive (deg)")
    ax[2, 0].set_ylabel("M₁ + M_c = Re F/a (g)")
    ax[2, 1].set_ylabel("M₂ = Im F/a (g)")
    for k in (0, 1):
        ax[2, k].set_xlabel("frequency (Hz)")
    for a_ in (ax[0, 0], ax[1, 0]):
        a_.set_yscale("log")
        _plain_log_ticks(a_.yaxis)
    if log_x:
        for a_ in ax.ravel():
            a_.set_xscale("log")
        _plain_log_ticks(ax[2, 0].xaxis)
        _plain_log_ticks(ax[2, 1].xaxis)
    for a_ in (ax[0, 0], ax[1, 0], ax[2, 0]):
        if a_.get_legend_handles_labels()[0]:
            a_.legend(fontsize=8)
    for a_ in ax.ravel():
        a_.grid(alpha=0.3)
    fig.suptitle(title or "Effective mass: force, acceleration, M̃ = F/a − M_c (Fig. F_a_m)")
    return _save(fig, path)


def _db(P, ref):
    """10 log₁₀(P/ref) (dB re the peak), floored at −80 dB."""
    return 10 * np.log10(np.maximum(P / ref, 1e-8))


def plot_bar(scans, path, *, log_x=False, title=None):
    """Fig. `resonant_bar`: P ∝ |a|²/ω² in dB re its peak with the half-power points (−3 dB)
    and each complex resonance (left), phase of a relative to the drive (right).

    On a dB scale a broad grain-like mode (Q ≈ 6) stays visible beside a sharp one (Q ≈ 46).

    Parameters
    ----------
    scans : list of (label, points, results)
        One row per scan (e.g. empty and loaded bar); `results` from
        :func:`~analysis.bar_scan.analyse_bar` (``half_power``, ``resonances``).
    log_x : bool
        Logarithmic frequency axis (for a log plan).
    """
    fig, ax = plt.subplots(len(scans), 2, figsize=(11, 4.8 * len(scans)), squeeze=False)
    for row, (label, pts, res) in enumerate(scans):
        f, a, d = _sorted(pts, "accel_bar", "drive_bar")
        P = power(f, a)
        hp = (res or {}).get("half_power")
        # dB re the peak: the half-power analysis' interpolated peak when there is one
        ref = hp["p_peak"] if hp else (P.max() if P.max() > 0 else 1.0)
        p_db = _db(P, ref)
        ph = _phase(a, d)
        ax[row, 0].plot(f, p_db, ".-", ms=2.5, lw=0.8, color="k", label="measured P")
        ax[row, 1].plot(f, ph, ".-", ms=2.5, lw=0.8, color="k", label="measured")
        if hp:
            fx = [hp["f_low_hz"], hp["f_high_hz"]]
            ax[row, 0].plot(fx, [_db(0.5 * hp["p_peak"], ref)] * 2, "o", mfc="none", mec="red",
                            ms=9, label=f"half-power points (−3 dB): f_R = {hp['f_hz']:.1f} Hz, "
                                        f"Q = {hp['q']:.0f}")
            ax[row, 1].plot(fx, np.interp(fx, f, ph), "o", mfc="none", mec="red", ms=9,
                            label="half-power points")
        for k, r in enumerate((res or {}).get("resonances", [])):
            color = f"C{k % 10}"
            for j in (0, 1):
                ax[row, j].axvline(r["f_hz"], color=color, lw=0.9, ls=":",
                                   label=(f"resonance {r['f_hz']:.0f} Hz, Q {r['q']:.0f}"
                                          + (f" ({r['kind']})" if r.get("kind") else ""))
                                   if j == 0 else None)
        if hp and hp["f_high_hz"] - hp["f_low_hz"] < (f[-1] - f[0]) / 200:
            # a sharp line (high Q): zoom on it, as the paper's empty-bar panel does
            width = hp["f_high_hz"] - hp["f_low_hz"]
            for k in (0, 1):
                ax[row, k].set_xlim(hp["f_hz"] - 6 * width, hp["f_hz"] + 6 * width)
            shown = np.abs(f - hp["f_hz"]) <= 6 * width
            ax[row, 0].set_ylim(max(p_db[shown].min() - 3, -80), 3)
        else:
            ax[row, 0].set_ylim(max(p_db.min() - 3, -80), 3)
        ax[row, 0].set_title(label, fontsize=10)
        ax[row, 1].set_title(f"{label}: {len(f)} points", fontsize=10)
        ax[row, 0].set_ylabel("P ∝ |a|²/ω² (dB re peak)")
        ax[row, 1].set_ylabel("phase of a re drive (deg)")
        for k in (0, 1):
            ax[row, k].set_xlabel("frequency (Hz)")
            ax[row, k].grid(alpha=0.3)
            if log_x:
                ax[row, k].set_xscale("log")
        ax[row, 0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.2), ncol=2)
    fig.suptitle(title or "Flex-bar resonance scans (Fig. resonant_bar)")
    return _save(fig, path)


def plot_modes(measured, predicted, path, *, f0_hz=None, title=None):
    """Resonances in the complex plane: Re f against Im f = −α/2π, measured beside predicted.

    Filled markers: bar-like modes; open: grain-like (each combination has its legend entry).
    Error bars where a mode carries ``f_hz_err`` / ``alpha_err`` (the prediction's expanded
    uncertainties).
    """
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for rows, marker, ms, color, label in ((measured, "o", 10, "tab:blue", "measured"),
                                           (predicted, "s", 7, "tab:red", "predicted")):
        for kind in ("bar-like", "grain-like"):
            sel = [r for r in rows if (r.get("kind") == "bar-like") == (kind == "bar-like")]
            if not sel:
                continue
            ax.plot([r["f_hz"] for r in sel], [-r["alpha"] / (2 * np.pi) for r in sel],
                    marker, ls="none", ms=ms, color=color,
                    mfc=color if kind == "bar-like" else "none", mew=1.5,
                    label=f"{label}, {kind}")
            err = [r for r in sel if "f_hz_err" in r or "alpha_err" in r]
            if err:
                ax.errorbar([r["f_hz"] for r in err], [-r["alpha"] / (2 * np.pi) for r in err],
                            xerr=[r.get("f_hz_err", 0.0) for r in err],
                            yerr=[r.get("alpha_err", 0.0) / (2 * np.pi) for r in err],
                            fmt="none", ecolor=color, elinewidth=1, capsize=3)
    if f0_hz is not None:
        ax.axvline(f0_hz, color="0.5", ls="--", lw=0.8, label=f"empty bar f₀ = {f0_hz:.0f} Hz")
    ax.axhline(0.0, color="0.3", lw=0.6)
    ax.set_xlabel("Re f = ω_R/2π (Hz)")
    ax.set_ylabel("Im f = −α/2π (Hz)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "Complex resonances of the loaded bar (§sec:timo)")
    return _save(fig, path)


def plot_ringdown(t, x, path, *, fit=None, title=None):
    """A ring-down record: its envelope |x + iH[x]| (the analytic signal) on a log axis with
    the fitted decay A e^(−αt) (top), and a zoom on the first carrier periods (bottom).

    The analytic signal is computed on the record zero-padded to 4× its length (otherwise its
    periodic extension jumps from the last sample to the first), and 2 % of the record at each
    end, where it still rings, is left out of the envelope. ``fit``: the RingDown results
    (``alpha``, ``f_hz``; ``alpha_scan`` = πf/Q of the scan, drawn when present).
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    env = np.abs(hilbert(x, 4 * len(x))[:len(x)])  # zero-padded: no wrap-around at the end
    edge = max(1, len(t) // 50)
    te, env = t[edge:-edge], env[edge:-edge]
    fig, (top, zoom) = plt.subplots(2, 1, figsize=(8.5, 7), height_ratios=(3, 2))
    top.semilogy(te, env, lw=0.8, color="k", label="envelope |x + iH[x]| of the record")
    has_fit = bool(fit) and "alpha" in fit
    amp = None
    if has_fit:
        alpha = fit["alpha"]
        # A of A e^(−αt): median of ln(envelope) + αt over the record's first half (above the
        # noise floor)
        half = slice(0, max(1, len(te) // 2))
        amp = float(np.exp(np.median(np.log(env[half]) + alpha * te[half])))
        top.semilogy(t, amp * np.exp(-alpha * t), "--", color="tab:red", lw=1.2,
                     label=f"fit A e^(−αt): α = {alpha:.3g} 1/s, f = {fit['f_hz']:.1f} Hz, "
                           f"Q = πf/α = {np.pi * fit['f_hz'] / alpha:.0f}")
        if fit.get("alpha_scan"):
            top.semilogy(t, amp * np.exp(-fit["alpha_scan"] * t), ":", color="tab:blue", lw=1.2,
                         label=f"from the scan's Q: α = πf/Q = {fit['alpha_scan']:.3g} 1/s")
    top.set_xlabel("time after the burst's end (s)")
    top.set_ylabel("envelope of the bar acceleration (m/s²)")
    top.grid(alpha=0.3, which="both")
    top.legend(fontsize=8, loc="best")
    top.set_title(title or "Ring-down")
    # the carrier: about ten periods from the start, inside ± the fitted envelope
    f_c = fit["f_hz"] if has_fit else _carrier(t, x)
    n = min(len(t), max(16, int(round(10 / (f_c * (t[1] - t[0]))))))
    zoom.plot(t[:n] * 1e3, x[:n], ".-", ms=2, lw=0.8, color="k", label="record")
    if amp is not None:
        e = amp * np.exp(-fit["alpha"] * t[:n])
        zoom.plot(t[:n] * 1e3, e, "--", color="tab:red", lw=1, label="± A e^(−αt)")
        zoom.plot(t[:n] * 1e3, -e, "--", color="tab:red", lw=1)
    peak = np.max(np.abs(x[:n]))
    zoom.set_ylim(-1.6 * peak, 1.6 * peak)
    zoom.set_xlabel("time after the burst's end (ms)")
    zoom.set_ylabel("bar acceleration (m/s²)")
    zoom.set_title(f"zoom on the first {n} samples: the carrier at {f_c:.1f} Hz", fontsize=9)
    zoom.grid(alpha=0.3)
    zoom.legend(fontsize=8, loc="upper right", ncol=2)
    return _save(fig, path)


def _carrier(t, x):
    """The frequency (Hz) of the largest spectral line of x."""
    spec = np.abs(np.fft.rfft(x))
    spec[0] = 0.0
    return float(np.fft.rfftfreq(len(x), t[1] - t[0])[np.argmax(spec)])


def _plain_log_ticks(axis):
    """Log-axis tick labels as plain numbers (6, 8, 10, 20), not 6×10⁰."""
    axis.set_major_formatter(LogFormatter(labelOnlyBase=False))
    axis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5)))


def _save(fig, path, dpi=110):
    """Lay out, write `fig` as PNG to `path`, close it; return `path`."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
