"""Input data: one pass that converts rows to float64 and checks the categorical states.

``CompiledSPN.check_data`` runs it on every raw query input; it used to be four numpy
passes (a copy, a NaN / integer test, a per-column min and max), serial: at B=1024 on
the DGSM network about a tenth of a ``log_likelihood`` call, and so the main serial
part of the call when the kernel runs on two threads. Here the conversion and the
checks are one pass, split over the query threads for large inputs. On a bad entry it only
reports that there is one; the caller then finds and words the error.
"""

from __future__ import annotations

import numpy as np

from .._numba_config import njit_serial


def _to_float_checked(A, limit, out, write, bad, T, t0, t1):
    """``out[i] = A[i]`` as float64 (if ``write``; else only the checks, e.g. on float64
    rows queried in place) for the rows of threads ``t0..t1-1`` of ``T`` (thread
    ``t`` takes the ``t``-th of ``T`` equal row blocks); ``bad[t] = 1`` unless every
    column ``j`` with ``limit[j] >= -1`` holds integer states in ``[-1, limit[j])`` there
    (NaN fails); columns with ``limit[j] < -1`` are not checked (real or unused variables)."""
    n, m = A.shape
    step = -(-n // T)
    for t in range(t0, t1):
        acc = 0
        for i in range(t * step, min(n, (t + 1) * step)):
            for j in range(m):
                x = np.float64(A[i, j])
                if write:
                    out[i, j] = x
                k = limit[j]
                # branch-free, so that it vectorises (NaN fails x == floor(x))
                fail = (x < -1.0) | (x >= k) | (x != np.floor(x))
                acc |= np.int64(fail & (k >= -1))
        bad[t] = 1 if acc else 0


#: run on ``spnkit._threads`` (not numba's ``prange``: a numba thread pool left spinning
#: after a parallel region took the second core from the query kernels' threads)
to_float_checked = njit_serial(_to_float_checked)
