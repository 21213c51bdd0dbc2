"""The command line's grammar: subcommands and flags, the TOML config merged under them, exit
codes. :mod:`shaker_daq.cli` runs the commands."""

import argparse
import tomllib
from pathlib import Path

from simulators.scenes import SCENES as SCENE_REGISTRY

__all__ = ["build_parser", "parse", "UsageError", "SCENES", "PANEL_SCENES", "DEMO_SCENES",
           "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_ABORTED", "EXIT_FILE", "STATUS_EXIT"]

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


def _rig_options(p, scenes=SCENES, scene_help="virtual rig scene: what the cup and the bar's "
                "cavity hold"):
    g = p.add_argument_group("rig (virtual by default; give both VISA addresses, or a "
                             "station file, for real instruments)")
    g.add_argument("--scene", choices=scenes, default="granular", help=scene_help)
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
                        "first run prepares it, ~2 min, and builds its reduced model, ~1-2 min; "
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
    _rig_options(p, scenes=("granular", "granular-dem"),
                 scene_help="virtual rig in the glove box: the continuum granular column, or "
                            "the DEM packing (the cached 5 000-grain cup; its reduced basis "
                            "over the campaign's contact states is built once, minutes, then "
                            "cached)")
    p.add_argument("--packing", metavar="FILE.h5", default=None,
                   help="granular-dem: this packing (Packing.save) instead of the default cup")
    p.add_argument("--schedule", default="paper",
                   help="'paper' (dry, 43 %%, 73 %%, 90 %%, desiccant over 125 h) or a TOML "
                        "file: schedule = [[hour, source], ...], epochs = [hours]")
    p.add_argument("--dmm-humidity", default=None, help="VISA address of the DMM on the "
                   "transmitter's humidity output (real rig; default the station file's)")
    p.add_argument("--dmm-temperature", default=None, help="... on its temperature output")
    p.add_argument("--out", required=True, help="the campaign's NeXus file")
    p.add_argument("--figures", metavar="DIR", default=None,
                   help="write glove_box.png, Mvstime.png, decay_rate.png there")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML file of flag values")

    p = sub.add_parser("ensemble", help="DEM packings scenes × protocols × seeds on Dask: "
                                        "f_g and M̃ of each filling, one NeXus file")
    p.add_argument("--kind", choices=("cup", "box"), default="cup", help="scene kind")
    p.add_argument("--grains", type=int, nargs="+", required=True, metavar="N",
                   help="grains per filling (one scene per value, crossed with the others)")
    p.add_argument("--fill-height", type=float, nargs="+", default=None, metavar="M",
                   help="fill depth(s), m (cup; default the paper's 3.07 cm)")
    p.add_argument("--cup-radius", type=float, nargs="+", default=None, metavar="M",
                   help="cup radius(es), m (default the paper's 1.27 cm)")
    p.add_argument("--friction", type=float, default=0.5, help="grain friction coefficient")
    p.add_argument("--protocols", nargs="+", default=["pour"],
                   choices=("pour", "tap", "vibrate", "compact", "pressure"))
    p.add_argument("--seeds", type=int, default=5, help="fillings per scene and protocol")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="a running Dask scheduler (tcp://host:8786); default a LocalCluster")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    p.add_argument("--fmin", type=float, default=50.0, help="M̃ grid start, Hz")
    p.add_argument("--fmax", type=float, default=10_000.0, help="M̃ grid stop, Hz")
    p.add_argument("--points", type=int, default=240, help="M̃ grid points (log-spaced)")
    p.add_argument("--out", required=True, help="the ensemble's NeXus file")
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
    commands = parser._subparsers._group_actions[0].choices
    tables = sorted(k for k, v in data.items() if isinstance(v, dict) and k not in commands)
    if tables:
        raise UsageError(f"--config {path}: unknown table(s) "
                         f"{', '.join(f'[{t}]' for t in tables)}; a table is named after a "
                         f"command: {', '.join(f'[{c}]' for c in commands)}.")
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
