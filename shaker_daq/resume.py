"""Resume: continue an incomplete run file from its first missing point."""

from shaker_daq import plans as _plans
from shaker_daq.bar import BarScan, RingDown
from shaker_daq.cup import CupProcedure, CupSweep, EmptyCupCalibration
from shaker_daq.engine import Result
from shaker_daq.settings import Settings
from shaker_daq.station import Station
from shaker_daq.storage import read_run

__all__ = ["resume", "PROCEDURES"]

#: Procedures a file can name, by their stored name.
PROCEDURES = {cls.name: cls for cls in (EmptyCupCalibration, CupSweep, BarScan, RingDown)}


def resume(path, station=None, *, progress=False, control=None, on_point=None):
    """Continue an incomplete run file from its first missing point, same plan and settings.

    On the virtual rig the station is reopened from the file (same scene and seed), so the
    result equals an uninterrupted run. Returns the :class:`Result`; a complete file is
    returned as it is.
    """
    data = read_run(path)
    if data.status == "complete":
        return Result(data.procedure, data.status, data.message, str(path), data.points,
                      data.results)
    if data.procedure not in PROCEDURES:
        raise ValueError(f"{path}: cannot resume procedure {data.procedure!r}.")
    cls = PROCEDURES[data.procedure]
    plan = _plans.plan_from_dict(data.plan)
    settings = dict(data.settings)
    extra = settings.pop("extra", {})
    contents = settings.pop("contents", None)
    settings.pop("sample_rate_hz_used", None)
    channels = settings.pop("channels", None) or list(cls.channels)
    own = station is None
    if own:
        station = Station.from_info(data.station)
    kw = dict(settings=Settings.from_dict(settings), out=str(path), contents=contents,
              control=control, on_point=on_point, progress=progress)
    if cls is RingDown:
        proc = cls(station, extra["frequency_hz"], q_scan=extra.get("q_scan"),
                   duration_s=extra.get("duration_s"), n_modes=extra.get("n_modes", 1), **kw)
    elif issubclass(cls, CupProcedure):
        proc = cls(station, plan, cup_mass=extra.get("cup_mass", 0.0), **kw)
    else:
        proc = cls(station, plan, **kw)
    proc._load_for_resume(data)
    if own and data.station.get("kind") == "virtual" and data.n_points:
        # the virtual clock continues from the last finished point, as if never interrupted
        t_last = float(data.points["time"][-1])
        station.clock.sleep(max(0.0, t_last - station.clock.time()))
    # restore the input ranges of the last finished point (so the noise sequence matches)
    if data.n_points and "input_range" in data.points:
        last = data.points["input_range"][-1]
        proc._restore_ranges = {c: float(last[k]) for k, c in enumerate(channels)}
    try:
        return proc.run()
    finally:
        if own:
            station.close()
