"""Statistics of a preparation-protocol study (paper Fig. `repro`): the main resonance of a
filling's M̃(f) and how much fillings of one protocol differ (`benchmarks/bench_protocols.py`)."""

from __future__ import annotations

import numpy as np

SMOOTH = 0.1   # relative width (σ in ln f) of the smoothing that merges a small packing's modes


def smoothed(f, a, width):
    """`a` averaged with a Gaussian of σ = `width` in ln f (normalised on the grid)."""
    x = np.log(f)
    w = np.exp(-0.5 * ((x[:, None] - x[None, :]) / width) ** 2)
    return (w @ a) / w.sum(axis=1)


def main_resonance(f, m, smooth=0.0):
    """f_g: the peak of |M̃| on the grid `f` (Hz), refined by a parabola in log f; with
    `smooth` > 0 the peak of |M̃| smoothed over σ = `smooth` in ln f (`smoothed`): the centre
    of the band where a small packing's discrete modes crowd, which a large one merges."""
    a = np.abs(m)
    if smooth > 0:
        a = smoothed(np.asarray(f, float), a, smooth)
    k = int(np.argmax(a))
    if 0 < k < len(f) - 1:
        x = np.log(f[k - 1:k + 2])
        c2, c1, _ = np.polyfit(x, a[k - 1:k + 2], 2)
        if c2 < 0:
            return float(np.exp(-c1 / (2 * c2)))
    return float(f[k])


def rival_peak(f, m, separation=0.15):
    """Height of the highest local maximum of |M̃| at least `separation` (relative) away
    from the main one, over the main one's height: near 1 the main resonance is ambiguous
    (a few discrete modes of similar weight, as in small packings)."""
    a = np.abs(m)
    k = int(np.argmax(a))
    loc = np.flatnonzero((a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:])) + 1
    far = loc[np.abs(np.log(f[loc] / f[k])) > np.log1p(separation)]
    return float(a[far].max() / a[k]) if len(far) else 0.0


def curve_spread(f, curves, fg):
    """Median over 0.5–1.5 f_g of std/mean of |M̃| across fillings (their reproducibility)."""
    a = np.abs(np.asarray(curves))
    band = (f >= 0.5 * fg) & (f <= 1.5 * fg)
    return float(np.median(a[:, band].std(axis=0, ddof=1) / a[:, band].mean(axis=0)))


def summarise(rows):
    """Per-protocol statistics of per-filling results {"f_g", "m_low", ...}."""
    out = {}
    for name in dict.fromkeys(r["label"] for r in rows):
        rs = [r for r in rows if r["label"] == name]
        curves = [(np.asarray(r["f"]), np.asarray(r["m_re"]) + 1j * np.asarray(r["m_im"]))
                  for r in rs]
        s = {"n": len(rs)}
        for key, fg in (("f_g", np.array([r["f_g"] for r in rs])),
                        ("f_s", np.array([main_resonance(f, m, SMOOTH) for f, m in curves]))):
            s[key] = float(fg.mean())
            s[key + "_std"] = float(fg.std(ddof=1)) if len(rs) > 1 else float("nan")
            s[key + "_rel"] = s[key + "_std"] / s[key]
        rival = [rival_peak(f, m) for f, m in curves]
        s["ambiguous"] = int(np.sum(np.asarray(rival) > 0.9))
        for key in ("m_low", "m_1hz", "phi", "coordination", "side_share"):
            v = np.array([r[key] for r in rs])
            s[key] = float(v.mean())
            s[key + "_std"] = float(v.std(ddof=1)) if len(rs) > 1 else float("nan")
        if len(rs) > 1:
            s["curve_spread"] = curve_spread(curves[0][0], [m for _, m in curves], s["f_s"])
        out[name] = s
    return out


def difference(s, a, b, key="f_g"):
    """(f_g(a) − f_g(b), its standard error) from the per-protocol statistics (or `key`)."""
    d = s[a][key] - s[b][key]
    err = np.hypot(s[a][key + "_std"] / np.sqrt(s[a]["n"]), s[b][key + "_std"] / np.sqrt(s[b]["n"]))
    return float(d), float(err)
