"""shaker-daq: acquisition of the dynamic effective mass and of flex-bar resonances.

The Python API for scripts (names imported on first use, so that ``import shaker_daq`` and
``shaker-daq --help`` stay fast)::

    import shaker_daq as sd

    with sd.Station.virtual("granular", seed=0) as rig:          # or sd.Station.visa(gen, acq)
        cal = sd.EmptyCupCalibration(rig, sd.LinearPlan(100, 10e3, 100)).run()
        res = sd.CupSweep(rig, sd.LinearPlan(100, 10e3, 400),
                          cup_mass=cal["cup_mass"], out="sweep.h5").run()
    res.points["effective_mass"]                                 # M̃(ω), complex, kg

See README.md for the rest: plans, bar scans, ring-downs, prediction,
storage, resume.
"""

from importlib import import_module

__version__ = "0.1.0"

_EXPORTS = {
    "WallClock": "shaker_daq.clock",
    "Plan": "shaker_daq.plans",
    "LinearPlan": "shaker_daq.plans",
    "LogPlan": "shaker_daq.plans",
    "ListPlan": "shaker_daq.plans",
    "AdaptivePlan": "shaker_daq.plans",
    "plan_from_dict": "shaker_daq.plans",
    "make_plan": "shaker_daq.plans",
    "Station": "shaker_daq.station",
    "IdentityError": "shaker_daq.station",
    "RunControl": "shaker_daq.control",
    "Aborted": "shaker_daq.control",
    "Interlock": "shaker_daq.control",
    "Settings": "shaker_daq.settings",
    "Procedure": "shaker_daq.engine",
    "Result": "shaker_daq.engine",
    "EmptyCupCalibration": "shaker_daq.cup",
    "CupSweep": "shaker_daq.cup",
    "BarScan": "shaker_daq.bar",
    "RingDown": "shaker_daq.bar",
    "Prediction": "shaker_daq.prediction",
    "format_table": "shaker_daq.prediction",
    "analyse_bar": "analysis.bar_scan",
    "resume": "shaker_daq.resume",
    "read_run": "shaker_daq.storage",
    "RunFile": "shaker_daq.storage",
    "run_demo": "shaker_daq.demo",
}
_SUBMODULES = {"clock", "plans", "station", "control", "settings", "engine", "cup", "bar",
               "prediction", "resume", "storage", "plots", "cli", "demo", "panel"}

__all__ = sorted(_EXPORTS) + sorted(_SUBMODULES) + ["__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        module = import_module(f"shaker_daq.{name}")
        globals()[name] = module
        return module
    raise AttributeError(f"module 'shaker_daq' has no attribute {name!r}")


def __dir__():
    return __all__
