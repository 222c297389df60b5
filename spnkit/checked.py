"""Input rows checked once against a network's variables (``CompiledSPN.check_data``,
``CompiledSPN.prepare``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _numba_config, _threads
from .build import VAR_CATEGORICAL
from .kernels.checks import to_float_checked
from .layout import Layout

__all__ = ["CheckedData", "check_rows"]

#: input dtypes ``check_rows`` converts and checks in one pass (others: a float64 copy first)
_CHECK_DTYPES = tuple(np.dtype(t) for t in (np.int64, np.int32, np.float64, np.float32))
#: inputs with at least this many entries are checked in parallel. Waking the second
#: thread costs ~0.14 ms on the 2-core test machine: DGSM rows (1176 entries), 64 rows
#: 0.117 ms serial against 0.255 ms on 2 threads, 256 rows equal (0.39 ms), 1024 rows
#: 1.5 against 1.1 ms
_PARALLEL_CHECK_MIN = 1 << 19


class CheckedData:
    """Rows checked once by :meth:`CompiledSPN.prepare`: every query takes them in
    place of ``X`` and skips its input checks (e.g. every iteration of ``fit``).

    Valid for any network over the same variables (number, kinds, state counts);
    another network checks them again. Behaves as a read-only 2-D array for ``len``,
    ``shape``, ``np.asarray`` and indexing (which gives plain arrays, checked again
    when queried). ``array`` is the checked float64 copy: do not modify it.
    """

    __slots__ = ("array", "input_dtype", "signature")

    def __init__(self, array: np.ndarray, signature: tuple, input_dtype: np.dtype) -> None:
        self.array = array
        self.signature = signature
        self.input_dtype = input_dtype

    def __len__(self) -> int:
        return int(self.array.shape[0])

    @property
    def shape(self) -> tuple[int, ...]:
        return self.array.shape

    @property
    def ndim(self) -> int:
        return 2

    def __getitem__(self, key: Any) -> np.ndarray:
        return self.array[key]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        if dtype is not None and np.dtype(dtype) != self.array.dtype:
            return self.array.astype(dtype)
        return self.array.copy() if copy else self.array

    def copy(self) -> np.ndarray:
        return self.array.copy()


def check_rows(L: Layout, state_limit: np.ndarray, signature: tuple, X: Any,
               what: str = "X", copy: bool = True) -> np.ndarray:
    """``CompiledSPN.check_data``: ``X`` as a checked C-contiguous float64 copy.

    ``copy=False`` (the queries, which never write into their input): a writeable
    C-contiguous float64 ``X`` is checked and returned as is (at B=1024 on the DGSM
    network the copy was ~0.5 ms of a 17 ms two-thread ``log_likelihood``).

    Raises ``ValueError`` naming the column/row for a wrong shape, NaN in a
    categorical column, non-integer or out-of-range states. A :class:`CheckedData`
    prepared for a network over the same variables is returned as is (its array,
    no copy, no checks).
    """
    if isinstance(X, CheckedData):
        if X.signature == signature:
            return X.array
        X = X.array
    try:
        A = np.asarray(X)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise ValueError(f"{what}: expected a numeric array, got {type(X).__name__}") from exc
    if A.dtype.kind not in "biuf":
        raise ValueError(f"{what}: expected a numeric array, got dtype {A.dtype}")
    if A.ndim != 2:
        raise ValueError(
            f"{what}: expected a 2-D array of shape (n, {L.num_vars}), got shape {A.shape}"
        )
    if A.shape[1] != L.num_vars:
        raise ValueError(
            f"{what}: expected {L.num_vars} columns (one per variable), got {A.shape[1]}"
        )
    if A.dtype not in _CHECK_DTYPES:
        A = np.array(A, dtype=np.float64, order="C")
        Xf = A  # converted in place below
    else:
        A = np.ascontiguousarray(A)
        in_place = not copy and A.dtype == np.float64 and A.flags.writeable
        Xf = A if in_place else np.empty(A.shape, dtype=np.float64)
    # one pass: convert and check the categorical states (row blocks on the
    # query threads for large inputs)
    big = A.size >= _PARALLEL_CHECK_MIN and _numba_config.num_threads() > 1
    T = min(_numba_config.num_threads(), A.shape[0]) if big else 1
    bad = np.zeros(max(T, 1), dtype=np.uint8)
    if A.shape[0]:
        _threads.run(to_float_checked, T, A, state_limit, Xf, Xf is not A, bad, T)
    if not bad.any():
        return Xf
    _raise_data_error(L, A, Xf, what)
    raise ValueError(f"{what}: invalid categorical states")  # pragma: no cover


def _raise_data_error(L: Layout, A: np.ndarray, Xf: np.ndarray, what: str) -> None:
    """Raise the error naming the first bad categorical entry of ``Xf`` (= ``A``)."""
    cat = np.flatnonzero(L.var_kinds == VAR_CATEGORICAL)
    if cat.size:
        C = Xf if cat.size == Xf.shape[1] else Xf[:, cat]
        integral = A.dtype.kind in "biu"
        K = L.num_states[cat][None, :]
        bad = np.isnan(C) if not integral else np.zeros((1, 1), dtype=bool)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise ValueError(
                f"{what}: NaN in categorical column {cat[c]} (row {r}); categorical "
                "variables mark missing values with -1"
            )
        bad = C != np.floor(C) if not integral else bad
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise ValueError(
                f"{what}: column {cat[c]} (row {r}) holds {float(C[r, c])}; categorical "
                "variables expect integer states (missing = -1)"
            )
        bad = (C < -1) | (C >= K)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise ValueError(
                f"{what}: column {cat[c]} (row {r}) holds state {C[r, c]:g}, expected "
                f"a state in [0, {int(K[0, c])}) or -1 for missing"
            )
