"""Command line interface ``shaker-daq``.

Subcommands: ``demo``, ``sweep``, ``bar-scan``, ``ringdown``, ``campaign``, ``analyze``,
``resume``, ``panel``. Every flag can also come from a TOML file (``--config FILE.toml``): top-level keys
apply to every subcommand, a table named after the subcommand (``[sweep]``, ``[bar-scan]``)
overrides them, and flags given on the command line override both. Keys are the long flag
names with ``-`` or ``_`` (``start = 100``, ``plan = "log"``, ``sample_rate_hz = 51200``).

Exit codes: 0 complete; 1 the run failed (instrument fault, timeout, lost connection); 2 bad
input (refused before any instrument moved); 3 aborted (operator, SIGINT/SIGTERM or safety
interlock); 4 a file that cannot be read.

While a run goes, SIGINT (Ctrl-C) and SIGTERM ask its :class:`~shaker_daq.control.RunControl`
to abort: the run stops between points, switches the outputs off and marks its file
``aborted`` (exit 3).
"""

import os

# One BLAS thread unless the user asks otherwise: the analysis does many small least-squares
# solves, which OpenBLAS threads slow down by ~50x on a shared 2-core machine.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

from shaker_daq.control import Aborted, RunControl, abort_on_signals  # noqa: E402
from shaker_daq.plans import AdaptivePlan, LinearPlan, make_plan  # noqa: E402
from simulators.scenes import SCENES as SCENE_REGISTRY  # noqa: E402

# The commands import the station, the procedures and the reports when they run (below):
# `shaker-daq --help` and every refusal of bad input then take 0.2 s instead of 4 s (the
# virtual rig, the instruments' stack, h5py and matplotlib; measured on this machine).

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_ABORTED, EXIT_FILE = 0, 1, 2, 3, 4
STATUS_EXIT = {"complete": EXIT_OK, "failed": EXIT_FAILED, "aborted": EXIT_ABORTED,
               "running": EXIT_FAILED}

#: Scenes of the virtual rig (:data:`simulators.scenes.SCENES`); the panel offers the quick
#: ones (no long one-off build at first use), the demo the granular ones.
SCENES = tuple(SCENE_REGISTRY)
PANEL_SCENES = tuple(n for n, s in SCENE_REGISTRY.items() if s.quick)
DEMO_SCENES = tuple(n for n, s in SCENE_REGISTRY.items() if s.grains)


class UsageError(Exception):
    """Bad input from the user: printed with what to fix, exit code 2."""


def _rig_options(p):
    g = p.add_argument_group("rig (virtual by default; give both VISA addresses, or a "
                             "station file, for real instruments)")
    g.add_argument("--scene", choices=SCENES, default="granular",
                   help="virtual rig scene: what the cup and the bar's cavity hold")
    g.add_argument("--seed", type=int, default=0, help="virtual rig noise seed")
    g.add_argument("--generator", metavar="ADDR", help="VISA address of the signal generator")
    g.add_argument("--scope", metavar="ADDR",
                   help="VISA address of the InfiniiVision oscilloscope")
    g.add_argument("--station", metavar="FILE.toml", default=None,
                   help="station file: addresses, sensor sensitivities, conditioner gains")
    g.add_argument("--acquisition", metavar="ADDR", dest="acquisition",
                   help="deprecated: use --scope")
    g.add_argument("--visa-library", default="", help="pyvisa library ('' = default, '@py')")


def _plan_options(p, start, stop, points, plan="lin"):
    g = p.add_argument_group("frequency plan")
    g.add_argument("--plan", choices=("lin", "log", "adaptive"), default=plan,
                   help="lin/log: `points` frequencies; adaptive: coarse pass of `points` then "
                        "refinement of each resonance to 10 points per half-power width")
    g.add_argument("--start", type=float, default=start, help="start frequency, Hz")
    g.add_argument("--stop", type=float, default=stop, help="stop frequency, Hz")
    g.add_argument("--points", type=int, default=None, help=f"number of points (coarse "
                   f"points for adaptive; default {points})")
    g.add_argument("--step", type=float, default=None,
                   help="step in Hz for a lin plan (instead of --points)")
    p.set_defaults(default_points=points)


def _run_options(p):
    g = p.add_argument_group("acquisition")
    g.add_argument("--amplitude", type=float, default=1.0, help="drive amplitude, Vpp")
    g.add_argument("--averages", type=int, default=1, help="records averaged per point")
    g.add_argument("--sample-rate", type=float, default=None, help="sample rate, Hz")
    g.add_argument("--max-drive", type=float, default=10.0, help="interlock: max drive, Vpp")
    g.add_argument("--max-accel", type=float, default=2000.0,
                   help="interlock: max acceleration amplitude, m/s^2")
    g.add_argument("--q-hint", type=float, default=None,
                   help="Q assumed for settling before a resonance is seen")
    g.add_argument("--timeout", type=float, default=5000.0,
                   help="instrument I/O timeout, ms")
    g.add_argument("--no-autorange", action="store_true",
                   help="flag overloads instead of raising the input range")
    g.add_argument("--raw", action="store_true", help="store raw records (gzip)")
    g.add_argument("--contents", choices=("empty", "fill", "keep"), default=None,
                   help="operator action first: empty or fill the cup/cavity, or keep")
    g = p.add_argument_group("sample (NXsample in the file)")
    g.add_argument("--sample-name", default=None, help="sample name")
    g.add_argument("--sample-mass", type=float, default=None, help="mass of the contents, kg")
    g.add_argument("--grain-mass", type=float, default=None, help="mean grain mass, kg")
    g.add_argument("--fill-height", type=float, default=None, help="fill height, m")
    g.add_argument("--protocol", default=None, help="preparation protocol")
    g.add_argument("--humidity", type=float, default=None, help="relative humidity, 0–1")
    g.add_argument("--temperature", type=float, default=None, help="temperature, °C")
    p.add_argument("--out", required=False, default=None, help="output HDF5 file")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing output file (refused otherwise)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="shaker-daq",
        description="Acquisition of the dynamic effective mass of granular media and of "
                    "flex-bar resonances, on the real rig or the virtual one.",
        epilog="Exit codes: 0 complete, 1 failed, 2 bad input, 3 aborted, 4 unreadable file.")
    parser.add_argument("--config", metavar="FILE.toml", help="TOML file of flag values")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("demo", help="the whole chain on the virtual rig: calibration, cup "
                                    "sweep, bar scans, ring-downs, prediction vs measurement")
    p.add_argument("--out", default="demo-out", help="output folder (HDF5 files, PNG plots)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scene", choices=DEMO_SCENES, default="granular",
                   help="granular: the analytic column; granular-dem: the DEM packing (the "
                        "first run prepares it, ~10 min, and builds its reduced model, ~1-2 min; "
                        "both are cached)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("sweep", help="cup sweep: F, a, M̃ = F/a − M_c")
    _rig_options(p)
    _plan_options(p, 100.0, 10000.0, 400)
    _run_options(p)
    p.add_argument("--cup-mass", type=float, default=None,
                   help="M_c in kg (default: run an empty-cup calibration first)")
    p.add_argument("--calibration-points", type=int, default=None,
                   help="points of the empty-cup calibration (default 100; it is stored in "
                        "the sweep's file, entry /calibration)")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("bar-scan", help="flex-bar scan: P ∝ |a|²/ω², f_R, Q, complex "
                                        "resonances")
    _rig_options(p)
    _plan_options(p, 2500.0, 3500.0, 101, plan="adaptive")
    _run_options(p)
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("ringdown", help="drive the bar at a resonance, stop, fit the decay")
    _rig_options(p)
    _run_options(p)
    p.add_argument("--frequency", type=float, default=None,
                   help="drive frequency, Hz (default: find it by an adaptive bar scan)")
    p.add_argument("--q-scan", type=float, default=None, help="the scan's Q (for comparison)")
    p.add_argument("--duration", type=float, default=None, help="record length, s")
    p.add_argument("--modes", type=int, default=1, help="modes to fit")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("campaign", help="the glove-box campaign (§sec:granmdehum): cup sweep, "
                                        "bar scan, ring-down and prediction at each epoch")
    p.add_argument("--scene", choices=("granular",), default="granular",
                   help="virtual rig in the glove box (the continuum granular column)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--schedule", default="paper",
                   help="'paper' (dry, 43 %%, 73 %%, 90 %%, desiccant over 125 h) or a TOML "
                        "file: schedule = [[hour, source], ...], epochs = [hours]")
    p.add_argument("--generator", default=None, help="VISA address (real rig)")
    p.add_argument("--acquisition", default=None, help="VISA address (real rig)")
    p.add_argument("--dmm-humidity", default=None, help="VISA address of the DMM on the "
                   "transmitter's humidity output (real rig)")
    p.add_argument("--dmm-temperature", default=None, help="... on its temperature output")
    p.add_argument("--visa-library", default="", help="pyvisa library (real rig)")
    p.add_argument("--out", required=True, help="the campaign's NeXus file")
    p.add_argument("--figures", metavar="DIR", default=None,
                   help="write glove_box.png, Mvstime.png, decay_rate.png there")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("analyze", help="resonances (f_hz, q, alpha) and M̃ summary of a file")
    p.add_argument("file", help="HDF5 run file")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", metavar="FILE.png", help="also write a plot")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("resume", help="continue an incomplete run from its first missing point")
    p.add_argument("file", help="HDF5 run file")
    p.add_argument("--max-drive", type=float, default=None,
                   help="new interlock limit: max drive, Vpp (recorded in the file)")
    p.add_argument("--max-accel", type=float, default=None,
                   help="new interlock limit: max acceleration amplitude, m/s^2 (recorded)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("panel", help="Qt panel (needs the 'gui' extra)")
    p.add_argument("--scene", choices=PANEL_SCENES, default="granular")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--screenshot", metavar="FILE.png",
                   help="headless: run a short sweep, save a screenshot and exit")
    p.add_argument("--points", type=int, default=60, help="points of the screenshot sweep")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")
    return parser


# -------------------------------------------------------------------------------------------
def _load_config(path, command, parser):
    try:
        data = tomllib.loads(Path(path).read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise UsageError(f"--config: no such file {path!r}.") from None
    except UnicodeDecodeError as exc:
        raise UsageError(f"--config {path}: not a UTF-8 TOML file (byte {exc.start} is not "
                         "UTF-8).") from None
    except OSError as exc:
        raise UsageError(f"--config {path}: cannot read it ({exc.strerror or exc}).") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"--config {path}: not valid TOML ({exc}).") from None
    tables = sorted(k for k, v in data.items() if isinstance(v, dict) and k not in COMMANDS)
    if tables:
        raise UsageError(f"--config {path}: unknown table(s) "
                         f"{', '.join(f'[{t}]' for t in tables)}; a table is named after a "
                         f"command: {', '.join(f'[{c}]' for c in COMMANDS)}.")
    values = {k: v for k, v in data.items() if not isinstance(v, dict)}
    values.update(data.get(command, {}) or {})
    return {k.replace("-", "_"): v for k, v in values.items()}


def parse(argv=None):
    """Parse `argv` applying ``--config`` defaults; returns the namespace."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.config and args.command:
        values = _load_config(args.config, args.command, parser)
        sub = parser._subparsers._group_actions[0].choices[args.command]
        known = {a.dest for a in sub._actions}
        unknown = sorted(set(values) - known)
        if unknown:
            raise UsageError(f"--config {args.config}: unknown key(s) {unknown} for "
                             f"'{args.command}'; known: {sorted(known - {'help', 'config'})}.")
        actions = {a.dest: a for a in sub._actions}
        for key, value in values.items():
            _check_config_value(args.config, key, value, actions[key])
        # flags given on the command line win: re-parse with the config as defaults
        sub.set_defaults(**values)
        args = parser.parse_args(argv)
    return parser, args


def _check_config_value(path, key, value, action):
    """Refuse a TOML value of the wrong type for its flag (argparse would misreport it)."""
    where = f"--config {path}: `{key}`"
    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        if not isinstance(value, bool):
            raise UsageError(f"{where} must be true or false, got {value!r}.")
        return
    kind = action.type
    if kind in (int, float):
        ok = isinstance(value, int) if kind is int else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok:
            what = "an integer" if kind is int else "a number"
            hint = " (write it without quotes)" if isinstance(value, str) else ""
            raise UsageError(f"{where} must be {what}, got {value!r}{hint}.")
    elif not isinstance(value, str):
        raise UsageError(f"{where} must be a string, got {value!r}.")
    if action.choices is not None and value not in action.choices:
        raise UsageError(f"{where} must be one of {', '.join(map(str, action.choices))}; "
                         f"got {value!r}.")


def _station(args):
    from shaker_daq.station import Station

    if getattr(args, "acquisition", None):
        print("shaker-daq: --acquisition is deprecated; use --scope (the InfiniiVision "
              "oscilloscope's VISA address).", file=sys.stderr)
        if args.scope and args.scope != args.acquisition:
            raise UsageError("give --scope only (--acquisition is its deprecated alias).")
        args.scope = args.acquisition
    real = bool(args.generator or args.scope or args.station)
    if real and not args.station and not (args.generator and args.scope):
        raise UsageError("give both --generator and --scope (or --station FILE.toml) for real "
                         "instruments, or none of them for the virtual rig.")
    if args.visa_library and not real:
        raise UsageError("--visa-library is for real instruments: give --generator and "
                         "--scope too (the virtual rig takes --scene).")
    if real:
        try:
            return Station.visa(args.generator, args.scope, args.visa_library,
                                operator=_prompt_operator, station=args.station)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    _dem_log(args.scene)
    return Station.virtual(args.scene, args.seed)


def _prompt_operator(action):
    text = {"empty": "Empty the cup and the bar's cavity", "fill": "Fill the cup and the "
            "bar's cavity with the sample"}.get(action, action)
    if action.startswith("swap:"):
        text = f"Swap the glove box's pan for {action[5:]} (saturated solution or desiccant)"
    try:
        input(f"{text}, then press Enter ")
    except (EOFError, OSError):  # no terminal (stdin closed, redirected or captured)
        raise Aborted(f"no operator at the terminal to confirm '{text}'; run interactively "
                      "or give --contents keep") from None


def _plan(args):
    from shaker_daq.engine import _generator_range

    if args.step is not None:
        if args.plan != "lin":
            raise UsageError(f"--step is for --plan lin (got --plan {args.plan}); give "
                             "--points instead.")
        if args.points is not None:
            raise UsageError(f"--points {args.points} and --step {args.step:g} conflict: give "
                             "one of them.")
    points = args.points if args.points is not None else (
        None if args.step is not None else args.default_points)
    try:
        plan = make_plan(args.plan, args.start, args.stop, points, step_hz=args.step)
        return plan.check_range(*_generator_range())
    except ValueError as exc:
        raise UsageError(f"bad plan: {exc}") from None


def _settings(args, **extra):
    from shaker_daq.settings import Settings

    try:
        return Settings(amplitude_vpp=args.amplitude, averages=args.averages,
                        sample_rate_hz=args.sample_rate, max_drive_vpp=args.max_drive,
                        max_accel=args.max_accel, autorange=not args.no_autorange,
                        raw=args.raw, q_hint=args.q_hint, timeout_ms=args.timeout, **extra)
    except ValueError as exc:
        raise UsageError(f"bad setting: {exc}") from None


def _sample(args):
    """NXsample fields from the flags, checked (call before any instrument moves)."""
    fields = {"name": args.sample_name, "mass": args.sample_mass, "grain_mass": args.grain_mass,
              "fill_height": args.fill_height, "preparation_protocol": args.protocol,
              "relative_humidity": args.humidity, "temperature": args.temperature}
    if args.humidity is not None and not 0 <= args.humidity <= 1:
        raise UsageError(f"--humidity must be a fraction in [0, 1], got {args.humidity}.")
    for flag, value, unit in (("--sample-mass", args.sample_mass, "kg"),
                              ("--grain-mass", args.grain_mass, "kg"),
                              ("--fill-height", args.fill_height, "m")):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise UsageError(f"{flag} must be a finite value >= 0 {unit}, got {value}.")
    if args.temperature is not None and not (math.isfinite(args.temperature)
                                             and args.temperature > -273.15):
        raise UsageError(f"--temperature must be a finite temperature in °C above -273.15, "
                         f"got {args.temperature}.")
    return {k: v for k, v in fields.items() if v is not None}


def _probe_folder(flag, path, folder):
    """Create and remove a file in `folder` (the only sure test that it can be written)."""
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".shaker-daq-probe-"):
            pass
    except OSError as exc:
        raise UsageError(f"{flag} {path}: cannot write in {folder} "
                         f"({exc.strerror or exc}).") from None


def _outputs(args, *paths):
    """Refuse output files that cannot be written or would replace a run (before any I/O)."""
    for path in map(Path, paths):
        if path.is_dir():
            raise UsageError(f"--out {path}: is a folder; give a file name ending in .h5.")
        folder = path.parent
        if not folder.is_dir():
            raise UsageError(f"--out {path}: no folder {folder}; create it first.")
        _probe_folder("--out", path, folder)
        if path.exists() and not args.overwrite:
            raise UsageError(f"--out {path} exists (an earlier run); give another --out, "
                             f"continue it with `shaker-daq resume {path}`, or add --overwrite.")


def _contents(args, default):
    if args.contents is None:
        return default
    return None if args.contents == "keep" else args.contents


def _report(result, echo=print):
    from shaker_daq.report import print_results

    pre = result.extra.get("prelude")
    if pre is not None:
        _report(pre, echo)
        if not pre.ok:
            return STATUS_EXIT.get(pre.status, EXIT_FAILED)
    echo(f"{result.procedure}: {result.status}"
         + (f" — {result.message}" if result.message else "")
         + f" ({result.n_points} points, {result.wall_time_s:.1f} s)"
         + (f" -> {result.path}" if result.path else ""))
    if result.ok:
        print_results(result.procedure, result.results, echo)
    return STATUS_EXIT.get(result.status, EXIT_FAILED)


def _dem_log(scene):
    """Show the DEM medium's long one-off steps (packing, reduced model) on stderr."""
    if scene == "granular-dem":
        import logging

        log = logging.getLogger("simulators.dem")
        if not log.handlers:
            h = logging.StreamHandler()
            h.setFormatter(logging.Formatter("  [dem] %(message)s"))
            log.addHandler(h)
        log.setLevel(logging.INFO)


def cmd_demo(args):
    from shaker_daq.demo import run_demo

    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {args.out}: cannot create the output folder "
                         f"({exc.strerror or exc}).") from None
    _probe_folder("--out", args.out, args.out)

    def echo(*a):  # flushed: stage lines keep their order beside stderr in a piped log
        print(*a, flush=True)

    _dem_log(args.scene)
    run_demo(args.out, seed=args.seed, scene=args.scene, progress=not args.no_progress,
             echo=echo)
    return EXIT_OK


def cmd_sweep(args):
    from shaker_daq.cup import CupSweep

    plan = _plan(args)
    settings = _settings(args)
    sample = _sample(args)
    if args.cup_mass is not None and args.calibration_points is not None:
        raise UsageError(f"--cup-mass {args.cup_mass:g} and --calibration-points "
                         f"{args.calibration_points} conflict: a sweep either uses M_c or "
                         "measures it first.")
    n_cal = 100 if args.calibration_points is None else args.calibration_points
    if n_cal < 2:
        raise UsageError(f"--calibration-points must be at least 2, got {n_cal}.")
    out = args.out or "sweep.h5"
    _outputs(args, out)
    cal = None if args.cup_mass is not None else LinearPlan(*plan.bounds, n_cal)
    with _station(args) as st:
        proc = CupSweep(st, plan, cup_mass=args.cup_mass, calibration=cal, settings=settings,
                        out=out, contents=_contents(args, "fill"),
                        progress=not args.no_progress, sample=sample, control=args.control,
                        overwrite=args.overwrite)
        return _report(proc.run())


def cmd_bar_scan(args):
    from shaker_daq.bar import BarScan

    plan = _plan(args)
    settings = _settings(args)
    sample = _sample(args)
    out = args.out or "bar_scan.h5"
    _outputs(args, out)
    with _station(args) as st:
        proc = BarScan(st, plan, settings=settings, out=out,
                       contents=_contents(args, None), progress=not args.no_progress,
                       sample=sample, control=args.control, overwrite=args.overwrite)
        return _report(proc.run())


def cmd_ringdown(args):
    from shaker_daq.bar import RingDown

    settings = _settings(args)
    sample = _sample(args)
    if args.modes < 1:
        raise UsageError(f"--modes must be at least 1, got {args.modes}.")
    for flag, value in (("--frequency", args.frequency), ("--q-scan", args.q_scan),
                        ("--duration", args.duration)):
        if value is not None and not (value > 0 and value != float("inf")):
            raise UsageError(f"{flag} must be a positive finite number, got {value}.")
    if args.q_scan is not None and args.frequency is None:
        raise UsageError(f"--q-scan {args.q_scan:g} needs --frequency (without it, a bar scan "
                         "finds the frequency and its Q).")
    out = args.out or "ringdown.h5"
    _outputs(args, out)
    with _station(args) as st:
        try:
            proc = RingDown(st, args.frequency, q_scan=args.q_scan, duration_s=args.duration,
                            n_modes=args.modes,
                            scan=AdaptivePlan(2500.0, 3500.0) if args.frequency is None
                            else None, settings=settings, out=out,
                            contents=_contents(args, None), sample=sample,
                            progress=not args.no_progress, control=args.control,
                            overwrite=args.overwrite)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        return _report(proc.run())


def _unreadable(command, path, exc):
    """One line saying why `path` cannot be read and what to do; returns exit code 4."""
    text = str(exc)
    p = Path(path)
    if not p.exists():
        why = "no such file; check the path"
    elif p.is_dir():
        why = "it is a folder; give one of the .h5 files in it"
    elif "unable to lock file" in text.lower():
        why = ("another process has it open (a run still in progress?); wait for it or set "
               "HDF5_USE_FILE_LOCKING=FALSE to read it anyway")
    elif "signature not found" in text:
        why = "not an HDF5 file; give a .h5 file written by shaker-daq"
    elif isinstance(exc, (OSError, KeyError)):
        detail = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
        why = f"damaged or truncated HDF5 file ({detail})"
    else:
        why = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
    print(f"shaker-daq {command}: cannot read {path}: {why}", file=sys.stderr)
    return EXIT_FILE


def cmd_campaign(args):
    from shaker_daq.campaign import GloveBoxCampaign, load_plan, paper_plan
    from shaker_daq.station import Station

    plan = paper_plan() if args.schedule == "paper" else load_plan(args.schedule)
    out = Path(args.out)
    _outputs(args, out)
    if bool(args.generator) != bool(args.acquisition):
        raise UsageError("give both --generator and --acquisition for real instruments "
                         "(or neither for the virtual rig).")
    for flag, value in (("--visa-library", args.visa_library),
                        ("--dmm-humidity", args.dmm_humidity),
                        ("--dmm-temperature", args.dmm_temperature)):
        if value and not args.generator:
            raise UsageError(f"{flag} is for real instruments: give --generator and "
                             "--acquisition too (the virtual rig has its own DMMs).")
    if args.generator:
        station = Station.visa(args.generator, args.acquisition, args.visa_library,
                               operator=_prompt_operator)
        for role in ("dmm_humidity", "dmm_temperature"):
            if getattr(args, role):
                station.addresses[role] = getattr(args, role)
    else:
        station = Station.virtual(args.scene, args.seed, glovebox=plan.glovebox())
    t0, c0 = time.time(), time.process_time()
    with station:
        res = GloveBoxCampaign(station, plan, out=out, control=args.control,
                               progress=not args.no_progress).run()
    print(f"{res.procedure}: {res.status}{' (' + res.message + ')' if res.message else ''}; "
          f"{len(res.points['epochs'])} epochs in {time.time() - t0:.1f} s wall, "
          f"{time.process_time() - c0:.1f} s CPU -> {out}")
    if args.figures and res.points["epochs"]:
        from shaker_daq.campaign_report import plot_campaign

        for path in plot_campaign(out, args.figures):
            print(f"  wrote {path}")
    return STATUS_EXIT.get(res.status, 1) if res.status != "complete" else EXIT_OK


def cmd_analyze(args):
    from shaker_daq.campaign import is_campaign_file
    from shaker_daq.report import analyze_file, plot_file, print_summary

    if is_campaign_file(args.file):
        from shaker_daq.campaign import read_campaign
        from shaker_daq.campaign_report import format_campaign, plot_campaign

        data = read_campaign(args.file)
        if args.json:
            print(json.dumps({k: data[k] for k in ("status", "message", "plan", "calibration",
                                                   "summary")}, indent=1, default=str))
        else:
            print(format_campaign(data))
        if args.plot and data["epochs"]:
            for path in plot_campaign(args.file, Path(args.plot).with_suffix("")):
                print(f"  wrote {path}")
        return EXIT_OK if data["status"] == "complete" else STATUS_EXIT.get(data["status"], 1)

    try:
        summary = analyze_file(args.file)
    except (OSError, KeyError, ValueError) as exc:
        return _unreadable("analyze", args.file, exc)
    if args.json:
        print(json.dumps(summary, indent=1, default=str))
    else:
        print_summary(summary)
    if args.plot:
        if summary.get("points") == 0:
            print(f"shaker-daq analyze: no plot: {args.file} holds no points (status "
                  f"{summary['status']}).", file=sys.stderr)
        else:
            try:
                plot_file(args.file, args.plot)
            except Exception as exc:  # noqa: BLE001 - the summary above still stands
                print(f"shaker-daq analyze: cannot plot {args.file}: {type(exc).__name__}: "
                      f"{exc}", file=sys.stderr)
                return EXIT_FILE
    return EXIT_OK if summary["status"] == "complete" else STATUS_EXIT.get(summary["status"], 1)


def cmd_resume(args):
    from shaker_daq.campaign import is_campaign_file, resume_campaign
    from shaker_daq.modes_file import is_prediction_file
    from shaker_daq.resume import resume
    from shaker_daq.storage import read_run

    if is_campaign_file(args.file):
        res = resume_campaign(args.file, progress=not args.no_progress, control=args.control)
        print(f"{res.procedure}: {res.status}; {len(res.points['epochs'])} epochs in "
              f"{args.file}")
        return EXIT_OK if res.ok else STATUS_EXIT.get(res.status, 1)

    if is_prediction_file(args.file):
        print(f"{args.file} holds a prediction (complete, not a run); nothing to resume.")
        return EXIT_OK
    try:
        data = read_run(args.file)
    except (OSError, KeyError, ValueError) as exc:
        return _unreadable("resume", args.file, exc)
    last = data.stages[-1]
    if data.status == "complete" and data.entry == last["entry"]:
        print(f"{args.file} is already complete ({data.n_points} points); nothing to do.")
        return EXIT_OK
    if data.status == "complete":
        print(f"resuming {args.file}: {data.procedure} complete, {last['procedure']} next")
    else:
        print(f"resuming {data.procedure} in {args.file}: {data.n_points} points done, status "
              f"{data.status}" + (f" ({data.message})" if data.message else ""))
    limits = {"max_accel": args.max_accel, "max_drive_vpp": args.max_drive}
    for flag, value in (("--max-accel", args.max_accel), ("--max-drive", args.max_drive)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag} must be a positive finite number, got {value}.")
    try:
        result = resume(args.file, progress=not args.no_progress, control=args.control,
                        **limits)
    except ValueError as exc:
        raise UsageError(f"resume {args.file}: {exc}") from None
    return _report(result)


def cmd_panel(args):
    try:
        from shaker_daq.panel import main as panel_main
    except ImportError as exc:
        print(f"the panel needs the 'gui' extra (PySide6, pyqtgraph): {exc}\n"
              "install it with: pip install 'shaker-daq[gui]'", file=sys.stderr)
        return EXIT_USAGE
    return panel_main(scene=args.scene, seed=args.seed, screenshot=args.screenshot,
                      points=args.points)


COMMANDS = {"demo": cmd_demo, "sweep": cmd_sweep, "bar-scan": cmd_bar_scan,
            "campaign": cmd_campaign,
            "ringdown": cmd_ringdown, "analyze": cmd_analyze, "resume": cmd_resume,
            "panel": cmd_panel}


#: Commands that run procedures: SIGINT and SIGTERM abort them cleanly.
RUN_COMMANDS = ("sweep", "bar-scan", "ringdown", "campaign", "resume")


def main(argv=None):
    """Entry point of ``shaker-daq``; returns the exit code."""
    try:
        parser, args = parse(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_OK
        args.control = RunControl()
        if args.command in RUN_COMMANDS:
            with abort_on_signals(args.control):
                return COMMANDS[args.command](args)
        return COMMANDS[args.command](args)
    except (UsageError, ValueError) as exc:
        # ValueErrors escaping a command come from validation before any instrument moved
        print(f"shaker-daq: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # a file or folder the command could not use
        print(f"shaker-daq: error: {exc}", file=sys.stderr)
        return EXIT_FILE
    except KeyboardInterrupt:
        print("shaker-daq: interrupted", file=sys.stderr)
        return EXIT_ABORTED


if __name__ == "__main__":
    sys.exit(main())
