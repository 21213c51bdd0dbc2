"""`DEMMedium`: a DEM packing in the cup as a medium of the virtual rig.

The rig asks a medium for M̃(ω) one frequency at a time (``.effective_mass(omega)``, contents
only, complex ω allowed), for ``.static_mass`` and ``.name``, and optionally ``.split(omega)``.
A DEM medium linearises its packing once (`simulators.dem.response`), builds a reduced-order
model over the band the instruments use (a dozen sparse factorisations: about 15 s for the
1 000-grain cup, 75 s for the 5 000-grain one), and then answers any number of frequencies in
microseconds each. The model is checked on the real axis from `band_hz[0]` to `band_hz[1]`
and used from 0 Hz (where it is exact, M̃ = M₀) to `band_hz[1]`, on and above the real axis:
M̃ − M̃_model is analytic in the upper half plane, so by the Poisson integral its size on a
line above the axis (the ring-down's contour) is bounded by its size on the axis. Requests
beyond the band, or more than 5 % of |Re ω| below the axis, are solved directly (one sparse
LU each). Reduced models are cached in memory and on disk (projected matrices only), keyed by
the packing and the parameters.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from simulators.dem.reduced_model import ReducedModel
from simulators.dem.response_cache import linear_response, packing_key

try:  # the rig's medium base class (scalar caching), when present
    from simulators.media import Medium as _Base
except ImportError:  # pragma: no cover - the rig package is optional here
    class _Base:
        def __init__(self):
            pass

        def effective_mass(self, omega):
            w = np.asarray(omega)
            out = np.asarray(self._effective_mass(w.astype(complex).ravel())).reshape(w.shape)
            return complex(out) if w.ndim == 0 else out

__all__ = ["DEMMedium", "default_dem_medium", "default_packing", "cache_dir"]

DEFAULT_BAND_HZ = (10.0, 40000.0)
"""Band (Hz) over which the reduced model is built by default: the rig's sweeps, the bar and
its ring-down contour (sampled at ≥ 25.6 kHz: Nyquist ≥ 12.8 kHz)."""

DEFAULT_ROM_TOL = 1e-5
"""Default tolerance of the medium's reduced model (the rig's noise floor is ~1e-3): a bound on
|M̃_r − M̃| / |M̃| at every candidate frequency (`ReducedModel.build`). The change-based
estimate it replaces was not one: on the 5 000-grain cup over 10 Hz–40 kHz, tol 1e-5 gave
an error 6.0e-5 of max |M̃| against 60 direct solves."""


def cache_dir():
    """Directory of the disk cache (``$SHAKER_DAQ_CACHE/dem`` or ``~/.cache/shaker-daq/dem``)."""
    root = os.environ.get("SHAKER_DAQ_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "shaker-daq"
    return base / "dem"


class DEMMedium(_Base):
    """The rig medium of a DEM packing: M̃(ω) by linear response (Eq. `netforce`).

    Parameters
    ----------
    packing : Packing
    band_hz : (float, float)
        Band of the reduced model (Hz); requests above it are solved directly.
    n_candidates : int
        Frequencies (log-spaced over the band, on the real axis) on which the greedy reduced
        model is checked.
    rom_tol : float
        Tolerance of the reduced model, relative to max |M̃| over the band.
    disk_cache : bool
        Store/reuse the reduced model on disk (`cache_dir`).
    name : str
    **params
        `ResponseParams` (damping, restitution, drag_rate, ...).
    """

    def __init__(self, packing, *, band_hz=DEFAULT_BAND_HZ, n_candidates=300,
                 rom_tol=DEFAULT_ROM_TOL, disk_cache=True, name="granular-dem", **params):
        super().__init__()
        lo, hi = (float(x) for x in band_hz)
        if not (0 < lo < hi and np.isfinite(hi)):
            raise ValueError(f"`band_hz` must be two increasing positive numbers, got {band_hz!r}")
        if int(n_candidates) < 8:
            raise ValueError(f"`n_candidates` must be at least 8, got {n_candidates}")
        self.packing = packing
        self.params = dict(params)
        self.band_hz = (lo, hi)
        self.n_candidates = int(n_candidates)
        self.rom_tol = float(rom_tol)
        self.disk_cache = bool(disk_cache)
        self.name = name
        self.system = linear_response(packing, **params)
        self.static_mass = float(packing.total_mass)
        self._rom = None

    # -------------------------------------------------------------- model
    def _key(self):
        blob = json.dumps({"packing": packing_key(self.packing),
                           "params": self.system.params.__dict__, "band": self.band_hz,
                           "n": self.n_candidates, "tol": self.rom_tol, "rom": 3}, sort_keys=True,
                          default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def candidates(self):
        """The frequencies (rad/s) the reduced model is built and checked on."""
        lo, hi = self.band_hz
        return 2 * np.pi * np.geomspace(lo, hi, self.n_candidates) + 0j

    @property
    def rom(self):
        """The reduced model over the band (built on first use, then cached)."""
        if self._rom is not None:
            return self._rom
        path = cache_dir() / f"rom_{self._key()}.npz"
        if self.disk_cache and path.exists():
            try:
                with np.load(path) as z:
                    self._rom = ReducedModel.from_arrays(self.system, dict(z))
                return self._rom
            except (OSError, ValueError, KeyError):
                pass
        log = logging.getLogger(__name__)
        log.info("DEM medium %r: building the reduced model of %d grains (%d DOF) over "
                 "%g-%g Hz (cached afterwards)", self.name, self.packing.n_particles,
                 self.system.n_dof, *self.band_hz)
        # a one-off build (minutes for 5 000 grains): a progress bar of its own, with the
        # elapsed time, on a terminal
        bar = tqdm(total=60, desc="DEM reduced model (once)", unit="shift", leave=False,
                   disable=not sys.stderr.isatty())

        def progress(n, total, change):
            bar.total = total
            bar.update(n - bar.n)
            bar.set_postfix(change=f"{change:.1e}", tol=f"{self.rom_tol:.0e}")

        with bar:
            self._rom = self.system.rom(self.candidates(), tol=self.rom_tol, verbose=progress)
        log.info("DEM medium %r: reduced model of size %d from %d shifts in %.0f s, estimated "
                 "error %.1e", self.name, self._rom.size, len(self._rom.shifts),
                 self._rom.build_time, self._rom.estimate)
        if self.disk_cache:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".part.npz")
                np.savez(tmp, **self._rom.to_arrays())
                tmp.replace(path)
            except OSError:
                pass
        return self._rom

    def _in_band(self, w):
        hi = 2 * np.pi * self.band_hz[1]
        return (np.abs(w.real) <= hi * 1.001) & (w.imag >= -0.05 * np.abs(w.real))

    def _evaluate(self, omega):
        w = np.asarray(omega, complex).ravel()
        out = {}
        inb = self._in_band(w)
        # M̃(−ω*) = M̃*(ω): negative real parts map onto the band
        flip = w.real < 0
        wq = np.where(flip, -np.conj(w), w)
        res = {}
        if inb.any():
            r = self.rom.evaluate(wq[inb], modal=True)
            for g, v in r.items():
                res.setdefault(g, np.zeros(w.shape, complex))[inb] = v
        if (~inb).any():
            r = self.system.direct(wq[~inb])
            for g, v in r.items():
                res.setdefault(g, np.zeros(w.shape, complex))[~inb] = v
        for g, v in res.items():
            out[g] = np.where(flip, np.conj(v), v)
        for kind in ("bottom", "side"):
            out.setdefault(kind, np.zeros(w.shape, complex))
        return out

    def _effective_mass(self, omega):
        return self._evaluate(omega)["total"]

    def split(self, omega):
        """M̃ by wall kind: {"bottom", "side", "drag", "total"} (Fig. `simulations`)."""
        w = np.asarray(omega, complex)
        res = self._evaluate(w.ravel())
        out = {g: v.reshape(w.shape) for g, v in res.items()}
        if w.ndim == 0:
            out = {g: complex(v) for g, v in out.items()}
        return out

    def __repr__(self):
        return (f"<DEMMedium {self.name!r} {self.packing.n_particles} grains "
                f"static_mass={self.static_mass:.6g} kg>")


_DEFAULT = {}


def default_packing(seed=0, n_particles=5000):
    """The default cup: H6's `cup_scene` + `prepare` (prepared once, then read from the cache).

    Raises RuntimeError when the DEM engine's scenes are not available in this checkout.
    """
    try:
        from simulators.dem import cup_scene, prepare
    except (ImportError, AttributeError) as exc:  # pragma: no cover - depends on the engine
        raise RuntimeError("the DEM engine's cup_scene/prepare are not available") from exc
    logging.getLogger(__name__).info(
        "default cup: %d grains, seed %d (prepared once by pouring, ~1.5 min for 5 000 grains, "
        "then read from the cache)", n_particles, seed)
    return prepare(cup_scene(n_particles, seed=seed), progress=sys.stderr.isatty() or None)


def default_dem_medium(seed=0, n_particles=5000, **params):
    """The default cup scene as a medium: :func:`default_packing`, linearised."""
    key = (seed, n_particles, tuple(sorted(params.items())))
    if key in _DEFAULT:
        return _DEFAULT[key]
    med = DEMMedium(default_packing(seed, n_particles), **params)
    _DEFAULT[key] = med
    return med


def scene_medium(seed=0, packing=None, **params):
    """The medium of the virtual rig's ``granular-dem`` scene: `packing` linearised, or by
    default the cached 5 000-grain cup (:func:`default_dem_medium`)."""
    med = DEMMedium(packing, **params) if packing is not None else \
        default_dem_medium(seed=seed, **params)
    med.rom  # noqa: B018 - the one-off build happens here, so no sweep's ETA includes it
    return med
