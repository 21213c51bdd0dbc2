"""Prediction (no instruments; §`sec:timo`, Appendices A and B): the loaded bar's complex modes
from the cup's measured M̃(ω), beside the measured ones."""

import numpy as np

from analysis import beams, loaded_bar, paper
from analysis._validate import frequency_axis
from analysis.bar_scan import resonance_dicts
from analysis.rational import continuation
from analysis.resonances import estimate_noise
from shaker_daq import plans as _plans

__all__ = ["Prediction", "match_modes", "format_table"]


class Prediction:
    """The loaded bar's complex modes predicted from the cup's M̃(ω), beside the measured ones.

    M̃ sampled on the real axis is continued to complex ω (:func:`analysis.continuation`,
    Appendix B); the Timoshenko bar (Eq. `tim`) with the point mass M̃ − M_h and the hinge ξ
    calibrated on the empty bar's measured f₀ (Appendix A, §`sec:timo`) gives the complex
    normal modes (:meth:`analysis.beams.CavityBar.modes`). Each mode is marked bar-like (the
    dominant one: largest predicted response at its frequency) or grain-like.

    Parameters
    ----------
    freq_hz, effective_mass : array_like
        The cup sweep's M̃ (contents only).
    f0_hz : float
        The empty bar's measured fundamental.
    q0 : float, optional
        The empty bar's Q (sets the steel's loss factor 1/Q₀).
    measured : list of dict, optional
        Measured loaded-bar resonances (``f_hz``, ``q``, ``alpha``, ``kind``).
    band_hz : (float, float), optional
        Modes kept (default: the measured M̃ band).
    bar, cavity : dict, optional
        Geometry (defaults: the paper's, :data:`analysis.paper.BAR`, :data:`analysis.paper.CAVITY`).
    method : ``"ensemble"`` (default) or ``"pole-residue"``:
        :func:`analysis.loaded_bar.predict_modes`, each mode with its uncertainty
        (``f_hz_err``, ``q_err``, ``alpha_err``), the modes the samples do not resolve in
        ``unresolved``, band default 0.5–1.5 f₀; or ``"aaa"``, ``"bulirsch-stoer"`` (the
        continuation alone, no uncertainty; band default the measured M̃ band).
    rtol : AAA's tolerance (method ``"aaa"``).
    tolerance : (relative f_R, relative Q), optional
        Modes predicted less precisely are reported unresolved (``"ensemble"``,
        ``"pole-residue"``; default :data:`analysis.loaded_bar.MAX_REL_ERR_F`, ``_Q``).
    """

    name = "Prediction"

    def __init__(self, freq_hz, effective_mass, f0_hz, *, q0=None, measured=None,
                 band_hz=None, bar=None, cavity=None, method="ensemble", rtol=None,
                 drive_position=None, tolerance=None):
        f = np.asarray(freq_hz, float)
        m = np.asarray(effective_mass, complex)
        o = np.argsort(f)
        self.freq_hz = frequency_axis("freq_hz", f[o], min_size=4, positive=True)
        self.effective_mass = m[o]
        self.f0_hz = _plans._frequency("f0_hz", f0_hz)
        self.q0 = q0
        self.measured = list(measured or [])
        self.band_given = bool(band_hz)
        self.band_hz = tuple(band_hz) if band_hz else (self.freq_hz[0], self.freq_hz[-1])
        self.bar = dict(paper.BAR, **(bar or {}))
        self.cavity = dict(paper.CAVITY, **(cavity or {}))
        if method not in loaded_bar.METHODS:
            raise ValueError(f"`method` must be one of {loaded_bar.METHODS}, got {method!r}")
        self.method = method
        self.rtol = rtol
        self.drive_position = drive_position
        self.tolerance = (tuple(tolerance) if tolerance is not None
                          else (loaded_bar.MAX_REL_ERR_F, loaded_bar.MAX_REL_ERR_Q))

    def run(self):
        if self.method in ("ensemble", "pole-residue"):
            return self._run_predict_modes()
        w = 2 * np.pi * self.freq_hz
        rtol = self.rtol
        if rtol is None and self.method == "aaa":
            rtol = max(1e-6, 3 * estimate_noise(self.effective_mass))
        self.continued = continuation(w, self.effective_mass, method=self.method, rtol=rtol)
        loss = 0.0 if not self.q0 else beams.loss_factor_for_q(self.q0)
        bar = beams.Bar(**self.bar, loss_factor=loss)
        cb = beams.CavityBar(bar, **self.cavity).calibrate_hinge(self.f0_hz)
        self.cavity_bar = cb
        lo, hi = self.band_hz
        seeds = sorted({float(r["f_hz"]) for r in self.measured} | {self.f0_hz}
                       | set(np.linspace(lo, hi, 7)[1:-1].tolist()))
        seeds = [s for s in seeds if lo <= s <= hi]

        def mass(omega):
            return self.continued(omega)

        modes = cb.modes(mass, seeds_hz=seeds)
        modes = [r for r in modes if lo <= r.f_hz <= hi and r.q > 0.5]
        # de-duplicate
        uniq = []
        for r in sorted(modes, key=lambda r: r.f_hz):
            if all(abs(r.omega - u.omega) > 1e-6 * abs(u.omega) for u in uniq):
                uniq.append(r)
        predicted = resonance_dicts(uniq)
        if predicted:
            x = self.drive_position or 0.9 * self.bar["length"] / 2
            heights = []
            for r in predicted:
                om = 2 * np.pi * r["f_hz"]
                try:
                    u = cb.drive_response(np.array([om]), mass, x)
                    heights.append(float(np.abs(np.asarray(u).ravel()[0]) ** 2))
                except Exception:  # noqa: BLE001 - fall back to closeness to f0
                    heights.append(1.0 / (1.0 + abs(r["f_hz"] - self.f0_hz)))
            k = int(np.argmax(heights))
            for j, r in enumerate(predicted):
                r["kind"] = "bar-like" if j == k else "grain-like"
                r["response"] = heights[j]
        self.predicted = predicted
        self.table = match_modes(self.measured, predicted)
        try:
            i1 = float(cb.i1())
        except Exception:  # noqa: BLE001
            i1 = float("nan")
        return {"f0_hz": self.f0_hz, "q0": self.q0 or float("nan"),
                "hinge": float(getattr(cb, "hinge", float("nan"))), "i1": i1,
                "predicted": predicted, "measured": self.measured, "table": self.table,
                "continuation_poles_hz": [complex(p) / (2 * np.pi) for p in
                                          np.atleast_1d(self.continued.poles())]}

    def _run_predict_modes(self):
        """:func:`analysis.loaded_bar.predict_modes`: modes with expanded uncertainties
        (``f_hz_err``, ``q_err``, ``alpha_err``) and the modes it cannot resolve."""
        loss = 0.0 if not self.q0 else beams.loss_factor_for_q(self.q0)
        bar = beams.Bar(**self.bar, loss_factor=loss)
        cb = beams.CavityBar(bar, **self.cavity).calibrate_hinge(self.f0_hz)
        self.cavity_bar = cb
        band = self.band_hz if self.band_given else loaded_bar.default_band(self.f0_hz)
        pred = loaded_bar.predict_modes(cb, self.freq_hz, self.effective_mass, band_hz=band,
                                        f0_hz=self.f0_hz, method=self.method,
                                        drive_position=self.drive_position,
                                        min_weight=loaded_bar.MATCH_WEIGHT,
                                        tolerance=self.tolerance)
        self.continued = pred.model
        self.predicted = [m.as_dict() for m in pred.modes]
        self.table = match_modes(self.measured, self.predicted, pred.unresolved)
        return {"f0_hz": self.f0_hz, "q0": self.q0 or float("nan"),
                "hinge": float(getattr(cb, "hinge", float("nan"))), "i1": float(cb.i1()),
                "predicted": self.predicted, "measured": self.measured, "table": self.table,
                "unresolved": pred.unresolved, "window_hz": list(pred.window_hz),
                "continuation_poles_hz": [complex(p) / (2 * np.pi) for p in pred.model.poles()]}


def match_modes(measured, predicted, unresolved=()):
    """Pair measured and predicted modes (nearest in the complex plane, greedy); each
    unresolved mode goes to the row of an unpaired measured mode within 5 % in f_R (key
    ``"unresolved"``) or to a row of its own."""
    rows = []
    used = set()
    for m in sorted(measured, key=lambda r: r["f_hz"]):
        zm = complex(m["f_hz"], -m["alpha"] / (2 * np.pi))
        best, dist = None, np.inf
        for j, p in enumerate(predicted):
            if j in used:
                continue
            d = abs(zm - complex(p["f_hz"], -p["alpha"] / (2 * np.pi)))
            if d < dist:
                best, dist = j, d
        row = {"measured": m, "predicted": None}
        if best is not None and dist < 0.25 * m["f_hz"]:
            used.add(best)
            row["predicted"] = predicted[best]
        rows.append(row)
    for j, p in enumerate(predicted):
        if j not in used:
            rows.append({"measured": None, "predicted": p})
    for u in unresolved:
        free = [r for r in rows if r["measured"] and r["predicted"] is None
                and "unresolved" not in r and abs(r["measured"]["f_hz"] / u["f_hz"] - 1) < 0.05]
        if free:
            min(free, key=lambda r: abs(r["measured"]["f_hz"] - u["f_hz"]))["unresolved"] = u
        else:
            rows.append({"measured": None, "predicted": None, "unresolved": u})
    rows.sort(key=lambda r: (r["measured"] or r["predicted"] or r["unresolved"])["f_hz"])
    return rows


def format_table(table):
    """The measured-vs-predicted table as text."""
    lines = [f"{'measured f_R (Hz)':>18} {'Q':>8} {'alpha (1/s)':>12} | "
             f"{'predicted f_R (Hz)':>18} {'Q':>8} {'alpha (1/s)':>12} | kind"]
    lines.append("-" * len(lines[0]))

    def cell(r, unresolved=None):
        if r is None and unresolved is not None:
            u = unresolved
            return (f"{'unresolved':>10} ({u['f_hz']:.0f} ± {u['f_hz_err']:.0f} Hz, Q "
                    f"{u['q']:.1f} ± {u['q_err']:.1f})")[:40].ljust(40)
        if r is None:
            return f"{'—':>18} {'—':>8} {'—':>12}"
        if "f_hz_err" in r:   # predicted with uncertainties
            return (f"{r['f_hz']:10.1f} ± {r['f_hz_err']:5.1f} {r['q']:5.1f} ± "
                    f"{r['q_err']:4.1f} {r['alpha']:12.2f}")
        return f"{r['f_hz']:18.1f} {r['q']:8.1f} {r['alpha']:12.2f}"

    notes = []
    for row in table:
        u = row.get("unresolved")
        kind = (row["measured"] or row["predicted"] or u).get("kind", "")
        pk = (row["predicted"] or {}).get("kind")
        if row["measured"] and pk and pk != kind:
            kind = f"{kind} (pred. {pk})"
        lines.append(f"{cell(row['measured'])} | {cell(row['predicted'], u)} | {kind}")
        if u is not None:
            notes.append(f"  unresolved near {u['f_hz']:.0f} Hz: {u['reason']}")
    return "\n".join(lines + notes)


