"""HDF5 run files, NeXus-style (DESIGN.md, Storage), written and flushed point by point.

Layout of one run file::

    /                          @default = "entry", @creator, @file_name, @HDF5_Version,
                               @stages_json (a run of several stages, see below)
    /calibration    NXentry    optional: a stage that precedes the main one (the empty-cup
                               calibration of a sweep, the scan before a ring-down); same
                               layout as /entry
    /entry          NXentry    @default = <nxdata>, @status, @message
        title, start_time, end_time, program_name (@version), definition-free
        plan        NXparameters   @kind …, plan_json (the plan, see shaker_daq.plans)
        procedure   NXparameters   name, settings_json (every setting of the run)
        station     NXcollection   kind (virtual | visa), scene, seed, params_json, addresses
        instrument  NXinstrument   one NXcollection per instrument: idn, snapshot_json, attrs
        sample      NXsample       name, mass, fill_height, preparation_protocol,
                                   relative_humidity, temperature, medium
        points      NXcollection   one resizable dataset per quantity (frequency, complex
                                   phasors, flags), each with @units, @long_name
        <nxdata>    NXdata         @signal, @axes, @auxiliary_signals: hard links into points
        raw         NXcollection   optional: records (n, channel, sample) float32, chunked, gzip
        results     NXcollection   written at the end (resonances, M_c, ...)

Every dataset carries ``long_name`` and ``units``. Log axes carry both
``@axes_scale_types`` (on the NXdata, NeXus) and ``@SILX_style`` with ``axes_scale_type``.
Complex quantities are complex datasets.

Crash safety: an entry's skeleton is written under a temporary name in the same folder
(``.NAME.PID.partial``; for a later stage, a copy of the file), closed, synced and renamed onto
the target, so the target is never a half-written skeleton. After every point the datasets
are resized, written, ``@points_done`` is raised and the file is flushed, so that a process
killed at any moment (``kill -9``) leaves either no file or a readable one holding every
finished point, with ``@status`` still ``running``. One run is one file: a stage that precedes
the main procedure is its own NXentry, ``@stages_json`` lists the stages (with what the next
one needs), and the root ``@default`` names the latest. :func:`read_run` reads an entry back;
:mod:`shaker_daq.resume` resumes whichever stage was interrupted.
"""

import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

__all__ = ["Quantity", "RunFile", "RunData", "read_run", "run_stages", "STATUSES"]

STATUSES = ("running", "complete", "aborted", "failed")


@dataclass(frozen=True)
class Quantity:
    """One per-point dataset: name, dtype ("f8", "c16", "i1", "bool"), units, long name."""

    name: str
    dtype: str = "f8"
    units: str = ""
    long_name: str = ""
    shape: tuple = ()


def _now():
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _str(group, name, value, **attrs):
    ds = group.create_dataset(name, data=str(value), dtype=h5py.string_dtype())
    attrs.setdefault("long_name", name.replace("_", " "))
    attrs.setdefault("units", "")
    for k, v in attrs.items():
        ds.attrs[k] = v
    return ds


def _versions():
    """Versions of the software that wrote a file."""
    import importlib.metadata as md

    out = {}
    for pkg in ("shaker-daq", "numpy", "scipy", "h5py", "pyvisa", "pyvisa-sim"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def _attr_value(v):
    if v is None:
        return "None"
    if isinstance(v, (bool, int, float, str, np.number)):
        return v
    if isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v) and v:
        return np.asarray(v, dtype=float)
    return json.dumps(v, default=str)


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=str))


class RunFile:
    """One NXentry of a run file open for writing, point by point. Use :meth:`create` or
    :meth:`reopen`."""

    def __init__(self, h5, path, entry="entry"):
        self.h5 = h5
        self.path = str(path)
        self.entry = h5[entry]
        self.points = self.entry["points"]
        self.quantities = [
            Quantity(n, self.points[n].attrs.get("dtype_code", "f8"),
                     self.points[n].attrs.get("units", ""), self.points[n].attrs.get("long_name", ""),
                     tuple(self.points[n].shape[1:]))
            for n in json.loads(self.points.attrs["order"])
        ]
        self._ds = {q.name: self.points[q.name] for q in self.quantities}
        self.raw = self.entry["raw"]["records"] if "raw" in self.entry else None
        self._raw_rate = self.entry["raw"]["sample_rate"] if self.raw is not None else None
        self._n = int(min([int(self.points.attrs["points_done"]),
                           *[ds.shape[0] for ds in self._ds.values()]]))

    # -- creation ----------------------------------------------------------------------------
    @classmethod
    def create(cls, path, *, procedure, plan, settings, quantities, nxdata, station=None,
               instruments=None, sample=None, raw_channels=None, raw_samples=None, title=None,
               version=None, entry="entry", overwrite=False, add=False, stages=None):
        """Write the skeleton of an NXentry (every group, attribute and empty dataset) and
        publish it atomically; return it open for appending.

        The skeleton is written under a temporary name in the same folder (a copy of the
        file when `add`), closed, synced and renamed onto `path`: at any moment `path` is
        either absent, the previous complete file, or a complete skeleton.

        Parameters
        ----------
        path : str or Path
            Output file. An existing file is refused (FileExistsError) unless `overwrite`
            or `add`.
        entry : str
            Name of the NXentry (``"entry"``; a preceding stage such as ``"calibration"``).
        add : bool
            Add the entry to the existing run file `path` (a later stage of one run).
        stages : list of dict, optional
            The run's stages in order (``{"entry", "procedure", ...}``), stored as the root
            attribute ``stages_json`` for resume.
        procedure : str
            Procedure name (e.g. "CupSweep").
        plan : dict
            ``Plan.to_dict()``.
        settings : dict
            Every setting of the run (JSON-able).
        quantities : list of Quantity
            The per-point datasets; the first must be ``frequency``.
        nxdata : list of dict
            NXdata groups: ``{"name", "signal", "axes", "auxiliary_signals", "log_x", "title"}``;
            the first is the default plot. Names refer to `quantities`.
        station, instruments, sample : dict, optional
            Rig description (for resume), instrument snapshots ({name: {"idn", "snapshot"}}),
            sample description (``mass`` kg, ``fill_height`` m, ``preparation_protocol``,
            ``relative_humidity``, ``temperature`` °C, ``name``, ``medium``).
        raw_channels, raw_samples : list of str, int, optional
            Store raw records of these channels with this many samples per record.
        """
        from shaker_daq import __version__

        version = __version__ if version is None else version
        if not quantities or quantities[0].name != "frequency":
            raise ValueError("`quantities` must start with the `frequency` quantity.")
        path = Path(path)
        if add and not path.is_file():
            raise FileNotFoundError(f"{path}: no run file to add the entry {entry!r} to.")
        if path.exists() and not (overwrite or add):
            raise FileExistsError(f"{path} exists; pass overwrite=True to replace it.")
        _remove_stale_partials(path)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
        if add:
            shutil.copyfile(path, tmp)
        h5 = h5py.File(tmp, "r+" if add else "w")
        try:
            if add and entry in h5:
                raise ValueError(f"{path} already holds an entry {entry!r}.")
            h5.attrs["default"] = entry
            if not add:
                h5.attrs["creator"] = f"shaker-daq {version}"
                h5.attrs["file_name"] = str(path)
                h5.attrs["file_time"] = _now()
                h5.attrs["HDF5_Version"] = h5py.version.hdf5_version
                h5.attrs["h5py_version"] = h5py.version.version
                h5.attrs["NX_class"] = "NXroot"
            if stages is not None:
                h5.attrs["stages_json"] = json.dumps(_jsonable(stages))
            entry_name = entry
            entry = h5.create_group(entry_name)
            entry.attrs["NX_class"] = "NXentry"
            entry.attrs["default"] = nxdata[0]["name"]
            entry.attrs["status"] = "running"
            entry.attrs["message"] = ""
            _str(entry, "title", title or procedure)
            _str(entry, "start_time", _now())
            prog = _str(entry, "program_name", "shaker-daq", version=version)
            prog.attrs["configuration"] = json.dumps(_versions())
            _str(entry, "experiment_description", procedure)

            g = entry.create_group("plan")
            g.attrs["NX_class"] = "NXparameters"
            for k, v in plan.items():
                g.attrs[k] = _attr_value(v)
            _str(g, "plan_json", json.dumps(plan))

            g = entry.create_group("procedure")
            g.attrs["NX_class"] = "NXparameters"
            _str(g, "name", procedure)
            _str(g, "settings_json", json.dumps(_jsonable(settings)))
            for k, v in settings.items():
                g.attrs[k] = _attr_value(v)

            g = entry.create_group("station")
            g.attrs["NX_class"] = "NXcollection"
            _str(g, "station_json", json.dumps(_jsonable(station or {})))
            for k, v in (station or {}).items():
                g.attrs[k] = _attr_value(v)

            g = entry.create_group("instrument")
            g.attrs["NX_class"] = "NXinstrument"
            _str(g, "name", "shaker-daq rig")
            for name, info in (instruments or {}).items():
                sub = g.create_group(name)
                sub.attrs["NX_class"] = "NXcollection"
                _str(sub, "idn", info.get("idn", ""))
                snap = _jsonable(info.get("snapshot", {}))
                _str(sub, "snapshot_json", json.dumps(snap))
                _flat_attrs(sub, snap)

            g = entry.create_group("sample")
            g.attrs["NX_class"] = "NXsample"
            sample = dict(sample or {})
            _str(g, "name", sample.pop("name", "cup contents"))
            units = {"mass": "kg", "fill_height": "m", "relative_humidity": "",
                     "temperature": "degC", "grain_mass": "kg", "static_mass": "kg"}
            for k, v in sample.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    ds = g.create_dataset(k, data=float(v))
                    ds.attrs["units"] = units.get(k, "")
                    ds.attrs["long_name"] = k.replace("_", " ")
                else:
                    _str(g, k, v, long_name=k.replace("_", " "), units="")

            pts = entry.create_group("points")
            pts.attrs["NX_class"] = "NXcollection"
            pts.attrs["order"] = json.dumps([q.name for q in quantities])
            pts.attrs["points_done"] = 0
            for q in quantities:
                dt = np.bool_ if q.dtype == "bool" else np.dtype(q.dtype)
                shape = tuple(q.shape)
                ds = pts.create_dataset(q.name, shape=(0, *shape), maxshape=(None, *shape),
                                        dtype=dt, chunks=(256, *shape))
                ds.attrs["units"] = q.units
                ds.attrs["long_name"] = q.long_name or q.name
                ds.attrs["dtype_code"] = q.dtype

            for spec in nxdata:
                nx = entry.create_group(spec["name"])
                nx.attrs["NX_class"] = "NXdata"
                nx.attrs["signal"] = spec["signal"]
                axes = spec.get("axes", "frequency")
                nx.attrs["axes"] = axes
                nx.attrs[f"{axes}_indices"] = 0
                aux = list(spec.get("auxiliary_signals", []))
                if aux:
                    nx.attrs["auxiliary_signals"] = aux
                if spec.get("title"):
                    _str(nx, "title", spec["title"])
                _scale_attrs(nx, spec.get("log_x", False), spec.get("log_y", False))
                for name in [axes, spec["signal"], *aux]:
                    nx[name] = pts[name]

            if raw_channels:
                g = entry.create_group("raw")
                g.attrs["NX_class"] = "NXcollection"
                g.attrs["channels"] = list(raw_channels)
                ds = g.create_dataset(
                    "records", shape=(0, len(raw_channels), int(raw_samples)),
                    maxshape=(None, len(raw_channels), int(raw_samples)), dtype="f4",
                    chunks=(1, len(raw_channels), int(raw_samples)), compression="gzip",
                    compression_opts=4, shuffle=True)
                ds.attrs["units"] = "engineering units per channel (see @channel_units)"
                ds.attrs["long_name"] = "raw records (point, channel, sample)"
                g.create_dataset("sample_rate", shape=(0,), maxshape=(None,), dtype="f8",
                                 chunks=(256,)).attrs.update({"units": "Hz",
                                                              "long_name": "sample rate"})
        except BaseException:
            h5.close()
            tmp.unlink(missing_ok=True)
            raise
        h5.close()
        _publish(tmp, path, replace=overwrite or add)
        return cls(h5py.File(path, "r+"), path, entry_name)

    @classmethod
    def reopen(cls, path, entry="entry"):
        """Open an entry of an existing run file for appending (resume); trims partial
        points."""
        h5 = h5py.File(path, "r+")
        if entry not in h5:
            h5.close()
            raise ValueError(f"{path} holds no entry {entry!r}.")
        run = cls(h5, path, entry)
        n = run.points_done
        for q in run.quantities:
            run._ds[q.name].resize(n, axis=0)
        if run.raw is not None and run.raw.shape[0] > n:
            run.raw.resize(n, axis=0)
            run._raw_rate.resize((n,))
        run.points.attrs["points_done"] = n
        run.set_status("running", "")
        return run

    # -- writing -----------------------------------------------------------------------------
    @property
    def points_done(self):
        """Number of complete points (the smallest dataset length and the counter)."""
        return self._n

    def append(self, values, raw=None, sample_rate=None):
        """Append one point (`values`: quantity name -> value; missing ones are NaN), flush.

        Every dataset is resized and written first; the ``@points_done`` counter is raised
        last, then the file is flushed.
        """
        n = self._n
        for q in self.quantities:
            ds = self._ds[q.name]
            ds.resize(n + 1, axis=0)
            v = values.get(q.name)
            if v is None:
                v = False if q.dtype == "bool" else (0 if q.dtype.startswith("i") else np.nan)
            ds[n] = v
        if self.raw is not None and raw is not None:
            self.raw.resize(n + 1, axis=0)
            self.raw[n] = raw
            self._raw_rate.resize((n + 1,))
            self._raw_rate[n] = np.nan if sample_rate is None else sample_rate
        self._n = n + 1
        self.points.attrs["points_done"] = n + 1
        self.h5.flush()

    def set_status(self, status, message=""):
        """Set @status (running, complete, aborted, failed) and @message; flush."""
        if status not in STATUSES:
            raise ValueError(f"`status` must be one of {STATUSES}, got {status!r}.")
        self.entry.attrs["status"] = status
        self.entry.attrs["message"] = str(message)
        if status != "running":
            if "end_time" in self.entry:
                del self.entry["end_time"]
            _str(self.entry, "end_time", _now())
        self.h5.flush()

    def change_settings(self, changes):
        """Record settings changed on resume (e.g. a safety limit): ``settings_json`` and
        the attributes take the new values, ``changes_json`` lists every change with the
        time and the number of points done before it."""
        g = self.entry["procedure"]
        settings = json.loads(g["settings_json"].asstr()[()])
        log = json.loads(g["changes_json"].asstr()[()]) if "changes_json" in g else []
        log.append({"time": _now(), "points_done": self.points_done,
                    "changes": {k: {"old": settings.get(k), "new": v}
                                for k, v in changes.items()}})
        settings.update(changes)
        for name, value in (("settings_json", settings), ("changes_json", log)):
            if name in g:
                del g[name]
            _str(g, name, json.dumps(_jsonable(value)))
        for k, v in changes.items():
            g.attrs[k] = _attr_value(v)
        self.h5.flush()

    def write_results(self, results):
        """Store `results` (dict of scalars/arrays/strings/lists of dicts) under entry/results."""
        if "results" in self.entry:
            del self.entry["results"]
        g = self.entry.create_group("results")
        g.attrs["NX_class"] = "NXcollection"
        _write_tree(g, results)
        self.h5.flush()

    def add_nxdata(self, name, columns, signal, axes, *, auxiliary_signals=(), log_x=False,
                   title=None, default=False):
        """Write a complete NXdata group from arrays: `columns` name -> (array, units, long_name)."""
        if name in self.entry:
            del self.entry[name]
        nx = self.entry.create_group(name)
        nx.attrs["NX_class"] = "NXdata"
        nx.attrs["signal"] = signal
        nx.attrs["axes"] = axes
        nx.attrs[f"{axes}_indices"] = 0
        if auxiliary_signals:
            nx.attrs["auxiliary_signals"] = list(auxiliary_signals)
        if title:
            _str(nx, "title", title)
        _scale_attrs(nx, log_x, False)
        for col, (arr, units, long_name) in columns.items():
            ds = nx.create_dataset(col, data=np.asarray(arr))
            ds.attrs["units"] = units
            ds.attrs["long_name"] = long_name
        if default:
            self.entry.attrs["default"] = name
        self.h5.flush()

    def close(self):
        if self.h5.id.valid:
            self.h5.flush()
            self.h5.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _publish(tmp, path, replace):
    """Sync the finished file `tmp` to disk and rename it onto `path` atomically (without
    `replace`, never over an existing file: FileExistsError)."""
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    try:
        if replace:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)  # atomic, and fails if `path` appeared meanwhile
            except FileExistsError:
                raise FileExistsError(f"{path} exists; pass overwrite=True to replace it.") \
                    from None
            except OSError:  # a filesystem without hard links
                if path.exists():
                    raise FileExistsError(f"{path} exists; pass overwrite=True to replace "
                                          "it.") from None
                os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _remove_stale_partials(path):
    """Remove temporary skeletons of `path` left by writers that were killed."""
    for tmp in path.parent.glob(f".{path.name}.*.partial"):
        try:
            pid = int(tmp.name[len(path.name) + 2:-len(".partial")])
            os.kill(pid, 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
        except (ValueError, OSError):
            continue


def _scale_attrs(nx, log_x, log_y):
    """Axis/signal scale hints: NeXus ``@axes_scale_types`` and silx's ``@SILX_style`` JSON."""
    if not (log_x or log_y):
        return
    x = "log" if log_x else "linear"
    nx.attrs["axes_scale_types"] = [x]
    style = {"axes_scale_types": [x], "axes_scale_type": x}
    if log_y:
        style["signal_scale_type"] = "log"
    nx.attrs["SILX_style"] = json.dumps(style)


def _flat_attrs(group, snap, prefix=""):
    for k, v in snap.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            _flat_attrs(group, v, prefix=f"{key}.")
        else:
            try:
                group.attrs[key] = _attr_value(v)
            except (TypeError, ValueError):
                group.attrs[key] = str(v)


def _write_tree(group, tree):
    for k, v in tree.items():
        if isinstance(v, dict):
            sub = group.create_group(k)
            sub.attrs["NX_class"] = "NXcollection"
            _write_tree(sub, v)
        elif isinstance(v, str):
            _str(group, k, v)
        elif isinstance(v, (list, tuple)) and v and isinstance(v[0], (dict, str)):
            _str(group, k + "_json", json.dumps(_jsonable(v)))
        elif v is None:
            continue
        else:
            arr = np.asarray(v)
            if arr.dtype == object:
                _str(group, k + "_json", json.dumps(_jsonable(v)))
            else:
                ds = group.create_dataset(k, data=arr)
                ds.attrs["long_name"] = k.replace("_", " ")
                ds.attrs["units"] = _RESULT_UNITS.get(k, "")


_RESULT_UNITS = {"cup_mass": "kg", "cup_mass_std": "kg", "cup_mass_imag": "kg",
                 "low_frequency_mass": "kg", "peak_abs_mass": "kg", "low_frequency_hz": "Hz",
                 "peak_hz": "Hz", "f_hz": "Hz", "f_low_hz": "Hz", "f_high_hz": "Hz",
                 "alpha": "1/s", "alpha_scan": "1/s", "omega_real": "rad/s",
                 "omega_imag": "rad/s", "p_peak": "a.u."}


def _read_tree(group):
    out = {}
    for k, v in group.items():
        if isinstance(v, h5py.Group):
            out[k] = _read_tree(v)
        elif k.endswith("_json"):
            out[k[:-5]] = json.loads(v.asstr()[()])
        elif v.dtype.kind in "OSU":
            out[k] = v.asstr()[()]
        else:
            val = v[()]
            out[k] = val.item() if np.ndim(val) == 0 else val
    return out


@dataclass
class RunData:
    """A run file read back: metadata, per-point arrays (complete points only), results."""

    path: str
    procedure: str
    status: str
    message: str
    plan: dict
    settings: dict
    station: dict
    sample: dict
    instruments: dict
    points: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)
    raw: np.ndarray | None = None
    entry: str = "entry"
    stages: list = field(default_factory=list)

    @property
    def n_points(self):
        return len(self.points.get("frequency", ()))

    @property
    def complete(self):
        return self.status == "complete"


def run_stages(h5):
    """The stages of the run in an open file, in order: ``[{"entry", "procedure", ...}]``
    (one ``entry`` stage for a single-procedure file)."""
    if "stages_json" in h5.attrs:
        return json.loads(h5.attrs["stages_json"])
    return [{"entry": "entry"}]


def read_run(path, raw=False, entry=None):
    """Read one entry of a run file (any status) into a :class:`RunData`.

    `entry` None reads the file's default entry (the latest stage written). Only complete
    points are returned (a killed writer may have resized some datasets for a point it
    never finished).
    """
    with h5py.File(path, "r") as h5:
        if entry is None:
            entry = h5.attrs.get("default", "entry")
            entry = entry if isinstance(entry, str) and entry in h5 else "entry"
        if entry not in h5 or "points" not in h5[entry]:
            raise ValueError(f"{path} is not a shaker-daq run file (no /{entry}/points).")
        name, stages = entry, run_stages(h5)
        entry = h5[name]
        pts = entry["points"]
        order = json.loads(pts.attrs["order"])
        n = int(min([int(pts.attrs["points_done"]), *[pts[k].shape[0] for k in order]]))
        points = {k: pts[k][:n] for k in order}
        sample = {}
        for k, v in entry["sample"].items():
            sample[k] = v.asstr()[()] if v.dtype.kind in "OSU" else float(v[()])
        instruments = {}
        for k, v in entry["instrument"].items():
            if isinstance(v, h5py.Group):
                instruments[k] = {"idn": v["idn"].asstr()[()],
                                  "snapshot": json.loads(v["snapshot_json"].asstr()[()])}
        results = _read_tree(entry["results"]) if "results" in entry else {}
        records = None
        if raw and "raw" in entry:
            records = entry["raw"]["records"][:n]
        return RunData(
            path=str(path),
            procedure=entry["procedure"]["name"].asstr()[()],
            status=str(entry.attrs["status"]),
            message=str(entry.attrs.get("message", "")),
            plan=json.loads(entry["plan"]["plan_json"].asstr()[()]),
            settings=json.loads(entry["procedure"]["settings_json"].asstr()[()]),
            station=json.loads(entry["station"]["station_json"].asstr()[()]),
            sample=sample,
            instruments=instruments,
            points=points,
            results=results,
            raw=records,
            entry=name,
            stages=stages,
        )


def write_modes_file(path, prediction):
    """Write a :class:`~shaker_daq.prediction.Prediction` result as a NeXus file.

    NXdata ``predicted`` (default) and ``measured``: Im f = −α/2π against Re f, with Q, α and
    the bar-like / grain-like mark of each mode; the table as JSON.
    """
    from shaker_daq import __version__

    with h5py.File(path, "w") as h5:
        h5.attrs["default"] = "entry"
        h5.attrs["NX_class"] = "NXroot"
        h5.attrs["creator"] = f"shaker-daq {__version__}"
        entry = h5.create_group("entry")
        entry.attrs["NX_class"] = "NXentry"
        entry.attrs["status"] = "complete"
        entry.attrs["message"] = ""
        _str(entry, "title", "Prediction: loaded-bar complex modes from the cup's M̃ (§sec:timo)")
        _str(entry, "program_name", "shaker-daq", version=__version__)
        names = []
        for key in ("predicted", "measured"):
            rows = sorted(prediction.get(key) or [], key=lambda r: r["f_hz"])
            if not rows:
                continue
            names.append(key)
            nx = entry.create_group(key)
            nx.attrs["NX_class"] = "NXdata"
            nx.attrs["signal"] = "imag_f"
            nx.attrs["axes"] = "real_f"
            nx.attrs["real_f_indices"] = 0
            cols = {
                "real_f": ([r["f_hz"] for r in rows], "Hz", "Re f_R"),
                "imag_f": ([-r["alpha"] / (2 * np.pi) for r in rows], "Hz", "Im f_R = −α/2π"),
                "q": ([r["q"] for r in rows], "", "quality factor Q"),
                "alpha": ([r["alpha"] for r in rows], "1/s", "decay rate α"),
                "omega": ([complex(r["omega_real"], r["omega_imag"]) for r in rows], "rad/s",
                          "complex resonance ω_R"),
            }
            for name, (arr, units, long_name) in cols.items():
                ds = nx.create_dataset(name, data=np.asarray(arr))
                ds.attrs["units"] = units
                ds.attrs["long_name"] = long_name
            ds = nx.create_dataset("kind", data=[r.get("kind", "") for r in rows],
                                   dtype=h5py.string_dtype())
            ds.attrs["units"] = ""
            ds.attrs["long_name"] = "bar-like or grain-like"
        entry.attrs["default"] = names[0] if names else ""
        res = entry.create_group("results")
        res.attrs["NX_class"] = "NXcollection"
        for k in ("f0_hz", "q0", "hinge", "i1"):
            if k in prediction:
                ds = res.create_dataset(k, data=float(prediction[k]))
                ds.attrs["units"] = {"f0_hz": "Hz"}.get(k, "")
                ds.attrs["long_name"] = k
        _str(res, "table_json", json.dumps(_jsonable(prediction.get("table", []))))
        _str(res, "prediction_json", json.dumps(_jsonable(
            {k: v for k, v in prediction.items() if k != "table"})))
    return path
