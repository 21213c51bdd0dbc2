"""Resume: continue an incomplete run file at whichever stage was interrupted.

A run file holds one entry per stage (:mod:`shaker_daq.storage`): e.g. the empty-cup
calibration in ``/calibration``, then the sweep in ``/entry``. Resume continues the first
incomplete stage from its first missing point, then runs the stages that follow (built from
what the first stage stored of them), with the same plans and settings.
"""

import h5py

from shaker_daq import plans as _plans
from shaker_daq.bar import BarScan, RingDown
from shaker_daq.cup import CupProcedure, CupSweep, EmptyCupCalibration
from shaker_daq.engine import Result
from shaker_daq.settings import Settings
from shaker_daq.station import Station
from shaker_daq.storage import read_run, run_stages

__all__ = ["resume", "build", "PROCEDURES", "LIMITS"]

#: Procedures a file can name, by their stored name.
PROCEDURES = {cls.name: cls for cls in (EmptyCupCalibration, CupSweep, BarScan, RingDown)}
#: Settings a resume may change: the safety limits.
LIMITS = ("max_accel", "max_drive_vpp")


def build(station, spec, *, out=None, control=None, on_point=None, progress=False):
    """The procedure a stored `spec` describes (:meth:`Procedure.spec`), writing to `out`
    (an existing file: the procedure then appends its entry or resumes it)."""
    if spec["procedure"] not in PROCEDURES:
        raise ValueError(f"cannot resume procedure {spec['procedure']!r}.")
    cls = PROCEDURES[spec["procedure"]]
    extra = spec.get("extra") or {}
    kw = dict(settings=Settings.from_dict(spec["settings"]), contents=spec.get("contents"),
              control=control, on_point=on_point, progress=progress,
              sample=spec.get("sample"), title=spec.get("title"))
    plan = _plans.plan_from_dict(spec["plan"])
    if cls is RingDown:
        scan = extra.get("scan") if extra.get("frequency_hz") is None else None
        proc = cls(station, extra.get("frequency_hz"), q_scan=extra.get("q_scan"),
                   duration_s=extra.get("duration_s"), n_modes=extra.get("n_modes", 1),
                   scan=None if scan is None else _plans.plan_from_dict(scan), **kw)
    elif cls is CupSweep and extra.get("calibration"):
        proc = cls(station, plan, calibration=_plans.plan_from_dict(extra["calibration"]), **kw)
        proc.cup_mass = float(extra.get("cup_mass", 0.0))
    elif issubclass(cls, CupProcedure):
        proc = cls(station, plan, cup_mass=extra.get("cup_mass", 0.0), **kw)
    else:
        proc = cls(station, plan, **kw)
    proc.entry = spec.get("entry", "entry")
    for p in (proc, proc.prelude):
        if p is not None:
            p.out = None if out is None else str(out)
    return proc


def _spec_of(data):
    """The spec of a stage from its entry read back (:class:`RunData`)."""
    settings = dict(data.settings)
    extra = settings.pop("extra", {})
    contents = settings.pop("contents", None)
    for key in ("sample_rate_hz_used", "channels"):
        settings.pop(key, None)
    return {"entry": data.entry, "procedure": data.procedure, "plan": data.plan,
            "settings": settings, "extra": extra, "contents": contents}


def resume(path, station=None, *, progress=False, control=None, on_point=None, operator=None,
           **limits):
    """Continue an incomplete run file at its interrupted stage, same plans and settings.

    On the virtual rig the station is reopened from the file (same scene and seed), so the
    result equals an uninterrupted run. `limits` may change the safety limits
    (``max_accel``, ``max_drive_vpp``) for the rest of the run; the change is recorded in
    the file. A real rig is reopened at its stored addresses with `operator` (the prompts).
    Returns the :class:`Result` of the last stage; a complete file is returned as it is.
    """
    unknown = set(limits) - set(LIMITS)
    if unknown:
        raise ValueError(f"resume can change only {LIMITS}, not {sorted(unknown)}.")
    limits = {k: float(v) for k, v in limits.items() if v is not None}
    with h5py.File(path, "r") as h5:
        stages = run_stages(h5)
        present = [s["entry"] for s in stages if s["entry"] in h5]
    datas = {name: read_run(path, entry=name) for name in present}
    main = stages[-1]
    last = datas.get(main["entry"])
    if last is not None and last.status == "complete":
        return Result(last.procedure, last.status, last.message, str(path), last.points,
                      last.results)
    spec = _spec_of(last) if last is not None else dict(main)
    spec["settings"] = {**spec["settings"], **limits}
    Settings.from_dict(spec["settings"])  # a bad limit is refused before the rig opens
    own = station is None
    if own:
        station = Station.from_info(next(iter(datas.values())).station, operator)
    try:
        proc = build(station, spec, out=path, control=control, on_point=on_point,
                     progress=progress)
        proc._limit_changes = limits
        running = proc  # the procedure whose entry continues
        if last is not None:
            proc._load_for_resume(last)
        else:
            pre = datas.get(stages[0]["entry"]) if len(stages) > 1 else None
            if pre is not None and pre.status == "complete":
                proc.prelude_result = Result(pre.procedure, pre.status, pre.message,
                                             str(path), pre.points, pre.results)
            elif pre is not None:
                proc.prelude._load_for_resume(pre)
                proc.prelude._limit_changes = limits
                running = proc.prelude
        done = [d for d in datas.values() if d.n_points]
        if own and station.info.get("kind") == "virtual" and done:
            # the virtual clock continues from the last finished point, as if never stopped
            t_last = float(done[-1].points["time"][-1])
            station.clock.sleep(max(0.0, t_last - station.clock.time()))
        if done and "input_range" in done[-1].points:
            # the input ranges of the last finished point (so the noise sequence matches)
            chans = done[-1].settings.get("channels") or list(running.channels)
            ranges = done[-1].points["input_range"][-1]
            restore = {c: float(ranges[k]) for k, c in enumerate(chans)}
            running._restore_ranges = restore
            if running is not proc:
                proc._restore_ranges = None
        return proc.run()
    finally:
        if own:
            station.close()
