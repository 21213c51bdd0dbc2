"""The glove-box campaign (§`sec:granmdehum`): cup and bar in a box whose humidity is set by
salt-saturated solutions and a desiccant, measured epoch after epoch for ≈ 120 h.

At each epoch of its schedule, :class:`GloveBoxCampaign` reads the hygrometer, sweeps the cup
(M̃, Eq. `def`), scans the bar and rings down its bar-like mode, predicts the bar's complex
modes from the epoch's M̃ (Appendices A and B, :class:`~shaker_daq.prediction.Prediction`),
finds the resonances of M̃ (f_g and weaker ones, :func:`analysis.campaign.mass_resonances`)
and classifies every mode as bar-like or grain-like. At a salt swap the operator is asked
(``station.act("swap:<source>")``) to put the next solution in; the virtual glove box follows
the schedule by itself.

Everything goes into one NeXus file, rewritten atomically after each epoch (a temporary file
renamed over the old one), so a kill at any moment leaves the previous epoch's file; ``resume``
reopens the station from it, jumps the virtual clock to the next epoch and continues, giving a
file equal to an uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from threadpoolctl import threadpool_limits

from analysis import paper
from analysis.campaign import bar_like, mass_resonances
from analysis.salts import PAPER_DURATION_H, PAPER_SCHEDULE_H, SALTS
from instruments import Hygrometer, InfiniiVisionScope, Multimeter, SignalGenerator
from shaker_daq.bar import BarScan, RingDown
from shaker_daq.control import Aborted, RunControl
from shaker_daq.cup import CupSweep, EmptyCupCalibration
from shaker_daq.engine import Result
from shaker_daq.plans import AdaptivePlan, LinearPlan, plan_from_dict
from shaker_daq.prediction import Prediction
from shaker_daq.settings import Settings
from shaker_daq.station import Station

__all__ = ["CampaignPlan", "GloveBoxCampaign", "paper_plan", "load_plan", "read_campaign",
           "resume_campaign", "is_campaign_file", "PROCEDURE"]

PROCEDURE = "GloveBoxCampaign"
HOUR = 3600.0
#: Each epoch's cup and bar data: signal name, units, long name (NXdata against frequency).
EPOCH_SIGNALS = {"cup": ("effective_mass", "kg", "M̃ = M₁ + iM₂ of the grains"),
                 "bar": ("accel_ref", "m/s^2", "bar acceleration referred to the drive's phase")}
#: Hygrometer log interval while waiting between epochs, s.
LOG_INTERVAL_S = 1800.0
#: Epochs of the paper's campaign (h): every 5 h, and 1.5 h / 5 h after each swap.
PAPER_EPOCHS_H = (3.0, 8.0, 11.0, 16.0, 22.0, 28.0, 34.0, 39.0, 42.0, 45.0, 51.0, 58.0, 65.0,
                  72.0, 79.0, 82.0, 85.0, 90.0, 96.0, 104.0, 107.0, 110.0, 115.0, 120.0, 124.0)


@dataclass
class CampaignPlan:
    """The schedule of sources and the epochs at which everything is measured (hours)."""

    schedule_h: list
    epochs_h: list
    name: str = "custom"
    # 80 cup points (94 Hz apart): the prediction (`Prediction`'s default) resolves the
    # bar-like mode within 0.5 % / 10 % at every epoch of the paper run; at 36-40 points it
    # reports it unresolved at 3 of 7 epochs
    cup: dict = field(default_factory=lambda: {"kind": "lin", "start_hz": 500.0,
                                               "stop_hz": 8000.0, "points": 80})
    bar: dict = field(default_factory=lambda: {"kind": "adaptive", "start_hz": 1500.0,
                                               "stop_hz": 5500.0, "coarse_points": 81})

    def __post_init__(self):
        self.schedule_h = [(float(t), str(s)) for t, s in self.schedule_h]
        self.epochs_h = [float(t) for t in self.epochs_h]
        if not self.schedule_h or self.schedule_h[0][0] != 0:
            raise ValueError("the schedule must start at hour 0.")
        times = [t for t, _ in self.schedule_h]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError(f"schedule hours must increase, got {times}.")
        for _, src in self.schedule_h:
            if src != "desiccant" and src not in SALTS:
                raise ValueError(f"unknown source {src!r}: use 'desiccant' or one of {SALTS}.")
        if not self.epochs_h:
            raise ValueError("no epochs.")
        if any(not math.isfinite(t) or t <= 0 for t in self.epochs_h) or \
                any(b <= a for a, b in zip(self.epochs_h, self.epochs_h[1:], strict=False)):
            raise ValueError(f"epoch hours must be positive and increase, got {self.epochs_h}.")
        for name in ("cup", "bar"):
            plan_from_dict(getattr(self, name))  # validates

    def to_dict(self):
        return {"name": self.name, "schedule_h": [list(s) for s in self.schedule_h],
                "epochs_h": list(self.epochs_h), "cup": dict(self.cup), "bar": dict(self.bar)}

    @classmethod
    def from_dict(cls, d):
        return cls(d["schedule_h"], d["epochs_h"], d.get("name", "custom"),
                   dict(d["cup"]), dict(d["bar"]))

    def glovebox(self):
        """The virtual glove box's parameters for this schedule (``open_rig(glovebox=...)``)."""
        return {"schedule_h": [list(s) for s in self.schedule_h],
                "duration_h": max(PAPER_DURATION_H, self.epochs_h[-1] + 1.0)}

    def source_at(self, hour):
        return [s for t, s in self.schedule_h if t <= hour][-1]


def paper_plan(epochs_h=PAPER_EPOCHS_H, **kw):
    """The paper's sequence (:data:`analysis.salts.PAPER_SCHEDULE_H`) at `epochs_h`."""
    return CampaignPlan(list(PAPER_SCHEDULE_H), list(epochs_h), name="paper", **kw)


def load_plan(path):
    """A campaign plan from TOML: ``schedule = [[0, "desiccant"], [6, "K2CO3"], ...]``,
    ``epochs = [3, 8, ...]`` (hours), optional ``[cup]`` / ``[bar]`` plan tables."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"cannot read the schedule {path}: {exc}") from None
    for key in ("schedule", "epochs"):
        if key not in data:
            raise ValueError(f"{path}: missing `{key}`.")
    kw = {k: data[k] for k in ("cup", "bar") if k in data}
    return CampaignPlan(data["schedule"], data["epochs"], name=Path(path).stem, **kw)


class GloveBoxCampaign:
    """The campaign: epochs of hygrometer, cup sweep, bar scan, ring-down, prediction.

    Parameters
    ----------
    station : Station
        The rig; on the virtual rig open it with ``glovebox=plan.glovebox()``. Its addresses
        ``dmm_humidity`` and ``dmm_temperature`` are the hygrometer's DMMs (skipped if absent).
    plan : CampaignPlan
    out : str or Path
        The campaign's NeXus file.
    calibration : dict, optional
        ``cup_mass`` (kg), ``f0_hz``, ``q0`` of the empty cup and bar; measured first if not
        given (the operator empties, then fills, both cavities).
    settings : Settings, optional
        Acquisition settings of every sweep.
    control : RunControl, optional
    on_epoch : callable, optional
        ``on_epoch(index, record)`` after each stored epoch.
    progress : bool
        Print one line per epoch.
    """

    name = PROCEDURE

    def __init__(self, station, plan, *, out, calibration=None, settings=None, control=None,
                 on_epoch=None, progress=False):
        if not isinstance(plan, CampaignPlan):
            raise ValueError(f"`plan` must be a CampaignPlan, got {type(plan).__name__}.")
        if out is None:
            raise ValueError("`out` is required: a campaign is one file.")
        self.station, self.plan, self.out = station, plan, Path(out)
        self.settings = settings if settings is not None else Settings()
        self.settings.validate()
        self.calibration = dict(calibration) if calibration else None
        if self.calibration is not None:
            for k in ("cup_mass", "f0_hz", "q0"):
                v = self.calibration.get(k)
                if v is None or not (math.isfinite(v) and v > 0):
                    raise ValueError(f"`calibration[{k!r}]` must be a positive number, got {v!r}.")
        self.control = control or RunControl()
        self.on_epoch = on_epoch
        self.progress = progress
        self.epochs: list[dict] = []
        self.log: list[tuple] = []  # (hour, humidity, °C) of the hygrometer between epochs
        self.status, self.message = "running", ""

    # ---- the run -------------------------------------------------------------------------
    def run(self):
        """Run (or continue) every epoch; returns a :class:`~shaker_daq.engine.Result`."""
        t_wall = time.time()
        # small least-squares per point: BLAS threads only contend (4 epochs: 27 s → 7.5 s CPU)
        with threadpool_limits(1):
            return self._run(t_wall)

    def _run(self, t_wall):
        try:
            self._write()
            if self.calibration is None:
                self.calibration = self._calibrate()
                self._write()
            hyg = self._hygrometer()
            for k in range(len(self.epochs), len(self.plan.epochs_h)):
                self.control.checkpoint()
                self.epochs.append(self._epoch(k, hyg))
                self._write()
                if self.on_epoch is not None:
                    self.on_epoch(k, self.epochs[-1])
            self.status, self.message = "complete", ""
        except Aborted as exc:
            self.status, self.message = "aborted", str(exc)
        except Exception as exc:  # noqa: BLE001 - keep every finished epoch, say why
            self.status, self.message = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            self._write()
        return Result(PROCEDURE, self.status, self.message, str(self.out),
                      {"epochs": self.epochs}, {"calibration": self.calibration,
                                                "epochs": [_summary(e) for e in self.epochs]},
                      wall_time_s=time.time() - t_wall)

    def _calibrate(self):
        st = self.station
        cal = EmptyCupCalibration(st, LinearPlan(500.0, 8000.0, 12), contents="empty",
                                  settings=self.settings).run().raise_for_status()
        # the calibration has just emptied the cup and the bar's cavity: no second prompt
        bar0 = BarScan(st, AdaptivePlan(2900.0, 3150.0), contents=None,
                       sample={"name": "empty cup and cavity", "mass": 0.0},
                       settings=Settings(q_hint=1000.0)).run().raise_for_status()
        mode = min(bar0.results["resonances"], key=lambda r: abs(r["f_hz"] - paper.BAR_F0_HZ))
        st.act("fill")
        # end_s: where the clock stands after the calibration (a resume continues from it)
        return {"cup_mass": cal.results["cup_mass"], "f0_hz": mode["f_hz"], "q0": mode["q"],
                "end_s": float(st.clock.time())}

    def _hygrometer(self):
        a = self.station.addresses
        if "dmm_humidity" not in a or "dmm_temperature" not in a:
            return None
        hyg = Hygrometer(Multimeter(self.station.resource_manager, a["dmm_humidity"]),
                         Multimeter(self.station.resource_manager, a["dmm_temperature"]),
                         self.station.transmitter)
        hyg.configure()
        return hyg

    def _epoch(self, k, hyg):
        st, plan, cal = self.station, self.plan, self.calibration
        hour = plan.epochs_h[k]
        previous = plan.source_at(plan.epochs_h[k - 1]) if k else plan.schedule_h[0][1]
        for t, src in plan.schedule_h:
            if (plan.epochs_h[k - 1] if k else 0.0) < t <= hour and src != previous:
                self._wait(t * HOUR, hyg)
                st.act(f"swap:{src}")
                previous = src
        self._wait(hour * HOUR, hyg)
        self._reset_instruments()
        rec = {"index": k, "hour": hour, "source": plan.source_at(hour),
               "start_s": st.clock.time()}
        rec["humidity"], rec["temperature_c"] = hyg.read() if hyg else (math.nan, math.nan)
        cup = CupSweep(st, plan_from_dict(plan.cup), cup_mass=cal["cup_mass"], contents=None,
                       settings=self.settings).run().raise_for_status()
        f, m = np.asarray(cup.points["frequency"]), np.asarray(cup.points["effective_mass"])
        rec["cup"] = {"frequency": f, "effective_mass": m}
        rec["mass_resonances"] = mass_resonances(f, m)
        bar = BarScan(st, plan_from_dict(plan.bar), contents=None,
                      settings=self.settings).run().raise_for_status()
        rec["bar"] = {"frequency": np.asarray(bar.points["frequency"]),
                      "accel_ref": np.asarray(bar.points["accel_ref"])}
        rec["measured"] = list(bar.results.get("resonances", []))
        main = bar_like(rec["measured"])
        rec["ringdown"] = {}
        if main is not None:
            rd = RingDown(st, main["f_hz"], q_scan=main["q"], contents=None,
                          settings=self.settings).run()
            if rd.ok:
                rec["ringdown"] = {k2: rd.results[k2] for k2 in ("alpha", "f_hz", "q")
                                   if k2 in rd.results}
        pr = Prediction(f, m, cal["f0_hz"], q0=cal["q0"], measured=rec["measured"],
                        band_hz=(plan.bar["start_hz"], plan.bar["stop_hz"])).run()
        rec["predicted"] = pr["predicted"]
        rec["unresolved"] = pr["unresolved"]
        rec["end_s"] = st.clock.time()
        if self.progress:
            print(_line(rec), flush=True)
        return rec

    def _wait(self, until_s, hyg):
        """Wait until `until_s`, logging the hygrometer every `LOG_INTERVAL_S`."""
        clock = self.station.clock
        while clock.time() < until_s - 1e-9:
            self.control.checkpoint()
            clock.sleep(min(LOG_INTERVAL_S, until_s - clock.time()))
            if hyg is not None:
                now = clock.time()  # the reading's time: its start (resume keeps ≤ an epoch)
                h, t = hyg.read()
                self.log.append((now / HOUR, h, t))

    def _reset_instruments(self):
        """*RST the generator and the scope: every epoch starts from the same state (input
        ranges included), and so a resumed campaign from the state of an uninterrupted one."""
        a, rm = self.station.addresses, self.station.resource_manager
        sensors = getattr(self.station, "sensors", None)
        for inst in (SignalGenerator(rm, a["generator"]),
                     InfiniiVisionScope(rm, a["scope"], sensors=sensors)):
            with inst:
                inst.reset()
                inst.check_errors()

    # ---- the file --------------------------------------------------------------------------
    def _write(self):
        """Write the whole campaign to a temporary file and rename it over `out` (atomic)."""
        tmp = self.out.with_name(self.out.name + ".tmp")
        with h5py.File(tmp, "w") as h5:
            h5.attrs["default"] = "entry"
            e = h5.create_group("entry")
            e.attrs.update(NX_class="NXentry", default="glove_box", procedure=PROCEDURE,
                           status=self.status, message=self.message)
            e.attrs["plan"] = json.dumps(self.plan.to_dict())
            e.attrs["settings"] = json.dumps(self.settings.to_dict())
            e.attrs["station"] = json.dumps(self.station.info, default=str)
            e.attrs["calibration"] = json.dumps(self.calibration)
            epochs = e.create_group("epochs")
            epochs.attrs["NX_class"] = "NXcollection"
            for rec in self.epochs:
                g = epochs.create_group(f"epoch_{rec['index']:03d}")
                for part, (signal, units, long) in EPOCH_SIGNALS.items():
                    sub = g.create_group(part)   # each epoch's sweep opens as a plot in silx
                    sub.attrs.update(NX_class="NXdata", signal=signal, axes="frequency")
                    f = sub.create_dataset("frequency", data=rec[part]["frequency"])
                    f.attrs.update(units="Hz", long_name="frequency")
                    ds = sub.create_dataset(signal, data=rec[part][signal])
                    ds.attrs.update(units=units, long_name=long)
                g.attrs["record"] = json.dumps({k: v for k, v in rec.items()
                                                if k not in ("cup", "bar")})
            if self.epochs:
                _series(e, self.epochs)
            hl = e.create_group("humidity_log")
            hl.attrs.update(NX_class="NXdata", signal="humidity", axes="time")
            arr = np.asarray(self.log, float).reshape(-1, 3)
            for i, (n, unit, long) in enumerate((("time", "h", "elapsed time"),
                                                 ("humidity", "1", "relative humidity"),
                                                 ("temperature", "degC", "temperature"))):
                ds = hl.create_dataset(n, data=arr[:, i])
                ds.attrs.update(units=unit, long_name=long)
        os.replace(tmp, self.out)


def _series(entry, epochs):
    """NXdata groups of the time series (the default plot: Fig. `glove_box`)."""
    s = [_summary(r) for r in epochs]
    t = np.array([x["hour"] for x in s])
    cols = {
        "humidity": ("%", "relative humidity in the box", [100 * x["humidity"] for x in s]),
        "f_bar_like": ("Hz", "measured bar-like Re f_R", [x["f_bar_like"] for x in s]),
        "f_bar_like_predicted": ("Hz", "predicted bar-like Re f_R",
                                 [x["f_bar_like_predicted"] for x in s]),
        "f_g": ("Hz", "main resonance of M̃", [x["f_g"] for x in s]),
        "width_g": ("Hz", "its width |Im f_g|", [x["width_g"] for x in s]),
    }
    for name, sig, aux in (("glove_box", "f_bar_like", ["f_bar_like_predicted", "f_g"]),
                           ("decay_rate", "alpha_bar_like", ["alpha_bar_like_predicted",
                                                             "alpha_g"])):
        g = entry.create_group(name)
        g.attrs.update(NX_class="NXdata", signal=sig, axes="time",
                       auxiliary_signals=np.array(aux, dtype=h5py.string_dtype()))
        ds = g.create_dataset("time", data=t)
        ds.attrs.update(units="h", long_name="elapsed time")
        if name == "glove_box":
            data = cols
        else:
            data = {"alpha_bar_like": ("1/s", "measured bar-like α", [x["alpha_bar_like"]
                                                                      for x in s]),
                    "alpha_bar_like_predicted": ("1/s", "predicted bar-like α",
                                                 [x["alpha_bar_like_predicted"] for x in s]),
                    "alpha_g": ("1/s", "α of f_g", [x["alpha_g"] for x in s])}
        for n, (unit, long, vals) in data.items():
            ds = g.create_dataset(n, data=np.asarray(vals, float))
            ds.attrs.update(units=unit, long_name=long)


def _summary(rec):
    """The per-epoch numbers `analyze` prints: humidity, f_g and its width, bar-like modes."""
    nan = math.nan
    mr = rec.get("mass_resonances") or []
    main = mr[0] if mr else {}
    meas, pred = bar_like(rec.get("measured", [])) or {}, bar_like(rec.get("predicted", [])) or {}
    return {"index": rec["index"], "hour": rec["hour"], "source": rec["source"],
            "humidity": rec.get("humidity", nan), "temperature_c": rec.get("temperature_c", nan),
            "f_g": main.get("f_hz", nan), "width_g": main.get("width_hz", nan),
            "q_g": main.get("q", nan), "alpha_g": main.get("alpha", nan),
            "f_bar_like": meas.get("f_hz", nan), "alpha_bar_like": meas.get("alpha", nan),
            "f_bar_like_predicted": pred.get("f_hz", nan),
            "alpha_bar_like_predicted": pred.get("alpha", nan),
            "alpha_ringdown": rec.get("ringdown", {}).get("alpha", nan)}


def _line(rec):
    s = _summary(rec)
    return (f"  t = {s['hour']:6.1f} h  H = {100 * s['humidity']:5.1f} %  f_g = {s['f_g']:6.0f}"
            f" ± {s['width_g']:5.0f} Hz  bar-like: measured {s['f_bar_like']:6.1f} Hz "
            f"α {s['alpha_bar_like']:7.1f}, predicted {s['f_bar_like_predicted']:6.1f} Hz "
            f"α {s['alpha_bar_like_predicted']:7.1f} 1/s")


# ---- reading and resuming ---------------------------------------------------------------
def is_campaign_file(path):
    """True if `path` is a campaign file."""
    try:
        with h5py.File(path, "r") as h5:
            return h5["entry"].attrs.get("procedure") == PROCEDURE
    except (OSError, KeyError):
        return False


def read_campaign(path):
    """The campaign file as a dict: ``status``, ``plan``, ``calibration``, ``station``,
    ``epochs`` (full records with ``cup``/``bar`` arrays), ``summary`` (per-epoch numbers)."""
    with h5py.File(path, "r") as h5:
        e = h5["entry"]
        out = {"status": e.attrs["status"], "message": e.attrs["message"],
               "plan": json.loads(e.attrs["plan"]), "settings": json.loads(e.attrs["settings"]),
               "station": json.loads(e.attrs["station"]),
               "calibration": json.loads(e.attrs["calibration"]), "epochs": []}
        for name in sorted(e["epochs"]):
            g = e["epochs"][name]
            rec = json.loads(g.attrs["record"])
            rec["cup"] = {n: g["cup"][n][()] for n in g["cup"]}
            rec["bar"] = {n: g["bar"][n][()] for n in g["bar"]}
            out["epochs"].append(rec)
        hl = e.get("humidity_log")
        out["humidity_log"] = None if hl is None else {
            "hour": hl["time"][()], "humidity": hl["humidity"][()],
            "temperature_c": hl["temperature"][()]}
    out["summary"] = [_summary(r) for r in out["epochs"]]
    return out


def resume_campaign(path, station=None, *, progress=False, control=None, operator=None):
    """Continue an interrupted campaign from its first missing epoch (a real rig reopened at
    its stored addresses, DMMs included, with `operator` to prompt the salt swaps)."""
    data = read_campaign(path)
    plan = CampaignPlan.from_dict(data["plan"])
    own = station is None
    if own:
        station = Station.from_info(data["station"], operator)
    camp = GloveBoxCampaign(station, plan, out=path, calibration=data["calibration"],
                            settings=Settings.from_dict(data["settings"]), control=control,
                            progress=progress)
    camp.epochs = data["epochs"]
    log = data["humidity_log"]
    if log is not None and camp.epochs:  # the log up to the last finished epoch
        keep = log["hour"] <= camp.epochs[-1]["hour"] + 1e-9
        camp.log = [tuple(map(float, r)) for r in zip(log["hour"][keep], log["humidity"][keep],
                                                       log["temperature_c"][keep], strict=True)]
    if data["status"] == "complete":
        camp.status = "complete"
        return Result(PROCEDURE, "complete", "", str(path), {"epochs": camp.epochs},
                      {"calibration": camp.calibration,
                       "epochs": [_summary(e) for e in camp.epochs]})
    # the clock continues where the last finished epoch (or the calibration) ended
    done_s = camp.epochs[-1]["end_s"] if camp.epochs else \
        (camp.calibration or {}).get("end_s", 0.0)
    station.clock.sleep(max(0.0, done_s - station.clock.time()))
    try:
        return camp.run()
    finally:
        if own:
            station.close()
