"""Model files: one ``.spn`` zip archive holding ``model.json`` and ``arrays.npz``.

Layout (format version 1):

``model.json`` (UTF-8 JSON)::

    {
      "format": "spnkit-model",          # marker: anything else is a foreign file
      "format_version": 1,               # newer versions are refused with a clear error
      "spnkit_version": "0.1.0",
      "num_nodes": N, "num_edges": E, "num_vars": V,
      "node_names": [null | str, ...],   # per node, compiled order
      "leaf_types": [{"kind": "gaussian", "params": ["mean", "std"]}, ...],
      "metadata": {...}                   # user data (JSON values), e.g. class names
    }

``arrays.npz`` (numpy, loaded with ``allow_pickle=False``): ``kind`` (int8, N: 0
indicator, 1 other leaf, 2 sum, 3 product), ``child_ptr`` (N+1), ``child_idx`` (E),
``sum_weights`` (one per sum edge), ``leaf_var``, ``leaf_state``,
``indicator_states`` (N, -1 = unspecified) and per leaf type ``leaf.<kind>.nodes``
and ``leaf.<kind>.<param>`` (the leaf type's packed parameters).

Nodes are stored in the compiled (topological) order, so loading reproduces the
same layout, the same ``net.weights`` order and the same node indices. Loading
rebuilds the IR and validates it, so a file can never produce an invalid network.
Writes are atomic (temporary file in the same directory, then ``os.replace``).
"""

from __future__ import annotations

import contextlib
import io as _io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidStructureError, ModelFileError
from .structure.nodes import Bernoulli, Categorical, Gaussian, Indicator, Node, Product, Sum

__all__ = ["FORMAT", "FORMAT_VERSION", "load", "save"]

FORMAT = "spnkit-model"
FORMAT_VERSION = 1
_BUILTIN_LEAVES: dict[str, type] = {
    c.kind: c for c in (Indicator, Categorical, Bernoulli, Gaussian)
}


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb"):
    """Open ``path`` for writing atomically: a temporary file in the same directory,
    fsynced and moved over ``path`` with ``os.replace`` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def save(net: Any, path: str | os.PathLike, metadata: dict[str, Any] | None = None) -> None:
    """Write a compiled network (``CompiledSPN``) or an IR root to ``path`` (atomic).

    ``metadata`` (JSON-serialisable) is merged over ``net.metadata`` and stored.
    """
    from . import __version__
    from .compiled import CompiledSPN, compile

    if isinstance(net, Node):
        net = compile(net)
    if not isinstance(net, CompiledSPN):
        raise TypeError(f"save: expected a CompiledSPN or a Node, got {type(net).__name__}")
    meta = dict(net.metadata)
    if metadata:
        meta.update(metadata)
    try:
        meta_json = json.loads(json.dumps(meta))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"metadata: expected JSON-serialisable values ({exc})") from None
    arrays, info = net.to_arrays()
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "spnkit_version": __version__,
        **info,
        "metadata": meta_json,
    }
    npz = _io.BytesIO()
    np.savez(npz, **arrays)
    buf = _io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("model.json", json.dumps(doc, indent=1))
        zf.writestr("arrays.npz", npz.getvalue())
    _atomic_write_bytes(Path(path), buf.getvalue())


def _leaf_class(kind: str, extra: dict[str, type] | None) -> type:
    if extra and kind in extra:
        return extra[kind]
    if kind in _BUILTIN_LEAVES:
        return _BUILTIN_LEAVES[kind]
    try:  # leaf types registered by plugins
        from .plugins import get_registry

        for entry in get_registry().leaf_kinds.values():
            cls = entry.leaf_class
            if getattr(cls, "kind", None) == kind:
                return cls
    except Exception:  # noqa: BLE001, S110 - plugin system broken: report the kind below
        pass
    raise ModelFileError(
        f"model file uses leaf type {kind!r}, which is not built in nor registered by a "
        "plugin (install the plugin, or pass leaf_types={kind: LeafClass} to load)"
    )


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    if not path.exists():
        raise FileNotFoundError(f"model file not found: {path}")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise ModelFileError(
            f"{path}: not a spnkit model file (expected a zip archive with model.json and "
            "arrays.npz; the file is corrupt, truncated or of another format)"
        ) from None
    with zf:
        names = set(zf.namelist())
        if "model.json" not in names or "arrays.npz" not in names:
            raise ModelFileError(
                f"{path}: not a spnkit model file (missing model.json or arrays.npz; "
                f"found {sorted(names)[:5]})"
            )
        try:
            doc = json.loads(zf.read("model.json").decode("utf-8"))
            raw = zf.read("arrays.npz")
        except (zipfile.BadZipFile, OSError, EOFError, ValueError, UnicodeDecodeError) as exc:
            raise ModelFileError(f"{path}: corrupt model file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not a spnkit model file (no \"format\": \"{FORMAT}\")")
    ver = doc.get("format_version")
    if not isinstance(ver, int):
        raise ModelFileError(f"{path}: corrupt model file (format_version {ver!r})")
    if ver > FORMAT_VERSION:
        raise ModelFileError(
            f"{path}: written by a newer spnkit (format version {ver}, this version reads "
            f"up to {FORMAT_VERSION}); upgrade spnkit to load it"
        )
    try:
        with np.load(_io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any numpy failure means a corrupt file
        raise ModelFileError(f"{path}: corrupt array data in model file ({exc})") from None
    return doc, arrays


def _need(arrays: dict[str, np.ndarray], key: str, path: Path) -> np.ndarray:
    if key not in arrays:
        raise ModelFileError(f"{path}: corrupt model file (array {key!r} missing)")
    return arrays[key]


def load(path: str | os.PathLike, leaf_types: dict[str, type] | None = None) -> Any:
    """Load a model written by :func:`save`; returns a ``CompiledSPN``.

    Corrupt, truncated, foreign or newer-version files raise
    :class:`~spnkit.errors.ModelFileError`.
    """
    from .compiled import CompiledSPN
    from .structure.validity import validate

    path = Path(path)
    doc, arrays = _read(path)
    return from_arrays(arrays, doc, leaf_types, source=path)


def from_arrays(arrays: dict[str, np.ndarray], doc: dict[str, Any],
                leaf_types: dict[str, type] | None = None, source: Any = "arrays") -> Any:
    """A ``CompiledSPN`` from the output of ``CompiledSPN.to_arrays`` (checked).

    ``doc`` holds at least ``node_names`` and ``leaf_types`` (and ``metadata``);
    inconsistent input raises :class:`~spnkit.errors.ModelFileError` naming
    ``source``.
    """
    from .compiled import CompiledSPN
    from .structure.validity import validate

    path = source
    try:
        kind = _need(arrays, "kind", path).astype(np.int64)
        ptr = _need(arrays, "child_ptr", path).astype(np.int64)
        ch = _need(arrays, "child_idx", path).astype(np.int64)
        w = _need(arrays, "sum_weights", path).astype(np.float64)
        leaf_var = _need(arrays, "leaf_var", path).astype(np.int64)
        leaf_state = _need(arrays, "leaf_state", path).astype(np.int64)
        ind_states = _need(arrays, "indicator_states", path).astype(np.int64)
        names = doc.get("node_names")
        N = kind.shape[0]
        if (
            not isinstance(names, list)
            or len(names) != N
            or ptr.shape != (N + 1,)
            or ptr[0] != 0
            or np.any(np.diff(ptr) < 0)
            or ptr[-1] != ch.shape[0]
            or leaf_var.shape != (N,)
            or leaf_state.shape != (N,)
            or ind_states.shape != (N,)
            or N == 0
        ):
            raise ModelFileError(f"{path}: corrupt model file (inconsistent array shapes)")
        owner = np.repeat(np.arange(N), np.diff(ptr))
        if ch.size and (np.any(ch < 0) or np.any(ch >= owner)):
            raise ModelFileError(
                f"{path}: corrupt model file (children must precede their parents)"
            )
        n_sum_edges = int(np.diff(ptr)[kind == 2].sum())
        if w.shape != (n_sum_edges,):
            raise ModelFileError(
                f"{path}: corrupt model file ({w.size} weights for {n_sum_edges} sum edges)"
            )
        generic: dict[int, tuple[type, dict[str, np.ndarray], int]] = {}
        for lt in doc.get("leaf_types", []):
            k = lt["kind"]
            cls = _leaf_class(k, leaf_types)
            nodes = _need(arrays, f"leaf.{k}.nodes", path).astype(np.int64)
            params = {p: _need(arrays, f"leaf.{k}.{p}", path) for p in lt["params"]}
            for j, n in enumerate(nodes):
                generic[int(n)] = (cls, params, j)
        built: list[Node] = []
        wpos = 0
        for n in range(N):
            k = int(kind[n])
            name = names[n]
            if k == 0:
                st = int(ind_states[n])
                built.append(Indicator(int(leaf_var[n]), int(leaf_state[n]),
                                       None if st < 0 else st, name=name))
            elif k == 1:
                if n not in generic:
                    raise ModelFileError(f"{path}: corrupt model file (leaf {n} has no type)")
                cls, params, j = generic[n]
                built.append(cls.unpack(params, j, int(leaf_var[n]), name))
            elif k in (2, 3):
                kids = [built[c] for c in ch[ptr[n]:ptr[n + 1]]]
                if k == 2:
                    d = len(kids)
                    built.append(Sum(kids, w[wpos:wpos + d], name=name))
                    wpos += d
                else:
                    built.append(Product(kids, name=name))
            else:
                raise ModelFileError(f"{path}: corrupt model file (node kind {k})")
        reach = [False] * N
        reach[N - 1] = True
        ptr_l, ch_l = ptr.tolist(), ch.tolist()
        for n in range(N - 1, -1, -1):
            if reach[n]:
                for c in ch_l[ptr_l[n]:ptr_l[n + 1]]:
                    reach[c] = True
        if not all(reach):
            raise ModelFileError(
                f"{path}: corrupt model file ({N - sum(reach)} nodes unreachable from the root)"
            )
        # children precede parents and all nodes are reachable: a topological order
        report = validate(built[-1], _order=built)
    except ModelFileError:
        raise
    except InvalidStructureError as exc:
        raise ModelFileError(f"{path}: model file holds an invalid network: {exc}") from None
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ModelFileError(f"{path}: corrupt model file ({type(exc).__name__}: {exc})") from None
    net = CompiledSPN.from_order(built, report)
    net.metadata = dict(doc.get("metadata") or {})
    return net
