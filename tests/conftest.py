import os

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
os.environ.setdefault("MPLBACKEND", "Agg")
# One BLAS thread: on a shared 2-core machine OpenBLAS threads make small SVDs ~50x slower.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
# numba's pool (read when numba is first imported): three threads, for the engine's test of
# the parallel loop on 2 and 3 threads; the engine sets its own count per run (`threads`)
os.environ.setdefault("NUMBA_NUM_THREADS", "3")


@pytest.fixture(autouse=True, scope="session")
def private_cache(tmp_path_factory):
    """Tests never write to the user's cache (``~/.cache/shaker-daq``): ``SHAKER_DAQ_CACHE``
    points to a folder of this session's tmp_path (a test may point it elsewhere again)."""
    mp = pytest.MonkeyPatch()
    path = tmp_path_factory.mktemp("shaker-daq-cache")
    mp.setenv("SHAKER_DAQ_CACHE", str(path))
    yield path
    mp.undo()
