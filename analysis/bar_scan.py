"""Analysis of a flex-bar frequency scan (paper §`sec:resbar`): half-power f_R and Q, every
complex resonance ω_R = 2π f_R − iα (Eq. `Q2`), and which of them is bar-like."""

import numpy as np

from analysis.resonances import find_resonances, half_power, power

__all__ = ["analyse_bar", "resonance_dicts", "MIN_POINTS_IN_WIDTH"]

#: Fewest scan points inside a half-power width for its f_R and Q to count as resolved.
MIN_POINTS_IN_WIDTH = 2


def resonance_dicts(res):
    """:class:`analysis.resonances.Resonance` objects as JSON-able dicts."""
    return [{"f_hz": float(r.f_hz), "q": float(r.q), "alpha": float(r.alpha),
             "omega_real": float(np.real(r.omega)), "omega_imag": float(np.imag(r.omega))}
            for r in res]


def analyse_bar(freq_hz, accel):
    """Half-power f_R, Q and every complex resonance of a bar scan (paper §`sec:resbar`).

    Each resonance is ω_R = 2π f_R (1 − i/2Q) = 2π f_R − iα (Eq. `Q2`), a zero of the rational
    continuation of 1/a (Appendix B); the half-power points are those of P ∝ |a|²/ω²
    (Eq. `power`).
    """
    f = np.asarray(freq_hz, float)
    a = np.asarray(accel, complex)
    o = np.argsort(f)
    f, a = f[o], a[o]
    keep = np.concatenate([[True], np.diff(f) > 0])
    f, a = f[keep], a[keep]
    out = {}
    try:
        hp = half_power(f, a)
        inside = int(np.count_nonzero((f >= hp.f_low_hz) & (f <= hp.f_high_hz)))
        out["half_power"] = {"f_hz": float(hp.f_hz), "q": float(hp.q),
                             "f_low_hz": float(hp.f_low_hz), "f_high_hz": float(hp.f_high_hz),
                             "p_peak": float(hp.p_peak), "points_in_width": inside}
        if inside < MIN_POINTS_IN_WIDTH:
            step = float(np.median(np.diff(f))) if f.size > 1 else float("nan")
            out.setdefault("warnings", []).append(
                f"the half-power width {hp.f_high_hz - hp.f_low_hz:.3g} Hz at "
                f"{hp.f_hz:.1f} Hz holds {inside} of the scan's points (step ≈ {step:.3g} Hz): "
                "f_R and Q are not resolved; rescan finer around it or use an adaptive plan.")
    except ValueError as exc:
        out["half_power_error"] = str(exc)
        if "not resolved" in str(exc):
            out.setdefault("warnings", []).append(f"half power: {exc}")
    try:
        # modes narrower than the step: recorded here rather than as a UserWarning
        res, det = find_resonances(f, a, return_details=True, warn_unresolved=False)
        if det["unresolved_message"]:
            out.setdefault("warnings", []).append(f"resonances: {det['unresolved_message']}")
        out["resonances"] = resonance_dicts(res)
    except ValueError as exc:
        out["resonances"] = []
        out["resonances_error"] = str(exc)
    # the dominant (bar-like) mode: largest P at its frequency
    if out["resonances"]:
        p = power(f, a)
        heights = [float(np.interp(r["f_hz"], f, p)) for r in out["resonances"]]
        k = int(np.argmax(heights))
        for j, r in enumerate(out["resonances"]):
            r["peak_power"] = heights[j]
            r["kind"] = "bar-like" if j == k else "grain-like"
    return out

