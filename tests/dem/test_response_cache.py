"""The cache of linearised systems is bounded by the memory its systems and models hold."""

import numpy as np
import pytest
from test_response import lattice

from simulators.dem import response_cache
from simulators.dem.linear_system import LinearResponse
from simulators.dem.response_cache import ResponseCache, linear_response, packing_key
from simulators.dem.response_params import ResponseParams

OMEGA = 2 * np.pi * np.geomspace(1e3, 3e4, 60)


def _system(nx, beta=0.2):
    return LinearResponse(lattice(nx, 2, 2), ResponseParams(beta=beta))


def test_nbytes_counts_matrices_and_models():
    s = _system(3)
    s._ordering()
    base = s.nbytes()
    mats = sum(m.data.nbytes + m.indices.nbytes + m.indptr.nbytes for m in (s.K0, s.Bc, s.M, s.Bd))
    assert base >= mats
    rom = s.rom(OMEGA, tol=1e-8, moments=6)
    assert rom.nbytes() >= rom.V.nbytes > 0
    assert s.nbytes() == base + rom.nbytes()


def test_evicts_least_recently_used_by_bytes():
    systems = [_system(n) for n in (3, 4, 5)]
    sizes = [s.nbytes() for s in systems]
    cache = ResponseCache(max_bytes=sizes[0] + sizes[1] + sizes[2] // 2)
    cache.get("a", lambda: systems[0])
    cache.get("b", lambda: systems[1])
    assert len(cache) == 2
    cache.get("a", lambda: pytest.fail("a is cached"))       # a is now the most recent
    cache.get("c", lambda: systems[2])                         # over the bound: b goes
    assert "a" in cache and "c" in cache and "b" not in cache
    assert cache.nbytes() <= cache.max_bytes
    assert systems[1].on_grow is None                          # evicted: no longer tracked


def test_a_growing_model_evicts_others_and_old_models():
    small, big = _system(3), _system(5)
    cache = ResponseCache(max_bytes=small.nbytes() + big.nbytes() + 1)
    cache.get("small", lambda: small)
    cache.get("big", lambda: big)
    big.rom(OMEGA, tol=1e-8, moments=6)       # the model pushes the total over: small goes
    assert "small" not in cache and "big" in cache
    # alone over the bound: the older model is dropped, the newest kept
    cache.max_bytes = big.nbytes() - 1
    r2 = big.rom(2 * np.pi * np.geomspace(3e4, 9e4, 40), tol=1e-8, moments=6)
    assert big._roms == [r2]


def test_linear_response_uses_the_bounded_cache(monkeypatch):
    cache = ResponseCache(max_bytes=1)                # every new system evicts the others
    monkeypatch.setattr(response_cache, "CACHE", cache)
    pk1, pk2 = lattice(3, 2, 2), lattice(4, 2, 2)
    s1 = linear_response(pk1, beta=0.2)
    assert linear_response(pk1, beta=0.2) is s1
    linear_response(pk2, beta=0.2)
    assert len(cache) == 1 and linear_response(pk1, beta=0.2) is not s1
    assert packing_key(pk1) != packing_key(pk2)


def test_bound_must_be_positive():
    with pytest.raises(ValueError, match="max_bytes"):
        ResponseCache(max_bytes=0)
