"""The linearised systems of packings, cached by packing and parameters, bounded in memory.

`linear_response(packing, **params)` assembles a `LinearResponse` once per (packing, params)
and keeps it, with the reduced models built on it, in a least-recently-used cache whose bound
is the memory held (`LinearResponse.nbytes`: sparse matrices, output vectors, every reduced
model's basis and projected matrices), not a number of entries. Measured: the committed
500-grain cup holds 2.4 MB, 29 MB with its 100 Hz–10 kHz model at tol 1e-6 (basis 2 996 × 430,
10 MB; the rest its modal form); the basis is n_DOF × r × 8 bytes, ~0.5 GB for 10 000 grains
(60 k DOF) and r ≈ 1 000.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import asdict

import numpy as np

from simulators.dem.linear_system import LinearResponse
from simulators.dem.response_params import ResponseParams

__all__ = ["linear_response", "packing_key", "ResponseCache", "CACHE", "DEFAULT_MAX_BYTES"]

DEFAULT_MAX_BYTES = 2 * 2**30
"""Default bound of the cache (bytes): 2 GiB, a few large systems with their models."""


class ResponseCache:
    """LRU cache of `LinearResponse` objects whose total `nbytes` stays ≤ `max_bytes`.

    On every insertion, and whenever a cached system adds a reduced model, the least recently
    used systems are evicted until the total fits; if the system in use alone exceeds the
    bound, its older reduced models are dropped (the newest is kept: it is being returned).
    An evicted system lives on while its caller holds it; the cache only lets it go.
    """

    def __init__(self, max_bytes=DEFAULT_MAX_BYTES):
        if not max_bytes > 0:
            raise ValueError(f"`max_bytes` must be positive, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self._items: OrderedDict = OrderedDict()

    def __len__(self):
        return len(self._items)

    def __contains__(self, key):
        return key in self._items

    def nbytes(self):
        """Total memory held by the cached systems (bytes)."""
        return sum(s.nbytes() for s in self._items.values())

    def get(self, key, make):
        """The system under `key`, made by `make()` on a miss (and the cache trimmed)."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        sysm = make()
        sysm.on_grow = self.trim
        self._items[key] = sysm
        self.trim(sysm)
        return sysm

    def trim(self, keep=None):
        """Evict least recently used systems (never `keep`) until the total fits the bound."""
        sizes = {k: s.nbytes() for k, s in self._items.items()}
        total = sum(sizes.values())
        for k in list(self._items):
            if total <= self.max_bytes:
                break
            if self._items[k] is keep:
                continue
            self._items.pop(k).on_grow = None
            total -= sizes[k]
        if total > self.max_bytes and keep is not None:
            keep.drop_roms(keep=1)

    def clear(self):
        for s in self._items.values():
            s.on_grow = None
        self._items.clear()


CACHE = ResponseCache()
"""The process's cache of linearised systems (set ``CACHE.max_bytes`` to change the bound)."""


def packing_key(packing):
    """A short hash of everything in `packing` that enters the linear response."""
    h = hashlib.sha256(packing.key().encode())
    c, w = packing.contacts, packing.wall_contacts
    for a in (packing.radii, packing.masses, packing.inertia, c.pairs, c.overlaps, c.sliding,
              w.particle, w.wall, w.overlaps, w.sliding):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr(sorted(packing.material.items())).encode())
    h.update(repr(sorted((packing.wall_material or {}).items())).encode())
    return h.hexdigest()[:20]


def linear_response(packing, **params) -> LinearResponse:
    """The linearised system of `packing` (cached by packing key and parameters in `CACHE`)."""
    prm = ResponseParams(**params)
    key = (packing_key(packing), tuple(sorted(asdict(prm).items())))
    return CACHE.get(key, lambda: LinearResponse(packing, prm))
