"""Bar procedures (paper §`sec:resbar`): the frequency scan of the flex bar and its ring-down."""

import math

import numpy as np

from analysis.bar_scan import analyse_bar, resonance_dicts
from analysis.resonances import power
from analysis.ringdown import ringdown_fit
from shaker_daq import plans as _plans
from shaker_daq.engine import BAR_CHANNELS, Procedure, _acq_limits, phase_deg
from shaker_daq.settings import Settings
from shaker_daq.storage import Quantity

__all__ = ["BarScan", "RingDown"]


class BarScan(Procedure):
    """Frequency scan of the flex bar: a(ω), P ∝ |a|²/ω² (the dissipated power, Eq. `power`),
    half-power f_R and Q, every complex resonance ω_R = 2π f_R − iα (Eq. `Q2`) by continuation
    of 1/a + Muller (:func:`analysis.find_resonances`).

    Parameters
    ----------
    contents : {"empty", "fill", None}
        Operator action first (default None: the cavity as it is).

    Notes
    -----
    The benders are driven from generator channel 2, whose SYNC triggers the scope: a(ω) is
    referred to the drive's phase (or to its monitor's, a scope input "drive_bar", if one is
    cabled).
    """

    name = "BarScan"
    generator_channel = 2
    drive_channel = "drive_bar"
    channels = BAR_CHANNELS

    def quantities(self):
        return super().quantities() + [
            Quantity("accel_bar_abs", "f8", "m/s^2", "|a| under the cavity"),
            Quantity("power", "f8", "a.u.", "P = |a|²/ω² (dissipated power, arbitrary units)"),
            Quantity("phase", "f8", "deg", "phase of a relative to the bender drive"),
            Quantity("accel_ref", "c16", "m/s^2",
                     "a referred to the drive phase: accel_bar · |drive|/drive"),
        ]

    def nxdata(self):
        log = self.plan.kind == "log"  # flag the frequency axis as log (silx, NeXus)
        return [
            {"name": "power_plot", "signal": "power", "axes": "frequency", "log_x": log,
             "title": "bar power P ∝ |a|²/ω²"},
            {"name": "phase_plot", "signal": "phase", "axes": "frequency", "log_x": log,
             "title": "accelerometer phase relative to the drive"},
        ]

    def derive(self, v):
        a = complex(v["accel_bar"])  # Python complex: bit-identical on resume
        drive = complex(v.get("drive_bar", 0))
        ref = drive / abs(drive) if abs(drive) > 0 else 1.0
        v.update(accel_bar_abs=abs(a), power=float(power(v["frequency"], a)),
                 phase=phase_deg(a / ref),
                 accel_ref=complex(a / ref))
        return complex(a / ref)

    def finish(self, points):
        out = analyse_bar(points["frequency"], points["accel_ref"])
        out["n_points"] = len(points["frequency"])
        return out


class RingDown(BarScan):
    """Drive the bar at `frequency_hz` to steady state, let it ring down, fit the decay.

    After the steady-state point, the generator plays a burst of N cycles at `frequency_hz`
    (N/f at least the settle time: settle periods plus ring-up times Q/(πf)), fired by
    ``*TRG``; its SYNC rises at the burst's start and the scope's trigger is delayed by N/f,
    so the record is the free decay from the burst's end (its time axis starts there). It is
    fitted by :func:`analysis.ringdown_fit`; α and f are compared with α = π f/Q of the
    scan (`q_scan`; Eq. `Q2`: ω_R = 2π f_R − iα). Result keys: ``resonances`` (fit),
    ``alpha_scan`` (π f/Q), ``alpha_ratio``.

    Parameters
    ----------
    frequency_hz : float, optional
        Drive frequency (a resonance of a scan).
    scan : Plan, optional
        Instead of `frequency_hz`: run a :class:`BarScan` on this plan first, into the entry
        ``scan`` of the same file, and ring down its strongest resonance (its Q is `q_scan`).
    q_scan : float, optional
        The scan's Q at that resonance (for the comparison and the settle).
    duration_s : float, optional
        Record length; default 6 decay times π f/Q (or 0.5 s).
    n_modes : int
        Modes fitted.
    """

    name = "RingDown"

    def __init__(self, station, frequency_hz=None, *, q_scan=None, duration_s=None,
                 n_modes=1, scan=None, **kw):
        if (frequency_hz is None) == (scan is None):
            raise ValueError("give `frequency_hz` or `scan` (a plan whose strongest resonance "
                             "sets it), one of them.")
        if scan is not None and not isinstance(scan, _plans.Plan):
            raise ValueError(f"`scan` must be a shaker_daq.plans.Plan, got "
                             f"{type(scan).__name__}.")
        if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"`duration_s` must be positive, got {duration_s!r}.")
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) \
                or n_modes < 1:
            raise ValueError(f"`n_modes` must be an integer >= 1, got {n_modes!r}.")
        self.n_modes = int(n_modes)
        self.scan, self._duration_arg = scan, duration_s
        settings = kw.pop("settings", None) or Settings()
        if isinstance(settings, dict):
            settings = Settings.from_dict(settings)
        self._base_settings = settings
        # before the scan: its highest frequency stands in, for the sampling checks
        f = scan.bounds[1] if frequency_hz is None else frequency_hz
        self.ring = None
        super().__init__(station, _plans.ListPlan([f]), settings=self._tune(f, q_scan), **kw)
        if scan is not None:
            self.prelude = BarScan(station, scan, settings=settings, out=self.out,
                                   contents=self.contents, control=self.control,
                                   on_point=self.on_point, progress=self.progress,
                                   sample=kw.get("sample"),
                                   overwrite=self.overwrite)
            self.prelude.entry = "scan"
            self.contents = None  # the scan did the operator's action
            self.frequency_hz = None

    def _tune(self, frequency_hz, q_scan):
        """Set the drive frequency and Q; return the settings derived for them."""
        f = _plans._frequency("frequency_hz", frequency_hz)
        if q_scan is not None and not (math.isfinite(q_scan) and q_scan > 0):
            raise ValueError(f"`q_scan` must be a positive number, got {q_scan!r}.")
        self.frequency_hz, self.q_scan = f, q_scan
        duration = self._duration_arg
        self.duration_s = float(duration if duration is not None
                                else 6.0 * q_scan / (math.pi * f) if q_scan else 0.5)
        settings = self._base_settings
        if settings.q_hint is None and q_scan:
            settings = settings.replace(q_hint=float(q_scan))
        if settings.sample_rate_hz is None:
            settings = settings.replace(sample_rate_hz=float(min(max(8 * f, 25600.0), 204800.0)))
        return settings

    def take_prelude(self, result):
        found = result.results.get("resonances") or []
        if not found:
            lo, hi = self.scan.bounds
            raise ValueError(f"the scan found no resonance in {lo:g}–{hi:g} Hz; give "
                             "`frequency_hz`.")
        best = max(found, key=lambda r: r.get("peak_power", 0))
        self.settings = self._tune(best["f_hz"], best["q"])
        self.plan = _plans.ListPlan([self.frequency_hz])
        self._check_sampling()

    def extra_settings(self):
        return {"frequency_hz": self.frequency_hz, "q_scan": self.q_scan,
                "duration_s": self.duration_s if self.frequency_hz else self._duration_arg,
                "n_modes": self.n_modes,
                "scan": None if self.scan is None else self.scan.to_dict()}

    def _loop(self, gen, acq, runfile, bar):
        super()._loop(gen, acq, runfile, bar)
        # steady state reached at the plan's single point: now the free decay
        self.control.checkpoint()
        fs, f = self.sample_rate_hz, self.frequency_hz
        n = int(min(max(256, round(self.duration_s * fs)), _acq_limits()[1][1]))
        acq.record_length = n
        self._length = n
        cycles = int(math.ceil(self._settle_time(f) * f))
        out = gen.channel(self.generator_channel)
        out.configure_burst(cycles, mode="TRIGGERED", trigger="BUS")
        end = cycles / f
        acq.trigger_delay = end
        try:
            acq.arm()
            gen.trigger()  # the burst starts, SYNC rises; the record starts at its end
            rec = acq.fetch(["accel_bar"])
        finally:
            acq.trigger_delay = 0.0
            out.burst_enabled = False
        gen.check_errors()
        acq.check_errors()
        self.ring = (np.asarray(rec.t, float) - end, np.asarray(rec.data["accel_bar"], float))

    def _extra_result(self):
        return {"ring": self.ring} if self.ring is not None else {}

    def _write_extra(self, runfile):
        if self.ring is None:
            return
        t, x = self.ring
        runfile.add_nxdata("ringdown_plot", {
            "time": (t, "s", "time after the burst's end"),
            "accel_bar": (x, "m/s^2", "bar acceleration (free decay)")},
            signal="accel_bar", axes="time", title="ring-down", default=True)

    def finish(self, points):
        t, x = self.ring
        res = ringdown_fit(t, x, n_modes=self.n_modes)
        out = {"resonances": resonance_dicts(res)}
        if res:
            best = min(res, key=lambda r: abs(r.f_hz - self.frequency_hz))
            out["alpha"] = float(best.alpha)
            out["f_hz"] = float(best.f_hz)
            out["q"] = float(best.q)
            if self.q_scan:
                a_scan = math.pi * self.frequency_hz / self.q_scan
                out["alpha_scan"] = a_scan
                out["alpha_ratio"] = float(best.alpha / a_scan)
        return out


