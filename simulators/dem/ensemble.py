"""Ensembles of packings on Dask: scenes × protocols × seeds, each member prepared, linearised
and reduced to its f_g and M̃(f) (the paper's depth, diameter and protocol studies, Figs.
`depthdep`, `repro`, `viscosity`, are ensembles of independent fillings).

Every member is one task on ``dask.distributed``: a `LocalCluster` of single-threaded worker
processes by default, or any running scheduler by address (``tcp://host:8786``), so the same
call runs on a laptop or a cluster. Packings are cached by `prepare` (key of scene, protocol
and schedule) and each member's result by its own key, in the client's cache directory: a
rerun computes only what is missing, and a member finished before a crash is never computed
again. The results go to one NeXus file whose NXdata carry the ensemble axes.

A member that fails (a packing that misses the static criterion, say) is recorded with its
reason and NaN values; the others go on.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import h5py
import numpy as np
from distributed import Client, LocalCluster, as_completed

from simulators.dem import config as C
from simulators.dem.diagnostics import diagnostics
from simulators.dem.protocols import ENGINE_VERSION, PROTOCOLS, prepare
from simulators.dem.response import effective_mass
from simulators.dem.scenes import box_scene, cup_scene
from simulators.dem.study import main_resonance
from simulators.dem.tails import tail_exponents

__all__ = ["Member", "EnsembleResult", "members", "run_member", "ensemble", "read_ensemble",
           "DEFAULT_FREQ_HZ"]

#: Frequency grid of each member's M̃ (Hz): through the main resonance of the coarse-grained
#: cups (their f_g lie at 0.5–5 kHz).
DEFAULT_FREQ_HZ = np.geomspace(50.0, 10_000.0, 240)
#: Version of a member's result (part of its cache key): bump when `run_member` changes.
RESULT_VERSION = 2
_SCENES = {"cup": cup_scene, "box": box_scene}


@dataclass(frozen=True)
class Member:
    """One filling: a scene (``kind`` "cup" or "box" and the keywords of `cup_scene` /
    `box_scene`), a preparation protocol, a seed and the protocol's schedule keywords."""

    scene: dict
    protocol: str = "pour"
    seed: int = 0
    schedule: dict = field(default_factory=dict)

    def __post_init__(self):
        kind = self.scene.get("kind")
        if kind not in _SCENES:
            raise ValueError(f"scene `kind` must be one of {sorted(_SCENES)}, got {kind!r}.")
        if "n_particles" not in self.scene:
            raise ValueError(f"scene {self.scene!r} needs `n_particles`.")
        if "seed" in self.scene:
            raise ValueError("give the seed as the member's `seed`, not inside the scene.")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"`protocol` must be one of {PROTOCOLS}, got {self.protocol!r}.")

    def build(self):
        """The member's `Scene`."""
        kw = {k: v for k, v in self.scene.items() if k != "kind"}
        return _SCENES[self.scene["kind"]](seed=int(self.seed), **kw)

    def key(self, freq_hz):
        """Cache key of the member's result on the grid `freq_hz`."""
        text = json.dumps([asdict(self), np.asarray(freq_hz, float).tolist(), RESULT_VERSION,
                           ENGINE_VERSION], sort_keys=True, default=float)
        return hashlib.sha1(text.encode()).hexdigest()[:20]


def members(scenes, protocols=("pour",), seeds=(0,), schedule=None):
    """The grid scenes × protocols × seeds as a list of :class:`Member` (row-major)."""
    if isinstance(seeds, int):
        seeds = range(seeds)
    out = [Member(dict(s), p, int(k), dict(schedule or {}))
           for s, p, k in itertools.product(scenes, protocols, seeds)]
    if not out:
        raise ValueError("the ensemble is empty: give at least one scene, protocol and seed.")
    return out


#: A member's tail numbers (`simulators.dem.tails.tail_exponents`) when asked for.
TAIL_KEYS = ("p_local", "p_global", "amp_global", "band_local_ratio")


def run_member(member, freq_hz, cache=True, tails=False):
    """Prepare `member`'s packing (cached), linearise it and reduce it (one Dask task).

    Returns a dict: ``f_g`` (Hz, the peak of |M̃|), ``m_total``, ``m_bottom``, ``m_side``
    (complex kg on `freq_hz`), ``m_drag`` (the air drag's share), ``mass`` (kg), ``m_1hz``
    (M̃(2π·1 Hz)/M₀), ``side_share``
    (static), ``height`` (the fill depth L = 2 z̄, twice the grains' mass-weighted mean
    height above the floor: a uniform column's centroid is at L/2), ``coordination``,
    ``packing_fraction``, ``static`` (the provenance numbers),
    ``prep_s``/``response_s`` (wall); with `tails` also the exponents of M₂'s tails
    (:data:`TAIL_KEYS`: local and global damping, Fig. `viscosity`) — or ``{"error": ...}``
    if the member failed.
    """
    f = np.asarray(freq_hz, float)
    t0 = time.perf_counter()
    try:
        pk = prepare(member.build(), member.protocol, cache=cache, **member.schedule)
        t1 = time.perf_counter()
        m = effective_mass(pk, 2 * np.pi * f, split=True)
        low = effective_mass(pk, 2 * np.pi * 1.0, method="direct")
        d = diagnostics(pk)
        tail = tail_exponents(pk) if tails else None
    except Exception as exc:  # noqa: BLE001 - one failed filling must not end the ensemble
        return {"error": f"{type(exc).__name__}: {exc}"}
    static = pk.provenance.get("static", {})
    extra = {}
    if tail is not None:
        lo, hi = tail["band_local"]
        extra = {"p_local": tail["p_local"], "p_global": tail["p_global"],
                 "amp_global": tail["amp_global"], "band_local_ratio": hi / lo}
    return {**extra, "f_g": main_resonance(f, m["total"]), "m_total": m["total"],
            "m_bottom": m.get("bottom", np.zeros_like(f, complex)),
            "m_side": m.get("side", np.zeros_like(f, complex)),
            "m_drag": m.get("drag", np.zeros_like(f, complex)), "mass": pk.total_mass,
            "m_1hz": float(np.real(low) / pk.total_mass), "side_share": d["side_share"],
            "height": float(2 * np.average(pk.positions[:, 2], weights=pk.masses)),
            "coordination": d["coordination"], "packing_fraction": d["packing_fraction"],
            "static": {k: v for k, v in static.items() if k != "thresholds"},
            "prep_s": t1 - t0, "response_s": time.perf_counter() - t1}


@dataclass
class EnsembleResult:
    """Results of :func:`ensemble`, shaped (scene, protocol, seed[, frequency])."""

    scenes: list
    protocols: list
    seeds: list
    freq_hz: np.ndarray
    f_g: np.ndarray
    m_total: np.ndarray
    m_bottom: np.ndarray
    m_side: np.ndarray
    m_drag: np.ndarray
    mass: np.ndarray
    m_1hz: np.ndarray
    side_share: np.ndarray
    height: np.ndarray
    errors: dict
    computed: int
    path: str | None = None
    tails: dict | None = None      # TAIL_KEYS → (scene, protocol, seed) arrays, if asked

    def f_g_stats(self):
        """(mean, sample standard deviation) of f_g over the seeds, shaped (scene, protocol)."""
        with np.errstate(invalid="ignore"):
            n = np.sum(np.isfinite(self.f_g), axis=2)
            mean = np.nanmean(self.f_g, axis=2)
            std = np.where(n > 1, np.nanstd(self.f_g, axis=2, ddof=min(1, len(self.seeds) - 1)),
                           np.nan)
        return mean, std


def _client(scheduler, n_workers):
    if scheduler:
        return Client(scheduler), None
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, env={"OPENBLAS_NUM_THREADS": "1"})
    return Client(cluster), cluster


def _results_dir(cache):
    """Where members' results are kept: beside the packings (``…/ensemble``)."""
    if cache is False:
        return None
    return (C.cache_dir().parent if cache is True else Path(cache)) / "ensemble"


def _load(path):
    with np.load(path, allow_pickle=False) as z:
        out = {k: z[k] for k in z.files if k != "meta"}
        out.update(json.loads(str(z["meta"])))
    return out


def _save(path, res):
    arrays = {k: v for k, v in res.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in res.items() if not isinstance(v, np.ndarray)}
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, meta=json.dumps(meta, default=float), **arrays)
    os.replace(tmp, path)


def ensemble(scenes, protocols=("pour",), seeds=(0,), *, freq_hz=DEFAULT_FREQ_HZ, out=None,
             scheduler=None, n_workers=2, cache=True, schedule=None, progress=None,
             tails=False):
    """Run the ensemble scenes × protocols × seeds on Dask and gather it.

    Parameters
    ----------
    scenes : list of dict
        Scene specs: ``{"kind": "cup", "n_particles": 2000, "fill_height": 0.02, ...}`` (the
        keywords of `cup_scene` / `box_scene`).
    protocols : sequence of str
        Preparation protocols (`prepare`'s).
    seeds : int or sequence of int
        Fillings per scene and protocol (an int n means seeds 0..n−1).
    freq_hz : array
        Frequency grid of M̃ (Hz).
    out : str or Path, optional
        NeXus file to write (``entry/f_g``, ``entry/effective_mass``, ...).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default a `LocalCluster`
        of `n_workers` single-threaded processes.
    cache : True, False or a directory
        Packing and result cache (True: ``$SHAKER_DAQ_CACHE``); the workers must see it
        (same machine or a shared file system).
    schedule : dict, optional
        Protocol keywords for every member (``taps=4``, ``pressure=1e5``, ...).
    progress : bool, optional
        Print one line per finished member to stderr (default: when stderr is a terminal).
    tails : bool
        Also fit the tails of M₂ of every member (`simulators.dem.tails`; ≈ 150 extra direct
        solves per member), kept in ``EnsembleResult.tails`` and the file.

    Returns
    -------
    EnsembleResult
    """
    f = np.asarray(freq_hz, float)
    if f.ndim != 1 or f.size < 3 or not np.all(np.isfinite(f)) or np.any(f <= 0) \
            or np.any(np.diff(f) <= 0):
        raise ValueError("`freq_hz` must be ≥ 3 increasing positive frequencies.")
    if not (isinstance(n_workers, int) and n_workers >= 1):
        raise ValueError(f"`n_workers` must be an integer ≥ 1, got {n_workers!r}.")
    grid = members(scenes, protocols, seeds, schedule)
    for m in grid:  # a scene that cannot be built is refused before any task runs
        try:
            m.build()
        except (TypeError, ValueError) as exc:
            raise ValueError(f"scene {m.scene!r} (seed {m.seed}): {exc}") from None
    seeds = sorted({m.seed for m in grid})
    scenes, protocols = [dict(s) for s in scenes], list(protocols)
    if progress is None:
        progress = sys.stderr.isatty()
    store = _results_dir(cache)
    if store is not None:
        store.mkdir(parents=True, exist_ok=True)
    results, todo = {}, []

    def key(m):
        return m.key(f) + ("-tails" if tails else "")

    for i, m in enumerate(grid):
        path = store / f"{key(m)}.npz" if store is not None else None
        if path is not None and path.is_file():
            results[i] = _load(path)
        else:
            todo.append(i)
    if todo:
        client, cluster = _client(scheduler, n_workers)
        try:
            futures = {client.submit(run_member, grid[i], f, cache, tails, pure=False): i
                       for i in todo}
            t0 = time.perf_counter()
            for done, fut in enumerate(as_completed(futures), 1):
                i = futures[fut]
                res = fut.result()
                results[i] = res
                if store is not None and "error" not in res:
                    _save(store / f"{key(grid[i])}.npz", res)
                if progress:
                    m = grid[i]
                    what = f"f_g {res['f_g']:.0f} Hz" if "error" not in res else res["error"]
                    print(f"ensemble: {done}/{len(todo)} {m.scene.get('kind')} "
                          f"{m.scene.get('n_particles')} grains, {m.protocol}, seed {m.seed}: "
                          f"{what} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    result = _gather(grid, results, scenes, protocols, seeds, f, computed=len(todo),
                     tails=tails)
    if out is not None:
        write_ensemble(out, result)
        result.path = str(out)
    return result


def _gather(grid, results, scenes, protocols, seeds, f, computed, tails=False):
    shape = (len(scenes), len(protocols), len(seeds))
    arr = {k: np.full(shape, np.nan) for k in ("f_g", "mass", "m_1hz", "side_share", "height")}
    tail = {k: np.full(shape, np.nan) for k in TAIL_KEYS} if tails else None
    cplx = {k: np.full((*shape, f.size), np.nan + 0j) for k in ("m_total", "m_bottom", "m_side",
                                                                   "m_drag")}
    errors = {}
    for i, m in enumerate(grid):
        idx = (scenes.index(m.scene), protocols.index(m.protocol), seeds.index(m.seed))
        res = results[i]
        if "error" in res:
            errors[idx] = res["error"]
            continue
        for k in arr:
            arr[k][idx] = res[k]
        for k in cplx:
            cplx[k][idx] = res[k]
        for k in tail or ():
            tail[k][idx] = res[k]
    return EnsembleResult(scenes, protocols, seeds, f, errors=errors, computed=computed,
                          tails=tail, **arr, **cplx)


def write_ensemble(path, r):
    """The ensemble as a NeXus file: default plot f_g against the seed axis; M̃ with the
    ensemble axes (scene, protocol, seed, frequency)."""
    tmp = Path(str(path) + ".tmp")
    with h5py.File(tmp, "w") as h5:
        h5.attrs["default"] = "entry"
        e = h5.create_group("entry")
        e.attrs.update(NX_class="NXentry", default="f_g", procedure="ensemble")
        e.attrs["scenes"] = json.dumps(r.scenes)
        e.attrs["errors"] = json.dumps({"/".join(map(str, k)): v for k, v in r.errors.items()})
        axes = {"scene": np.arange(len(r.scenes)), "protocol": np.arange(len(r.protocols)),
                "seed": np.asarray(r.seeds)}

        def nxdata(name, signal, data, units, long, extra=()):
            g = e.create_group(name)
            names = ["scene", "protocol", "seed", *extra]
            g.attrs.update(NX_class="NXdata", signal=signal, axes=names)
            ds = g.create_dataset(signal, data=data)
            ds.attrs.update(units=units, long_name=long)
            for a in names:
                if a == "frequency":
                    d = g.create_dataset(a, data=r.freq_hz)
                    d.attrs.update(units="Hz", long_name="frequency")
                else:
                    d = g.create_dataset(a, data=axes[a])
                    d.attrs.update(units="", long_name=f"{a} index" if a != "seed" else a)
            g.create_dataset("protocol_names", data=np.array(r.protocols, dtype="S"))
            return g

        nxdata("f_g", "f_g", r.f_g, "Hz", "main resonance of M̃ (peak of |M̃|)")
        for k, long in (("m_total", "M̃ of the grains"), ("m_bottom", "M̃ on the bottom"),
                        ("m_side", "M̃ on the side walls"), ("m_drag", "M̃ of the air drag")):
            nxdata(k, k, r.__dict__[k], "kg", long, extra=("frequency",))
        for k, units, long in (("mass", "kg", "grain mass M₀"),
                               ("m_1hz", "", "M̃(2π·1 Hz)/M₀"),
                               ("side_share", "", "static side-wall share of the weight"),
                               ("height", "m", "fill depth L = 2 × mean grain height")):
            nxdata(k, k, r.__dict__[k], units, long)
        tails = (("p_local", "exponent of M₂ ∝ f^p, local contact damping"),
                 ("p_global", "exponent of M₂ ∝ f^p, global damping"),
                 ("amp_global", "ωM₂/ΣB_w over the global band (Eq. hflim2: 1)"),
                 ("band_local_ratio", "width f_hi/f_lo of the local band"))
        for k, long in tails if r.tails is not None else ():
            nxdata(k, k, r.tails[k], "", long)
    os.replace(tmp, path)


def read_ensemble(path):
    """The arrays of an ensemble file as a dict (``f_g``, ``m_total``, ..., ``scenes``,
    ``protocols``, ``seeds``, ``freq_hz``, ``errors``)."""
    with h5py.File(path, "r") as h5:
        e = h5["entry"]
        out = {k: e[k][k][()] for k in ("f_g", "m_total", "m_bottom", "m_side", "m_drag",
                                        "mass", "m_1hz", "side_share", "height")}
        out["scenes"] = json.loads(e.attrs["scenes"])
        out["protocols"] = [p.decode() for p in e["f_g"]["protocol_names"][()]]
        out["seeds"] = e["f_g"]["seed"][()].tolist()
        out["freq_hz"] = e["m_total"]["frequency"][()]
        out["errors"] = json.loads(e.attrs["errors"])
        for k in TAIL_KEYS:
            if k in e:
                out[k] = e[k][k][()]
    return out
