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

import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

# The commands import the station, the procedures and the reports when they run (below):
# `shaker-daq --help` and every refusal of bad input then take 0.2 s instead of 4 s (the
# virtual rig, the instruments' stack, h5py and matplotlib; measured on this machine).
from shaker_daq.cli_args import (  # noqa: E402
    EXIT_ABORTED,
    EXIT_FAILED,
    EXIT_FILE,
    EXIT_OK,
    EXIT_USAGE,
    STATUS_EXIT,
    UsageError,
    parse,
)
from shaker_daq.control import Aborted, RunControl, abort_on_signals  # noqa: E402
from shaker_daq.plans import AdaptivePlan, LinearPlan, make_plan  # noqa: E402


def _station(args, **dmms):
    """The run's station: the real instruments of the flags/station file, or the virtual rig
    (`dmms`: the hygrometer's DMM addresses, for the campaign)."""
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
                                operator=_prompt_operator, station=args.station, **dmms)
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
    dmms = {"dmm_humidity": args.dmm_humidity, "dmm_temperature": args.dmm_temperature}
    if any(dmms.values()) and not (args.generator or args.scope or args.station):
        raise UsageError("--dmm-humidity/--dmm-temperature are for real instruments: give "
                         "--generator and --scope (or --station) too (the virtual rig has "
                         "its own DMMs).")
    real = bool(args.generator or args.scope or args.station or args.acquisition)
    if args.packing and (real or args.scene != "granular-dem"):
        raise UsageError("--packing is for --scene granular-dem (the virtual rig).")
    if real:
        station = _station(args, **dmms)
        if "dmm_humidity" not in station.addresses:
            print("shaker-daq campaign: no hygrometer DMMs given (--dmm-humidity, "
                  "--dmm-temperature or the station file's [dmm_humidity]/[dmm_temperature]);"
                  " the epochs will carry no humidity reading.", file=sys.stderr)
    else:
        extra = {"packing": str(Path(args.packing).resolve())} if args.packing else {}
        _dem_log(args.scene)
        t0, c0 = time.time(), time.process_time()
        station = Station.virtual(args.scene, args.seed, glovebox=plan.glovebox(), **extra)
        model = getattr(station.rig.lab.environment, "model", None)
        if model is not None:
            print(f"DEM medium: {model.packing.n_particles} grains, {model.summary()}; "
                  f"{time.time() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU")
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


def cmd_ensemble(args):
    import itertools

    import numpy as np

    from simulators.dem.ensemble import ensemble

    out = Path(args.out)
    if out.exists() and not args.overwrite and not out.is_dir():
        raise UsageError(f"--out {out} exists; add --overwrite to rewrite it (members already "
                         "computed come from the cache, only missing ones run).")
    _outputs(args, out)
    for flag, v in (("--seeds", args.seeds), ("--workers", args.workers),
                    ("--points", args.points)):
        if v < 1:
            raise UsageError(f"{flag} must be ≥ 1, got {v}.")
    if not 0 < args.fmin < args.fmax:
        raise UsageError(f"need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}.")
    if args.kind == "box" and (args.fill_height or args.cup_radius):
        raise UsageError("--fill-height and --cup-radius are for --kind cup.")
    axes = {"n_particles": args.grains, "fill_height": args.fill_height,
            "cup_radius": args.cup_radius}
    axes = {k: v for k, v in axes.items() if v}
    scenes = [{"kind": args.kind, "friction": args.friction, **dict(zip(axes, combo,
                                                                         strict=True))}
              for combo in itertools.product(*axes.values())]
    freq = np.geomspace(args.fmin, args.fmax, args.points)
    t0 = time.time()
    res = ensemble(scenes, args.protocols, args.seeds, freq_hz=freq, out=out,
                   scheduler=args.scheduler, n_workers=args.workers,
                   progress=not args.no_progress)
    mean, std = res.f_g_stats()
    print(f"ensemble: {len(scenes)} scene(s) × {len(args.protocols)} protocol(s) × "
          f"{args.seeds} seed(s); {res.computed} computed, the rest from the cache; "
          f"{time.time() - t0:.1f} s -> {out}")
    for i, sc in enumerate(scenes):
        label = ", ".join(f"{k}={v:g}" for k, v in sc.items() if k not in ("kind", "friction"))
        for j, proto in enumerate(args.protocols):
            print(f"  {label:40s} {proto:9s} f_g = {mean[i, j]:7.0f} ± {std[i, j]:5.0f} Hz")
    for idx, why in res.errors.items():
        print(f"  failed {idx}: {why}", file=sys.stderr)
    return EXIT_OK if not res.errors else 1


def cmd_resume(args):
    from shaker_daq.campaign import is_campaign_file, resume_campaign
    from shaker_daq.modes_file import is_prediction_file
    from shaker_daq.resume import resume
    from shaker_daq.storage import read_run

    if is_campaign_file(args.file):
        res = resume_campaign(args.file, progress=not args.no_progress, control=args.control,
                              operator=_prompt_operator)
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
                        operator=_prompt_operator, **limits)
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
            "campaign": cmd_campaign, "ensemble": cmd_ensemble,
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
