"""Data pipelines on Dask: many inputs (maps, logs) -> chunked ``.npz`` data sets, in parallel.

``map_to_npz(items, fn, out_dir)`` runs ``fn(item) -> {name: array}`` for every item
(a list, or a Dask bag of items) on the workers and writes each result as one
``.npz`` file (written to a temporary name, then renamed: a crash leaves no partial
file). ``npz_array(paths, key)`` reads one array of those files back as a Dask
array chunked by file, ready for ``net.fit(X, client=...)`` or the ``*_dask``
inference functions. For DGSM, ``fn`` turns one map directory or robot log into
its polar grids and labels (e.g. with ``spnkit_dgsm.data``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..io import atomic_open

__all__ = ["map_to_npz", "npz_array"]


def _write_one(item: Any, index: int, fn: Callable[[Any], dict[str, np.ndarray]],
               out_dir: str, prefix: str) -> str:
    result = fn(item)
    if not isinstance(result, dict) or not result:
        raise TypeError(f"fn(item {index}): expected a non-empty dict of arrays, got "
                        f"{type(result).__name__}")
    arrays = {str(k): np.asarray(v) for k, v in result.items()}
    path = os.path.join(out_dir, f"{prefix}-{index:05d}.npz")
    with atomic_open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


def map_to_npz(items: Any, fn: Callable[[Any], dict[str, np.ndarray]],
               out_dir: str | os.PathLike, prefix: str = "part",
               client: Any = None) -> list[str]:
    """Apply ``fn`` to every item in parallel and write one ``.npz`` per item.

    Args:
        items: a sequence of inputs (paths, configs ...) or a Dask bag of them.
        fn: ``fn(item) -> {name: array}``; must be importable by the workers (a
            module-level function, or a ``functools.partial`` of one).
        out_dir: output directory (created; shared by the workers).
        prefix: file names are ``<prefix>-<index:05d>.npz``, index = item order.
        client: a ``distributed.Client``; default: the current one, else the local
            Dask scheduler.

    Returns:
        The written paths, in item order.
    """
    import dask
    import dask.bag as db

    if not callable(fn):
        raise TypeError(f"fn: expected a callable item -> dict of arrays, got {fn!r}")
    out = os.fspath(out_dir)
    os.makedirs(out, exist_ok=True)
    if isinstance(items, db.Bag):
        items = list(items.compute() if client is None else client.compute(items).result())
    if not isinstance(items, Sequence) or isinstance(items, (str, bytes)):
        raise TypeError(f"items: expected a sequence or a Dask bag, got {type(items).__name__}")
    tasks = [dask.delayed(_write_one, pure=False)(it, i, fn, out, prefix)
             for i, it in enumerate(items)]
    if client is not None:
        return list(client.gather(client.compute(tasks)))
    return list(dask.compute(*tasks))


def _load_key(path: str, key: str) -> np.ndarray:
    with np.load(path) as z:
        if key not in z:
            raise KeyError(f"{path}: no array {key!r} (has {sorted(z.files)})")
        return z[key]


def _npz_header(path: str, key: str) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype of array ``key`` in an ``.npz`` file, without reading the data."""
    import zipfile

    with zipfile.ZipFile(path) as zf:
        names = [n[:-4] for n in zf.namelist() if n.endswith(".npy")]
        if key not in names:
            raise KeyError(f"{path}: no array {key!r} (has {sorted(names)})")
        with zf.open(key + ".npy") as f:
            major, _ = np.lib.format.read_magic(f)
            read = (np.lib.format.read_array_header_1_0 if major == 1
                    else np.lib.format.read_array_header_2_0)
            shape, _, dtype = read(f)
    return shape, dtype


def npz_array(paths: Sequence[str | os.PathLike], key: str = "X") -> Any:
    """Array ``key`` of every ``.npz`` file, stacked by rows as a Dask array (one chunk per file).

    Shapes are read from the file headers on the caller, the data only by the tasks.
    """
    import dask
    import dask.array as da

    if not len(paths):
        raise ValueError("paths: expected at least one .npz file, got none")
    blocks = []
    for p in paths:
        p = os.fspath(p)
        shape, dtype = _npz_header(p, key)
        blocks.append(da.from_delayed(dask.delayed(_load_key)(p, key), shape, dtype=dtype))
    return da.concatenate(blocks, axis=0)
