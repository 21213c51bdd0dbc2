"""Procedures: an engine that runs a frequency plan point by point, and the paper's measurements.

A procedure is handed a :class:`Station` (a pyvisa resource manager, the instruments'
addresses, a clock and an operator) and never knows whether the instruments are simulated.
At each point of its plan it sets the generator frequency, settles (a number of periods plus
``ringup_times`` ring-up times Q/(πf) of the sharpest resonance seen so far, through the
clock), acquires one record of all channels, demodulates them to phasors (e^(−iωt),
:func:`analysis.phasors.demodulate`), averages if asked, checks the error queues and overloads
(autorange or flag) and the safety interlock, and writes the point (:mod:`shaker_daq.storage`).
Pause, resume and abort are thread-safe (:class:`RunControl`); cleanup in ``finally`` switches
every generator output off.

Procedures (paper §`sec:expproc`, §`sec:resbar`, §`sec:timo`):

- :class:`EmptyCupCalibration` → M_c (the empty cup's frequency-independent F/a);
- :class:`CupSweep` → F, a_A, a_B, a = (a_A + a_B)/2, M̃ = F/a − M_c (Eq. `def`);
- :class:`BarScan` → a(ω), P ∝ |a|²/ω², half-power f_R and Q, every complex resonance;
- :class:`RingDown` → drive at a resonance, stop, fit the decay (α, f) against π f/Q;
- :class:`Prediction` → M̃ continued to complex ω, the Timoshenko cavity bar with ξ
  calibrated on the empty bar's f₀, its complex modes beside the measured ones.
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from shaker_daq import plans as _plans
from shaker_daq.storage import Quantity, RunFile, read_run

__all__ = [
    "Station",
    "RunControl",
    "Settings",
    "Result",
    "Procedure",
    "EmptyCupCalibration",
    "CupSweep",
    "BarScan",
    "RingDown",
    "Prediction",
    "Aborted",
    "Interlock",
    "IdentityError",
    "check_identity",
    "resume",
    "PROCEDURES",
]

#: Channels of the cup experiment and of the bar experiment.
CUP_CHANNELS = ("force", "accel_a", "accel_b", "drive")
BAR_CHANNELS = ("accel_bar", "drive_bar")
#: Largest number of re-acquisitions for autorange at one point.
MAX_AUTORANGE = 4
#: Fewest scan points inside a half-power width for its f_R and Q to count as resolved.
MIN_POINTS_IN_WIDTH = 2


class Aborted(Exception):
    """The run was aborted (by the operator or a safety interlock)."""


class Interlock(Aborted):
    """A safety limit was exceeded; outputs were switched off."""


class IdentityError(RuntimeError):
    """An address answers nothing, or not the commands its role needs (swapped addresses?)."""


#: A query of each role's own command set, sent after ``*IDN?`` to check the wiring.
_PROBES = {"generator": ("SOUR1:FREQ?", "frequency of channel 1"),
           "acquisition": ("ACQ:SRAT?", "sample rate")}


def check_identity(inst, role):
    """Check that `inst` answers ``*IDN?`` and a query of its `role`'s command set.

    Stale errors left in its queue by an earlier session are read and dropped first. Returns
    the identity string; raises :class:`IdentityError` saying what to check.
    """
    from instruments import InstrumentError

    where = f"the {role} at {inst.address}"
    try:
        inst.drain_errors()
        idn = inst.idn
    except InstrumentError as exc:  # pragma: no cover - an unparsable queue
        raise IdentityError(f"{where} does not answer SYST:ERR? ({exc}).") from exc
    except Exception as exc:  # noqa: BLE001 - pyvisa I/O errors of any kind
        raise IdentityError(f"{where} does not answer *IDN? ({exc}); check the address, "
                            "the cable and that the instrument is on.") from exc
    if not idn:
        raise IdentityError(f"no instrument answered *IDN? at {inst.address} (empty reply); "
                            f"check --{role} and the VISA library.")
    command, what = _PROBES[role]
    try:
        float(inst.query(command))
        errors = inst.drain_errors()
    except Exception as exc:  # noqa: BLE001
        errors = [(0, str(exc))]
    if errors:
        text = "; ".join(f"{c},{m}" if c else m for c, m in errors)
        raise IdentityError(
            f"{where} ({idn}) does not answer the {role}'s {command} ({what}): {text}. "
            "Wrong address, or are --generator and --acquisition swapped?")
    return idn


# -------------------------------------------------------------------------------------------
# Station: what a procedure is handed
# -------------------------------------------------------------------------------------------
@dataclass
class Station:
    """The rig as a procedure sees it: resource manager, addresses, clock, operator.

    Parameters
    ----------
    resource_manager : pyvisa.ResourceManager
        Opens the addresses (real VISA library or the virtual rig's).
    addresses : dict
        At least ``"generator"`` and ``"acquisition"``.
    clock : object
        ``.time()`` and ``.sleep(s)``: :class:`shaker_daq.clock.WallClock` or the virtual one.
    operator : callable, optional
        ``operator(action)`` with action ``"empty"`` (empty the cup and the bar's cavity) or
        ``"fill"`` (fill them with the sample). Defaults to doing nothing.
    info : dict
        How to reopen this station (stored in the file, used by :func:`resume`):
        ``{"kind": "virtual", "scene", "seed", "params"}`` or ``{"kind": "visa", ...}``.
    """

    resource_manager: object
    addresses: dict
    clock: object
    operator: object = None
    info: dict = field(default_factory=dict)
    rig: object = None
    sample: dict = field(default_factory=dict)

    @classmethod
    def virtual(cls, scene="granular", seed=0, **params):
        """Open the virtual rig (``simulators.open_rig``); the operator sets the lab's medium."""
        import simulators

        rig = simulators.open_rig(scene=scene, seed=seed, **params)
        lab = rig.lab
        filled = getattr(lab, "medium", None)

        def operator(action):
            from simulators.media import EmptyMedium

            if action == "empty":
                lab.set_medium(EmptyMedium())
            elif action == "fill":
                lab.set_medium(filled if filled is not None else EmptyMedium())
            else:
                raise ValueError(f"unknown operator action {action!r}; use 'empty' or 'fill'.")

        sample = _describe_medium(filled, scene)
        info = {"kind": "virtual", "scene": scene, "seed": int(seed),
                "params": json.loads(json.dumps(params, default=str))}
        return cls(rig.resource_manager, dict(rig.addresses), rig.clock, operator, info, rig,
                   sample)

    @classmethod
    def visa(cls, generator, acquisition, visa_library="", operator=None):
        """Real instruments at VISA `generator` and `acquisition` addresses, the wall clock.

        Parameters
        ----------
        generator, acquisition : str
            VISA resource names (e.g. ``"TCPIP0::192.168.1.20::inst0::INSTR"``).
        visa_library : str
            pyvisa library: ``""`` (the system's VISA), ``"@py"`` (pyvisa-py) or
            ``"rig.yaml@sim"`` (plain pyvisa-sim serving a YAML, for dry runs).
        operator : callable, optional
            ``operator(action)`` asked to ``"empty"`` or ``"fill"`` the cup.

        Raises
        ------
        ValueError
            An address is empty or the same for both, or the VISA library cannot be loaded
            (the message says which and why). Nothing is opened until a procedure runs.
        """
        import pyvisa

        from shaker_daq.clock import WallClock

        for name, value in (("generator", generator), ("acquisition", acquisition)):
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"`{name}` must be a VISA resource name, got {value!r}.")
        if generator == acquisition:
            raise ValueError(f"`generator` and `acquisition` are the same address "
                             f"{generator!r}; give each instrument its own.")
        if not isinstance(visa_library, str):
            raise ValueError(f"`visa_library` must be a string, got {visa_library!r}.")
        try:
            rm = pyvisa.ResourceManager(visa_library) if visa_library \
                else pyvisa.ResourceManager()
        except Exception as exc:  # noqa: BLE001 - pyvisa raises OSError, ValueError, ...
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            if isinstance(exc, FileNotFoundError) and visa_library.endswith("@sim"):
                first = f"no such file {visa_library[:-4]!r}"
            raise ValueError(
                f"cannot load the VISA library {visa_library or '(system default)'!r}: "
                f"{type(exc).__name__}: {first[:300]}. Use '' for the system VISA, '@py' for "
                "pyvisa-py or 'FILE.yaml@sim' for pyvisa-sim.") from None
        info = {"kind": "visa", "generator": generator, "acquisition": acquisition,
                "visa_library": visa_library}
        return cls(rm, {"generator": generator, "acquisition": acquisition}, WallClock(),
                   operator, info)

    @classmethod
    def from_info(cls, info):
        """Reopen a station from its stored :attr:`info`."""
        kind = info.get("kind")
        if kind == "virtual":
            return cls.virtual(info.get("scene", "granular"), info.get("seed", 0),
                               **info.get("params", {}))
        if kind == "visa":
            return cls.visa(info["generator"], info["acquisition"], info.get("visa_library", ""))
        raise ValueError(f"cannot reopen a station of kind {kind!r}; give one explicitly.")

    def describe(self):
        """Snapshot of the virtual lab's model parameters (None on a real rig)."""
        lab = getattr(self.rig, "lab", None)
        if lab is not None and hasattr(lab, "describe"):
            try:
                return lab.describe()
            except Exception:  # noqa: BLE001 - a snapshot must not stop a run
                return None
        return None

    def act(self, action):
        """Ask the operator to ``"empty"`` or ``"fill"`` the cup and the bar's cavity."""
        if self.operator is not None:
            self.operator(action)

    def close(self):
        if self.rig is not None and hasattr(self.rig, "close"):
            self.rig.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


#: The paper's tungsten granules: mean grain mass 44.2 µg (§`sec:expproc`).
TUNGSTEN_GRAIN_MASS = 44.2e-9


def _describe_medium(medium, scene):
    """NXsample fields of a virtual-rig medium (what the operator would write down)."""
    name = getattr(medium, "name", scene)
    sample = {"name": f"{scene}: {name}", "medium": type(medium).__name__}
    if getattr(medium, "static_mass", None) is not None:
        sample["mass"] = float(medium.static_mass)
    params = dict(getattr(medium, "params", {}) or {})
    height = getattr(medium, "fill_height", None) or params.get("height")
    if height is None and scene.startswith("granular"):
        from analysis.models import GRANULAR_DEFAULTS
        height = GRANULAR_DEFAULTS["height"]
    if height is not None:
        sample["fill_height"] = float(height)
    if scene.startswith("granular"):
        sample["grain_mass"] = TUNGSTEN_GRAIN_MASS
        preset = getattr(medium, "preset", None)
        sample["preparation_protocol"] = {
            "compacted": "mechanical compaction (press and plunger)",
            "tapped": "tapping"}.get(preset, f"virtual rig scene {scene}")
        if params:
            sample["model_parameters"] = json.dumps(params)
    else:
        sample["preparation_protocol"] = f"virtual rig scene {scene}"
    for key, out in (("humidity", "relative_humidity"), ("temperature_c", "temperature")):
        if getattr(medium, key, None) is not None:
            sample[out] = float(getattr(medium, key))
    return sample


# -------------------------------------------------------------------------------------------
# Run control: pause / resume / abort from any thread
# -------------------------------------------------------------------------------------------
class RunControl:
    """Thread-safe pause, resume and abort flags, checked by the engine between points."""

    def __init__(self):
        self._run = threading.Event()
        self._run.set()
        self._abort = threading.Event()
        self.reason = ""

    def pause(self):
        """Hold the run before its next point."""
        self._run.clear()

    def resume(self):
        """Continue a paused run."""
        self._run.set()

    def abort(self, reason="aborted by the operator"):
        """End the run before its next point (outputs off, status ``aborted``)."""
        self.reason = str(reason)
        self._abort.set()
        self._run.set()

    @property
    def paused(self):
        return not self._run.is_set()

    @property
    def aborted(self):
        return self._abort.is_set()

    def checkpoint(self, on_pause=None):
        """Block while paused; raise :class:`Aborted` if aborted."""
        if self.paused and on_pause is not None:
            on_pause()
        while not self._run.wait(0.05):
            pass
        if self._abort.is_set():
            raise Aborted(self.reason)


# -------------------------------------------------------------------------------------------
# Settings
# -------------------------------------------------------------------------------------------
@dataclass
class Settings:
    """Acquisition settings of a run (stored in the file; every field has a unit in its name).

    Attributes
    ----------
    amplitude_vpp : float
        Generator amplitude (Vpp), ≤ `max_drive_vpp`.
    sample_rate_hz : float or None
        Acquisition rate; None picks ≥ 5× the plan's highest frequency (≥ 25.6 kHz).
    record_length : int
        Minimum samples per record (raised to hold `min_periods` periods).
    min_periods : float
        Periods per record at least.
    settle_periods : float
        Periods waited after each frequency step.
    ringup_times : float
        Ring-up times Q/(πf) of the sharpest resonance seen so far added to the settle.
    q_hint : float or None
        Q assumed before any resonance is seen (e.g. 1000 for the empty bar).
    averages : int
        Records averaged per point (phasors averaged).
    autorange : bool
        On overload raise that input's range and re-acquire; otherwise only flag it.
    max_drive_vpp : float
        Interlock: refuse larger amplitudes, stop if the drive monitor exceeds it.
    max_accel : float
        Interlock: stop if any acceleration amplitude exceeds it (m/s²).
    raw : bool
        Store the raw records (chunked, gzip).
    timeout_ms : int
        Instrument I/O timeout.
    """

    amplitude_vpp: float = 1.0
    sample_rate_hz: float | None = None
    record_length: int = 2048
    min_periods: float = 8.0
    settle_periods: float = 10.0
    ringup_times: float = 5.0
    q_hint: float | None = None
    averages: int = 1
    autorange: bool = True
    max_drive_vpp: float = 10.0
    max_accel: float = 2000.0
    raw: bool = False
    timeout_ms: int = 5000

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Raise ValueError naming a bad setting."""
        def positive(name, integer=False):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"setting `{name}` must be a positive number, got {v!r}.")
            if integer and int(v) != v:
                raise ValueError(f"setting `{name}` must be an integer, got {v!r}.")

        for name in ("amplitude_vpp", "record_length", "min_periods", "max_drive_vpp",
                     "max_accel", "timeout_ms"):
            positive(name, integer=name in ("record_length", "timeout_ms"))
        positive("averages", integer=True)
        for name in ("settle_periods", "ringup_times"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"setting `{name}` must be a number >= 0, got {v!r}.")
        if self.sample_rate_hz is not None:
            positive("sample_rate_hz")
        if self.q_hint is not None:
            positive("q_hint")
        if self.amplitude_vpp > self.max_drive_vpp:
            raise ValueError(
                f"setting `amplitude_vpp` ({self.amplitude_vpp:g} Vpp) exceeds the interlock "
                f"`max_drive_vpp` ({self.max_drive_vpp:g} Vpp).")
        self.record_length = int(self.record_length)
        self.averages = int(self.averages)
        self.timeout_ms = int(self.timeout_ms)

    @classmethod
    def from_dict(cls, data):
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown setting(s) {sorted(unknown)}; known: {sorted(known)}.")
        return cls(**data)

    def to_dict(self):
        return asdict(self)


# -------------------------------------------------------------------------------------------
# Result
# -------------------------------------------------------------------------------------------
@dataclass
class Result:
    """What a run returns: status, message, the per-point arrays, the analysis results."""

    procedure: str
    status: str
    message: str
    path: str | None
    points: dict
    results: dict
    wall_time_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def ok(self):
        return self.status == "complete"

    @property
    def n_points(self):
        return len(self.points.get("frequency", ()))

    def __getitem__(self, key):
        if key in self.results:
            return self.results[key]
        return self.points[key]

    def raise_for_status(self):
        """Raise RuntimeError unless the run completed."""
        if not self.ok:
            raise RuntimeError(f"{self.procedure} {self.status}: {self.message}")
        return self


def _generator_range():
    """The generator's sine range (Hz), from its driver."""
    from instruments.generator import FREQUENCY_RANGE
    return FREQUENCY_RANGE


def _acq_limits():
    """Sample-rate range, record-length range and input ranges, from the acquisition driver."""
    from instruments.acquisition import INPUT_RANGES, RECORD_LENGTH_RANGE, SAMPLE_RATE_RANGE
    return SAMPLE_RATE_RANGE, RECORD_LENGTH_RANGE, INPUT_RANGES


# -------------------------------------------------------------------------------------------
# The engine
# -------------------------------------------------------------------------------------------
class Procedure:
    """Base of the swept procedures: runs a plan point by point (see the module docstring).

    Parameters
    ----------
    station : Station
        The rig.
    plan : shaker_daq.plans.Plan
        Frequencies; validated against the generator's range here, before any I/O.
    settings : Settings or dict, optional
        Acquisition settings.
    out : str or Path, optional
        HDF5 file written point by point (none: keep the data in memory only).
    contents : {"empty", "fill", None}
        Operator action before the run (None: leave the cup as it is).
    control : RunControl, optional
        Pause / resume / abort from another thread.
    on_point : callable, optional
        ``on_point(procedure, index, values)`` after each stored point.
    progress : bool
        Show a tqdm progress bar (only when stderr is a terminal).
    sample : dict, optional
        NXsample fields (mass kg, fill_height m, preparation_protocol, relative_humidity,
        temperature °C), merged over the station's.
    """

    name = "Procedure"
    generator_channel = 1
    #: Generator channel kept on at the same frequency as a phase reference (its monitor is
    #: the acquisition's "drive" input), or None.
    reference_channel = None
    channels = CUP_CHANNELS
    default_contents = None
    default_plan_log = False

    def __init__(self, station, plan, *, settings=None, out=None, contents="default",
                 control=None, on_point=None, progress=False, sample=None, title=None):
        if not isinstance(plan, _plans.Plan):
            raise ValueError(f"`plan` must be a shaker_daq.plans.Plan, got {type(plan).__name__}.")
        plan.check_range(*_generator_range())
        self.plan = plan
        if settings is None:
            settings = Settings()
        elif isinstance(settings, dict):
            settings = Settings.from_dict(settings)
        settings.validate()
        self.settings = settings
        self._check_sampling()
        self.station = station
        self.out = None if out is None else str(out)
        self.contents = self.default_contents if contents == "default" else contents
        if self.contents not in (None, "empty", "fill"):
            raise ValueError(f"`contents` must be 'empty', 'fill' or None, got {self.contents!r}.")
        self.control = control or RunControl()
        self.on_point = on_point
        self.progress = progress
        if self.contents == "empty":
            self.sample = {"name": "empty cup and cavity", "mass": 0.0,
                           "preparation_protocol": "emptied by the operator"}
        else:
            self.sample = dict(getattr(station, "sample", {}) or {})
        self.sample.update(sample or {})
        self.title = title
        self._resume = False
        self._restore_ranges = None
        self._responses = []
        self.points = {}
        self._q_seen = None  # (q, f_hz) of the sharpest resonance seen

    # -- things a subclass defines -----------------------------------------------------------
    def extra_settings(self):
        """Procedure-specific settings stored with the run (JSON-able dict)."""
        return {}

    @property
    def acquired_channels(self):
        """Every channel of the acquisition (one record holds them all); the procedure's own
        `channels` first."""
        extra = [c for c in getattr(self, "_all_channels", ()) if c not in self.channels]
        return list(self.channels) + extra

    def quantities(self):
        chans = self.acquired_channels
        q = [Quantity("frequency", "f8", "Hz", "frequency"),
             Quantity("time", "f8", "s", "clock time at the record")]
        units = {"force": "N", "accel_a": "m/s^2", "accel_b": "m/s^2", "accel_bar": "m/s^2",
                 "drive": "V", "drive_bar": "V"}
        units.update(getattr(self, "_units", {}))
        for c in chans:
            q.append(Quantity(c, "c16", units.get(c, ""), f"{c} phasor (e^-iwt, peak)"))
        q.append(Quantity("overload", "bool", "", "input overloaded, per channel "
                          f"({', '.join(chans)})", (len(chans),)))
        q.append(Quantity("input_range", "f8", "V", "input range, per channel "
                          f"({', '.join(chans)})", (len(chans),)))
        return q

    def nxdata(self):
        raise NotImplementedError

    def derive(self, values):
        """Add derived quantities to a point's `values` and return its plan response."""
        raise NotImplementedError

    def finish(self, points):
        """Analysis at the end of a complete run: a dict for /entry/results."""
        return {}

    # -- validation ------------------------------------------------------------------------
    def _check_sampling(self):
        (fs_lo, fs_hi), (n_lo, n_hi), _ = _acq_limits()
        f_hi = self.plan.bounds[1]
        fs = self.settings.sample_rate_hz
        if fs is None:
            fs = min(max(25600.0, 5.0 * f_hi), fs_hi)
        if not fs_lo <= fs <= fs_hi:
            raise ValueError(f"setting `sample_rate_hz` ({fs:g} Hz) is outside the "
                             f"acquisition's range {fs_lo:g}–{fs_hi:g} Hz.")
        if f_hi > fs / 2.5:
            raise ValueError(
                f"the plan reaches {f_hi:g} Hz but the sample rate is {fs:g} Hz; it must be "
                f"at least 2.5× the highest frequency (set `sample_rate_hz` ≥ {2.5 * f_hi:g} "
                f"or lower `stop_hz`).")
        n_needed = self._record_length(self.plan.bounds[0], fs)
        if n_needed > n_hi:
            raise ValueError(
                f"{self.settings.min_periods:g} periods at {self.plan.bounds[0]:g} Hz need "
                f"{n_needed} samples at {fs:g} Hz, above the acquisition's {n_hi}; raise "
                f"`start_hz` or lower `sample_rate_hz`.")
        self.sample_rate_hz = fs

    def _record_length(self, f_hz, fs):
        n = int(math.ceil(self.settings.min_periods * fs / f_hz))
        return max(self.settings.record_length, n)

    # -- the run ---------------------------------------------------------------------------
    def run(self):
        """Run the plan; return a :class:`Result` (status complete, aborted or failed).

        Faults (instrument errors, timeouts, disconnects) end the run as ``failed`` with
        their message; every finished point stays in the file. The outputs are switched off
        in every case.
        """
        from instruments import Acquisition, SignalGenerator

        t_wall = time.perf_counter()
        if not self._resume:
            self.points, self._responses, self._q_seen = {}, [], None
        st = self.settings
        status, message = "running", ""
        gen = acq = runfile = None
        bar = None
        results = {}
        try:
            if self.contents:
                self.station.act(self.contents)
            rm, addr = self.station.resource_manager, self.station.addresses
            gen = SignalGenerator(rm, addr["generator"], timeout_ms=st.timeout_ms)
            acq = Acquisition(rm, addr["acquisition"], timeout_ms=st.timeout_ms)
            self._gen, self._acq = gen, acq
            idns = [check_identity(gen, "generator"), check_identity(acq, "acquisition")]
            if addr["generator"] == addr["acquisition"]:
                raise IdentityError(f"the generator and the acquisition have the same address "
                                    f"{addr['generator']} ({idns[0]}); give each its own.")
            self._configure(gen, acq)
            runfile = self._open_file(gen, acq)
            if self.progress:
                from tqdm import tqdm
                # disable=None: no bar (no carriage-return lines) unless stderr is a terminal
                bar = tqdm(total=self.plan.estimated_points, desc=self.name, unit="pt",
                           leave=False, disable=None)
                bar.update(len(self.points.get("frequency", ())))
            self._loop(gen, acq, runfile, bar)
            status = "complete"
            try:
                results = self.finish(self.points)
            except Exception as exc:  # noqa: BLE001 - analysis must not lose the data
                results = {"analysis_error": f"{type(exc).__name__}: {exc}"}
        except Interlock as exc:
            status, message = "aborted", f"safety interlock: {exc}"
        except Aborted as exc:
            status, message = "aborted", str(exc) or "aborted"
        except Exception as exc:  # noqa: BLE001 - every fault ends the run as failed
            status = "failed"
            message = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        except KeyboardInterrupt:
            status, message = "aborted", "interrupted (KeyboardInterrupt)"
            raise
        finally:
            if bar is not None:
                bar.close()
            self._safe_off(gen)
            for inst in (gen, acq):
                if inst is not None:
                    try:
                        inst.close()
                    except Exception:  # noqa: BLE001
                        pass
            if runfile is not None:
                try:
                    if results:
                        runfile.write_results(results)
                    self._write_extra(runfile)
                    runfile.set_status(status, message)
                finally:
                    runfile.close()
        self.result = Result(self.name, status, message, self.out,
                             {k: np.asarray(v) for k, v in self.points.items()}, results,
                             time.perf_counter() - t_wall, self._extra_result())
        return self.result

    def _extra_result(self):
        """Hook: extra items of the Result (e.g. the ring-down record)."""
        return {}

    def _write_extra(self, runfile):
        """Hook: extra groups (e.g. a ring-down record) written before the status."""

    def _safe_off(self, gen):
        if gen is None:
            return
        for ch in gen.channels:
            try:
                ch.output = False
            except Exception:  # noqa: BLE001 - best effort on a dead link
                pass

    def _configure(self, gen, acq):
        st = self.settings
        for ch in gen.channels:
            ch.output = False
        for number in self._driven():
            out = gen.channel(number)
            out.function = "SIN"
            out.offset = 0.0
            out.amplitude = st.amplitude_vpp
        acq.trigger_source = "IMMEDIATE"
        acq.sample_rate = self.sample_rate_hz
        self._all_channels = list(acq.channels)
        self._units = {name: ch.units for name, ch in acq.channels.items()}
        for c, r in (self._restore_ranges or {}).items():
            acq.channels[c].range = r
        self._length = None
        gen.check_errors()
        acq.check_errors()

    def _driven(self):
        chans = [self.generator_channel]
        if self.reference_channel is not None and self.reference_channel not in chans:
            chans.append(self.reference_channel)
        return chans

    def _open_file(self, gen, acq):
        if self.out is None:
            return None
        if self._resume:
            runfile = RunFile.reopen(self.out)
            return runfile
        instruments = {}
        for name, inst in (("generator", gen), ("acquisition", acq)):
            snap = inst.snapshot()
            instruments[name] = {"idn": snap.get("idn", ""), "snapshot": snap}
        lab = self.station.describe() if hasattr(self.station, "describe") else None
        if lab is not None:
            instruments["virtual_lab"] = {"idn": "shaker-daq virtual lab", "snapshot": lab}
        settings = dict(self.settings.to_dict())
        settings["sample_rate_hz_used"] = self.sample_rate_hz
        settings["contents"] = self.contents
        settings["channels"] = self.acquired_channels
        settings["extra"] = self.extra_settings()
        raw_ch = self.acquired_channels if self.settings.raw else None
        raw_n = self._record_length(self.plan.bounds[0], self.sample_rate_hz) if raw_ch else None
        return RunFile.create(
            self.out, procedure=self.name, plan=self.plan.to_dict(), settings=settings,
            quantities=self.quantities(), nxdata=self.nxdata(), station=self.station.info,
            instruments=instruments, sample=self.sample, raw_channels=raw_ch,
            raw_samples=raw_n, title=self.title or f"{self.name} ({self.plan.kind} plan)")

    def _loop(self, gen, acq, runfile, bar):
        done_f = list(self.points.get("frequency", ()))
        resp_done = list(self._responses) if self._resume else []
        all_f, all_r = [], []
        batch = list(self.plan.initial())
        i = 0
        output_on = False
        while batch:
            for f in batch:
                if i < len(done_f):  # replay of a resumed run
                    if not math.isclose(f, done_f[i], rel_tol=1e-12, abs_tol=1e-9):
                        raise RuntimeError(
                            f"resume: the plan's point {i} is {f:g} Hz but the file holds "
                            f"{done_f[i]:g} Hz; the file does not belong to this plan.")
                    all_f.append(done_f[i])
                    all_r.append(resp_done[i])
                    i += 1
                    continue
                self.control.checkpoint()
                if not output_on:
                    for number in self._driven():
                        gen.channel(number).output = True
                    output_on = True
                values, response = self._measure(gen, acq, float(f))
                i += 1
                all_f.append(float(f))
                all_r.append(response)
                self._store(values, runfile)
                if bar is not None:
                    bar.update(1)
                if self.on_point is not None:
                    self.on_point(self, i - 1, values)
            batch = list(self.plan.next(np.asarray(all_f), np.asarray(all_r)))
            if bar is not None and batch:
                bar.total = max(bar.total or 0, i + len(batch))
                bar.refresh()

    def _store(self, values, runfile):
        raw = values.pop("_raw", None)
        for k, v in values.items():
            self.points.setdefault(k, []).append(v)
        self._responses.append(values["_response"])
        values.pop("_response", None)
        self.points.pop("_response", None)
        if runfile is not None:
            runfile.append(values, raw=raw, sample_rate=self.sample_rate_hz)
        self._update_q()

    def _settle_time(self, f_hz):
        t = self.settings.settle_periods / f_hz
        q = None
        if self._q_seen is not None:
            q, fq = self._q_seen
        elif self.settings.q_hint is not None:
            q, fq = self.settings.q_hint, f_hz
        if q is not None:
            t += self.settings.ringup_times * q / (math.pi * fq)
        return t

    def _update_q(self, force=False):
        n = len(self.points.get("frequency", ()))
        if n < 5 or (not force and n > 20 and n % 5):
            return
        f = np.asarray(self.points["frequency"], float)
        r = np.asarray(self._responses)
        probe = _plans.AdaptivePlan(float(f.min()) * 0.999 + 1e-9, float(f.max()) * 1.001,
                                    coarse_points=5)
        try:
            peaks = probe.peaks(f, r)
        except Exception:  # noqa: BLE001 - a rough estimate only
            return
        best = self._q_seen
        for d in peaks:
            if d["width"] > 0:
                q = d["f0"] / d["width"]
                if best is None or q > best[0]:
                    best = (min(q, 1e6), d["f0"])
        self._q_seen = best

    def _ensure_length(self, acq, f_hz):
        n = self._record_length(f_hz, self.sample_rate_hz)
        if self.settings.raw:
            n = self._record_length(self.plan.bounds[0], self.sample_rate_hz)
        if n != self._length:
            acq.record_length = n
            self._length = n

    def _acquire(self, acq, f_hz):
        """One averaged set of phasors at `f_hz`, with autorange; returns (phasors, over, rec)."""
        from analysis.phasors import demodulate

        chans = self.acquired_channels
        _, _, ranges = _acq_limits()
        for attempt in range(MAX_AUTORANGE + 1):
            sums = np.zeros(len(chans), complex)
            over = dict.fromkeys(chans, False)
            rec = None
            for _ in range(self.settings.averages):
                rec = acq.acquire(chans)
                x = np.vstack([rec.data[c] for c in chans]).astype(float)
                sums += demodulate(rec.t, x, f_hz)
                for c in chans:
                    over[c] = over[c] or bool(rec.overload.get(c, False))
            phasors = sums / self.settings.averages
            bad = [c for c in chans if over[c]]
            if not bad or not self.settings.autorange or attempt == MAX_AUTORANGE:
                return phasors, over, rec
            raised = False
            for c in bad:
                ch = acq.channels[c]
                current = ch.range
                bigger = [r for r in ranges if r > current * (1 + 1e-9)]
                if bigger:
                    ch.range = bigger[0]
                    raised = True
            if not raised:
                return phasors, over, rec
        return phasors, over, rec  # pragma: no cover

    def _measure(self, gen, acq, f_hz):
        st = self.settings
        for number in self._driven():
            gen.channel(number).frequency = f_hz
        self.station.clock.sleep(self._settle_time(f_hz))
        self._ensure_length(acq, f_hz)
        phasors, over, rec = self._acquire(acq, f_hz)
        gen.check_errors()
        acq.check_errors()
        chans = self.acquired_channels
        values = {"frequency": f_hz, "time": float(self.station.clock.time())}
        for k, c in enumerate(chans):
            values[c] = complex(phasors[k])
        values["overload"] = np.array([over[c] for c in chans])
        values["input_range"] = np.array([float(acq.channels[c]._known("range")) for c in chans])
        self._interlock(values, gen)
        response = self.derive(values)
        values["_response"] = response
        if st.raw and rec is not None:
            values["_raw"] = np.vstack([rec.data[c] for c in chans]).astype("f4")
        return values, response

    def _interlock(self, values, gen):
        st = self.settings
        for c in ("drive", "drive_bar"):
            drive = values.get(c)
            if drive is not None and 2 * abs(drive) > st.max_drive_vpp * 1.05:
                self._safe_off(gen)
                raise Interlock(f"{c} monitor {2 * abs(drive):.3g} Vpp > max_drive_vpp "
                                f"{st.max_drive_vpp:g} Vpp at {values['frequency']:g} Hz; "
                                "output off")
        for c in ("accel_a", "accel_b", "accel_bar"):
            if c in values and abs(values[c]) > st.max_accel:
                self._safe_off(gen)
                raise Interlock(f"{c} amplitude {abs(values[c]):.3g} m/s^2 > max_accel "
                                f"{st.max_accel:g} m/s^2 at {values['frequency']:g} Hz; "
                                "output off")

    # -- resume ----------------------------------------------------------------------------
    def _load_for_resume(self, data):
        self._resume = True
        self.points = {k: list(v) for k, v in data.points.items()}
        self._responses = []
        for i in range(data.n_points):
            values = {k: v[i] for k, v in data.points.items()}
            self._responses.append(self.derive(dict(values)))
        # replay the settle estimate exactly as the interrupted run updated it
        full, self._q_seen = self.points, None
        for m in range(1, data.n_points + 1):
            self.points = {"frequency": full["frequency"][:m]}
            self._update_q()
        self.points = full

    def __call__(self):
        return self.run()


# -------------------------------------------------------------------------------------------
# Cup procedures
# -------------------------------------------------------------------------------------------
def _deg(z):
    return math.degrees(math.atan2(z.imag, z.real))


class _CupProcedure(Procedure):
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
        # Python complex arithmetic throughout, so that values re-derived from a file (numpy
        # scalars) are bit-identical to the live ones (resume)
        force, aa, ab = complex(v["force"]), complex(v["accel_a"]), complex(v["accel_b"])
        drive = complex(v.get("drive", 0))
        a = 0.5 * (aa + ab)
        ref = drive / abs(drive) if abs(drive) > 0 else 1.0
        mt = force / a if a != 0 else complex("nan")
        m = mt - self.cup_mass
        v.update(accel=a, mass_total=mt, effective_mass=m, M1=m.real, M2=m.imag,
                 force_abs=abs(force), force_phase=_deg(force / ref),
                 accel_abs=abs(a), accel_phase=_deg(a / ref),
                 accel_a_abs=abs(aa), accel_b_abs=abs(ab))
        return complex(m) * v["frequency"]  # the plan sees P = |M̃|²


class EmptyCupCalibration(_CupProcedure):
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


class CupSweep(_CupProcedure):
    """Cup sweep of a medium: F, a_A, a_B, a, M̃ = F/a − M_c (paper Eq. `def`).

    Results: the low-frequency limit of M₁ (the static mass), the main resonance of M̃ (peak of
    |M̃|, f_g) and ωM₂ ≥ 0 (passivity) as a fraction of points.
    """

    name = "CupSweep"
    default_contents = "fill"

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


# -------------------------------------------------------------------------------------------
# Bar procedures
# -------------------------------------------------------------------------------------------
def _resonance_dicts(res):
    return [{"f_hz": float(r.f_hz), "q": float(r.q), "alpha": float(r.alpha),
             "omega_real": float(np.real(r.omega)), "omega_imag": float(np.imag(r.omega))}
            for r in res]


def analyse_bar(freq_hz, accel):
    """Half-power f_R, Q and every complex resonance of a bar scan (paper §`sec:resbar`).

    Each resonance is ω_R = 2π f_R (1 − i/2Q) = 2π f_R − iα (Eq. `Q2`), a zero of the rational
    continuation of 1/a (Appendix B); the half-power points are those of P ∝ |a|²/ω²
    (Eq. `power`).
    """
    from analysis.resonances import find_resonances, half_power

    f = np.asarray(freq_hz, float)
    a = np.asarray(accel, complex)
    o = np.argsort(f)
    f, a = f[o], a[o]
    keep = np.concatenate([[True], np.diff(f) > 0])
    f, a = f[keep], a[keep]
    out = {}
    try:
        hp = half_power(f, a)
        inside = int(np.count_nonzero((f >= hp.f_low_hz) & (f <= hp.f_high_hz)))
        out["half_power"] = {"f_hz": float(hp.f_hz), "q": float(hp.q),
                             "f_low_hz": float(hp.f_low_hz), "f_high_hz": float(hp.f_high_hz),
                             "p_peak": float(hp.p_peak), "points_in_width": inside}
        if inside < MIN_POINTS_IN_WIDTH:
            step = float(np.median(np.diff(f))) if f.size > 1 else float("nan")
            out.setdefault("warnings", []).append(
                f"the half-power width {hp.f_high_hz - hp.f_low_hz:.3g} Hz at "
                f"{hp.f_hz:.1f} Hz holds {inside} of the scan's points (step ≈ {step:.3g} Hz): "
                "f_R and Q are not resolved; rescan finer around it or use an adaptive plan.")
    except ValueError as exc:
        out["half_power_error"] = str(exc)
        if "not resolved" in str(exc):
            out.setdefault("warnings", []).append(f"half power: {exc}")
    try:
        # modes narrower than the step: recorded here rather than as a UserWarning
        res, det = find_resonances(f, a, return_details=True, warn_unresolved=False)
        if det["unresolved_message"]:
            out.setdefault("warnings", []).append(f"resonances: {det['unresolved_message']}")
        out["resonances"] = _resonance_dicts(res)
    except ValueError as exc:
        out["resonances"] = []
        out["resonances_error"] = str(exc)
    # the dominant (bar-like) mode: largest P at its frequency
    if out["resonances"]:
        p = np.abs(a) ** 2 / (2 * np.pi * f) ** 2
        heights = [float(np.interp(r["f_hz"], f, p)) for r in out["resonances"]]
        k = int(np.argmax(heights))
        for j, r in enumerate(out["resonances"]):
            r["peak_power"] = heights[j]
            r["kind"] = "bar-like" if j == k else "grain-like"
    return out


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
    The benders are driven from generator channel 2; a(ω) is referred to the phase of its
    monitor, the acquisition input "drive_bar" (the stored ``accel_bar`` phasor is raw, the
    ``phase`` quantity and the analysis use a/drive_bar).
    """

    name = "BarScan"
    generator_channel = 2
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
        w = 2 * math.pi * float(v["frequency"])
        drive = complex(v.get("drive_bar", 0))
        ref = drive / abs(drive) if abs(drive) > 0 else 1.0
        v.update(accel_bar_abs=abs(a), power=abs(a) ** 2 / w**2, phase=_deg(a / ref),
                 accel_ref=complex(a / ref))
        return complex(a / ref)

    def finish(self, points):
        out = analyse_bar(points["frequency"], points["accel_ref"])
        out["n_points"] = len(points["frequency"])
        return out


class RingDown(BarScan):
    """Drive the bar at `frequency_hz` to steady state, switch the drive off, fit the decay.

    The record is triggered by the generator's output switching off (trigger ``OUTPUT_OFF``)
    and fitted by :func:`analysis.ringdown_fit`; α and f are compared with α = π f/Q of the
    scan (`q_scan`; Eq. `Q2`: ω_R = 2π f_R − iα). Result keys: ``resonances`` (fit), ``alpha_scan`` (π f/Q), ``alpha_ratio``.

    Parameters
    ----------
    frequency_hz : float
        Drive frequency (a resonance of the scan).
    q_scan : float, optional
        The scan's Q at that resonance (for the comparison and the settle).
    duration_s : float, optional
        Record length; default 6 decay times π f/Q (or 0.5 s).
    n_modes : int
        Modes fitted.
    """

    name = "RingDown"

    def __init__(self, station, frequency_hz, *, q_scan=None, duration_s=None, n_modes=1,
                 **kw):
        f = _plans._frequency("frequency_hz", frequency_hz)
        if q_scan is not None and not (math.isfinite(q_scan) and q_scan > 0):
            raise ValueError(f"`q_scan` must be a positive number, got {q_scan!r}.")
        self.frequency_hz, self.q_scan = f, q_scan
        if duration_s is None:
            duration_s = 6.0 * q_scan / (math.pi * f) if q_scan else 0.5
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"`duration_s` must be positive, got {duration_s!r}.")
        self.duration_s = float(duration_s)
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) \
                or n_modes < 1:
            raise ValueError(f"`n_modes` must be an integer >= 1, got {n_modes!r}.")
        self.n_modes = int(n_modes)
        settings = kw.pop("settings", None) or Settings()
        if isinstance(settings, dict):
            settings = Settings.from_dict(settings)
        if settings.q_hint is None and q_scan:
            settings.q_hint = float(q_scan)
        if settings.sample_rate_hz is None:
            settings.sample_rate_hz = float(min(max(8 * f, 25600.0), 204800.0))
        self.ring = None
        super().__init__(station, _plans.ListPlan([f]), settings=settings, **kw)

    def extra_settings(self):
        return {"frequency_hz": self.frequency_hz, "q_scan": self.q_scan,
                "duration_s": self.duration_s, "n_modes": self.n_modes}

    def _loop(self, gen, acq, runfile, bar):
        super()._loop(gen, acq, runfile, bar)
        # steady state reached at the plan's single point: now the free decay
        self.control.checkpoint()
        fs = self.sample_rate_hz
        n = int(min(max(256, round(self.duration_s * fs)), _acq_limits()[1][1]))
        acq.record_length = n
        self._length = n
        acq.trigger_source = "OUTPUT_OFF"
        acq.arm()
        gen.channel(self.generator_channel).output = False
        rec = acq.fetch(["accel_bar"])
        acq.trigger_source = "IMMEDIATE"
        gen.check_errors()
        acq.check_errors()
        self.ring = (np.asarray(rec.t, float), np.asarray(rec.data["accel_bar"], float))

    def _extra_result(self):
        return {"ring": self.ring} if self.ring is not None else {}

    def _write_extra(self, runfile):
        if self.ring is None:
            return
        t, x = self.ring
        runfile.add_nxdata("ringdown_plot", {
            "time": (t, "s", "time after the drive switched off"),
            "accel_bar": (x, "m/s^2", "bar acceleration (free decay)")},
            signal="accel_bar", axes="time", title="ring-down", default=True)

    def finish(self, points):
        from analysis.ringdown import ringdown_fit

        t, x = self.ring
        res = ringdown_fit(t, x, n_modes=self.n_modes)
        out = {"resonances": _resonance_dicts(res)}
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


# -------------------------------------------------------------------------------------------
# Prediction (no instruments): §sec:timo, Appendices A and B
# -------------------------------------------------------------------------------------------
#: The paper's cavity bar (§`sec:resbar`) and cavity (§`sec:expproc`).
PAPER_BAR = {"length": 0.2032, "width": 0.0381, "thickness": 0.0318, "density": 7830.0,
             "vc": 5800.0, "vs": 3100.0}
PAPER_CAVITY = {"cavity_radius": 0.0254 / 2, "cavity_depth": 0.0307}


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
        Geometry (defaults: the paper's, :data:`PAPER_BAR`, :data:`PAPER_CAVITY`).
    method, rtol : continuation method and tolerance.
    """

    name = "Prediction"

    def __init__(self, freq_hz, effective_mass, f0_hz, *, q0=None, measured=None,
                 band_hz=None, bar=None, cavity=None, method="aaa", rtol=None,
                 drive_position=None):
        from analysis._validate import frequency_axis

        f = np.asarray(freq_hz, float)
        m = np.asarray(effective_mass, complex)
        o = np.argsort(f)
        self.freq_hz = frequency_axis("freq_hz", f[o], min_size=4, positive=True)
        self.effective_mass = m[o]
        self.f0_hz = _plans._frequency("f0_hz", f0_hz)
        self.q0 = q0
        self.measured = list(measured or [])
        self.band_hz = tuple(band_hz) if band_hz else (self.freq_hz[0], self.freq_hz[-1])
        self.bar = dict(PAPER_BAR, **(bar or {}))
        self.cavity = dict(PAPER_CAVITY, **(cavity or {}))
        self.method = method
        self.rtol = rtol
        self.drive_position = drive_position

    def run(self):
        from analysis import beams
        from analysis.rational import continuation

        w = 2 * np.pi * self.freq_hz
        rtol = self.rtol
        if rtol is None and self.method == "aaa":
            from analysis.resonances import estimate_noise
            rtol = max(1e-6, 3 * estimate_noise(self.effective_mass))
        self.continued = continuation(w, self.effective_mass, method=self.method, rtol=rtol)
        loss = 0.0 if not self.q0 else 1.0 / float(self.q0)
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
        predicted = _resonance_dicts(uniq)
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


def match_modes(measured, predicted):
    """Pair measured and predicted modes (nearest in the complex plane, greedy)."""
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
    rows.sort(key=lambda r: (r["measured"] or r["predicted"])["f_hz"])
    return rows


def format_table(table):
    """The measured-vs-predicted table as text."""
    lines = [f"{'measured f_R (Hz)':>18} {'Q':>8} {'alpha (1/s)':>12} | "
             f"{'predicted f_R (Hz)':>18} {'Q':>8} {'alpha (1/s)':>12} | kind"]
    lines.append("-" * len(lines[0]))

    def cell(r):
        if r is None:
            return f"{'—':>18} {'—':>8} {'—':>12}"
        return f"{r['f_hz']:18.1f} {r['q']:8.1f} {r['alpha']:12.2f}"

    for row in table:
        kind = (row["measured"] or row["predicted"]).get("kind", "")
        pk = (row["predicted"] or {}).get("kind")
        if row["measured"] and pk and pk != kind:
            kind = f"{kind} (pred. {pk})"
        lines.append(f"{cell(row['measured'])} | {cell(row['predicted'])} | {kind}")
    return "\n".join(lines)


# -------------------------------------------------------------------------------------------
# Resume
# -------------------------------------------------------------------------------------------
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
    elif issubclass(cls, _CupProcedure):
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
