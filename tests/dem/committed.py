"""The small prepared packings committed in tests/data (made by tests/data/make_packings.py)."""

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"


def committed_packing(name):
    """The packing tests/data/<name>.h5, or skip saying how to make it."""
    from simulators.dem.packing import Packing

    path = DATA / f"{name}.h5"
    if not path.is_file():
        pytest.skip(f"{path} missing: run python tests/data/make_packings.py {name}")
    return Packing.load(path)
