"""DEM tests: `prepare` must not write to the user's ~/.cache."""

import pytest


@pytest.fixture(autouse=True)
def _cache_in_tmp(tmp_path_factory, monkeypatch):
    """`prepare` caches under $SHAKER_DAQ_CACHE: point it at the session's temporary dir."""
    monkeypatch.setenv("SHAKER_DAQ_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
