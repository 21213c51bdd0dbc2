"""Cup procedures (paper §`sec:expproc`): the empty-cup calibration M_c and the cup sweep
F, a_A, a_B, a = (a_A + a_B)/2, M̃ = F/a − M_c (Eq. `def`)."""

import math

import numpy as np

from analysis.phasors import effective_mass
from shaker_daq import plans as _plans
from shaker_daq.engine import CUP_CHANNELS, Procedure, phase_deg
from shaker_daq.storage import Quantity

__all__ = ["EmptyCupCalibration", "CupSweep", "CupProcedure"]


class CupProcedure(Procedure):
    """Base of the cup procedures: M̃ = F/a − M_c at every point (Eq. `def`)."""

    generator_channel = 1
    channels = CUP_CHANNELS

    def __init__(self, station, plan, *, cup_mass=0.0, **kw):
        cm = float(cup_mass)
        if not math.isfinite(cm) or cm < 0:
            raise ValueError(f"`cup_mass` must be a finite mass >= 0 kg, got {cup_mass!r}.")
        self.cup_mass = cm
        super().__init__(station, plan, **kw)

    def extra_settings(self):
        return {"cup_mass": self.cup_mass}

    def quantities(self):
        q = super().quantities()
        q += [
            Quantity("accel", "c16", "m/s^2", "mean cup acceleration a = (a_A + a_B)/2"),
            Quantity("mass_total", "c16", "kg", "F/a = M̃ + M_c"),
            Quantity("effective_mass", "c16", "kg", "M̃ = F/a − M_c"),
            Quantity("M1", "f8", "kg", "M_1 = Re M̃"),
            Quantity("M2", "f8", "kg", "M_2 = Im M̃"),
            Quantity("force_abs", "f8", "N", "|F|"),
            Quantity("force_phase", "f8", "deg", "phase of F relative to the drive"),
            Quantity("accel_abs", "f8", "m/s^2", "|a|"),
            Quantity("accel_phase", "f8", "deg", "phase of a relative to the drive"),
            Quantity("accel_a_abs", "f8", "m/s^2", "|a_A|"),
            Quantity("accel_b_abs", "f8", "m/s^2", "|a_B|"),
        ]
        return q

    def nxdata(self):
        log = self.plan.kind == "log"
        return [
            {"name": "effective_mass_plot", "signal": "M1", "auxiliary_signals": ["M2"],
             "axes": "frequency", "log_x": log, "title": "M̃ = M1 + i M2 (Eq. def)"},
            {"name": "force_plot", "signal": "force_abs", "axes": "frequency", "log_x": log,
             "title": "|F|"},
            {"name": "accel_plot", "signal": "accel_abs", "auxiliary_signals":
             ["accel_a_abs", "accel_b_abs"], "axes": "frequency", "log_x": log,
             "title": "|a| (mean and each accelerometer)"},
        ]

    def derive(self, v):
        # every input as a Python complex first, so that values re-derived from a file (numpy
        # scalars) are bit-identical to the live ones (resume)
        force, aa, ab = complex(v["force"]), complex(v["accel_a"]), complex(v["accel_b"])
        drive = complex(v.get("drive", 0))
        a = 0.5 * (aa + ab)
        ref = drive / abs(drive) if abs(drive) > 0 else 1.0
        if a != 0:
            mt = complex(effective_mass(force, [aa, ab]))
            m = complex(effective_mass(force, [aa, ab], cup_mass=self.cup_mass))
        else:
            mt = m = complex("nan")
        v.update(accel=a, mass_total=mt, effective_mass=m, M1=m.real, M2=m.imag,
                 force_abs=abs(force), force_phase=phase_deg(force / ref),
                 accel_abs=abs(a), accel_phase=phase_deg(a / ref),
                 accel_a_abs=abs(aa), accel_b_abs=abs(ab))
        return complex(m) * v["frequency"]  # the plan sees P = |M̃|²


class EmptyCupCalibration(CupProcedure):
    """Empty-cup sweep: M_c = mean of Re(F/a) (frequency independent, paper §`sec:expproc`).

    The two accelerometers are averaged, which cancels the cup's ~6 kHz wobble. Result keys:
    ``cup_mass`` (kg), ``cup_mass_std`` (kg), ``cup_mass_imag`` (kg, should be ≈ 0).
    """

    name = "EmptyCupCalibration"
    default_contents = "empty"

    def __init__(self, station, plan, **kw):
        kw.setdefault("cup_mass", 0.0)
        super().__init__(station, plan, **kw)

    def finish(self, points):
        mt = np.asarray(points["mass_total"])
        good = np.isfinite(mt)
        return {"cup_mass": float(np.mean(mt[good].real)),
                "cup_mass_std": float(np.std(mt[good].real)),
                "cup_mass_imag": float(np.mean(mt[good].imag)),
                "units": "kg"}


class CupSweep(CupProcedure):
    """Cup sweep of a medium: F, a_A, a_B, a, M̃ = F/a − M_c (paper Eq. `def`).

    Results: the low-frequency limit of M₁ (the static mass), the main resonance of M̃ (peak of
    |M̃|, f_g) and ωM₂ ≥ 0 (passivity) as a fraction of points.

    Parameters
    ----------
    cup_mass : float, optional
        M_c in kg (default 0: F/a is stored as M̃).
    calibration : Plan, optional
        Instead of `cup_mass`: run an :class:`EmptyCupCalibration` on this plan first, into
        the entry ``calibration`` of the same file (one run, one file), and use its M_c.
    """

    name = "CupSweep"
    default_contents = "fill"

    def __init__(self, station, plan, *, cup_mass=None, calibration=None, **kw):
        if calibration is not None and cup_mass is not None:
            raise ValueError("give `cup_mass` or `calibration` (a plan for the empty-cup "
                             "calibration), not both.")
        if calibration is not None and not isinstance(calibration, _plans.Plan):
            raise ValueError(f"`calibration` must be a shaker_daq.plans.Plan, got "
                             f"{type(calibration).__name__}.")
        super().__init__(station, plan, cup_mass=0.0 if cup_mass is None else cup_mass, **kw)
        self.calibration = calibration
        if calibration is not None:
            self.prelude = EmptyCupCalibration(
                station, calibration, settings=self.settings, out=self.out,
                control=self.control, on_point=self.on_point, progress=self.progress,
                overwrite=self.overwrite)
            self.prelude.entry = "calibration"

    def extra_settings(self):
        cal = None if self.calibration is None else self.calibration.to_dict()
        return {"cup_mass": self.cup_mass, "calibration": cal}

    def take_prelude(self, result):
        self.cup_mass = float(result.results["cup_mass"])

    def finish(self, points):
        f = np.asarray(points["frequency"])
        m = np.asarray(points["effective_mass"])
        o = np.argsort(f)
        f, m = f[o], m[o]
        k = int(np.argmax(np.abs(m)))
        return {"cup_mass": self.cup_mass,
                "low_frequency_mass": float(m[0].real),
                "low_frequency_hz": float(f[0]),
                "peak_hz": float(f[k]),
                "peak_abs_mass": float(abs(m[k])),
                "passive_fraction": float(np.mean(m.imag >= -1e-3 * np.abs(m)))}


