"""One BLAS thread around SuperLU and the small dense solves of the linear response.

SuperLU's supernodal kernels make many small BLAS calls; with OpenBLAS threads spinning on a
shared machine they slow down by 10–50× (measured: 0.5 s vs 20–45 s for one factorisation), and
the reduced model's dense solves are too small to gain from threads. `threadpoolctl` sets the
limit on every BLAS library loaded (numpy's and scipy's OpenBLAS, MKL, BLIS).
"""

from __future__ import annotations

from threadpoolctl import ThreadpoolController

__all__ = ["single_thread_blas"]

_CONTROLLER: ThreadpoolController | None = None


def single_thread_blas():
    """Context manager: every BLAS library limited to one thread, restored on exit.

    The same as ``threadpoolctl.threadpool_limits(1, "blas")`` on one controller made once
    (0.02 ms per use instead of 0.6 ms for re-scanning the loaded libraries at every solve).
    """
    global _CONTROLLER
    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")
