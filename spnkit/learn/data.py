"""Training data as one array or as chunks (for data larger than memory)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numpy as np

__all__ = ["ArrayChunks", "DataSource", "NpyChunks", "as_source"]


class ArrayChunks:
    """Re-iterable view of an array as consecutive chunks of ``chunk_size`` rows."""

    def __init__(self, X: np.ndarray, chunk_size: int = 4096) -> None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) \
                or chunk_size < 1:
            raise ValueError(f"chunk_size: expected a positive int, got {chunk_size!r}")
        self.X = X
        self.chunk_size = int(chunk_size)

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(0, len(self.X), self.chunk_size):
            yield self.X[i : i + self.chunk_size]

    def __len__(self) -> int:
        return (len(self.X) + self.chunk_size - 1) // self.chunk_size


class NpyChunks(ArrayChunks):
    """Chunks of a ``.npy`` file read through a memory map (never loaded whole)."""

    def __init__(self, path: str | os.PathLike, chunk_size: int = 4096) -> None:
        super().__init__(np.load(os.fspath(path), mmap_mode="r"), chunk_size)
        self.path = os.fspath(path)

    def __iter__(self) -> Iterator[np.ndarray]:
        for chunk in super().__iter__():
            yield np.array(chunk)  # copy one chunk into memory


DataSource = np.ndarray | Iterable[np.ndarray] | Callable[[], Iterable[np.ndarray]]


class _Source:
    """Normalised data: ``chunks()`` yields arrays, fresh on every call."""

    def __init__(self, array: np.ndarray | None, factory: Callable[[], Iterable[Any]] | None):
        self.array = array
        self._factory = factory

    @property
    def in_memory(self) -> bool:
        return self.array is not None

    def chunks(self, chunk_size: int | None = None) -> Iterator[np.ndarray]:
        if self.array is not None:
            if chunk_size is None or chunk_size >= len(self.array):
                yield self.array
            else:
                yield from ArrayChunks(self.array, chunk_size)
            return
        any_chunk = False
        for i, c in enumerate(self._factory()):
            arr = _as_2d(c, f"chunk {i}")
            if len(arr):
                any_chunk = True
                yield arr
        if not any_chunk:
            raise ValueError("training data: expected at least one row, got no rows in any chunk")


def _as_2d(X: Any, what: str) -> np.ndarray:
    try:
        arr = np.asarray(X)
    except Exception as exc:  # pragma: no cover - numpy raises many types
        raise TypeError(f"{what}: expected an array of shape (n, num_vars), got "
                        f"{type(X).__name__}") from exc
    if arr.dtype == object:
        raise TypeError(f"{what}: expected a numeric array of shape (n, num_vars), got an "
                        "object array")
    if arr.ndim != 2:
        raise ValueError(f"{what}: expected a 2-D array of shape (n, num_vars), got shape "
                         f"{arr.shape}")
    return arr


def as_source(X: DataSource) -> _Source:
    """Accept an array, a re-iterable of chunks, or a callable returning chunks.

    A one-shot iterator (e.g. a generator object) cannot be re-read every
    iteration; pass a list, an :class:`ArrayChunks`/:class:`NpyChunks`, or a
    function that returns a fresh iterator instead.
    """
    if isinstance(X, np.ndarray) or (
        isinstance(X, (list, tuple)) and X and not isinstance(X[0], np.ndarray)
    ):
        arr = _as_2d(X, "X")
        if len(arr) == 0:
            raise ValueError("X: expected at least one row of training data, got 0 rows")
        return _Source(arr, None)
    if callable(X):
        return _Source(None, X)
    if isinstance(X, Iterator):
        raise TypeError(
            "X: got a one-shot iterator, but training reads the data once per iteration; "
            "pass a list of chunks, spnkit.learn.ArrayChunks / NpyChunks, or a callable "
            "returning a fresh iterator of chunks"
        )
    if isinstance(X, Iterable):
        return _Source(None, lambda: X)
    raise TypeError(f"X: expected an array, an iterable of chunks or a callable, got "
                    f"{type(X).__name__}")
