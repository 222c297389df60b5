"""Input data: one pass that converts rows to float64 and checks the categorical states.

``CompiledSPN.check_data`` runs it on every raw query input; it used to be four numpy
passes (a copy, a NaN / integer test, a per-column min and max), serial: at B=1024 on
the DGSM network about a tenth of a ``log_likelihood`` call, and so the main serial
part of the call when the kernel runs on two threads. Here the conversion and the
checks are one pass, parallel over rows for large inputs. On a bad entry it only
reports that there is one; the caller then finds and words the error.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .._numba_config import njit_parallel, njit_serial_copy


def _to_float_checked(A, limit, out):
    """``out[:] = A`` as float64; True if every column ``j`` with ``limit[j] >= -1`` holds
    integer states in ``[-1, limit[j])`` (NaN fails); columns with ``limit[j] < -1`` are
    not checked (real or unused variables)."""
    n, m = A.shape
    bad = np.zeros(n, dtype=np.uint8)
    for i in prange(n):
        ok = True
        for j in range(m):
            x = np.float64(A[i, j])
            out[i, j] = x
            k = limit[j]
            if k >= -1:
                ok = ok and (x >= -1.0) and (x < k) and (x == math.floor(x))
        bad[i] = 0 if ok else 1
    for i in range(n):
        if bad[i] != 0:
            return False
    return True


to_float_checked = njit_parallel(_to_float_checked)
to_float_checked_serial = njit_serial_copy(_to_float_checked)
