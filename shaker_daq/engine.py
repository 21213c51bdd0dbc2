"""The engine: a procedure runs a frequency plan point by point and returns a :class:`Result`.

A procedure is handed a :class:`~shaker_daq.station.Station` and never knows whether the
instruments are simulated. At each point of its plan it sets the generator frequency, settles
(a number of periods plus ``ringup_times`` ring-up times Q/(πf) of the sharpest resonance seen
so far, through the clock), acquires ``averages`` records of all channels through the
acquisition interface (:class:`instruments.Recorder`, here the InfiniiVision scope), each
triggered by the generator's SYNC on the scope's EXT TRIG so that it starts at the drive's
phase 0, checks each record's peaks against the safety interlock, demodulates it to phasors
(e^(−iωt), :func:`analysis.phasors.demodulate`) referred to the drive's phase
(:func:`~shaker_daq.acquire.refer_to_drive`: the drive monitor's phasor if one is cabled, else the SYNC phase
:data:`~shaker_daq.acquire.SYNC_DRIVE`, so that averaging is coherent), averages them, checks the error
queues and overloads (autorange or flag), and writes the point
(:mod:`shaker_daq.storage`). Pause, resume and abort are thread-safe
(:class:`~shaker_daq.control.RunControl`); cleanup in ``finally`` switches every generator
output off. The paper's procedures are subclasses: :mod:`shaker_daq.cup`,
:mod:`shaker_daq.bar`.
"""

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from analysis.resonances import peaks as power_peaks
from instruments import InfiniiVisionScope, SignalGenerator
from instruments.generator import FREQUENCY_RANGE
from shaker_daq import plans as _plans
from shaker_daq.acquire import PointAcquisition
from shaker_daq.control import Aborted, Interlock, RunControl
from shaker_daq.settings import Settings
from shaker_daq.station import IdentityError, check_identity
from shaker_daq.storage import Quantity, RunFile

__all__ = ["Procedure", "Result", "CUP_CHANNELS", "BAR_CHANNELS"]

#: Channels of the cup experiment and of the bar experiment (a drive monitor, "drive" or
#: "drive_bar", is optional: wired, it is recorded and used as the phase reference).
CUP_CHANNELS = ("force", "accel_a", "accel_b")
BAR_CHANNELS = ("accel_bar",)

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


def phase_deg(z):
    """Phase of the complex number `z` in degrees."""
    return math.degrees(math.atan2(z.imag, z.real))


def _generator_range():
    """The generator's sine range (Hz), from its driver."""
    return FREQUENCY_RANGE


def _acq_limits():
    """Sample-rate range, record-length range and input ranges, from the acquisition driver."""
    return (InfiniiVisionScope.SAMPLE_RATE_RANGE, InfiniiVisionScope.RECORD_LENGTH_RANGE,
            InfiniiVisionScope.INPUT_RANGES)


class Procedure(PointAcquisition):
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
        HDF5 file written point by point (none: keep the data in memory only). An existing
        file is refused (ValueError) unless `overwrite`; continue one with
        :func:`shaker_daq.resume`.
    overwrite : bool
        Replace an existing `out`.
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
    #: Generator channel kept on at the same frequency, or None.
    reference_channel = None
    #: Monitor of the driven generator channel, if the station cables one to the scope:
    #: every record is then referred to its phase (else to the SYNC phase).
    drive_channel = "drive"
    channels = CUP_CHANNELS
    default_contents = None
    default_plan_log = False
    #: NXentry of the run file this procedure writes (a preceding stage has its own name).
    entry = "entry"

    def __init__(self, station, plan, *, settings=None, out=None, contents="default",
                 control=None, on_point=None, progress=False, sample=None, title=None,
                 overwrite=False):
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
        self.overwrite = bool(overwrite)
        if self.out is not None and os.path.lexists(self.out) and not self.overwrite:
            raise ValueError(f"`out` {self.out} exists (an earlier run); give another file, "
                             f"continue it with shaker_daq.resume({self.out!r}), or pass "
                             "overwrite=True.")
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
        #: A procedure run first into the same file, its own NXentry (e.g. the empty-cup
        #: calibration of a sweep); its result is handed to :meth:`take_prelude`.
        self.prelude = None
        self.prelude_result = None
        self._stages = None  # the run's stages, written with the first skeleton
        self._limit_changes = {}  # safety limits changed by a resume (recorded in the file)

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
            q.append(Quantity(c, "c16", units.get(c, ""),
                              f"{c} phasor (e^-iwt, peak), referred to the phase of "
                              f"{self.drive_channel}"))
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

    def take_prelude(self, result):
        """Use the complete result of :attr:`prelude` (e.g. M_c) before this stage runs."""

    def spec(self):
        """What resume needs to build this procedure again (stored with a preceding stage)."""
        return {"entry": self.entry, "procedure": self.name, "plan": self.plan.to_dict(),
                "settings": self.settings.to_dict(), "extra": self.extra_settings(),
                "contents": self.contents, "sample": self.sample, "title": self.title}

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

        A :attr:`prelude` runs first, into its own entry of the same file; this stage runs
        only if it completes. Faults (instrument errors, timeouts, disconnects) end the run
        as ``failed`` with their message; every finished point stays in the file. The
        outputs are switched off in every case.
        """
        with self.control.running():
            pre = self.prelude
            if pre is not None and not self._resume:
                if self.prelude_result is None or not self.prelude_result.ok:
                    pre._stages = [{"entry": pre.entry, "procedure": pre.name}, self.spec()]
                    self.prelude_result = pre._run()
                if not self.prelude_result.ok:
                    r = self.prelude_result
                    return self._stopped(r.status, f"{r.procedure}: {r.message}")
                try:
                    self.take_prelude(self.prelude_result)
                except ValueError as exc:
                    return self._stopped("failed", str(exc))
            return self._run()

    def _stopped(self, status, message):
        """The Result of a run that ended before this stage started."""
        pre = self.prelude_result
        self.result = Result(self.name, status, message, self.out, {}, {}, pre.wall_time_s,
                             {"prelude": pre})
        return self.result

    def _run(self):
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
            if addr["generator"] == addr["scope"]:
                raise IdentityError(f"the generator and the scope have the same address "
                                    f"{addr['generator']}; give each its own.")
            acq = InfiniiVisionScope(rm, addr["scope"], timeout_ms=st.timeout_ms,
                                     sensors=getattr(self.station, "sensors", None))
            self._gen, self._acq = gen, acq
            check_identity(gen, "generator")
            check_identity(acq, "scope")
            self._configure(gen, acq)
            runfile = self._open_file(gen, acq)
            if self.progress:
                # disable=None: no bar (no carriage-return lines) unless stderr is a terminal
                bar = tqdm(total=self.plan.estimated_points, desc=self.name, unit="pt",
                           leave=False, disable=None)
                bar.update(len(self.points.get("frequency", ())))
            self._loop(gen, acq, runfile, bar)
            self.control.checkpoint()  # an abort after the last point: no analysis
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
        extra = self._extra_result()
        if self.prelude_result is not None:
            extra["prelude"] = self.prelude_result
        self.result = Result(self.name, status, message, self.out,
                             {k: np.asarray(v) for k, v in self.points.items()}, results,
                             time.perf_counter() - t_wall, extra)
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
        # the driven channel's SYNC (cabled to the scope's EXT TRIG) starts every record
        gen.sync_source = f"CH{self.generator_channel}"
        gen.sync = True
        acq.trigger_source = "SYNC"
        acq.trigger_delay = 0.0
        acq.sample_rate = self.sample_rate_hz
        self._all_channels = list(acq.channels)
        self._units = {name: ch.units for name, ch in acq.channels.items()}
        missing = [c for c in self.channels if c not in self._all_channels]
        if missing:
            raise ValueError(f"the scope has no input for {', '.join(missing)} (its channels: "
                             f"{', '.join(self._all_channels)}); wire them in the station "
                             "file.")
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
            runfile = RunFile.reopen(self.out, self.entry)
            if self._limit_changes:
                runfile.change_settings(self._limit_changes)
            return runfile
        instruments = {}
        for name, inst in (("generator", gen), ("scope", acq)):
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
            raw_samples=raw_n, title=self.title or f"{self.name} ({self.plan.kind} plan)",
            entry=self.entry, overwrite=self.overwrite, add=self.prelude is not None,
            stages=self._stages)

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
        try:
            found = power_peaks(f, r)
        except Exception:  # noqa: BLE001 - a rough estimate only
            return
        best = self._q_seen
        for d in found:
            if d.width_hz > 0:
                q = d.f_hz / d.width_hz
                if best is None or q > best[0]:
                    best = (min(q, 1e6), d.f_hz)
        self._q_seen = best

    def _ensure_length(self, acq, f_hz):
        n = self._record_length(f_hz, self.sample_rate_hz)
        if self.settings.raw:
            n = self._record_length(self.plan.bounds[0], self.sample_rate_hz)
        if n != self._length:
            acq.record_length = n
            self._length = n

    def _measure(self, gen, acq, f_hz):
        st = self.settings
        for number in self._driven():
            gen.channel(number).frequency = f_hz
        self.station.clock.sleep(self._settle_time(f_hz))
        self._ensure_length(acq, f_hz)
        phasors, over, rec = self._acquire(gen, acq, f_hz)
        gen.check_errors()
        acq.check_errors()
        chans = self.acquired_channels
        values = {"frequency": f_hz, "time": float(self.station.clock.time())}
        for k, c in enumerate(chans):
            values[c] = complex(phasors[k])
        values["overload"] = np.array([over[c] for c in chans])
        values["input_range"] = np.array([float(acq.channels[c].range) for c in chans])
        response = self.derive(values)
        values["_response"] = response
        if st.raw and rec is not None:
            values["_raw"] = np.vstack([rec.data[c] for c in chans]).astype("f4")
        return values, response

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


