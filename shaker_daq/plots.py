"""PNG figures (matplotlib, Agg): the paper's Figs. `F_a_m` and `resonant_bar`, modes in the
complex plane, a ring-down.

Every function takes plain arrays/dicts (e.g. ``Result.points`` or ``read_run(path).points``)
and a path, and returns the path written.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.resonances import power  # noqa: E402

__all__ = ["plot_cup", "plot_bar", "plot_modes", "plot_ringdown"]


def _sorted(points, *keys):
    f = np.asarray(points["frequency"], float)
    o = np.argsort(f)
    return [f[o]] + [np.asarray(points[k])[o] for k in keys]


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
    ax[0, 1].set_ylabel("phase of F (deg)")
    ax[1, 0].set_ylabel("|a| (m/s²)")
    ax[1, 1].set_ylabel("phase of a (deg)")
    ax[2, 0].set_ylabel("M₁ + M_c = Re F/a (g)")
    ax[2, 1].set_ylabel("M₂ = Im F/a (g)")
    for k in (0, 1):
        ax[2, k].set_xlabel("frequency (Hz)")
    ax[0, 0].set_yscale("log")
    ax[1, 0].set_yscale("log")
    if log_x:
        for a_ in ax.ravel():
            a_.set_xscale("log")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].legend(fontsize=8)
    ax[2, 0].legend(fontsize=8)
    for a_ in ax.ravel():
        a_.grid(alpha=0.3)
    fig.suptitle(title or "Effective mass: force, acceleration, M̃ = F/a − M_c (Fig. F_a_m)")
    return _save(fig, path)


def plot_bar(scans, path, *, title=None):
    """Fig. `resonant_bar`: P ∝ |a|²/ω² with its half-power points (left), phase (right).

    Parameters
    ----------
    scans : list of (label, points, results)
        One row per scan (e.g. empty and loaded bar); `results` from
        :func:`~analysis.bar_scan.analyse_bar` (``half_power``, ``resonances``).
    """
    fig, ax = plt.subplots(len(scans), 2, figsize=(10, 3.6 * len(scans)), squeeze=False)
    for row, (label, pts, res) in enumerate(scans):
        f, a, d = _sorted(pts, "accel_bar", "drive_bar")
        P = power(f, a)
        scale = P.max() if P.max() > 0 else 1.0
        ax[row, 0].plot(f, P / scale, ".-", ms=2.5, lw=0.8, color="k")
        ph = _phase(a, d)
        ax[row, 1].plot(f, ph, ".-", ms=2.5, lw=0.8, color="k")
        hp = (res or {}).get("half_power")
        if hp:
            for fx in (hp["f_low_hz"], hp["f_high_hz"]):
                ax[row, 0].plot([fx], [0.5 * hp["p_peak"] / scale], "o", mfc="none",
                                mec="red", ms=9)
                ax[row, 1].plot([fx], [np.interp(fx, f, ph)], "o", mfc="none", mec="red",
                                ms=9)
            ax[row, 0].set_title(f"{label}: half-power f_R = {hp['f_hz']:.1f} Hz, "
                                 f"Q = {hp['q']:.0f}", fontsize=10)
        else:
            ax[row, 0].set_title(label, fontsize=10)
        for r in (res or {}).get("resonances", []):
            ax[row, 0].axvline(r["f_hz"], color="tab:blue", lw=0.7, ls=":")
            ax[row, 0].annotate(f"{r['f_hz']:.0f} Hz\nQ {r['q']:.0f}\n{r.get('kind', '')}",
                                (r["f_hz"], 0.9), fontsize=7, color="tab:blue",
                                ha="left", va="top")
        if hp and hp["f_high_hz"] - hp["f_low_hz"] < (f[-1] - f[0]) / 200:
            # a sharp line (high Q): zoom on it, as the paper's empty-bar panel does
            width = hp["f_high_hz"] - hp["f_low_hz"]
            for k in (0, 1):
                ax[row, k].set_xlim(hp["f_hz"] - 6 * width, hp["f_hz"] + 6 * width)
        ax[row, 0].set_ylabel("P ∝ |a|²/ω² (a.u.)")
        ax[row, 1].set_ylabel("phase of a (deg)")
        for k in (0, 1):
            ax[row, k].set_xlabel("frequency (Hz)")
            ax[row, k].grid(alpha=0.3)
        ax[row, 1].set_title(f"{len(f)} points", fontsize=9)
    fig.suptitle(title or "Flex-bar resonance scans (Fig. resonant_bar)")
    return _save(fig, path)


def plot_modes(measured, predicted, path, *, f0_hz=None, title=None):
    """Resonances in the complex plane: Re f against Im f = −α/2π, measured beside predicted.

    Filled markers: bar-like modes; open: grain-like.
    """
    fig, ax = plt.subplots(figsize=(7, 5))
    for rows, marker, color, label in ((measured, "o", "tab:blue", "measured"),
                                       (predicted, "s", "tab:red", "predicted")):
        for i, r in enumerate(rows):
            bar_like = r.get("kind") == "bar-like"
            ax.plot([r["f_hz"]], [-r["alpha"] / (2 * np.pi)], marker, ms=10 if marker == "o"
                    else 7, color=color, mfc=color if bar_like else "none", mew=1.5,
                    label=label if i == 0 else None)
    if f0_hz is not None:
        ax.axvline(f0_hz, color="0.5", ls="--", lw=0.8, label=f"empty bar f₀ = {f0_hz:.0f} Hz")
    ax.set_xlabel("Re f (Hz)")
    ax.set_ylabel("Im f = −α/2π (Hz)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="filled: bar-like, open: grain-like", title_fontsize=8)
    ax.set_title(title or "Complex resonances of the loaded bar (§sec:timo)")
    return _save(fig, path)


def plot_ringdown(t, x, path, *, fit=None, title=None):
    """A ring-down record with the fitted envelope e^(−αt) (``fit``: dict with alpha, f_hz)."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, x, lw=0.4, color="k")
    if fit and "alpha" in fit:
        n0 = max(8, len(x) // 50)
        amp = np.max(np.abs(x[:n0]))
        env = amp * np.exp(-fit["alpha"] * t)
        ax.plot(t, env, color="tab:red", lw=1, label=f"α = {fit['alpha']:.2f} 1/s, "
                                                      f"f = {fit['f_hz']:.1f} Hz")
        ax.plot(t, -env, color="tab:red", lw=1)
        ax.legend(fontsize=8)
    ax.set_xlabel("time after the drive switched off (s)")
    ax.set_ylabel("bar acceleration (m/s²)")
    ax.grid(alpha=0.3)
    ax.set_title(title or "Ring-down")
    return _save(fig, path)


def _save(fig, path, dpi=110):
    """Lay out, write `fig` as PNG to `path`, close it; return `path`."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
